//! `planrun schedule DIR`: runs every plan in DIR whose `schedule` (cron) has
//! come round since it last ran (a plan that never ran is due at once), one
//! at a time. With `--once` it then exits (for a timer), non-zero when a plan
//! failed; otherwise it sleeps until the next one is due (for a service
//! manager to keep alive). A stop signal ends the running plan after its
//! current cycle and the scheduler with it.

use crate::cli::{PlanArgs, RunArgs, ScheduleArgs};
use crate::cmd::run::run;
use crate::exit::{self, INTERRUPTED, RunEnded};
use crate::stop::Stop;
use anyhow::Context;
use results::rundir;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

type Utc = chrono::DateTime<chrono::Utc>;

fn to_chrono(t: OffsetDateTime) -> Utc {
    Utc::from_timestamp(t.unix_timestamp(), 0).unwrap_or_default()
}

/// The runs under `out`: when each plan last started.
fn last_starts(out: &Path) -> anyhow::Result<HashMap<String, OffsetDateTime>> {
    let mut last = HashMap::new();
    for (_, m) in rundir::list(out)? {
        if let Ok(t) = OffsetDateTime::parse(&m.started_at, &Rfc3339) {
            let e = last.entry(m.plan_name.clone()).or_insert(t);
            if t > *e {
                *e = t;
            }
        }
    }
    Ok(last)
}

/// The plan files of `dir`, in name order.
fn plan_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| results::Error::Io {
            path: dir.display().to_string(),
            cause: e,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
        .collect();
    entries.sort();
    Ok(entries)
}

/// A scheduled plan and when it is due.
struct Due {
    path: PathBuf,
    name: String,
    expr: String,
    /// None: it never ran, so it is due now.
    at: Option<Utc>,
}

/// The scheduled plans of `dir` with their next time after their last start.
/// A plan that does not parse is reported and left out; a bad cron
/// expression is an error.
fn scheduled(dir: &Path, out: &Path) -> anyhow::Result<Vec<Due>> {
    let last = last_starts(out)?;
    let mut due = Vec::new();
    for path in plan_files(dir)? {
        let text = match crate::open::read_text(&path) {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!(target: "planrun::schedule", file = %path.display(), "skipping {e}");
                continue;
            }
        };
        let plan = match engine::plan::parse(&path.display().to_string(), &text) {
            Ok(p) => p,
            Err(e) => {
                tracing::warn!(target: "planrun::schedule", file = %path.display(), "skipping {e}");
                continue;
            }
        };
        let Some(expr) = plan.schedule.clone() else {
            continue;
        };
        let cron = croner::Cron::from_str(&expr)
            .map_err(|e| anyhow::anyhow!("{}: schedule: {e}", path.display()))?;
        let at = match last.get(&plan.name) {
            None => None,
            Some(t) => match cron.find_next_occurrence(&to_chrono(*t), false) {
                Ok(next) => Some(next),
                Err(_) => continue,
            },
        };
        due.push(Due {
            path,
            name: plan.name,
            expr,
            at,
        });
    }
    Ok(due)
}

pub fn schedule(args: &ScheduleArgs, stop: &Stop) -> anyhow::Result<()> {
    loop {
        let now = match &args.now {
            Some(t) => OffsetDateTime::parse(t, &Rfc3339).context("--now")?,
            None => OffsetDateTime::now_utc(),
        };
        let mut next_due: Option<Utc> = None;
        let mut failed: Vec<(String, anyhow::Error)> = Vec::new();
        for plan in scheduled(&args.dir, &args.out)? {
            match plan.at {
                Some(at) if at > to_chrono(now) => {
                    if next_due.is_none_or(|n| at < n) {
                        next_due = Some(at);
                    }
                    continue;
                }
                Some(at) => tracing::info!(
                    target: "planrun::schedule",
                    plan = %plan.name,
                    due = %at.to_rfc3339(),
                    schedule = %plan.expr,
                    "{}: due {} ({}): running",
                    plan.name,
                    at.to_rfc3339(),
                    plan.expr
                ),
                None => tracing::info!(
                    target: "planrun::schedule",
                    plan = %plan.name,
                    schedule = %plan.expr,
                    "{}: never ran ({}): running",
                    plan.name,
                    plan.expr
                ),
            }
            let run_args = RunArgs {
                plan: PlanArgs {
                    plan: plan.path.clone(),
                    cell: None,
                    seed: None,
                },
                out: args.out.clone(),
                json: false,
                quiet: false,
            };
            let result = run(&run_args, stop);
            if stop.requested() {
                return Err(stopped(result.err()));
            }
            // One plan failing does not stop the others, nor the service.
            if let Err(e) = result {
                tracing::error!(
                    target: "planrun::schedule",
                    plan = %plan.name,
                    exit_code = exit::code(&e),
                    "{}: {e:#}",
                    plan.name
                );
                failed.push((plan.name, e));
            }
        }
        if args.once {
            return once_outcome(failed);
        }
        if !sleep_until(next_due, stop) {
            return Err(stopped(None));
        }
    }
}

/// The scheduler's end on a stop signal: the interrupted run's own message,
/// or that the scheduler stopped between plans.
fn stopped(run_error: Option<anyhow::Error>) -> anyhow::Error {
    run_error.unwrap_or_else(|| {
        RunEnded {
            code: INTERRUPTED,
            message: "schedule stopped".into(),
        }
        .into()
    })
}

/// A `--once` pass fails when any plan failed, with the first failure's
/// exit code, so that a timer's oneshot service reports it.
fn once_outcome(failed: Vec<(String, anyhow::Error)>) -> anyhow::Result<()> {
    let Some((name, first)) = failed.first() else {
        return Ok(());
    };
    let names: Vec<&str> = failed.iter().map(|(n, _)| n.as_str()).collect();
    Err(RunEnded {
        code: exit::code(first),
        message: format!(
            "schedule: {} of the due plans failed ({}); the first, {name}, as above",
            failed.len(),
            names.join(", ")
        ),
    }
    .into())
}

/// Sleeps until the next plan is due, waking each minute to notice new plans
/// (and each second to notice a stop). False when a stop came.
fn sleep_until(next_due: Option<Utc>, stop: &Stop) -> bool {
    let wait = next_due
        .map(|d| {
            (d - to_chrono(OffsetDateTime::now_utc()))
                .num_seconds()
                .clamp(1, 60) as u64
        })
        .unwrap_or(60);
    for _ in 0..wait * 10 {
        if stop.requested() {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    !stop.requested()
}
