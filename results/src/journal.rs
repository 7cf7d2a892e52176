//! The run journal: one JSON line per cycle, appended as each cycle ends. On a
//! real cell every line is synced before the next cycle begins, so a completed
//! specimen is never lost; the simulated cell groups syncs to stay fast. The
//! journal is the record of truth; the parquet table is derived from it.

use crate::{Error, io};
use engine::cell::{RecordError, Recorder};
use engine::record::CycleRecord;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncPolicy {
    /// Flush and fsync after every cycle (real cells).
    EveryCycle,
    /// Flush every `n` cycles and fsync at the end (simulations).
    Grouped(u32),
}

pub struct Journal {
    path: PathBuf,
    out: BufWriter<File>,
    policy: SyncPolicy,
    since_flush: u32,
    cycles: Vec<CycleRecord>,
    line: Vec<u8>,
}

impl Journal {
    pub fn create(path: &Path, policy: SyncPolicy) -> Result<Journal, Error> {
        let f = File::options()
            .create_new(true)
            .append(true)
            .open(path)
            .map_err(io(path))?;
        Ok(Journal {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, f),
            policy,
            since_flush: 0,
            cycles: Vec::new(),
            line: Vec::with_capacity(1024),
        })
    }

    /// The cycles recorded so far.
    pub fn cycles(&self) -> &[CycleRecord] {
        &self.cycles
    }

    /// Flushes and syncs everything written.
    pub fn sync(&mut self) -> Result<(), Error> {
        self.out.flush().map_err(io(&self.path))?;
        self.out.get_ref().sync_data().map_err(io(&self.path))?;
        self.since_flush = 0;
        Ok(())
    }

    /// Syncs and returns the recorded cycles.
    pub fn finish(mut self) -> Result<Vec<CycleRecord>, Error> {
        self.sync()?;
        Ok(self.cycles)
    }

    fn append(&mut self, cycle: &CycleRecord) -> std::io::Result<()> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, cycle)?;
        self.line.push(b'\n');
        self.out.write_all(&self.line)?;
        match self.policy {
            SyncPolicy::EveryCycle => {
                self.out.flush()?;
                self.out.get_ref().sync_data()?;
            }
            SyncPolicy::Grouped(n) => {
                self.since_flush += 1;
                if self.since_flush >= n {
                    self.out.flush()?;
                    self.since_flush = 0;
                }
            }
        }
        Ok(())
    }
}

impl Recorder for Journal {
    fn record(&mut self, cycle: &CycleRecord) -> Result<(), RecordError> {
        self.append(cycle)
            .map_err(|e| RecordError(format!("{}: {e}", self.path.display())))?;
        self.cycles.push(cycle.clone());
        Ok(())
    }
}

/// Reads a journal back. A torn last line (a crash mid-write) is ignored; any
/// other bad line is an error.
pub fn read(path: &Path) -> Result<Vec<CycleRecord>, Error> {
    let f = File::open(path).map_err(io(path))?;
    let lines: Vec<String> = BufReader::new(f)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(io(path))?;
    let mut out = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str(line) {
            Ok(c) => out.push(c),
            Err(_) if i + 1 == lines.len() => break,
            Err(e) => {
                return Err(Error::Format {
                    path: path.display().to_string(),
                    message: format!("line {}: {e}", i + 1),
                });
            }
        }
    }
    Ok(out)
}
