//! A run in progress, for every command that runs cycles (run, resume,
//! bend): its folder, manifest, journal, progress bar and the stop token it
//! polls between cycles; and how it is closed (the cycle table, the final
//! manifest, the report) and what its end means as the command's result.

use crate::exit::{ABORTED, INTERRUPTED, IO, RunEnded};
use crate::stop::Stop;
use anyhow::Context;
use engine::interpreter::{RunHooks, RunStatus, RunSummary};
use engine::record::CycleRecord;
use indicatif::{ProgressBar, ProgressStyle};
use results::{Journal, Manifest, RunColumns, RunDir, SyncPolicy, rundir};
use sim::CellFile;
use std::path::Path;

pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The commit this binary was built from (build.rs).
pub const COMMIT: &str = env!("PLANRUN_COMMIT");

/// How often a running run's report is refreshed.
const REPORT_EVERY: std::time::Duration = std::time::Duration::from_secs(10);

pub struct Hooks {
    bar: ProgressBar,
    stop: Stop,
    run_dir: std::path::PathBuf,
    last_report: std::time::Instant,
}

/// A cycle's outcome in the log: a warning when it failed.
fn log_cycle(c: &CycleRecord) {
    use engine::record::CycleStatus;
    macro_rules! cycle_event {
        ($level:ident) => {
            tracing::$level!(
                target: "planrun::cycle",
                cycle = c.seq,
                point = c.point,
                replicate = c.replicate,
                status = c.status.as_str(),
                phase = c.phase.as_str(),
                preheat_s = c.preheat_s,
                heating_s = c.heating_s,
                beta_target_deg = c.beta_target_deg,
                beta_measured_deg = c.measured_beta_deg,
                beta_error_deg = c.beta_error_deg,
                reason = c.reason.as_deref(),
                "cycle {}: {}",
                c.seq,
                c.status.as_str()
            )
        };
    }
    match c.status {
        CycleStatus::Ok | CycleStatus::Overheated => cycle_event!(info),
        CycleStatus::MeasurementFailed | CycleStatus::Fault | CycleStatus::Scrap => {
            cycle_event!(warn)
        }
    }
}

impl RunHooks for Hooks {
    fn cycle_done(&mut self, cycle: &CycleRecord) {
        log_cycle(cycle);
        self.bar.inc(1);
        // A long run keeps its report current, so it can be watched while it
        // runs; a report that cannot be written now is not worth stopping for.
        if self.last_report.elapsed() >= REPORT_EVERY {
            let _ = results::report::write(&self.run_dir);
            self.last_report = std::time::Instant::now();
        }
    }

    fn should_stop(&mut self) -> bool {
        self.stop.requested()
    }
}

/// What a run records about its source: a plan or a geometry-file.
pub struct Source<'a> {
    pub name: &'a str,
    pub file: &'a str,
    pub hash: &'a str,
    pub text: &'a str,
    pub material: &'a str,
    pub tape_batch: Option<&'a str>,
    pub planned: Option<usize>,
}

/// A run in progress: its folder, manifest, journal and progress hooks.
pub struct Session {
    pub dir: RunDir,
    pub manifest: Manifest,
    started: time::OffsetDateTime,
    pub journal: Journal,
    pub hooks: Hooks,
    /// The run in the log: every line logged inside it names the run.
    span: tracing::Span,
    /// Held while the run goes: one run per cell at a time.
    _lock: rundir::CellLock,
}

/// A real cell syncs every journal line before it moves on; the simulated
/// cell groups syncs (every line is still written as it happens, and a crash
/// of the process loses nothing the kernel has).
pub fn journal_policy(cell: &CellFile) -> SyncPolicy {
    match cell.kind {
        sim::cellfile::CellKind::Sim => SyncPolicy::Grouped(1000),
        sim::cellfile::CellKind::Remote => SyncPolicy::EveryCycle,
    }
}

impl Session {
    pub fn start(
        out: &Path,
        src: &Source,
        cell: &CellFile,
        seed: u64,
        json: bool,
        stop: &Stop,
    ) -> anyhow::Result<Session> {
        let mut lock = rundir::CellLock::acquire(out, &cell.name)?;
        let started = time::OffsetDateTime::now_utc();
        let manifest_of = |id: &str| Manifest {
            format_version: results::formats::FORMAT_VERSION,
            run_id: id.to_string(),
            program_version: VERSION.into(),
            program_commit: Some(COMMIT.into()),
            plan_name: src.name.into(),
            plan_file: src.file.into(),
            plan_hash: src.hash.into(),
            plan_text: src.text.into(),
            cell_name: cell.name.clone(),
            cell_kind: cell.kind.as_str().into(),
            cell_file: cell.path.clone(),
            cell_text: cell.source.clone(),
            material: src.material.into(),
            tape_batch: src.tape_batch.map(str::to_string),
            seed,
            started_at: results::rfc3339(started),
            ended_at: None,
            status: "running".into(),
            reason: None,
            planned_cycles: src.planned,
            cycles: 0,
            measured: 0,
            failed: 0,
            params_written: None,
        };
        // The folder appears with its manifest and (empty) journal, or not
        // at all: a kill at any moment leaves a run that can be resumed.
        let dir = RunDir::create_with(out, started, src.name, seed, |d| {
            manifest_of(&d.id).write(&d.file(rundir::MANIFEST))?;
            Journal::create(&d.file(rundir::JOURNAL), journal_policy(cell))?;
            Ok(())
        })?;
        lock.name(&dir.id)?;
        let manifest = manifest_of(&dir.id);
        let journal =
            Journal::append_to(&dir.file(rundir::JOURNAL), journal_policy(cell), Vec::new())?;
        Ok(Self::attach(
            dir, manifest, started, journal, lock, json, stop,
        ))
    }

    /// Takes up an interrupted run where its journal ends.
    pub fn resume(
        dir: RunDir,
        mut manifest: Manifest,
        cell: &CellFile,
        cycles: Vec<CycleRecord>,
        json: bool,
        stop: &Stop,
    ) -> anyhow::Result<Session> {
        let out = dir.path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut lock = rundir::CellLock::acquire(&out, &cell.name)?;
        lock.name(&dir.id)?;
        let started = time::OffsetDateTime::parse(
            &manifest.started_at,
            &time::format_description::well_known::Rfc3339,
        )
        .context("the manifest's start time")?;
        let journal = Journal::append_to(&dir.file(rundir::JOURNAL), journal_policy(cell), cycles)?;
        manifest.status = "running".into();
        manifest.ended_at = None;
        manifest.write(&dir.file(rundir::MANIFEST))?;
        let s = Self::attach(dir, manifest, started, journal, lock, json, stop);
        s.hooks.bar.set_position(s.journal.cycles().len() as u64);
        Ok(s)
    }

    fn attach(
        dir: RunDir,
        manifest: Manifest,
        started: time::OffsetDateTime,
        journal: Journal,
        lock: rundir::CellLock,
        json: bool,
        stop: &Stop,
    ) -> Session {
        let bar = if json || crate::log::is_quiet() {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(manifest.planned_cycles.unwrap_or(0) as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} {msg} [{bar:30}] {pos}/{len} specimens, {elapsed} elapsed, eta {eta}",
            )
            .expect("static template")
            .progress_chars("=> "),
        );
        bar.set_message(manifest.plan_name.clone());
        crate::log::set_bar(&bar);
        let span = tracing::info_span!("run", run_id = %dir.id);
        span.in_scope(|| {
            tracing::info!(
                target: "planrun::run",
                plan = %manifest.plan_name,
                cell = %manifest.cell_name,
                seed = manifest.seed,
                planned = manifest.planned_cycles,
                resumed_after = manifest.cycles,
                "run {} started",
                dir.id
            )
        });
        let hooks = Hooks {
            bar,
            stop: stop.clone(),
            run_dir: dir.path.clone(),
            last_report: std::time::Instant::now(),
        };
        Session {
            dir,
            manifest,
            started,
            journal,
            hooks,
            span,
            _lock: lock,
        }
    }

    /// Enters the run's span: until the guard drops, every log line names
    /// the run (also what its end writes, after [`Session::record_cycles`]).
    pub fn enter(&self) -> tracing::span::EnteredSpan {
        self.span.clone().entered()
    }

    /// Syncs the journal and writes the cycle table: the cycles, and the
    /// cell's lock, to hold until the run is closed.
    pub fn record_cycles(
        self,
    ) -> anyhow::Result<(RunDir, Manifest, Vec<CycleRecord>, rundir::CellLock)> {
        self.hooks.bar.finish_and_clear();
        crate::log::drop_bar();
        let cycles = self.journal.finish()?;
        let m = &self.manifest;
        let columns = RunColumns {
            run_id: self.dir.id.clone(),
            plan_name: m.plan_name.clone(),
            plan_hash: m.plan_hash.clone(),
            program_version: VERSION.into(),
            cell: m.cell_name.clone(),
            material: m.material.clone(),
            tape_batch: m.tape_batch.clone(),
            started_at_ms: (self.started.unix_timestamp_nanos() / 1_000_000) as i64,
        };
        results::write_cycles(&self.dir.file(rundir::CYCLES), &columns, &cycles)?;
        Ok((self.dir, self.manifest, cycles, self._lock))
    }
}

/// Writes the final manifest and the report.
pub fn close(
    dir: &RunDir,
    manifest: &mut Manifest,
    summary: &RunSummary,
    ended: time::OffsetDateTime,
) -> anyhow::Result<()> {
    manifest.ended_at = Some(results::rfc3339(ended));
    manifest.status = summary.status.as_str().into();
    manifest.reason = match &summary.status {
        RunStatus::Aborted(r) | RunStatus::RecordFailed(r) => Some(r.clone()),
        _ => None,
    };
    manifest.cycles = summary.cycles;
    manifest.measured = summary.measured;
    manifest.failed = summary.failed;
    manifest.write(&dir.file(rundir::MANIFEST))?;
    results::report::write(&dir.path)?;
    tracing::info!(
        target: "planrun::run",
        status = %manifest.status,
        reason = manifest.reason.as_deref(),
        cycles = manifest.cycles,
        measured = manifest.measured,
        failed = manifest.failed,
        params_written = manifest.params_written.as_deref(),
        "run {} ended: {}",
        dir.id,
        manifest.status
    );
    Ok(())
}

/// How the run ended, as the command's result.
pub fn outcome(dir: &RunDir, summary: &RunSummary) -> anyhow::Result<()> {
    match &summary.status {
        RunStatus::Completed => Ok(()),
        RunStatus::Aborted(r) => Err(RunEnded {
            code: ABORTED,
            message: format!("run {} aborted: {r}", dir.id),
        }
        .into()),
        RunStatus::Interrupted => Err(RunEnded {
            code: INTERRUPTED,
            message: format!(
                "run {} interrupted after {} specimens; the cell was left safe (lamp off). Its cycles are in {}; go on with `planrun resume {}`",
                dir.id,
                summary.cycles,
                dir.path.display(),
                dir.path.display()
            ),
        }
        .into()),
        RunStatus::RecordFailed(r) => Err(RunEnded {
            code: IO,
            message: format!("run {} stopped: {r}", dir.id),
        }
        .into()),
    }
}
