//! A run's folder: `<out>/<run id>/` with the manifest, the journal, the cycle
//! table and the fits. Run ids sort by start time and name the plan and seed.

use crate::{Error, io};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct RunDir {
    pub id: String,
    pub path: PathBuf,
}

pub const MANIFEST: &str = "manifest.json";
pub const JOURNAL: &str = "journal.jsonl";
pub const CYCLES: &str = "cycles.parquet";
pub const CHOICE: &str = "choice.json";
pub const OFFSETS: &str = "offsets.json";
pub const CONTROL: &str = "control.json";
/// A simulation's folder holds its summary (and no manifest).
pub const SUMMARY: &str = "summary.json";

impl RunDir {
    /// Creates a new, empty run folder under `out`. The id is
    /// `<UTC start>-<plan>-s<seed>`, with a suffix if that folder exists.
    pub fn create(
        out: &Path,
        started: time::OffsetDateTime,
        plan: &str,
        seed: u64,
    ) -> Result<RunDir, Error> {
        Self::create_with(out, started, plan, seed, |_| Ok(()))
    }

    /// Creates a run folder with its first files in one step: `fill` writes
    /// them into a hidden folder, which is then renamed into place. A
    /// process killed before the rename leaves only the hidden folder (not a
    /// run, and never listed), so a run folder always has its manifest.
    pub fn create_with(
        out: &Path,
        started: time::OffsetDateTime,
        plan: &str,
        seed: u64,
        mut fill: impl FnMut(&RunDir) -> Result<(), Error>,
    ) -> Result<RunDir, Error> {
        std::fs::create_dir_all(out).map_err(io(out))?;
        let base = format!("{}-{plan}-s{seed}", stamp(started));
        for n in 0..1000 {
            let id = if n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            };
            let path = out.join(&id);
            if path.exists() {
                continue;
            }
            let partial = out.join(format!(".{id}.partial-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&partial);
            std::fs::create_dir(&partial).map_err(io(&partial))?;
            if let Err(e) = fill(&RunDir {
                id: id.clone(),
                path: partial.clone(),
            }) {
                let _ = std::fs::remove_dir_all(&partial);
                return Err(e);
            }
            match std::fs::rename(&partial, &path) {
                Ok(()) => {
                    // The rename reaches the disk with the folder's parent.
                    if let Ok(d) = std::fs::File::open(out) {
                        let _ = d.sync_all();
                    }
                    return Ok(RunDir { id, path });
                }
                // Taken meanwhile: the next name, with files naming it.
                Err(_) if path.exists() => {
                    let _ = std::fs::remove_dir_all(&partial);
                    continue;
                }
                Err(e) => return Err(io(&path)(e)),
            }
        }
        Err(Error::Format {
            path: out.display().to_string(),
            message: format!("too many runs named {base}"),
        })
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }
}

/// A UTC time as `YYYYmmddTHHMMSSZ`: run ids and history versions start
/// with it, so that they sort by time.
pub fn stamp(t: time::OffsetDateTime) -> String {
    format!(
        "{:04}{:02}{:02}T{:02}{:02}{:02}Z",
        t.year(),
        t.month() as u8,
        t.day(),
        t.hour(),
        t.minute(),
        t.second()
    )
}

/// The runs under `out` with their manifests, oldest first. Folders without a
/// readable manifest are not runs and are skipped.
pub fn list(out: &Path) -> Result<Vec<(RunDir, crate::Manifest)>, Error> {
    let entries = match std::fs::read_dir(out) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(out)(e)),
    };
    let mut runs = Vec::new();
    for entry in entries {
        let entry = entry.map_err(io(out))?;
        // Hidden folders are partial run folders (or not planrun's).
        if entry.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        let path = entry.path();
        let Ok(m) = crate::Manifest::read(&path.join(MANIFEST)) else {
            continue;
        };
        runs.push((
            RunDir {
                id: m.run_id.clone(),
                path,
            },
            m,
        ));
    }
    runs.sort_by(|a, b| (&a.1.started_at, &a.0.id).cmp(&(&b.1.started_at, &b.0.id)));
    Ok(runs)
}

/// One run per cell at a time: an exclusive lock on `<out>/.cell-<name>.lock`,
/// which names the run holding it. The operating system releases it when the
/// holder ends, however it ends (a crash, SIGKILL), so it never goes stale.
#[derive(Debug)]
pub struct CellLock {
    file: std::fs::File,
    path: PathBuf,
}

impl CellLock {
    /// Takes the cell, or says which run holds it. Nothing else is touched
    /// before it is held.
    pub fn acquire(out: &Path, cell: &str) -> Result<CellLock, Error> {
        use std::io::Read;
        std::fs::create_dir_all(out).map_err(io(out))?;
        let path = out.join(format!(".cell-{cell}.lock"));
        let mut f = std::fs::File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io(&path))?;
        if f.try_lock().is_err() {
            let mut holder = String::new();
            let _ = f.read_to_string(&mut holder);
            return Err(Error::Busy {
                cell: cell.into(),
                holder: holder.trim().to_string(),
            });
        }
        Ok(CellLock { file: f, path })
    }

    /// Names the run holding the cell, for anyone refused it.
    pub fn name(&mut self, run_id: &str) -> Result<(), Error> {
        use std::io::{Seek, Write};
        self.file.set_len(0).map_err(io(&self.path))?;
        self.file
            .seek(std::io::SeekFrom::Start(0))
            .map_err(io(&self.path))?;
        writeln!(self.file, "{run_id}").map_err(io(&self.path))
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder,
/// synced, then renamed over `path`, and the folder synced, so that a crash
/// leaves either the old file or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(bytes).map_err(io(&tmp))?;
    f.sync_all().map_err(io(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io(path))?;
    if let Ok(d) = std::fs::File::open(dir) {
        // Not every filesystem can sync a folder; the rename is still atomic.
        let _ = d.sync_all();
    }
    Ok(())
}
