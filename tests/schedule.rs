//! End-to-end tests of `planrun schedule` and the nightly control it runs:
//! plans run when their cron schedule comes round; a two-week campaign with
//! the nightly recalibration keeps production within a degree; SIGINT and
//! SIGTERM stop a scheduled plan of every design kind within a cycle; a plan
//! that never ran, and a fresh checkout without a parameter-file, are
//! announced as what they are.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

mod common;
use common::{
    Background, copy_plans, journal_cycles, json, manifest, paced_cell, plan, plan_on_cell,
    planrun, repo, run_folders, unfinished_cycles, wait_for_cycles, write_params,
};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("schedule", name)
}

#[test]
fn schedule_runs_plans_when_their_time_has_come_round() {
    let dir = scratch("schedule");
    std::fs::create_dir_all(dir.join("sched")).unwrap();
    let text = std::fs::read_to_string(plan("heating_curve.yaml"))
        .unwrap()
        .replace("choose:", "schedule: \"0 2 * * *\"\nchoose:");
    std::fs::write(dir.join("sched/curve.yaml"), text).unwrap();
    std::fs::write(
        dir.join("sched/unscheduled.yaml"),
        std::fs::read_to_string(plan("heat_sweep.yaml")).unwrap(),
    )
    .unwrap();
    let runs = || run_folders(&dir).len();
    // Never run: due at once.
    let out = planrun(&dir, &["schedule", "sched", "--once"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(runs(), 1, "only the scheduled plan runs");
    // Ran just now: not due again until tomorrow's 02:00.
    planrun(&dir, &["schedule", "sched", "--once"]);
    assert_eq!(runs(), 1);
    let tomorrow = (time::OffsetDateTime::now_utc() + time::Duration::days(1))
        .replace_time(time::macros::time!(2:30));
    let now = tomorrow
        .format(&time::format_description::well_known::Rfc3339)
        .unwrap();
    planrun(&dir, &["schedule", "sched", "--once", "--now", &now]);
    assert_eq!(runs(), 2, "due again after its next 02:00");
    // A bad schedule is refused like any bad key.
    std::fs::write(
        dir.join("bad.yaml"),
        std::fs::read_to_string(dir.join("sched/curve.yaml"))
            .unwrap()
            .replace("0 2 * * *", "every night"),
    )
    .unwrap();
    let out = planrun(&dir, &["validate", "bad.yaml"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("schedule: not a cron expression"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A two-week campaign on the simulated cell: the ambient falls from 22 °C to
/// about 11 °C with a ±3 °C daily swing, and a new tape batch arrives on day
/// 8. Each night `plans/nightly.yaml` bends its control specimens and
/// recalibrates only when its chart signals; each afternoon a preform is
/// bent. With the nightly plan the daily production error (mean |β error|)
/// stays under 1°; without recalibration it drifts beyond.
#[test]
fn a_two_week_campaign_keeps_production_within_a_degree() {
    let (with, nights, spent) = campaign(true);
    let (without, _, spent_without) = campaign(false);
    eprintln!(
        "day  with nightly  without   (recalibrated on nights {nights:?}; {spent} specimens spent at night, {spent_without} without recalibration)"
    );
    for d in 0..14 {
        eprintln!("{:>3}  {:>11.2}°  {:>7.2}°", d + 1, with[d], without[d]);
    }
    assert!(
        with.iter().all(|e| *e < 1.0),
        "production error with the nightly plan: {with:?}"
    );
    assert!(
        without.iter().any(|e| *e > 1.0),
        "without recalibration the error should drift beyond 1°: {without:?}"
    );
    assert!(
        !nights.is_empty() && nights.len() < 14,
        "recalibrating only on the nights the drift calls for: {nights:?}"
    );
}

/// The campaign, with or without the nightly recalibration: each day's
/// production error, the nights that recalibrated, and the specimens spent
/// at night.
fn campaign(recalibrate: bool) -> (Vec<f64>, Vec<usize>, usize) {
    let dir = campaign_folder(recalibrate);
    let geometry = repo()
        .join("tests/plans/production.yaml")
        .display()
        .to_string();
    commission(&dir);
    let (mut errors, mut recalibrated, mut spent) = (Vec::new(), Vec::new(), 0usize);
    for day in 1..=14u32 {
        let (night_spent, night_recalibrated) = night(&dir, day);
        spent += night_spent;
        if night_recalibrated {
            recalibrated.push(day as usize);
        }
        errors.push(production(&dir, &geometry, day));
    }
    std::fs::remove_dir_all(&dir).unwrap();
    (errors, recalibrated, spent)
}

/// A scratch folder with the campaign's plans; without recalibration the
/// nightly plan recalibrates nothing.
fn campaign_folder(recalibrate: bool) -> PathBuf {
    let dir = scratch(if recalibrate {
        "campaign"
    } else {
        "campaign-none"
    });
    std::fs::create_dir_all(dir.join("plans")).unwrap();
    for p in [
        "heat_sweep.yaml",
        "adaptive_heating.yaml",
        "offset_table_nightly.yaml",
    ] {
        std::fs::copy(plan(p), dir.join("plans").join(p)).unwrap();
    }
    let nightly = std::fs::read_to_string(plan("nightly.yaml")).unwrap();
    let nightly = if recalibrate {
        nightly
    } else {
        nightly.replace(
            "recalibrate: [plans/adaptive_heating.yaml, plans/offset_table_nightly.yaml]",
            "recalibrate: []",
        )
    };
    std::fs::write(dir.join("plans/nightly.yaml"), nightly).unwrap();
    dir
}

/// The simulated cell of `day` at `hour`: the falling ambient and, from day
/// 8, the new tape batch.
fn conditions(day: u32, hour: f64) -> String {
    let ambient = 22.0 - 0.8 * day as f64;
    let batch = if day >= 8 { 0.5 } else { 0.0 };
    format!(
        "version: 1\nname: cell\nkind: sim\nenvironment: {{ambient_c: {ambient}, ambient_daily_c: 3.0, start_hour: {hour}}}\nbatches: [{{after_specimens: 0, e50_offset_s: {batch}}}]\n"
    )
}

/// Commissioning on day 0: the heating time and the offset table.
fn commission(dir: &Path) {
    std::fs::write(dir.join("day.yaml"), conditions(0, 14.0)).unwrap();
    for p in ["plans/heat_sweep.yaml", "plans/offset_table_nightly.yaml"] {
        let j = json(&planrun(
            dir,
            &[p, "--cell", "day.yaml", "--seed", "100", "--json"],
        ));
        assert_eq!(j["status"], "completed");
    }
}

/// Night `day`'s nightly plan: the specimens it spent, its recalibration
/// runs' included, and whether it recalibrated.
fn night(dir: &Path, day: u32) -> (usize, bool) {
    std::fs::write(dir.join("night.yaml"), conditions(day, 2.0)).unwrap();
    let j = json(&planrun(
        dir,
        &[
            "plans/nightly.yaml",
            "--cell",
            "night.yaml",
            "--seed",
            &day.to_string(),
            "--json",
        ],
    ));
    assert_eq!(j["status"], "completed", "night {day}");
    let control: Value = serde_json::from_str(
        &std::fs::read_to_string(
            dir.join(j["run_dir"].as_str().unwrap())
                .join("control.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let mut spent = j["specimens"].as_u64().unwrap() as usize;
    let recalibrated = control["recalibrated"] == true;
    if recalibrated {
        for r in control["recalibration_runs"].as_array().unwrap() {
            let m: Value = serde_json::from_str(
                &std::fs::read_to_string(
                    dir.join("runs")
                        .join(r.as_str().unwrap())
                        .join("manifest.json"),
                )
                .unwrap(),
            )
            .unwrap();
            spent += m["cycles"].as_u64().unwrap() as usize;
        }
    }
    (spent, recalibrated)
}

/// The day's production, three preforms in the afternoon: their mean |β
/// error|.
fn production(dir: &Path, geometry: &str, day: u32) -> f64 {
    std::fs::write(dir.join("day.yaml"), conditions(day, 14.0)).unwrap();
    let mut e: Vec<f64> = Vec::new();
    for k in 0..3 {
        let b = json(&planrun(
            dir,
            &[
                "bend",
                geometry,
                "--cell",
                "day.yaml",
                "--seed",
                &(1000 + 10 * day + k).to_string(),
                "--json",
            ],
        ));
        assert_eq!(b["status"], "completed");
        let cycles = journal_cycles(&dir.join(b["run_dir"].as_str().unwrap()));
        e.extend(
            cycles
                .iter()
                .map(|c| c["beta_error_deg"].as_f64().unwrap().abs()),
        );
    }
    e.iter().sum::<f64>() / e.len() as f64
}

/// A scratch folder for the scheduler: `sched/` holding the one plan
/// `kind` (a shipped plan of that design kind, due at once, on a cell paced
/// so that a cycle takes about 1 s), and a parameter-file.
fn due_on_a_paced_cell(name: &str, kind: &str) -> PathBuf {
    let dir = scratch(name);
    write_params(&dir);
    std::fs::create_dir_all(dir.join("sched")).unwrap();
    let cell = paced_cell(&dir, 0.08);
    let mut text = plan_on_cell(kind, &cell);
    if !text.contains("\nschedule:") {
        text = text.replacen("\ncell:", "\nschedule: \"0 2 * * *\"\ncell:", 1);
    }
    if kind == "offset_table.yaml" {
        // Three fulcrums, one validation round: about 10 cycles.
        text = text
            .replace(
                "fulcrums_deg: [-70, -55, -40, -25, -10, 10, 25, 40, 60]",
                "fulcrums_deg: [-55, -25, 40]",
            )
            .replace("replicates: 3", "replicates: 2")
            .replace("rounds: 3", "rounds: 1")
            .replace("midpoints: true", "midpoints: false");
    }
    if kind == "nightly.yaml" {
        // The test is about stopping the night: a drift it may signal after
        // its resume would start the recalibration plans on the paced cell.
        text = text.replace(
            "recalibrate: [plans/adaptive_heating.yaml, plans/offset_table_nightly.yaml]",
            "recalibrate: []",
        );
        assert!(text.contains("recalibrate: []"), "nightly.yaml changed");
    }
    std::fs::write(dir.join("sched").join(kind), text).unwrap();
    dir
}

/// Issue 16: under `planrun schedule`, SIGINT (Ctrl-C) and SIGTERM (the
/// service manager's stop) did not stop the running plan. The scheduler
/// must end the current cycle, switch the lamp off, mark the run
/// interrupted and exit 130 within a cycle; `planrun resume` completes the
/// run.
fn a_signal_stops_the_scheduled_plan_within_a_cycle(kind: &str, signal: &str) {
    let dir = due_on_a_paced_cell(&format!("{signal}-{kind}"), kind);
    let mut scheduler = Background::start(&dir, &["schedule", "sched"]);
    let Some(run) = wait_for_cycles(&dir.join("runs"), 1, Duration::from_secs(60)) else {
        panic!("{kind}: no cycle ended within 60 s: {}", scheduler.stderr());
    };
    scheduler.signal(signal);
    let signalled = Instant::now();
    let ended_before = journal_cycles_so_far(&run);
    let status = scheduler.wait_for(Duration::from_secs(5));
    let after = signalled.elapsed();
    let err = scheduler.stderr();
    let Some(status) = status else {
        panic!(
            "{kind}: the scheduler still runs {after:?} after SIG{signal} ({} cycles since): {err}",
            journal_cycles_so_far(&run) - ended_before
        );
    };
    assert_eq!(
        status.code(),
        Some(130),
        "{kind}: SIG{signal}: the scheduler exited {status} after {after:?}: {err}"
    );
    let ended = journal_cycles(&run).len();
    assert!(
        ended <= ended_before + 1,
        "{kind}: {} cycles ended after SIG{signal}, not at most the one running",
        ended - ended_before
    );
    // The cycle that was running ended (the lamp goes off at its end):
    // nothing was left heated.
    assert_eq!(unfinished_cycles(&run), Vec::<u64>::new(), "{kind}");
    let m = manifest(&run);
    assert_eq!(m["status"], "interrupted", "{kind}: {m}");
    assert!(m["ended_at"].is_string(), "{kind}: {m}");
    assert!(
        err.contains("planrun resume"),
        "{kind}: say how to go on: {err}"
    );

    let resumed = json(&planrun(&dir, &["resume", run.to_str().unwrap(), "--json"]));
    assert_eq!(resumed["status"], "completed", "{kind}");
    assert_eq!(manifest(&run)["status"], "completed", "{kind}");
    let cycles = journal_cycles(&run);
    let mut seqs: Vec<u64> = cycles.iter().map(|c| c["seq"].as_u64().unwrap()).collect();
    seqs.dedup();
    assert_eq!(seqs.len(), cycles.len(), "{kind}: a cycle recorded twice");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The ended cycles of a run's journal while it is being written.
fn journal_cycles_so_far(run: &std::path::Path) -> usize {
    common::journal_entries(run)
        .iter()
        .filter(|e| e.get("cycle").is_some())
        .count()
}

#[test]
fn sigint_stops_a_scheduled_static_sweep_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("heat_sweep.yaml", "INT");
}

#[test]
fn sigterm_stops_a_scheduled_static_sweep_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("heat_sweep.yaml", "TERM");
}

#[test]
fn sigint_stops_a_scheduled_adaptive_search_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("adaptive_heating.yaml", "INT");
}

#[test]
fn sigterm_stops_a_scheduled_adaptive_search_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("adaptive_heating.yaml", "TERM");
}

#[test]
fn sigint_stops_a_scheduled_offset_table_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("offset_table.yaml", "INT");
}

#[test]
fn sigterm_stops_a_scheduled_offset_table_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("offset_table.yaml", "TERM");
}

#[test]
fn sigint_stops_a_scheduled_nightly_control_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("nightly.yaml", "INT");
}

#[test]
fn sigterm_stops_a_scheduled_nightly_control_within_a_cycle() {
    a_signal_stops_the_scheduled_plan_within_a_cycle("nightly.yaml", "TERM");
}

/// Issue 16: the scheduler announced a plan that never ran as "due
/// 1970-01-01T02:00:00". It says the plan never ran.
#[test]
fn schedule_announces_a_plan_that_never_ran_as_never_run() {
    let dir = scratch("never");
    std::fs::create_dir_all(dir.join("sched")).unwrap();
    let text = std::fs::read_to_string(plan("heating_curve.yaml"))
        .unwrap()
        .replace("choose:", "schedule: \"0 2 * * *\"\nchoose:");
    std::fs::write(dir.join("sched/curve.yaml"), text).unwrap();
    let out = planrun(&dir, &["schedule", "sched", "--once"]);
    let said =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    assert_eq!(run_folders(&dir).len(), 1, "a plan that never ran is due");
    assert!(!said.contains("1970"), "{said}");
    assert!(
        said.lines()
            .any(|l| l.contains("heating_curve") && l.contains("never")),
        "the plan is not announced as never run: {said}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 16: on a fresh checkout, `planrun schedule plans/ --once` stopped
/// with "nightly: params/TC960.yaml: No such file or directory (os error 2):
/// No such file or directory (os error 2)" and exited 0 (a systemd timer
/// reported success). It names the missing parameter-file once, the plan
/// that makes one, and exits non-zero.
#[test]
fn schedule_on_a_fresh_checkout_says_the_parameter_file_is_missing_once() {
    let dir = scratch("fresh");
    copy_plans(&dir);
    let out = planrun(&dir, &["schedule", "plans/", "--once"]);
    let said =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "a night that could not run must not exit 0: {said}"
    );
    assert_eq!(
        said.matches("params/TC960.yaml").count(),
        1,
        "the missing file named once: {said}"
    );
    assert!(
        said.matches("No such file or directory").count() <= 1,
        "{said}"
    );
    assert!(
        said.contains("plans/adaptive_heating.yaml"),
        "the plan that makes the parameter-file is not named: {said}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
