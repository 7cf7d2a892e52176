//! End-to-end tests of what analysts read: `planrun report` and `planrun runs`
//! over the example plans' runs, the reports in headless Chromium, and
//! Python Polars, pyarrow and DuckDB reading all runs with one glob.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{json, plan, planrun, python_or_skip, repo, write_params};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("report", name)
}

#[test]
fn every_example_plan_runs_and_python_reads_all_runs_with_one_glob() {
    // Without the test Python, the runs, reports and listings are still checked.
    let python = python_or_skip("every_example_plan_runs_and_python_reads_all_runs_with_one_glob");
    let dir = scratch("all");
    let (rows, runs, mut reports) = run_the_examples(&dir);
    reports.push(history_report(&dir));
    // The reports as a browser shows them: headless Chromium, no network.
    if let Some(python) = &python {
        check_in_chromium(python, &reports);
    }
    assert_eq!(rows, 12 + 24 + 8);
    check_the_listings(&dir);
    let Some(python) = &python else {
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    };
    check_the_python_readers(python, &dir, rows, runs);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs three example plans and rewrites their reports with `planrun
/// report`: the specimens and runs written, and each report as
/// `report_check.py` takes it (`path:plots:specimens`).
fn run_the_examples(dir: &Path) -> (u64, u64, Vec<String>) {
    let mut rows = 0;
    let mut runs = 0;
    let mut reports = Vec::new();
    // (plan, plots its report must show: response curves, heat maps, errors)
    for (p, plots) in [
        ("heat_sweep.yaml", 2),
        ("factorial.yaml", 6 + 2 + 1),
        ("heating_curve.yaml", 2),
    ] {
        let j = json(&planrun(dir, &[&plan(p), "--seed", "2", "--json"]));
        assert_eq!(j["status"], "completed", "{p}");
        assert!(
            !j["choices"].as_array().unwrap().is_empty(),
            "{p} made no choice"
        );
        rows += j["specimens"].as_u64().unwrap();
        runs += 1;
        // `planrun report` rewrites the report the run wrote.
        let run_dir = dir.join(j["run_dir"].as_str().unwrap());
        let out = planrun(dir, &["report", j["run_id"].as_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            "runs/".to_string() + j["run_id"].as_str().unwrap() + "/report.html"
        );
        reports.push(format!(
            "{}:{plots}:{}",
            run_dir.join("report.html").display(),
            j["specimens"]
        ));
    }
    (rows, runs, reports)
}

/// `planrun report --history` shows the choices and the parameter change;
/// the history page as `report_check.py` takes it.
fn history_report(dir: &Path) -> String {
    let out = planrun(dir, &["report", "--history"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let history = std::fs::read_to_string(dir.join("runs/history.html")).unwrap();
    assert!(
        history.contains("heat_sweep: chosen heating_s") && history.contains("params/TC960.yaml"),
        "the history page lacks the choices or the parameter change"
    );
    format!("{}:1:0", dir.join("runs/history.html").display())
}

fn check_in_chromium(python: &str, reports: &[String]) {
    let out = Command::new(python)
        .arg(repo().join("tests/report_check.py"))
        .args(reports)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "reports failed in Chromium (the test command installs chromium and playwright):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
}

/// `planrun runs` lists the three runs as a table and as JSON lines.
fn check_the_listings(dir: &Path) {
    let listed = planrun(dir, &["runs"]);
    assert!(listed.status.success());
    let text = String::from_utf8_lossy(&listed.stdout);
    assert_eq!(text.lines().count(), 1 + 3, "{text}");
    assert!(
        text.contains("heat_sweep") && text.contains("heating_s=") && text.contains("completed"),
        "{text}"
    );
    let listed = planrun(dir, &["runs", "--json"]);
    let lines: Vec<Value> = String::from_utf8_lossy(&listed.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["plan"], "factorial");
    assert_eq!(lines[1]["choices"].as_array().unwrap().len(), 2);
    // factorial.yaml chooses for both of its targets.
}

/// Polars, pyarrow and DuckDB read all runs with one glob, and the shipped
/// example analysis runs over the same runs.
fn check_the_python_readers(python: &str, dir: &Path, rows: u64, runs: u64) {
    let out = Command::new(python)
        .arg(repo().join("tests/read_runs.py"))
        .arg(dir.join("runs"))
        .arg(rows.to_string())
        .arg(runs.to_string())
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "python reader failed (the test command installs polars, pyarrow, duckdb):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    let out = Command::new(python)
        .arg(repo().join("examples/analysis.py"))
        .arg(dir.join("runs"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "examples/analysis.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("44 specimens in 3 runs"));
}

/// Every example plan runs, and its report renders in headless Chromium with
/// its plots and cycle table, no console errors and no request off the page.
#[test]
fn every_example_plans_report_renders_in_chromium() {
    let Some(python) = python_or_skip("every_example_plans_report_renders_in_chromium") else {
        return;
    };
    let dir = scratch("reports");
    write_params(&dir);
    std::fs::create_dir_all(dir.join("plans")).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(repo().join("plans"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".yaml"))
        .collect();
    // The offset tables before the nightly control that applies them.
    names.sort_by_key(|n| (n == "nightly.yaml", n.clone()));
    for n in &names {
        std::fs::copy(plan(n), dir.join("plans").join(n)).unwrap();
    }
    let mut reports = Vec::new();
    for n in &names {
        let j = json(&planrun(
            &dir,
            &[&format!("plans/{n}"), "--seed", "3", "--json"],
        ));
        assert_eq!(j["status"], "completed", "{n}");
        let report = dir.join(j["run_dir"].as_str().unwrap()).join("report.html");
        reports.push(format!("{}:2:{}", report.display(), j["specimens"]));
    }
    assert!(reports.len() >= 7, "{names:?}");
    let out = Command::new(python)
        .arg(repo().join("tests/report_check.py"))
        .args(&reports)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
