//! `planrun run PLAN` (also `planrun PLAN`): a plan's cycles on its cell,
//! then what the run writes: the fits and the choice, the offset table, the
//! parameter-file, the nightly chart point and the report.

use crate::cli::RunArgs;
use crate::cmd::nightly;
use crate::open::{self, Loaded};
use crate::output;
use crate::session::{self, Session, Source};
use crate::stop::Stop;
use anyhow::Context;
use engine::design::{PlanDesign, Schedule};
use engine::interpreter::{self, RunStatus, RunSummary};
use engine::params::ParamEntry;
use engine::plan::Plan;
use results::rundir;
use std::path::Path;

pub fn run(args: &RunArgs, stop: &Stop) -> anyhow::Result<()> {
    let Loaded { plan, cell } = open::plan_and_cell(&args.plan.plan, args.plan.cell.as_deref())?;
    let seed = args
        .plan
        .seed
        .or(plan.seed)
        .unwrap_or_else(open::clock_seed);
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
        Some(c) => PlanDesign::Schedule(Schedule::from_cycles(nightly::control_points(c)?)),
        None => PlanDesign::new(&plan, seed),
    };
    production_times(&plan, &mut schedule)?;
    // Opened before the run folder: a cell that cannot be reached leaves none.
    let mut sim = open::cell(&cell, seed)?;
    let mut session = Session::start(&args.out, &src, &cell, seed, args.json, stop)?;
    let summary = interpreter::run(
        &plan,
        &mut schedule,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
    );
    finish_plan(
        &plan, seed, session, &schedule, summary, args.json, args.quiet, stop,
    )
}

/// The end of a plan run (new or resumed): the cycle table, the fits and the
/// choice, the offset table, the parameter-file, the manifest and the report.
#[allow(clippy::too_many_arguments)]
pub fn finish_plan(
    plan: &Plan,
    seed: u64,
    session: Session,
    schedule: &PlanDesign,
    summary: RunSummary,
    json: bool,
    quiet: bool,
    stop: &Stop,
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
    let mut recalibration = Ok(());
    if let Some(c) = &plan.design.control {
        // The recalibration runs take the cell themselves.
        drop(lock);
        recalibration =
            nightly::after_control_night(c, &dir, &manifest, &cycles, &summary, json, stop);
    }
    // The night's own run is closed whatever its recalibration did.
    session::close(&dir, &mut manifest, &summary, ended)?;
    recalibration?;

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
    session::outcome(&dir, &summary)
}

fn round_ms(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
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

/// An offset-table search that takes its heating times from the
/// parameter-file reads it here.
pub fn production_times(plan: &Plan, design: &mut PlanDesign) -> anyhow::Result<()> {
    if let (PlanDesign::Offset(search), Some(path)) = (
        design,
        plan.design.offset.as_ref().and_then(|o| o.params.as_ref()),
    ) {
        let params = open::params_file(Path::new(path))?;
        search
            .use_params(params)
            .map_err(|m| anyhow::anyhow!("{path}: {m}"))?;
    }
    Ok(())
}
