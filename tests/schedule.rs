//! End-to-end tests of `planrun schedule` and the nightly control it runs:
//! plans run when their cron schedule comes round; a two-week campaign with
//! the nightly recalibration keeps production within a degree.

use serde_json::Value;
use std::path::PathBuf;

mod common;
use common::{journal_cycles, json, plan, planrun, repo, run_folders};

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
    let campaign = |recalibrate: bool| -> (Vec<f64>, Vec<usize>, usize) {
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
        let geometry = repo()
            .join("tests/plans/production.yaml")
            .display()
            .to_string();
        let conditions = |day: u32, hour: f64| {
            let ambient = 22.0 - 0.8 * day as f64;
            let batch = if day >= 8 { 0.5 } else { 0.0 };
            format!(
                "version: 1\nname: cell\nkind: sim\nenvironment: {{ambient_c: {ambient}, ambient_daily_c: 3.0, start_hour: {hour}}}\nbatches: [{{after_specimens: 0, e50_offset_s: {batch}}}]\n"
            )
        };
        // Commissioning on day 0: the heating time and the offset table.
        std::fs::write(dir.join("day.yaml"), conditions(0, 14.0)).unwrap();
        for p in ["plans/heat_sweep.yaml", "plans/offset_table_nightly.yaml"] {
            let j = json(&planrun(
                &dir,
                &[p, "--cell", "day.yaml", "--seed", "100", "--json"],
            ));
            assert_eq!(j["status"], "completed");
        }
        let (mut errors, mut recalibrated, mut spent) = (Vec::new(), Vec::new(), 0usize);
        for day in 1..=14u32 {
            std::fs::write(dir.join("night.yaml"), conditions(day, 2.0)).unwrap();
            let j = json(&planrun(
                &dir,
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
            spent += j["specimens"].as_u64().unwrap() as usize;
            if control["recalibrated"] == true {
                recalibrated.push(day as usize);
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
            // The day's production: three preforms in the afternoon.
            std::fs::write(dir.join("day.yaml"), conditions(day, 14.0)).unwrap();
            let mut e: Vec<f64> = Vec::new();
            for k in 0..3 {
                let b = json(&planrun(
                    &dir,
                    &[
                        "bend",
                        &geometry,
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
            errors.push(e.iter().sum::<f64>() / e.len() as f64);
        }
        std::fs::remove_dir_all(&dir).unwrap();
        (errors, recalibrated, spent)
    };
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
