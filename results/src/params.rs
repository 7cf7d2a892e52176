//! Writing the parameter-file: read the current file, set the new entries,
//! keep the previous version in `<name>.history/`, and replace the file
//! atomically (write, fsync, rename), so the production program never reads a
//! torn or half-updated file.

use crate::rundir::write_atomic;
use crate::{Error, io};
use engine::params::{ParamEntry, ParamFile};
use std::path::{Path, PathBuf};

/// What an update did.
#[derive(Debug, Clone, PartialEq)]
pub struct Updated {
    pub path: PathBuf,
    /// Where the previous version was kept (none for a new file).
    pub previous: Option<PathBuf>,
}

/// Sets `entries` in the parameter-file at `path` for `material`.
pub fn update(
    path: &Path,
    material: &str,
    entries: Vec<ParamEntry>,
    stamp: &str,
) -> Result<Updated, Error> {
    let old_text = match std::fs::read_to_string(path) {
        Ok(t) => Some(t),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io(path)(e)),
    };
    let mut file = match &old_text {
        Some(t) => ParamFile::parse(t).map_err(|e| Error::Format {
            path: path.display().to_string(),
            message: format!(
                "not a parameter-file ({}{}); not overwritten",
                e.message,
                e.line.map(|l| format!(" at line {l}")).unwrap_or_default()
            ),
        })?,
        None => ParamFile::new(material),
    };
    if file.material != material {
        return Err(Error::Format {
            path: path.display().to_string(),
            message: format!(
                "is the parameter-file of {}, not of {material}; not overwritten",
                file.material
            ),
        });
    }
    for e in entries {
        file.upsert(e);
    }
    replace(path, old_text.as_deref(), &file.to_yaml(), stamp)
}

/// Replaces `path` (whose current text is `old`) by `new` atomically, keeping
/// the old text as `<name>.history/<stamp>.yaml`.
fn replace(path: &Path, old: Option<&str>, new: &str, stamp: &str) -> Result<Updated, Error> {
    let previous = match old {
        Some(t) => {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let keep = path
                .with_file_name(format!("{name}.history"))
                .join(format!("{stamp}.yaml"));
            write_atomic(&keep, t.as_bytes())?;
            Some(keep)
        }
        None => None,
    };
    write_atomic(path, new.as_bytes())?;
    Ok(Updated {
        path: path.to_path_buf(),
        previous,
    })
}

/// Writes an offset table to `path`, keeping the previous version; refuses to
/// replace a file that is not an offset table of the same material.
pub fn write_offsets(
    path: &Path,
    table: &engine::offset::OffsetTable,
    stamp: &str,
) -> Result<Updated, Error> {
    let old = match std::fs::read_to_string(path) {
        Ok(t) => Some(t),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io(path)(e)),
    };
    if let Some(t) = &old {
        let current = engine::offset::OffsetTable::parse(t).map_err(|e| Error::Format {
            path: path.display().to_string(),
            message: format!("not an offset table ({}); not overwritten", e.message),
        })?;
        if current.material != table.material {
            return Err(Error::Format {
                path: path.display().to_string(),
                message: format!(
                    "is the offset table of {}, not of {}; not overwritten",
                    current.material, table.material
                ),
            });
        }
    }
    replace(path, old.as_deref(), &table.to_yaml(), stamp)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(beta: f64, h: f64, run: &str) -> ParamEntry {
        ParamEntry {
            beta_deg: beta,
            preheat_s: 3.0,
            heating_s: h,
            run_id: run.into(),
            updated_at: "2026-12-12T00:00:00Z".into(),
            expected_beta_deg: Some(beta + 2.0),
        }
    }

    #[test]
    fn creates_then_updates_keeping_the_previous_version() {
        let dir = std::env::temp_dir().join(format!("planrun-params-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("params").join("TC960.yaml");
        let first = update(&path, "TC960", vec![entry(-45.0, 1.5, "r1")], "s1").unwrap();
        assert_eq!(first.previous, None);
        let v1 = std::fs::read_to_string(&path).unwrap();
        let second = update(
            &path,
            "TC960",
            vec![entry(-45.0, 1.7, "r2"), entry(-30.0, 1.0, "r2")],
            "s2",
        )
        .unwrap();
        let kept = second.previous.unwrap();
        assert_eq!(std::fs::read_to_string(&kept).unwrap(), v1);
        let now = ParamFile::parse(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(now.entries.len(), 2);
        assert_eq!(now.entries[0].heating_s, 1.7);
        assert_eq!(now.entries[0].run_id, "r2");
        // No temporary files are left behind.
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_to_overwrite_a_foreign_file() {
        let dir = std::env::temp_dir().join(format!("planrun-params-bad-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("TC960.yaml");
        std::fs::write(&path, "something: else\n").unwrap();
        assert!(update(&path, "TC960", vec![entry(-45.0, 1.5, "r")], "s").is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "something: else\n");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
