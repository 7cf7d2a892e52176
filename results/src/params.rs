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
    table: &engine::offsets::OffsetTable,
    stamp: &str,
) -> Result<Updated, Error> {
    let old = match std::fs::read_to_string(path) {
        Ok(t) => Some(t),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io(path)(e)),
    };
    if let Some(t) = &old {
        let current = engine::offsets::OffsetTable::parse(t).map_err(|e| Error::Format {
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

/// One version of a parameter-file or offset table: the current one or one
/// kept in its history.
#[derive(Debug, Clone, PartialEq)]
pub struct Version {
    /// `current`, or the history file's stem (the run or rollback that
    /// replaced it, which sorts by time).
    pub name: String,
    pub path: PathBuf,
    pub text: String,
}

fn history_dir(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{name}.history"))
}

/// Every version, newest first (the current one first).
pub fn versions(path: &Path) -> Result<Vec<Version>, Error> {
    let mut out = Vec::new();
    match std::fs::read_to_string(path) {
        Ok(text) => out.push(Version {
            name: "current".into(),
            path: path.to_path_buf(),
            text,
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(path)(e)),
    }
    let dir = history_dir(path);
    let mut kept: Vec<Version> = match std::fs::read_dir(&dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
            .map(|p| {
                let text = std::fs::read_to_string(&p).map_err(io(&p))?;
                Ok(Version {
                    name: p
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                    path: p,
                    text,
                })
            })
            .collect::<Result<_, Error>>()?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(io(&dir)(e)),
    };
    kept.sort_by(|a, b| b.name.cmp(&a.name));
    out.extend(kept);
    Ok(out)
}

/// Puts version `name` (default: the newest kept one) back as the current
/// file; the replaced current file is kept in the history as `stamp`.
pub fn rollback(path: &Path, name: Option<&str>, stamp: &str) -> Result<Updated, Error> {
    let all = versions(path)?;
    let current = all.iter().find(|v| v.name == "current");
    let target = match name {
        Some(n) => all.iter().find(|v| v.name == n && v.name != "current"),
        None => all.iter().find(|v| v.name != "current"),
    }
    .ok_or_else(|| Error::Format {
        path: path.display().to_string(),
        message: match name {
            Some(n) => format!("has no kept version `{n}` (see `planrun params history`)"),
            None => "has no earlier version to roll back to".into(),
        },
    })?;
    replace(path, current.map(|c| c.text.as_str()), &target.text, stamp)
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
            reason: Some("test".into()),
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
    fn history_lists_versions_and_rollback_restores_one() {
        let dir = std::env::temp_dir().join(format!("planrun-params-rb-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("TC960.yaml");
        update(
            &path,
            "TC960",
            vec![entry(-45.0, 1.5, "r1")],
            "20260101T000000Z-a",
        )
        .unwrap();
        let v1 = std::fs::read_to_string(&path).unwrap();
        update(
            &path,
            "TC960",
            vec![entry(-45.0, 1.9, "r2")],
            "20260102T000000Z-b",
        )
        .unwrap();
        let v2 = std::fs::read_to_string(&path).unwrap();
        let all = versions(&path).unwrap();
        assert_eq!(
            all.iter().map(|v| v.name.as_str()).collect::<Vec<_>>(),
            vec!["current", "20260102T000000Z-b"]
        );
        assert_eq!(all[1].text, v1);
        rollback(&path, None, "20260103T000000Z-rollback").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), v1);
        // The rolled-back version is kept too: nothing is lost.
        let all = versions(&path).unwrap();
        assert_eq!(all.len(), 3);
        assert_eq!(all[1].name, "20260103T000000Z-rollback");
        assert_eq!(all[1].text, v2);
        assert!(rollback(&path, Some("nope"), "x").is_err());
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
