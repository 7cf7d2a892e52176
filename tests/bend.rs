//! End-to-end tests of production: the offset table's run, `planrun bend` of
//! the example preforms (and its refusals before anything moves), and the
//! parameter-file's versions (`planrun params history` and `rollback`).

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{journal_cycles, json, plan, planrun, python_or_skip, repo, write_params};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("bend", name)
}

#[test]
fn bend_runs_the_example_preforms_within_a_degree() {
    let dir = scratch("bend");
    write_params(&dir);
    // The offset table first, as production would.
    let j = json(&planrun(
        &dir,
        &[&plan("offset_table.yaml"), "--seed", "1", "--json"],
    ));
    assert_eq!(j["status"], "completed");
    assert_eq!(j["params_written"], "params/TC960.offsets.yaml");
    for geometry in ["zigzag.yaml", "skewed.yaml"] {
        let g = repo().join("plans/geometry").join(geometry);
        let dry = planrun(&dir, &["bend", g.to_str().unwrap(), "--dry-run"]);
        assert!(
            dry.status.success(),
            "{}",
            String::from_utf8_lossy(&dry.stderr)
        );
        let text = String::from_utf8_lossy(&dry.stdout);
        assert!(
            text.contains("offsets from params/TC960.offsets.yaml") && text.contains("then feed"),
            "{text}"
        );
        let mut errors: Vec<Vec<f64>> = Vec::new();
        for seed in 1..=3 {
            let j = json(&planrun(
                &dir,
                &[
                    "bend",
                    g.to_str().unwrap(),
                    "--seed",
                    &seed.to_string(),
                    "--json",
                ],
            ));
            assert_eq!(j["status"], "completed");
            let cycles = journal_cycles(&dir.join(j["run_dir"].as_str().unwrap()));
            errors.push(
                cycles
                    .iter()
                    .map(|c| c["beta_error_deg"].as_f64().unwrap())
                    .collect(),
            );
        }
        let bends = errors[0].len();
        for b in 0..bends {
            let mean = errors.iter().map(|e| e[b]).sum::<f64>() / errors.len() as f64;
            assert!(
                mean.abs() <= 1.0,
                "{geometry} bend {b}: mean error {mean:.2}°"
            );
        }
        for run in &errors {
            let mean_abs = run.iter().map(|e| e.abs()).sum::<f64>() / run.len() as f64;
            assert!(
                mean_abs <= 1.0,
                "{geometry}: mean |error| of a run {mean_abs:.2}°"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bend_refuses_what_it_cannot_bend_before_anything_moves() {
    let dir = scratch("bend-bad");
    write_params(&dir);
    let g = dir.join("g.yaml");
    let cases = [
        (
            "beta_deg: -120",
            "bend 1: beta_deg -120° (commanded -120.00°) is outside the cell's limits",
        ),
        (
            "beta_deg: 10",
            "bend 1: no parameter-file entry covers beta_deg 10°",
        ),
        (
            "alpha_deg: 80, beta_deg: -45",
            "bend 1: alpha_deg 80° is outside",
        ),
    ];
    for (bend, message) in cases {
        std::fs::write(&g, format!("version: 1\nname: g\nmaterial: TC960\nbends:\n  - {{l_mm: 50, beta_deg: -45}}\n  - {{l_mm: 50, {bend}}}\n")).unwrap();
        let out = planrun(&dir, &["bend", g.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(3), "{bend}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(message) && err.contains("bends[1]"),
            "{bend}: {err}"
        );
    }
    std::fs::write(
        &g,
        "version: 1\nname: g\nmaterial: TC960\nbends:\n  - {l_mm: 50, beta_deg: -45}\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("other.offsets.yaml"),
        "version: 1\nmaterial: PA6\nrun_id: r\ncreated_at: now\npreheat_s: 3\nheating_s: 1.7\nfulcrums: []\n",
    )
    .unwrap();
    let out = planrun(
        &dir,
        &[
            "bend",
            g.to_str().unwrap(),
            "--offsets",
            "other.offsets.yaml",
        ],
    );
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the offset table is for PA6"));
    assert!(!dir.join("runs").exists(), "nothing may run");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_offset_table_run_writes_its_table_and_report_and_a_failed_one_writes_nothing() {
    let dir = scratch("offsets");
    let j = json(&planrun(
        &dir,
        &[&plan("offset_table.yaml"), "--seed", "3", "--json"],
    ));
    assert_eq!(j["status"], "completed");
    let run_dir = dir.join(j["run_dir"].as_str().unwrap());
    let table = std::fs::read_to_string(dir.join("params/TC960.offsets.yaml")).unwrap();
    assert!(table.contains(j["run_id"].as_str().unwrap()) && table.contains("correction_deg"));
    let offsets: Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("offsets.json")).unwrap())
            .unwrap();
    assert_eq!(offsets["table"]["fulcrums"].as_array().unwrap().len(), 9);
    assert!(
        offsets["rounds"].as_array().unwrap().len() >= 2,
        "a first round and at least one validation"
    );
    // The report shows the error before and after, the correction curve and
    // the errors in run order.
    let test = "an_offset_table_run_writes_its_table_and_report_and_a_failed_one_writes_nothing (its report in Chromium)";
    if let Some(py) = python_or_skip(test) {
        let out = Command::new(py)
            .arg(repo().join("tests/report_check.py"))
            .arg(format!(
                "{}:3:{}",
                run_dir.join("report.html").display(),
                j["specimens"]
            ))
            .output()
            .expect("python3 runs");
        assert!(
            out.status.success(),
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }

    // A run a fault aborts leaves the table as it was.
    let cell = dir.join("faulty.yaml");
    std::fs::write(
        &cell,
        "version: 1\nname: faulty\nkind: sim\nfaults: {robot_at_specimens: [20]}\n",
    )
    .unwrap();
    let out = planrun(
        &dir,
        &[
            &plan("offset_table.yaml"),
            "--cell",
            cell.to_str().unwrap(),
            "--seed",
            "4",
            "--json",
        ],
    );
    assert_eq!(out.status.code(), Some(4));
    assert_eq!(
        std::fs::read_to_string(dir.join("params/TC960.offsets.yaml")).unwrap(),
        table
    );
    assert!(!dir.join("params/TC960.offsets.yaml.history").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn params_history_and_rollback() {
    let dir = scratch("params");
    let a = json(&planrun(
        &dir,
        &[&plan("heat_sweep.yaml"), "--seed", "1", "--json"],
    ));
    let b = json(&planrun(
        &dir,
        &[&plan("heat_sweep.yaml"), "--seed", "2", "--json"],
    ));
    let out = planrun(&dir, &["params", "history", "params/TC960.yaml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let (ra, rb) = (a["run_id"].as_str().unwrap(), b["run_id"].as_str().unwrap());
    // Newest first: the current version is b's, the kept one a's.
    let (pa, pb) = (
        text.find(&format!("run {ra}")).unwrap(),
        text.find(&format!("run {rb}")).unwrap(),
    );
    assert!(pb < pa, "{text}");
    assert!(
        text.contains("heat_sweep: compromise"),
        "the reason is kept: {text}"
    );
    let out = planrun(&dir, &["params", "rollback", "params/TC960.yaml"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let now = std::fs::read_to_string(dir.join("params/TC960.yaml")).unwrap();
    assert!(now.contains(ra) && !now.contains(rb), "{now}");
    let out = planrun(
        &dir,
        &[
            "params",
            "rollback",
            "params/TC960.yaml",
            "--to",
            "no-such-version",
        ],
    );
    assert_eq!(out.status.code(), Some(5));
    std::fs::remove_dir_all(&dir).unwrap();
}
