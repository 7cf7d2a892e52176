//! The commands that load a plan: `run`, `validate` and `show`.

use crate::cli::{BendArgs, PlanArgs, ReportArgs, ResumeArgs, RunArgs, RunsArgs};
use crate::exit::{ABORTED, INTERRUPTED, IO, RunEnded};
use crate::measurement::load_cell;
use crate::output;
use anyhow::Context;
use engine::design::{PlanDesign, Schedule};
use engine::interpreter::{self, RunHooks, RunStatus, RunSummary};
use engine::params::ParamEntry;
use engine::plan::{self, CellRef, Plan};
use engine::record::CycleRecord;
use indicatif::{ProgressBar, ProgressStyle};
use results::{Journal, Manifest, RunColumns, RunDir, SyncPolicy, rundir};
use sim::{CellFile, SimCell};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A plan with the cell it runs on, both validated.
pub(crate) struct Loaded {
    pub plan: Plan,
    pub cell: CellFile,
}

pub(crate) fn load(args: &PlanArgs) -> anyhow::Result<Loaded> {
    let file = args.plan.display().to_string();
    let text = std::fs::read_to_string(&args.plan).map_err(|e| results::Error::Io {
        path: file.clone(),
        source: e,
    })?;
    let plan = plan::parse(&file, &text)?;
    let cell_ref = match (&args.cell, &plan.cell) {
        (Some(c), _) => c.clone(),
        (None, CellRef::Sim) => "sim".to_string(),
        (None, CellRef::File(p)) => p.clone(),
    };
    let cell = load_cell(&cell_ref)?;
    plan::check_against_cell(&plan, &cell.limits)?;
    Ok(Loaded { plan, cell })
}

pub fn validate(args: &PlanArgs) -> anyhow::Result<()> {
    let l = load(args)?;
    let d = &l.plan.design;
    if let Some(a) = &d.adaptive {
        println!(
            "{}: ok (adaptive {} search over {}, at most {} specimens for {} target(s) on cell `{}`)",
            args.plan.display(),
            a.strategy.key(),
            a.factors
                .iter()
                .map(|f| f.key())
                .collect::<Vec<_>>()
                .join(" × "),
            d.cycles(),
            a.targets.len(),
            l.cell.name
        );
        return Ok(());
    }
    println!(
        "{}: ok ({} design points × {} replicates = {} cycles on cell `{}`)",
        args.plan.display(),
        d.points(),
        d.replicates,
        d.cycles(),
        l.cell.name
    );
    Ok(())
}

pub fn show(args: &PlanArgs) -> anyhow::Result<()> {
    let l = load(args)?;
    if let Some(a) = &l.plan.design.adaptive {
        let t = &l.cell.timing;
        let s = &l.plan.specimen;
        let longest = t.cycle_s(
            s.length_mm,
            a.ranges[0][1].max(l.plan.fixed_preheat_s.unwrap_or(0.0)),
            a.ranges.last().map(|r| r[1]).unwrap_or(0.0),
            a.targets.iter().fold(0.0, |m, b| b.abs().max(m)),
        );
        println!(
            "plan {} on cell `{}`: an adaptive {} search over {} for β {:?}°; it picks each specimen from the ones measured before, so there is no fixed schedule.\nat most {} specimens ({} per target), {:.2} m of tape, cell time at most {:.0} s; `planrun simulate {}` tells what to expect",
            l.plan.name,
            l.cell.name,
            a.strategy.key(),
            a.factors
                .iter()
                .zip(&a.ranges)
                .map(|(f, r)| format!("{f} {}..{}", r[0], r[1]))
                .collect::<Vec<_>>()
                .join(" × "),
            a.targets,
            a.max_cycles(),
            a.budget,
            a.max_cycles() as f64 * s.length_mm / 1000.0,
            a.max_cycles() as f64 * longest,
            args.plan.display()
        );
        return Ok(());
    }
    let seed = args.seed.or(l.plan.seed).unwrap_or(0);
    let schedule = Schedule::new(&l.plan, seed);
    let estimate = schedule.estimate(&l.plan, &l.cell.timing);
    print!(
        "{}",
        output::schedule(&l.plan, &l.cell, &schedule, &estimate)
    );
    Ok(())
}

/// How often a running run's report is refreshed.
const REPORT_EVERY: std::time::Duration = std::time::Duration::from_secs(10);

struct Hooks {
    bar: ProgressBar,
    stop: Arc<AtomicBool>,
    run_dir: std::path::PathBuf,
    last_report: std::time::Instant,
}

impl RunHooks for Hooks {
    fn cycle_done(&mut self, _cycle: &CycleRecord) {
        self.bar.inc(1);
        // A long run keeps its report current, so it can be watched while it
        // runs; a report that cannot be written now is not worth stopping for.
        if self.last_report.elapsed() >= REPORT_EVERY {
            let _ = results::report::write(&self.run_dir);
            self.last_report = std::time::Instant::now();
        }
    }

    fn should_stop(&mut self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// What a run records about its source: a plan or a geometry-file.
struct Source<'a> {
    name: &'a str,
    file: &'a str,
    hash: &'a str,
    text: &'a str,
    material: &'a str,
    tape_batch: Option<&'a str>,
    planned: Option<usize>,
}

/// A run in progress: its folder, manifest, journal and progress hooks.
struct Session {
    dir: RunDir,
    manifest: Manifest,
    started: time::OffsetDateTime,
    journal: Journal,
    hooks: Hooks,
    /// Held while the run goes: one run per cell at a time.
    _lock: rundir::CellLock,
}

/// A real cell syncs every journal line before it moves on; the simulated
/// cell groups syncs (every line is still written as it happens, and a crash
/// of the process loses nothing the kernel has).
fn journal_policy(cell: &CellFile) -> SyncPolicy {
    match cell.kind {
        sim::cellfile::CellKind::Sim => SyncPolicy::Grouped(1000),
        sim::cellfile::CellKind::Remote => SyncPolicy::EveryCycle,
    }
}

impl Session {
    fn start(
        out: &Path,
        src: &Source,
        cell: &CellFile,
        seed: u64,
        json: bool,
    ) -> anyhow::Result<Session> {
        let mut lock = rundir::CellLock::acquire(out, &cell.name)?;
        let started = time::OffsetDateTime::now_utc();
        let manifest_of = |id: &str| Manifest {
            run_id: id.to_string(),
            program_version: VERSION.into(),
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
        Ok(Self::attach(dir, manifest, started, journal, lock, json))
    }

    /// Takes up an interrupted run where its journal ends.
    fn resume(
        dir: RunDir,
        mut manifest: Manifest,
        cell: &CellFile,
        cycles: Vec<CycleRecord>,
        json: bool,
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
        let s = Self::attach(dir, manifest, started, journal, lock, json);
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
    ) -> Session {
        let stop = Arc::new(AtomicBool::new(false));
        {
            let stop = stop.clone();
            // If installing the handler fails, Ctrl-C simply ends the process.
            let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
        }
        let bar = if json {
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
        let hooks = Hooks {
            bar,
            stop,
            run_dir: dir.path.clone(),
            last_report: std::time::Instant::now(),
        };
        Session {
            dir,
            manifest,
            started,
            journal,
            hooks,
            _lock: lock,
        }
    }

    /// Syncs the journal and writes the cycle table; the cycles.
    /// Syncs the journal and writes the cycle table: the cycles, and the
    /// cell's lock, to hold until the run is closed.
    fn record_cycles(
        self,
    ) -> anyhow::Result<(RunDir, Manifest, Vec<CycleRecord>, rundir::CellLock)> {
        self.hooks.bar.finish_and_clear();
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
fn close(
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
    Ok(())
}

/// How the run ended, as the command's result.
fn outcome(dir: &RunDir, summary: &RunSummary) -> anyhow::Result<()> {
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

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let Loaded { plan, cell } = load(&args.plan)?;
    let seed = args.plan.seed.or(plan.seed).unwrap_or_else(clock_seed);
    let src = Source {
        name: &plan.name,
        file: &plan.source.file,
        hash: &plan.source.hash,
        text: &plan.source.text,
        material: &plan.material,
        tape_batch: plan.tape_batch.as_deref(),
        planned: Some(plan.design.cycles()),
    };
    let mut schedule = match &plan.design.control {
        Some(c) => PlanDesign::Schedule(Schedule::from_cycles(control_points(c)?)),
        None => PlanDesign::new(&plan, seed),
    };
    production_times(&plan, &mut schedule)?;
    // Opened before the run folder: a cell that cannot be reached leaves none.
    let mut sim = crate::remote::open_cell(&cell, seed)?;
    let mut session = Session::start(&args.out, &src, &cell, seed, args.json)?;
    let summary = interpreter::run(
        &plan,
        &mut schedule,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
    );
    finish_plan(
        &plan, seed, session, &schedule, summary, args.json, args.quiet,
    )
}

/// The end of a plan run (new or resumed): the cycle table, the fits and the
/// choice, the offset table, the parameter-file, the manifest and the report.
fn finish_plan(
    plan: &Plan,
    seed: u64,
    session: Session,
    schedule: &PlanDesign,
    summary: RunSummary,
    json: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let (dir, mut manifest, cycles, lock) = session.record_cycles()?;
    // A resumed run's summary counts every cycle of its journal.
    let summary = RunSummary::of(summary.status, &cycles);

    let report = match &plan.choose {
        Some(_) if summary.measured > 0 => {
            let r = engine::fit::choose(plan, &cycles, seed)?;
            let mut value = serde_json::to_value(&r).context("serialising the fits")?;
            if let PlanDesign::Adaptive(a) = schedule {
                value["search"] =
                    serde_json::to_value(a.notes()).context("serialising the search")?;
            }
            let mut text = serde_json::to_vec_pretty(&value).context("serialising the fits")?;
            text.push(b'\n');
            rundir::write_atomic(&dir.file(rundir::CHOICE), &text)?;
            Some(r)
        }
        _ => None,
    };

    // Only a completed run may touch the parameter-file or the offset table.
    let ended = time::OffsetDateTime::now_utc();
    if let PlanDesign::Offset(search) = schedule {
        let mut table = search.table(&plan.material, &dir.id, &results::rfc3339(ended));
        table.reason = Some(format!(
            "{}: {} fulcrums, {} rounds",
            plan.name,
            table.fulcrums.len(),
            search.rounds().len()
        ));
        let record = serde_json::json!({"table": table, "rounds": search.rounds()});
        let mut text =
            serde_json::to_vec_pretty(&record).context("serialising the offset table")?;
        text.push(b'\n');
        rundir::write_atomic(&dir.file(rundir::OFFSETS), &text)?;
        if summary.status == RunStatus::Completed
            && search.finished()
            && let Some(target) = plan.design.offset.as_ref().and_then(|o| o.write.as_ref())
        {
            let up = results::params::write_offsets(Path::new(target), &table, &dir.id)?;
            manifest.params_written = Some(up.path.display().to_string());
        }
    }
    if summary.status == RunStatus::Completed
        && let (Some(c), Some(r)) = (&plan.choose, &report)
        && let Some(target) = &c.write
    {
        let entries: Vec<ParamEntry> = r
            .choices
            .iter()
            .filter(|ch| ch.feasible)
            .map(|ch| ParamEntry {
                beta_deg: ch.beta_target_deg,
                preheat_s: round_ms(ch.preheat_s),
                heating_s: round_ms(ch.heating_s),
                run_id: dir.id.clone(),
                updated_at: results::rfc3339(ended),
                expected_beta_deg: Some((ch.expected_beta_deg * 100.0).round() / 100.0),
                reason: Some(format!(
                    "{}: {} choice of {}",
                    plan.name,
                    objective_name(&c.objective),
                    ch.parameter
                )),
            })
            .collect();
        if !entries.is_empty() {
            let up = results::params::update(Path::new(target), &plan.material, entries, &dir.id)?;
            manifest.params_written = Some(up.path.display().to_string());
        }
    }
    if let Some(c) = &plan.design.control {
        // The recalibration runs take the cell themselves.
        drop(lock);
        nightly(c, &dir, &manifest, &cycles, &summary, json)?;
    }
    close(&dir, &mut manifest, &summary, ended)?;

    match (quiet, json) {
        (true, _) => {}
        (false, true) => println!(
            "{}",
            output::json_summary(&dir, &summary, report.as_ref(), &manifest)
        ),
        (false, false) => print!(
            "{}{}",
            output::search_notes(schedule.search_notes()),
            output::summary(plan, &dir, &summary, &cycles, report.as_ref(), &manifest)
        ),
    }
    outcome(&dir, &summary)
}

/// A run folder given as a path or as an id under `out`.
pub(crate) fn run_folder(run: &Path, out: &Path) -> anyhow::Result<RunDir> {
    let path = if run.join(rundir::MANIFEST).is_file() {
        run.to_path_buf()
    } else {
        out.join(run)
    };
    if !path.join(rundir::MANIFEST).is_file() {
        anyhow::bail!(results::Error::Format {
            path: run.display().to_string(),
            message: format!("not a run folder, nor the id of a run in {}", out.display()),
        });
    }
    let id = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(RunDir { id, path })
}

pub fn resume(args: &ResumeArgs) -> anyhow::Result<()> {
    let dir = run_folder(&args.run, &args.out)?;
    let manifest = Manifest::read(&dir.file(rundir::MANIFEST))?;
    if manifest.status == "completed" {
        anyhow::bail!(RunEnded {
            code: crate::exit::INVALID,
            message: format!("run {} is complete: there is nothing to resume", dir.id),
        });
    }
    let plan = plan::parse(&manifest.plan_file, &manifest.plan_text)
        .context("only plan runs can be resumed (the run's plan does not parse)")?;
    let mut cell = crate::measurement::parse(&manifest.cell_file, &manifest.cell_text)?;
    // An injected crash happens once: the resumed run is past it.
    cell.faults.crash_after_cycles = None;
    let seed = manifest.seed;
    let contents = results::journal::read_all(&dir.file(rundir::JOURNAL))?;
    let mut design = PlanDesign::new(&plan, seed);
    production_times(&plan, &mut design)?;
    engine::resume::rebuild(&mut design, &contents.cycles)
        .map_err(|e| anyhow::anyhow!("cannot resume {}: {e}", dir.id))?;
    // The simulated cell replays the ended cycles to be where the
    // uninterrupted run would be; a remote cell simply goes on.
    let mut sim: Box<dyn engine::cell::Cell> = match cell.kind {
        sim::cellfile::CellKind::Sim => {
            let mut sim = SimCell::with_models(cell.clone(), seed, &crate::measurement::models());
            engine::resume::replay(&plan, &contents.cycles, &mut sim)
                .map_err(|e| anyhow::anyhow!("cannot resume {}: {e}", dir.id))?;
            Box::new(sim)
        }
        sim::cellfile::CellKind::Remote => crate::remote::open_cell(&cell, seed)?,
    };
    let s = &plan.specimen;
    let scrapped: Vec<CycleRecord> = contents
        .unfinished
        .iter()
        .filter_map(|(seq, p, phase)| {
            engine::resume::scrap(*seq, p, *phase, s.length_mm, s.l_mm, s.alpha_deg)
        })
        .collect();
    let next_seq = contents
        .cycles
        .iter()
        .map(|c| c.seq + 1)
        .chain(contents.unfinished.iter().map(|u| u.0 + 1))
        .max()
        .unwrap_or(0);
    let done = contents.cycles.len();
    let mut session = Session::resume(dir, manifest, &cell, contents.cycles, args.json)?;
    for c in &scrapped {
        session.journal.add(c)?;
    }
    if !args.json {
        eprintln!(
            "resuming {} after {done} cycles{}",
            session.dir.id,
            if scrapped.is_empty() {
                String::new()
            } else {
                format!(
                    " ({} specimen(s) scrapped: heated, never measured)",
                    scrapped.len()
                )
            }
        );
    }
    let summary = interpreter::run_from(
        &plan,
        &mut design,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
        next_seq,
    );
    finish_plan(&plan, seed, session, &design, summary, args.json, false)
}

pub fn bend(args: &BendArgs) -> anyhow::Result<()> {
    let file = args.geometry.display().to_string();
    let text = std::fs::read_to_string(&args.geometry).map_err(|e| results::Error::Io {
        path: file.clone(),
        source: e,
    })?;
    let geometry = engine::geometry::parse(&file, &text)?;
    let cell = load_cell(args.cell.as_deref().unwrap_or("sim"))?;
    let read = |path: &Path| -> anyhow::Result<String> {
        Ok(
            std::fs::read_to_string(path).map_err(|e| results::Error::Io {
                path: path.display().to_string(),
                source: e,
            })?,
        )
    };
    let params_path = args
        .params
        .clone()
        .unwrap_or_else(|| format!("params/{}.yaml", geometry.material).into());
    let params = engine::params::ParamFile::parse(&read(&params_path)?).map_err(|e| {
        results::Error::Format {
            path: params_path.display().to_string(),
            message: format!("not a parameter-file: {}", e.message),
        }
    })?;
    let offsets_path = args.offsets.clone().or_else(|| {
        Some(format!("params/{}.offsets.yaml", geometry.material).into())
            .filter(|p: &std::path::PathBuf| p.is_file())
    });
    let offsets = match &offsets_path {
        Some(p) if !args.no_offsets => {
            Some(engine::offset::OffsetTable::parse(&read(p)?).map_err(|e| {
                results::Error::Format {
                    path: p.display().to_string(),
                    message: format!("not an offset table: {}", e.message),
                }
            })?)
        }
        _ => None,
    };
    let program = engine::geometry::program(&geometry, &params, offsets.as_ref(), &cell.limits)?;
    if args.dry_run {
        print!(
            "{}",
            output::program(
                &geometry,
                &program,
                &params_path,
                offsets_path.as_deref().filter(|_| offsets.is_some())
            )
        );
        return Ok(());
    }
    let seed = args.seed.unwrap_or_else(clock_seed);
    let hash = engine::plan::sha256_hex(&text);
    let src = Source {
        name: &geometry.name,
        file: &file,
        hash: &hash,
        text: &text,
        material: &geometry.material,
        tape_batch: None,
        planned: Some(program.steps.len()),
    };
    let mut sim = crate::remote::open_cell(&cell, seed)?;
    let mut session = Session::start(&args.out, &src, &cell, seed, args.json)?;
    let summary = interpreter::run_program(
        &program,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
    );
    let (dir, mut manifest, cycles, _lock) = session.record_cycles()?;
    close(
        &dir,
        &mut manifest,
        &summary,
        time::OffsetDateTime::now_utc(),
    )?;
    if args.json {
        println!("{}", output::json_summary(&dir, &summary, None, &manifest));
    } else {
        print!("{}", output::bends(&dir, &summary, &cycles));
    }
    outcome(&dir, &summary)
}

fn round_ms(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// A seed for runs that name none; it is recorded in the manifest, so the run
/// can still be repeated with `--seed`.
pub(crate) fn clock_seed() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64 % 1_000_000)
        .unwrap_or(0)
}

pub fn runs(args: &RunsArgs) -> anyhow::Result<()> {
    let runs = rundir::list(&args.out)?;
    // A run without a readable choice.json simply shows no choice.
    let choices: Vec<Option<serde_json::Value>> = runs
        .iter()
        .map(|(dir, _)| {
            let text = std::fs::read_to_string(dir.file(rundir::CHOICE)).ok()?;
            serde_json::from_str(&text).ok()
        })
        .collect();
    print!("{}", output::runs(&runs, &choices, args.json));
    Ok(())
}

pub fn schema(kind: crate::cli::SchemaKind) -> anyhow::Result<()> {
    let schema = match kind {
        crate::cli::SchemaKind::Plan => engine::plan::raw::schema(),
        crate::cli::SchemaKind::Cell => sim::cellfile::schema(),
        crate::cli::SchemaKind::Geometry => engine::geometry::schema(),
    };
    println!("{}", serde_json::to_string_pretty(&schema)?);
    Ok(())
}

pub fn report(args: &ReportArgs) -> anyhow::Result<()> {
    let path = if args.history {
        results::report::write_history(&args.out)?
    } else {
        let run = args
            .run
            .as_ref()
            .expect("clap requires RUN without --history");
        let dir = run_folder(run, &args.out)?.path;
        results::report::write(&dir)?
    };
    println!("{}", path.display());
    if args.open {
        // The desktop's opener; without one the path printed above is enough.
        if let Err(e) = std::process::Command::new("xdg-open").arg(&path).status() {
            eprintln!(
                "planrun: cannot open a browser ({e}); open {} yourself",
                path.display()
            );
        }
    }
    Ok(())
}

fn objective_name(o: &engine::plan::Objective) -> String {
    match o {
        engine::plan::Objective::LeastDeviation => "least-deviation".into(),
        engine::plan::Objective::Compromise { per_deg, per_s } => {
            format!("compromise ({per_deg}/°, {per_s}/s)")
        }
        engine::plan::Objective::FastestWithin { tolerance_deg, .. } => {
            format!("fastest within {tolerance_deg}°")
        }
    }
}

pub fn params(args: &crate::cli::ParamsArgs) -> anyhow::Result<()> {
    use crate::cli::ParamsCommand;
    match &args.command {
        ParamsCommand::History { file } => {
            let all = results::params::versions(file)?;
            if all.is_empty() {
                anyhow::bail!(results::Error::Format {
                    path: file.display().to_string(),
                    message: "does not exist and has no history".into()
                });
            }
            print!("{}", output::param_versions(&all));
            Ok(())
        }
        ParamsCommand::Rollback { file, to } => {
            let stamp = format!(
                "{}-rollback",
                rundir::stamp(time::OffsetDateTime::now_utc())
            );
            let up = results::params::rollback(file, to.as_deref(), &stamp)?;
            println!(
                "{} rolled back{}; the replaced version is kept as {}",
                up.path.display(),
                to.as_ref().map(|t| format!(" to {t}")).unwrap_or_default(),
                up.previous
                    .map(|p| p.display().to_string())
                    .unwrap_or_default()
            );
            Ok(())
        }
    }
}

/// A control night's specimens, from the parameter-file and offset table it
/// names.
fn control_points(
    c: &engine::control::ControlSpec,
) -> anyhow::Result<Vec<engine::design::CyclePoint>> {
    let read = |p: &str| -> anyhow::Result<String> {
        Ok(std::fs::read_to_string(p).map_err(|e| results::Error::Io {
            path: p.into(),
            source: e,
        })?)
    };
    let params = engine::params::ParamFile::parse(&read(&c.params)?).map_err(|e| {
        results::Error::Format {
            path: c.params.clone(),
            message: format!("not a parameter-file: {}", e.message),
        }
    })?;
    let offsets = match &c.offsets {
        Some(p) if Path::new(p).is_file() => {
            Some(engine::offset::OffsetTable::parse(&read(p)?).map_err(|e| {
                results::Error::Format {
                    path: p.clone(),
                    message: format!("not an offset table: {}", e.message),
                }
            })?)
        }
        _ => None,
    };
    c.points(&params, offsets.as_ref())
        .map_err(|m| anyhow::anyhow!(m))
}

/// After a control night: put it on the chart (history: earlier nights of
/// the same plan in this runs folder) and, on a signal, run the
/// recalibration plans in turn.
fn nightly(
    c: &engine::control::ControlSpec,
    dir: &RunDir,
    manifest: &Manifest,
    cycles: &[CycleRecord],
    summary: &RunSummary,
    json: bool,
) -> anyhow::Result<()> {
    let out = dir.path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let history: Vec<engine::control::ChartPoint> = rundir::list(&out)?
        .into_iter()
        .filter(|(d, m)| m.plan_name == manifest.plan_name && d.id != dir.id)
        .filter_map(|(d, _)| std::fs::read_to_string(d.file(rundir::CONTROL)).ok())
        .filter_map(|t| serde_json::from_str(&t).ok())
        .collect();
    let Some(mut point) = engine::control::chart(&history, &dir.id, cycles, c) else {
        return Ok(());
    };
    if point.signal && summary.status == RunStatus::Completed && !c.recalibrate.is_empty() {
        for p in &c.recalibrate {
            if !json {
                eprintln!(
                    "drift: EWMA {:+.2}° beyond ±{:.2}°: recalibrating with {p}",
                    point.ewma_deg, point.limit_deg
                );
            }
            let before: Vec<String> = rundir::list(&out)?.into_iter().map(|(d, _)| d.id).collect();
            let args = RunArgs {
                plan: PlanArgs {
                    plan: p.into(),
                    cell: Some(manifest.cell_file.clone()).filter(|f| f != "<embedded sim cell>"),
                    seed: Some(manifest.seed),
                },
                out: out.clone(),
                json: false,
                quiet: true,
            };
            let result = run(&args);
            let made: Vec<String> = rundir::list(&out)?
                .into_iter()
                .map(|(d, _)| d.id)
                .filter(|id| !before.contains(id))
                .collect();
            point.recalibration_runs.extend(made);
            result.with_context(|| format!("recalibration with {p}"))?;
        }
        point.recalibrated = true;
    }
    let mut text = serde_json::to_vec_pretty(&point).context("serialising the control chart")?;
    text.push(b'\n');
    rundir::write_atomic(&dir.file(rundir::CONTROL), &text)?;
    if !json {
        eprintln!(
            "control: mean error {:+.2}° (n {}), EWMA {:+.2}° against ±{:.2}°: {}",
            point.mean_error_deg,
            point.n,
            point.ewma_deg,
            point.limit_deg,
            if point.recalibrated {
                "drift, recalibrated"
            } else if point.signal {
                "drift"
            } else {
                "in control"
            }
        );
    }
    Ok(())
}

/// The runs under `out`: when each plan last started.
fn last_starts(
    out: &Path,
) -> anyhow::Result<std::collections::HashMap<String, time::OffsetDateTime>> {
    let mut last = std::collections::HashMap::new();
    for (_, m) in rundir::list(out)? {
        if let Ok(t) = time::OffsetDateTime::parse(
            &m.started_at,
            &time::format_description::well_known::Rfc3339,
        ) {
            let e = last.entry(m.plan_name.clone()).or_insert(t);
            if t > *e {
                *e = t;
            }
        }
    }
    Ok(last)
}

/// `planrun schedule DIR`: runs every plan in DIR whose schedule has come
/// round since it last ran (a plan that never ran is due at once), one at a
/// time; with --once it then exits (for a timer), otherwise it sleeps until
/// the next one is due (for a service manager to keep alive).
pub fn schedule(args: &crate::cli::ScheduleArgs) -> anyhow::Result<()> {
    use std::str::FromStr;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    loop {
        let now = match &args.now {
            Some(t) => {
                time::OffsetDateTime::parse(t, &time::format_description::well_known::Rfc3339)
                    .context("--now")?
            }
            None => time::OffsetDateTime::now_utc(),
        };
        let to_chrono = |t: time::OffsetDateTime| {
            chrono::DateTime::<chrono::Utc>::from_timestamp(t.unix_timestamp(), 0)
                .unwrap_or_default()
        };
        let mut entries: Vec<std::path::PathBuf> = std::fs::read_dir(&args.dir)
            .map_err(|e| results::Error::Io {
                path: args.dir.display().to_string(),
                source: e,
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
            .collect();
        entries.sort();
        let last = last_starts(&args.out)?;
        let mut next_due: Option<chrono::DateTime<chrono::Utc>> = None;
        for path in entries {
            let text = match std::fs::read_to_string(&path) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("planrun schedule: {}: {e}", path.display());
                    continue;
                }
            };
            let plan = match plan::parse(&path.display().to_string(), &text) {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("planrun schedule: skipping {e}");
                    continue;
                }
            };
            let Some(expr) = &plan.schedule else { continue };
            let cron = croner::Cron::from_str(expr)
                .map_err(|e| anyhow::anyhow!("{}: schedule: {e}", path.display()))?;
            let since = last
                .get(&plan.name)
                .map(|t| to_chrono(*t))
                .unwrap_or_default();
            let Ok(due) = cron.find_next_occurrence(&since, false) else {
                continue;
            };
            if due <= to_chrono(now) {
                println!(
                    "{}: due {} ({}): running",
                    plan.name,
                    due.to_rfc3339(),
                    expr
                );
                let args = RunArgs {
                    plan: PlanArgs {
                        plan: path.clone(),
                        cell: None,
                        seed: None,
                    },
                    out: args.out.clone(),
                    json: false,
                    quiet: false,
                };
                // One plan failing does not stop the others, nor the service.
                if let Err(e) = run(&args) {
                    eprintln!("planrun schedule: {}: {e:#}", plan.name);
                }
            } else if next_due.is_none_or(|n| due < n) {
                next_due = Some(due);
            }
        }
        if args.once || stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        // Sleep until the next plan is due, waking each minute to notice new
        // plans and a stop request.
        let wait = next_due
            .map(|d| {
                (d - to_chrono(time::OffsetDateTime::now_utc()))
                    .num_seconds()
                    .clamp(1, 60) as u64
            })
            .unwrap_or(60);
        for _ in 0..wait {
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            std::thread::sleep(std::time::Duration::from_secs(1));
        }
    }
}

/// An offset-table search that takes its heating times from the
/// parameter-file reads it here.
fn production_times(plan: &Plan, design: &mut PlanDesign) -> anyhow::Result<()> {
    if let (PlanDesign::Offset(search), Some(path)) = (
        design,
        plan.design.offset.as_ref().and_then(|o| o.params.as_ref()),
    ) {
        let text = std::fs::read_to_string(path).map_err(|e| results::Error::Io {
            path: path.clone(),
            source: e,
        })?;
        let params =
            engine::params::ParamFile::parse(&text).map_err(|e| results::Error::Format {
                path: path.clone(),
                message: format!("not a parameter-file: {}", e.message),
            })?;
        search
            .use_params(params)
            .map_err(|m| anyhow::anyhow!("{path}: {m}"))?;
    }
    Ok(())
}
