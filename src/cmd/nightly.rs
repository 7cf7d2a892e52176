//! The nightly control's part of a run: after the night, its chart point
//! and, on a drift signal, the recalibration plans run in turn (each
//! honouring the same stop token).

use crate::cli::{PlanArgs, RunArgs};
use crate::cmd::run::run;
use crate::stop::Stop;
use engine::interpreter::{RunStatus, RunSummary};
use engine::record::CycleRecord;
use results::{Manifest, RunDir, rundir};
use std::path::Path;

/// After a control night: put it on the chart (history: earlier nights of
/// the same plan in this runs folder) and, on a signal, run the
/// recalibration plans in turn.
pub fn after_control_night(
    c: &engine::plan::ControlSpec,
    dir: &RunDir,
    manifest: &Manifest,
    cycles: &[CycleRecord],
    summary: &RunSummary,
    stop: &Stop,
) -> anyhow::Result<()> {
    let out = dir.path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let history: Vec<engine::design::control::ChartPoint> = rundir::list(&out)?
        .into_iter()
        .filter(|(d, m)| m.plan_name == manifest.plan_name && d.id != dir.id)
        .filter_map(|(d, _)| results::ControlFile::read(&d.path).ok().flatten())
        .map(|f| f.point)
        .collect();
    let Some(mut point) = engine::design::control::chart(&history, &dir.id, cycles, c) else {
        return Ok(());
    };
    let mut failed = None;
    let recalibrate =
        engine::design::rules::recalibration(c, &point, summary.status == RunStatus::Completed);
    if !recalibrate.is_empty() {
        for p in &recalibrate {
            tracing::warn!(
                target: "planrun::control",
                ewma_deg = point.ewma_deg,
                limit_deg = point.limit_deg,
                plan = %p,
                "signal: {}; recalibrating with {p}",
                point.describe()
            );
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
            let result = run(&args, stop);
            let made: Vec<String> = rundir::list(&out)?
                .into_iter()
                .map(|(d, _)| d.id)
                .filter(|id| !before.contains(id))
                .collect();
            point.recalibration_runs.extend(made);
            // The night stays on the chart whatever became of its
            // recalibration (a fault, a stop): the error is returned after.
            if let Err(e) = result {
                failed = Some(e.context(format!("recalibration with {p}")));
                break;
            }
        }
        point.recalibrated = failed.is_none();
    }
    results::ControlFile::write(&dir.path, &point)?;
    let verdict = if point.recalibrated {
        "drift, recalibrated"
    } else if point.signal {
        "drift"
    } else {
        "in control"
    };
    tracing::info!(
        target: "planrun::control",
        mean_error_deg = point.mean_error_deg,
        n = point.n,
        ewma_deg = point.ewma_deg,
        limit_deg = point.limit_deg,
        verdict,
        "control: {}; {verdict}",
        point.describe(),
    );
    match failed {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
