//! End-to-end tests of the commands that judge and fit without bending:
//! `planrun simulate` (a plan against the simulated truth, its table; a
//! control plan's nightly campaigns) and `planrun choose` (a run's
//! specimens fitted again with other costs).

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{json, plan, planrun, python_or_skip, run_folders};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("simulate", name)
}

#[test]
fn simulate_judges_a_plan_against_the_truth_and_writes_its_table() {
    let dir = scratch("simulate");
    let heat = plan("heat_sweep.yaml");
    let args = [
        "simulate",
        &heat,
        "--replicates",
        "8",
        "--seed",
        "5",
        "--vary",
        "e50_s=2.5..3.0",
        "--vary",
        "measurement.beta_noise_deg=0.3..0.6",
        "--json",
    ];
    let v = json(&planrun(&dir, &args));
    let s = &v["summary"];
    assert_eq!(s["replicates"], 8);
    assert_eq!(s["chosen"], 8);
    assert_eq!(s["specimens"]["median"], 12.0);
    // A heat sweep's choice is never worse than the optimum.
    assert!(s["regret"]["median"].as_f64().unwrap() >= 0.0);
    assert!(s["relative_regret"]["p90"].as_f64().unwrap() < 0.2, "{s}");
    // Every choice's interval is judged, with the share's binomial interval
    // around it; a compromise makes no tolerance claims.
    let holds = &s["interval_holds"];
    assert_eq!(holds["of"], 8, "{s}");
    let (lo, share, hi) = (
        holds["lo"].as_f64().unwrap(),
        holds["share"].as_f64().unwrap(),
        holds["hi"].as_f64().unwrap(),
    );
    assert!(lo <= share && share <= hi && hi - lo > 0.1, "{holds}");
    assert!(
        s["claims_held"].is_null() && s["reliability"].is_null(),
        "{s}"
    );
    // The interval's factor these cells call for; no map without a
    // tolerance.
    let learned = &s["calibration"];
    assert_eq!(learned["intervals"], 8, "{learned}");
    assert!(learned["interval_scale"].as_f64().unwrap() > 0.0);
    assert!(learned["within"].is_null(), "{learned}");
    // The ideal measurement states no standard errors: nothing to score.
    assert!(s["measurement"].is_null(), "{s}");
    // Nothing is written to the parameter-file.
    assert!(!dir.join("params").exists());
    // The report shows the outcomes; a compromise has no reliability plot.
    let report = std::fs::read_to_string(
        dir.join(v["simulation_dir"].as_str().unwrap())
            .join("report.html"),
    )
    .unwrap();
    assert!(report.contains("Simulation of heat_sweep") && report.contains("regret"));
    assert!(!report.contains("Reliability"));
    let table = dir
        .join(v["simulation_dir"].as_str().unwrap())
        .join("simulation.parquet");
    let script = "import sys, polars as pl\n\
        d = pl.read_parquet(sys.argv[1])\n\
        assert d.height == 8, d.height\n\
        assert d['process.e50_s'].is_between(2.5, 3.0).all()\n\
        assert d['measurement.beta_noise_deg'].is_between(0.3, 0.6).all()\n\
        assert (d['specimens'] == 12).all()\n\
        assert (d['regret'] >= 0).all()\n\
        assert (d['interval_lo'] <= d['chosen_heating_s']).all()\n\
        assert (d['chosen_heating_s'] <= d['interval_hi']).all()\n\
        inside = (d['interval_lo'] - 1e-9 <= d['optimum_heating_s']) & (d['optimum_heating_s'] <= d['interval_hi'] + 1e-9)\n\
        assert (d['interval_holds'] == inside).all()\n\
        print(d['replicate'].n_unique())\n";
    let test =
        "simulate_judges_a_plan_against_the_truth_and_writes_its_table (its table read by Polars)";
    if let Some(python) = python_or_skip(test) {
        let py = Command::new(python)
            .args(["-c", script, table.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            py.status.success(),
            "{}",
            String::from_utf8_lossy(&py.stderr)
        );
        assert_eq!(String::from_utf8_lossy(&py.stdout).trim(), "8");
    }
    // The simulation's folder is not a run: `runs` lists none.
    let listed = planrun(&dir, &["runs", "--json"]);
    assert!(listed.status.success());
    assert!(String::from_utf8_lossy(&listed.stdout).trim().is_empty());

    // Same seed, same outcomes, whatever the threads.
    let one_thread: Vec<&str> = args.iter().copied().chain(["--threads", "1"]).collect();
    let again = json(&planrun(&dir, &one_thread));
    assert_eq!(again["summary"], v["summary"]);
}

/// A tolerance choice's simulation reports its reliability: the table and
/// the plot of stated chances against how often they held.
#[test]
fn simulate_of_a_tolerance_choice_draws_its_reliability() {
    let dir = scratch("reliability");
    let args = [
        "simulate",
        &plan("heating_curve.yaml"),
        "--replicates",
        "6",
        "--seed",
        "2",
        "--json",
    ];
    let v = json(&planrun(&dir, &args));
    let bins = v["summary"]["reliability"].as_array().unwrap();
    let choices: u64 = bins.iter().map(|b| b["held"]["of"].as_u64().unwrap()).sum();
    assert_eq!(choices, 6);
    let report = std::fs::read_to_string(
        dir.join(v["simulation_dir"].as_str().unwrap())
            .join("report.html"),
    )
    .unwrap();
    assert!(report.contains("<h2>Reliability</h2>") && report.contains("<svg"));
    assert!(report.contains("Calibration these cells call for"));
    // A row per bin.
    assert_eq!(report.matches("<tr><td class=\"l\">0.").count(), bins.len());

    // The calibration the cells call for, as a plan's block: the plan
    // with it in place is valid, its dry run says so, and it learns the
    // same map again (it is learned from the uncalibrated shares).
    let learned = &v["summary"]["calibration"];
    let knots = learned["within"].as_array().unwrap();
    assert_eq!(learned["choices"], 6, "{learned}");
    assert_eq!(knots[0][0], 0.0);
    assert_eq!(knots[knots.len() - 1][0], 1.0);
    let block = std::fs::read_to_string(
        dir.join(v["simulation_dir"].as_str().unwrap())
            .join("calibration.yaml"),
    )
    .unwrap();
    let text = std::fs::read_to_string(plan("heating_curve.yaml")).unwrap();
    let calibrated = dir.join("calibrated.yaml");
    std::fs::write(&calibrated, with_calibration(&text, &block)).unwrap();
    let shown = planrun(&dir, &["show", calibrated.to_str().unwrap()]);
    assert!(
        shown.status.success(),
        "{}",
        String::from_utf8_lossy(&shown.stderr)
    );
    assert!(
        String::from_utf8_lossy(&shown.stdout)
            .contains("calibrated over simulated cells (planrun simulate, 6 cells, seed 2)"),
        "{}",
        String::from_utf8_lossy(&shown.stdout)
    );
    let again_args: Vec<&str> = args
        .iter()
        .map(|a| {
            if *a == args[1] {
                calibrated.to_str().unwrap()
            } else {
                a
            }
        })
        .collect();
    let again = json(&planrun(&dir, &again_args));
    // The interval's factor is learned about the choice, which the map
    // moves; the map itself is the same.
    assert_eq!(again["summary"]["calibration"]["within"], learned["within"]);
    assert_eq!(again["summary"]["calibration"]["intervals"], 6);
}

/// `plan` (whose last section is `choose:`) with `block` (a `calibration:`
/// block at column 0) as its calibration, in place of any it has.
fn with_calibration(plan: &str, block: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for line in plan.lines() {
        if line.starts_with("  calibration:") {
            skipping = true;
            continue;
        }
        if skipping && line.starts_with("    ") {
            continue;
        }
        skipping = false;
        out.push_str(line);
        out.push('\n');
    }
    for line in block.lines().filter(|l| !l.starts_with('#')) {
        out.push_str("  ");
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The shipped nightly plan, as a user in the project folder would
/// simulate it: its recalibration plans calibrate each drawn cell, the
/// offset table's fulcrums are judged, the chart runs on the unchanged
/// cells and through drifts.
#[test]
fn simulate_runs_a_control_plans_campaigns() {
    let dir = scratch("campaign");
    common::copy_plans(&dir);
    let args = [
        "simulate",
        "plans/nightly.yaml",
        "--replicates",
        "4",
        "--nights",
        "15",
        "--seed",
        "3",
        "--vary",
        "scatter_deg=0.3..0.6",
        "--json",
    ];
    let s = json(&planrun(&dir, &args));
    assert_eq!(s["cells"], 4);
    assert_eq!(s["failed"], 0);
    // Five fulcrums per cell, each against its truth.
    assert_eq!(s["fulcrums"], 20);
    let z = s["fulcrum_z_median"].as_f64().unwrap();
    assert!(z > 0.0 && z < 3.0, "{s}");
    let interval = &s["fulcrum_z_median_interval"];
    let (lo, hi) = (interval[0].as_f64().unwrap(), interval[1].as_f64().unwrap());
    assert!(lo <= z && z <= hi, "{s}");
    let nights = s["false_alarms"]["of"].as_u64().unwrap()
        + s["beyond_tolerance"]["of"].as_u64().unwrap_or(0);
    assert_eq!(nights, 4 * 15);
    // Each drift overall and at each onset (the one after 30 nights starts
    // after the 15 there are); a 2° drift on a cell this quiet never goes
    // unseen for 30 nights.
    let drifts = s["drifts"].as_array().unwrap();
    assert_eq!(drifts.len(), 2 * 4);
    assert!(
        drifts.iter().all(|d| d["episodes"].as_u64().unwrap() > 0),
        "{s}"
    );
    let two = drifts
        .iter()
        .find(|d| d["shift_deg"] == 2.0 && d["onset"].is_null())
        .unwrap();
    assert_eq!(two["episodes"], 4 * 3);
    assert_eq!(two["missed"], 0);
    let folder = &run_folders(&dir)[0];
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(folder.join("campaign.json")).unwrap()).unwrap();
    assert_eq!(record["cells"].as_array().unwrap().len(), 4);
    assert_eq!(record["cells"][0]["nights"].as_array().unwrap().len(), 15);
}

#[test]
fn simulate_refuses_what_it_cannot_simulate() {
    let dir = scratch("simulate-bad");
    let bad_key = planrun(
        &dir,
        &["simulate", &plan("heat_sweep.yaml"), "--vary", "e50=2..3"],
    );
    assert_eq!(bad_key.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&bad_key.stderr).contains("process.e50_s"),
        "{}",
        String::from_utf8_lossy(&bad_key.stderr)
    );
    let bad_range = planrun(
        &dir,
        &["simulate", &plan("heat_sweep.yaml"), "--vary", "e50_s=3..2"],
    );
    assert_eq!(bad_range.status.code(), Some(2));
    let no_choice = planrun(&dir, &["simulate", &plan("offset_table.yaml")]);
    assert_eq!(no_choice.status.code(), Some(2));
    // A control plan's recalibration plans are read as the nightly run
    // reads them, from the folder it runs in: here there are none.
    let no_plans = planrun(&dir, &["simulate", &plan("nightly.yaml")]);
    assert_ne!(no_plans.status.code(), Some(0));
    assert!(
        String::from_utf8_lossy(&no_plans.stderr).contains("plans/adaptive_heating.yaml"),
        "{}",
        String::from_utf8_lossy(&no_plans.stderr)
    );
    assert!(run_folders(&dir).is_empty());
}

#[test]
fn choose_fits_a_run_again_with_other_costs() {
    let dir = scratch("choose");
    let v = json(&planrun(
        &dir,
        &[&plan("heat_sweep.yaml"), "--seed", "3", "--json"],
    ));
    let id = v["run_id"].as_str().unwrap().to_string();
    let before = v["choice"]["heating_s"].as_f64().unwrap();
    let same = json(&planrun(&dir, &["choose", &id, "--json"]));
    assert_eq!(same["choices"][0]["heating_s"].as_f64().unwrap(), before);
    // Time costing four times as much: a shorter heating time.
    let cheap = json(&planrun(
        &dir,
        &[
            "choose",
            &id,
            "--objective",
            "{compromise: {per_deg: 1.0, per_s: 2.0}}",
            "--json",
        ],
    ));
    let after = cheap["choices"][0]["heating_s"].as_f64().unwrap();
    assert!(after < before, "{after} vs {before}");
    assert_eq!(cheap["specimens"], 12);
    // Two runs pooled.
    let v2 = json(&planrun(
        &dir,
        &[&plan("heat_sweep.yaml"), "--seed", "4", "--json"],
    ));
    let pooled = json(&planrun(
        &dir,
        &["choose", &id, v2["run_id"].as_str().unwrap(), "--json"],
    ));
    assert_eq!(pooled["specimens"], 24);
    // A bad objective names itself.
    let bad = planrun(
        &dir,
        &[
            "choose",
            &id,
            "--objective",
            "{compromise: {per_deg: -1, per_s: 1}}",
        ],
    );
    assert_eq!(bad.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("per_deg"));
}
