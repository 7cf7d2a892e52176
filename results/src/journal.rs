//! The run journal: JSON lines appended as the run goes: `{"progress": ...}`
//! when a cycle starts and when its lamp is about to go on, `{"cycle": ...}`
//! when it ends, each line with its `format_version` ([`Line`]). On a real cell every line is synced before the cell moves on,
//! so a completed specimen is never lost and after a crash the journal says
//! how far each specimen got; the simulated cell groups syncs to stay fast.
//! The journal is the record of truth; the parquet table is derived from it.

use crate::formats::{FORMAT_VERSION, newer, version_1};
use crate::{Error, io};
use engine::cell::{RecordError, Recorder};
use engine::design::CyclePoint;
use engine::record::{CycleRecord, Phase};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncPolicy {
    /// Fsync every entry (real cells): nothing is lost even to a power cut.
    EveryCycle,
    /// Fsync every `n` entries and at the end (simulations); every entry
    /// still reaches the operating system at once.
    Grouped(u32),
}

/// One line of the journal: its format version and either how far a cycle
/// got or a cycle that ended. A line without `format_version` is of
/// version 1, whose shape is the same.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(
    title = "planrun journal.jsonl line",
    description = "One line of a run's journal: a cycle's progress, or the record of a cycle that ended.",
    extend("oneOf" = [{"required": ["progress"]}, {"required": ["cycle"]}])
)]
pub struct Line {
    /// 1; a line without it is of version 1.
    #[serde(default = "version_1")]
    #[schemars(range(min = 1, max = 1))]
    pub format_version: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub progress: Option<Progress>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle: Option<CycleRecord>,
}

/// How far a cycle got: written when it starts and before its lamp goes on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Progress {
    pub seq: u32,
    pub point: CyclePoint,
    pub phase: Phase,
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
        Ok(Self::with(path, f, policy, Vec::new()))
    }

    /// Opens an existing journal to go on appending (a resumed run), with the
    /// cycles it already holds.
    pub fn append_to(
        path: &Path,
        policy: SyncPolicy,
        cycles: Vec<CycleRecord>,
    ) -> Result<Journal, Error> {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = File::options()
            .read(true)
            .append(true)
            .open(path)
            .map_err(io(path))?;
        // A torn last line from the crash must not glue onto the next entry.
        let len = f.metadata().map_err(io(path))?.len();
        if len > 0 {
            f.seek(SeekFrom::Start(len - 1)).map_err(io(path))?;
            let mut last = [0u8; 1];
            f.read_exact(&mut last).map_err(io(path))?;
            if last[0] != b'\n' {
                f.write_all(b"\n").map_err(io(path))?;
            }
        }
        Ok(Self::with(path, f, policy, cycles))
    }

    fn with(path: &Path, f: File, policy: SyncPolicy, cycles: Vec<CycleRecord>) -> Journal {
        Journal {
            path: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, f),
            policy,
            since_flush: 0,
            cycles,
            line: Vec::with_capacity(1024),
        }
    }

    /// Appends records that the run itself did not produce (a resumed run's
    /// scrapped specimens).
    pub fn add(&mut self, cycle: &CycleRecord) -> Result<(), Error> {
        self.record(cycle).map_err(|e| Error::Format {
            path: self.path.display().to_string(),
            message: e.to_string(),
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

    fn append(&mut self, entry: &Line) -> std::io::Result<()> {
        self.line.clear();
        serde_json::to_writer(&mut self.line, entry)?;
        self.line.push(b'\n');
        self.out.write_all(&self.line)?;
        // Every entry reaches the operating system before the cell moves on,
        // so killing the process loses nothing; only the fsync (against
        // power loss) is grouped for simulations.
        self.out.flush()?;
        match self.policy {
            SyncPolicy::EveryCycle => self.out.get_ref().sync_data()?,
            SyncPolicy::Grouped(n) => {
                self.since_flush += 1;
                if self.since_flush >= n {
                    self.out.get_ref().sync_data()?;
                    self.since_flush = 0;
                }
            }
        }
        Ok(())
    }
}

impl Recorder for Journal {
    fn record(&mut self, cycle: &CycleRecord) -> Result<(), RecordError> {
        let mut line = Line {
            format_version: FORMAT_VERSION,
            progress: None,
            cycle: Some(cycle.clone()),
        };
        self.append(&line)
            .map_err(|e| RecordError(format!("{}: {e}", self.path.display())))?;
        self.cycles.extend(line.cycle.take());
        Ok(())
    }

    fn progress(&mut self, seq: u32, point: &CyclePoint, phase: Phase) -> Result<(), RecordError> {
        self.append(&Line {
            format_version: FORMAT_VERSION,
            progress: Some(Progress {
                seq,
                point: *point,
                phase,
            }),
            cycle: None,
        })
        .map_err(|e| RecordError(format!("{}: {e}", self.path.display())))
    }
}

/// What a journal holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contents {
    /// Every ended cycle, in order.
    pub cycles: Vec<CycleRecord>,
    /// Cycles that started but never ended (the run stopped during them):
    /// their last progress entry.
    pub unfinished: Vec<(u32, CyclePoint, Phase)>,
}

/// Reads a journal's cycles.
pub fn read(path: &Path) -> Result<Vec<CycleRecord>, Error> {
    Ok(read_all(path)?.cycles)
}

/// Reads a journal back. A torn last line (a crash mid-write) is ignored; any
/// other bad line is an error.
pub fn read_all(path: &Path) -> Result<Contents, Error> {
    let f = File::open(path).map_err(io(path))?;
    let lines: Vec<String> = BufReader::new(f)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(io(path))?;
    let mut out = Contents::default();
    let mut progress: Vec<(u32, CyclePoint, Phase)> = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.is_empty() {
            continue;
        }
        let bad = |message: String| Error::Format {
            path: path.display().to_string(),
            message: format!("line {}: {message}", i + 1),
        };
        let parsed = serde_json::from_str::<Line>(line);
        if let Some(m) = parsed.as_ref().ok().and_then(|l| newer(l.format_version)) {
            return Err(bad(m));
        }
        match parsed {
            Ok(Line { cycle: Some(c), .. }) => {
                progress.retain(|p| p.0 != c.seq);
                out.cycles.push(c);
            }
            Ok(Line {
                progress: Some(p), ..
            }) => {
                progress.retain(|q| q.0 != p.seq);
                progress.push((p.seq, p.point, p.phase));
            }
            Ok(_) => return Err(bad("neither `progress` nor `cycle`".into())),
            Err(_) if i + 1 == lines.len() => break,
            Err(e) => return Err(bad(e.to_string())),
        }
    }
    out.unfinished = progress;
    Ok(out)
}
