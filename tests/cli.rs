//! End-to-end tests of the `planrun` command: the example plans run on the
//! simulated cell and leave their results; bad plans are refused with their
//! position and the right exit code; the parameter-file is only written by a
//! completed run; analysts' tools read the tables with one glob.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{journal_cycles, json, planrun, python, repo};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("e2e", name)
}

fn plan(name: &str) -> String {
    repo().join("plans").join(name).display().to_string()
}

/// The run folders under `<dir>/runs` (none if it does not exist).
fn run_folders(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir.join("runs"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.is_dir())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn heat_sweep_runs_records_chooses_and_writes_the_parameter_file() {
    let dir = scratch("heat");
    let out = planrun(
        &dir,
        &[
            &plan("heat_sweep.yaml"),
            "--seed",
            "5",
            "--out",
            "runs",
            "--json",
        ],
    );
    let j = json(&out);
    assert_eq!(j["status"], "completed");
    assert_eq!(j["specimens"], 12);
    assert_eq!(j["seed"], 5);
    let choice = &j["choice"];
    assert_eq!(choice["parameter"], "heating_s");
    let h = choice["value"].as_f64().unwrap();
    assert!((0.0..=2.5).contains(&h));
    let iv = choice["interval"].as_array().unwrap();
    assert!(iv[0].as_f64().unwrap() <= h && h <= iv[1].as_f64().unwrap());
    assert!(choice["expected_beta_deg"].as_f64().unwrap() < -40.0);

    let run_dir = dir.join(j["run_dir"].as_str().unwrap());
    for f in [
        "manifest.json",
        "journal.jsonl",
        "cycles.parquet",
        "choice.json",
    ] {
        assert!(run_dir.join(f).is_file(), "{f} missing");
    }
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["status"], "completed");
    assert_eq!(manifest["seed"], 5);
    assert!(
        manifest["plan_text"]
            .as_str()
            .unwrap()
            .contains("heat_sweep")
    );
    assert!(manifest["cell_text"].as_str().unwrap().contains("e50_s"));
    assert!(manifest["ended_at"].is_string());
    assert_eq!(journal_cycles(&run_dir).len(), 12);

    let params = std::fs::read_to_string(dir.join("params/TC960.yaml")).unwrap();
    assert!(params.contains(j["run_id"].as_str().unwrap()), "{params}");
    assert!(params.contains("heating_s: "));
    assert_eq!(j["params_written"], "params/TC960.yaml");

    // A second run keeps the first version.
    let again = json(&planrun(
        &dir,
        &[&plan("heat_sweep.yaml"), "--seed", "6", "--json"],
    ));
    assert_eq!(again["status"], "completed");
    let history: Vec<_> = std::fs::read_dir(dir.join("params/TC960.yaml.history"))
        .unwrap()
        .collect();
    assert_eq!(history.len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_same_seed_gives_the_same_specimens() {
    let dir = scratch("seed");
    let a = json(&planrun(
        &dir,
        &["run", &plan("heat_sweep.yaml"), "--seed", "9", "--json"],
    ));
    let b = json(&planrun(
        &dir,
        &["run", &plan("heat_sweep.yaml"), "--seed", "9", "--json"],
    ));
    assert_ne!(a["run_id"], b["run_id"], "every run gets its own folder");
    assert_eq!(a["choice"], b["choice"]);
    let strip = |v: &Value| {
        let p = dir
            .join(v["run_dir"].as_str().unwrap())
            .join("journal.jsonl");
        std::fs::read_to_string(p).unwrap()
    };
    assert_eq!(strip(&a), strip(&b));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_example_plan_runs_and_python_reads_all_runs_with_one_glob() {
    let dir = scratch("all");
    let mut rows = 0;
    let mut runs = 0;
    let mut reports = Vec::new();
    // (plan, plots its report must show: response curves, heat maps, errors)
    for (p, plots) in [
        ("heat_sweep.yaml", 2),
        ("factorial.yaml", 6 + 2 + 1),
        ("heating_curve.yaml", 2),
    ] {
        let j = json(&planrun(&dir, &[&plan(p), "--seed", "2", "--json"]));
        assert_eq!(j["status"], "completed", "{p}");
        assert!(
            !j["choices"].as_array().unwrap().is_empty(),
            "{p} made no choice"
        );
        rows += j["specimens"].as_u64().unwrap();
        runs += 1;
        // `planrun report` rewrites the report the run wrote.
        let run_dir = dir.join(j["run_dir"].as_str().unwrap());
        let out = planrun(&dir, &["report", j["run_id"].as_str().unwrap()]);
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
    let out = planrun(&dir, &["report", "--history"]);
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
    reports.push(format!("{}:1:0", dir.join("runs/history.html").display()));

    // The reports as a browser shows them: headless Chromium, no network.
    let out = Command::new(python())
        .arg(repo().join("tests/report_check.py"))
        .args(&reports)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "reports failed in Chromium (the test command installs chromium and playwright):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    assert_eq!(rows, 12 + 24 + 8);
    let listed = planrun(&dir, &["runs"]);
    assert!(listed.status.success());
    let text = String::from_utf8_lossy(&listed.stdout);
    assert_eq!(text.lines().count(), 1 + 3, "{text}");
    assert!(
        text.contains("heat_sweep") && text.contains("heating_s=") && text.contains("completed"),
        "{text}"
    );
    let listed = planrun(&dir, &["runs", "--json"]);
    let lines: Vec<Value> = String::from_utf8_lossy(&listed.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["plan"], "factorial");
    assert_eq!(lines[1]["choices"].as_array().unwrap().len(), 2);
    // factorial.yaml chooses for both of its targets.
    let out = Command::new(python())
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
    // The shipped example analysis runs over the same runs.
    let out = Command::new(python())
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
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_plan_is_refused_with_its_position_and_nothing_runs() {
    let dir = scratch("bad");
    let text = std::fs::read_to_string(plan("heat_sweep.yaml")).unwrap();
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, text.replace("step: 0.5", "step: 0")).unwrap();
    let out = planrun(&dir, &[bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.yaml:12:") && err.contains("design.sweep.heating_s.step"),
        "{err}"
    );
    assert!(
        !dir.join("runs").exists(),
        "a refused plan must not start a run"
    );

    std::fs::write(
        &bad,
        text.replace(
            "fixed: {preheat_s: 3.0}",
            "fixed: {preheat_s: 3.0}\nrepliactes: 2",
        ),
    )
    .unwrap();
    let out = planrun(&dir, &["validate", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown field `repliactes`") && err.contains("bad.yaml:11:"),
        "{err}"
    );

    // Over the lamp limit of the cell given on the command line.
    let cell = dir.join("small_lamp.yaml");
    std::fs::write(&cell, "version: 1\nname: small\nkind: sim\nlimits:\n  max_lamp_on_s: 4.0\n  beta_deg: {min: -90, max: 90}\n  alpha_deg: {min: -45, max: 45}\n  l_mm: {min: 20, max: 250}\n  length_mm: {min: 40, max: 300}\n").unwrap();
    let out = planrun(
        &dir,
        &[&plan("heat_sweep.yaml"), "--cell", cell.to_str().unwrap()],
    );
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("lamp limit is 4 s"));
    assert!(!dir.join("runs").exists() && !dir.join("params").exists());

    let out = planrun(&dir, &["missing.yaml"]);
    assert_eq!(out.status.code(), Some(5));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn validate_and_show_describe_the_plan_without_running_it() {
    let dir = scratch("show");
    let out = planrun(&dir, &["validate", &plan("factorial.yaml")]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("24 cycles"));
    let out = planrun(&dir, &["show", &plan("heat_sweep.yaml")]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.lines()
            .filter(|l| l.trim_start().starts_with(char::is_numeric) && !l.contains("specimens"))
            .count(),
        12
    );
    assert!(
        text.contains("12 specimens")
            && text.contains("1.44 m of tape")
            && text.contains("estimated cell time"),
        "{text}"
    );
    assert!(!dir.join("runs").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_aborted_by_a_fault_records_it_and_leaves_the_parameter_file_alone() {
    let dir = scratch("fault");
    let cell = dir.join("faulty.yaml");
    std::fs::write(&cell, "version: 1\nname: faulty\nkind: sim\nfaults: {robot_at_specimens: [4], measurement_at_specimens: [1]}\n").unwrap();
    let out = planrun(
        &dir,
        &[
            &plan("heat_sweep.yaml"),
            "--cell",
            cell.to_str().unwrap(),
            "--seed",
            "1",
            "--json",
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["status"], "aborted");
    assert_eq!(j["specimens"], 5);
    assert_eq!(j["failed"], 2);
    assert!(
        j["reason"].as_str().unwrap().contains("cycle 4"),
        "{}",
        j["reason"]
    );
    assert!(j["params_written"].is_null());
    assert!(
        !dir.join("params").exists(),
        "an aborted run must not touch the parameter-file"
    );
    let run_dir = dir.join(j["run_dir"].as_str().unwrap());
    let manifest = std::fs::read_to_string(run_dir.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"status\": \"aborted\""));
    let cycles = journal_cycles(&run_dir);
    let last = cycles.last().unwrap();
    assert_eq!(last["status"], "fault");
    assert_eq!(last["phase"], "preheated");
    assert_eq!(cycles[1]["status"], "measurement_failed");
    assert!(
        run_dir.join("cycles.parquet").is_file(),
        "the cycles of an aborted run are kept"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_shipped_json_schemas_are_the_generated_ones() {
    let kinds = [
        "plan", "cell", "geometry", "manifest", "journal", "choice", "offsets", "control",
        "summary",
    ];
    for kind in kinds {
        let out = planrun(&repo(), &["schema", kind]);
        assert!(out.status.success());
        let shipped =
            std::fs::read_to_string(repo().join(format!("schema/{kind}.schema.json"))).unwrap();
        assert_eq!(
            String::from_utf8_lossy(&out.stdout),
            shipped,
            "schema/{kind}.schema.json is stale: regenerate it with `planrun schema {kind} > schema/{kind}.schema.json`"
        );
    }
}

/// An editor validating with the JSON Schema and `planrun validate` agree:
/// the example plans pass both, every plan in tests/bad_plans fails both.
#[test]
fn the_json_schema_rejects_what_validate_rejects() {
    let mut good: Vec<PathBuf> = ["plans", "engine/tests/cases"]
        .iter()
        .flat_map(|d| std::fs::read_dir(repo().join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    good.push(repo().join("benches/factorial_100k.yaml"));
    let bad: Vec<PathBuf> = std::fs::read_dir(repo().join("tests/bad_plans"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(good.len() >= 6 && bad.len() >= 15);

    let out = Command::new(python())
        .arg(repo().join("tests/schema_check.py"))
        .arg(repo().join("schema/plan.schema.json"))
        .args(good.iter().chain(&bad))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "schema check failed (the test command installs jsonschema, pyyaml):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let verdicts = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut disagreements = Vec::new();
    for (files, want_ok) in [(&good, true), (&bad, false)] {
        for f in files {
            let schema_ok = verdicts.lines().any(|l| l == format!("ok {}", f.display()));
            let validate_ok = planrun(&repo(), &["validate", f.to_str().unwrap()])
                .status
                .success();
            if schema_ok != want_ok || validate_ok != want_ok {
                disagreements.push(format!(
                    "{}: schema ok {schema_ok}, validate ok {validate_ok}",
                    f.display()
                ));
            }
        }
    }
    assert!(
        disagreements.is_empty(),
        "\n{}\n{verdicts}",
        disagreements.join("\n")
    );
}

/// A parameter-file covering ±45° (reaching ±25..65°) at the heating time
/// heat_sweep finds, as production would have it.
fn write_params(dir: &Path) {
    std::fs::create_dir_all(dir.join("params")).unwrap();
    let entry = |b: f64| {
        format!(
            "- beta_deg: {b}\n  preheat_s: 3.0\n  heating_s: 1.7\n  run_id: test\n  updated_at: now\n"
        )
    };
    std::fs::write(
        dir.join("params/TC960.yaml"),
        format!(
            "version: 1\nmaterial: TC960\nentries:\n{}{}",
            entry(-45.0),
            entry(45.0)
        ),
    )
    .unwrap();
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
    let out = Command::new(python())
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

/// The fields a cycle's outcome is judged by (not its number or times).
fn outcome_of(c: &Value) -> Value {
    let keys = [
        "point",
        "replicate",
        "preheat_s",
        "heating_s",
        "beta_target_deg",
        "beta_cmd_deg",
        "measured_beta_deg",
        "measured_alpha_deg",
        "measured_l_mm",
        "status",
    ];
    Value::Object(keys.iter().map(|k| (k.to_string(), c[k].clone())).collect())
}

/// SIGKILL at 20 random points of a 60-cycle run on a paced simulated cell;
/// `planrun resume` then completes it. No completed cycle is lost or
/// duplicated, and the cycles equal the uninterrupted run's, apart from the
/// specimens recorded as scrap (heated when the process died), each with its
/// phase and reason.
#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    let dir = scratch("kill");
    std::fs::write(
        dir.join("paced.yaml"),
        "version: 1\nname: paced\nkind: sim\nreal_time: 0.001\n",
    )
    .unwrap();
    let sixty = repo().join("tests/plans/sixty.yaml").display().to_string();
    let args = |out: &str| {
        vec![
            sixty.clone(),
            "--cell".into(),
            "paced.yaml".into(),
            "--seed".into(),
            "8".into(),
            "--out".into(),
            out.into(),
            "--json".into(),
        ]
    };
    let reference = json(&planrun(
        &dir,
        &args("reference")
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    ));
    let expected: Vec<Value> = journal_cycles(&dir.join(reference["run_dir"].as_str().unwrap()))
        .iter()
        .map(outcome_of)
        .collect();
    assert_eq!(expected.len(), 60);

    let mut state = 0x9e3779b97f4a7c15u64;
    let mut scrapped = 0;
    for k in 0..20 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let at = std::time::Duration::from_millis(30 + (state >> 33) % 600);
        let out = format!("killed-{k}");
        let mut child = Command::new(env!("CARGO_BIN_EXE_planrun"))
            .args(args(&out))
            .current_dir(&dir)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(at);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        // A hidden folder is a run folder being made (it appears, renamed,
        // with its manifest): killed before that, there is nothing to resume.
        let Some(run) = std::fs::read_dir(dir.join(&out)).ok().and_then(|mut d| {
            d.find(|e| {
                let e = e.as_ref().unwrap();
                e.path().is_dir() && !e.file_name().to_string_lossy().starts_with('.')
            })
        }) else {
            continue;
        };
        let run = run.unwrap().path();
        let resumed = planrun(&dir, &["resume", run.to_str().unwrap(), "--json"]);
        let finished_already =
            String::from_utf8_lossy(&resumed.stderr).contains("nothing to resume");
        if !finished_already {
            let j = json(&resumed);
            assert_eq!(j["status"], "completed", "kill {k} at {at:?}");
        }
        let cycles = journal_cycles(&run);
        let seqs: Vec<u64> = cycles.iter().map(|c| c["seq"].as_u64().unwrap()).collect();
        let mut unique = seqs.clone();
        unique.dedup();
        assert_eq!(
            unique.len(),
            seqs.len(),
            "kill {k}: a cycle recorded twice: {seqs:?}"
        );
        for c in cycles.iter().filter(|c| c["status"] == "scrap") {
            scrapped += 1;
            assert!(c["reason"].as_str().unwrap().contains("heated"), "{c}");
            assert!(
                ["heating", "preheated", "bent", "released", "measured"]
                    .contains(&c["phase"].as_str().unwrap()),
                "{c}"
            );
            assert!(c["measured_beta_deg"].is_null());
        }
        let got: Vec<Value> = cycles
            .iter()
            .filter(|c| c["status"] != "scrap")
            .map(outcome_of)
            .collect();
        assert_eq!(
            got, expected,
            "kill {k} at {at:?}: the resumed run differs from the uninterrupted one"
        );
        // The table is derived from the whole journal, scrap included.
        let manifest: Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(manifest["status"], "completed");
        assert_eq!(manifest["cycles"].as_u64().unwrap() as usize, cycles.len());
    }
    eprintln!("{scrapped} specimens scrapped over 20 kills");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_second_run_on_a_held_cell_is_refused_with_the_holders_id() {
    let dir = scratch("lock");
    std::fs::write(
        dir.join("slow.yaml"),
        "version: 1\nname: slow\nkind: sim\nreal_time: 0.002\n",
    )
    .unwrap();
    let sixty = repo().join("tests/plans/sixty.yaml").display().to_string();
    let mut first = Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args([
            sixty.as_str(),
            "--cell",
            "slow.yaml",
            "--seed",
            "1",
            "--json",
        ])
        .current_dir(&dir)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let second = planrun(&dir, &[&sixty, "--cell", "slow.yaml", "--seed", "2"]);
    let holder = run_folders(&dir)[0].file_name().unwrap().to_owned();
    let _ = first.kill();
    let _ = first.wait();
    assert_eq!(
        second.status.code(),
        Some(6),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(
        err.contains("cell `slow` is in use by run") && err.contains(holder.to_str().unwrap()),
        "{err}"
    );
    let folders = run_folders(&dir).len();
    assert_eq!(folders, 1, "the refused run must leave nothing behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_injected_power_cut_is_resumed() {
    let dir = scratch("crash");
    std::fs::write(
        dir.join("crashing.yaml"),
        "version: 1\nname: crashing\nkind: sim\nfaults: {crash_after_cycles: 25}\n",
    )
    .unwrap();
    let sixty = repo().join("tests/plans/sixty.yaml").display().to_string();
    let out = planrun(&dir, &[&sixty, "--cell", "crashing.yaml", "--seed", "4"]);
    assert!(
        !out.status.success() && out.status.code().is_none(),
        "the process died of a signal"
    );
    let run = run_folders(&dir).remove(0);
    // The 25th piece died with the process at its cut: 24 cycles ended.
    assert_eq!(journal_cycles(&run).len(), 24);
    let j = json(&planrun(&dir, &["resume", run.to_str().unwrap(), "--json"]));
    assert_eq!(j["status"], "completed");
    let cycles = journal_cycles(&run);
    assert_eq!(
        cycles.iter().filter(|c| c["status"] == "scrap").count(),
        1,
        "the 25th specimen is scrap"
    );
    assert_eq!(cycles.iter().filter(|c| c["status"] == "ok").count(), 60);
    assert_eq!(j["specimens"], 61);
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

/// Every example plan runs, and its report renders in headless Chromium with
/// its plots and cycle table, no console errors and no request off the page.
#[test]
fn every_example_plans_report_renders_in_chromium() {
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
    let out = Command::new(python())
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
    // Nothing is written to the parameter-file.
    assert!(!dir.join("params").exists());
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
        print(d['replicate'].n_unique())\n";
    let py = Command::new(python())
        .args(["-c", script, table.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&py.stdout).trim(), "8");
    // The simulation's folder is not a run: `runs` lists none.
    let listed = planrun(&dir, &["runs", "--json"]);
    assert!(listed.status.success());
    assert!(String::from_utf8_lossy(&listed.stdout).trim().is_empty());

    // Same seed, same outcomes, whatever the threads.
    let one_thread: Vec<&str> = args.iter().copied().chain(["--threads", "1"]).collect();
    let again = json(&planrun(&dir, &one_thread));
    assert_eq!(again["summary"], v["summary"]);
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
    assert!(run_folders(&dir).is_empty());
}

#[test]
fn an_adaptive_run_records_its_search_and_resumes_after_a_kill() {
    let dir = scratch("adaptive");
    let v = json(&planrun(
        &dir,
        &[&plan("adaptive_heating.yaml"), "--seed", "4", "--json"],
    ));
    assert_eq!(v["status"], "completed");
    let n = v["specimens"].as_u64().unwrap();
    assert!((4..=9).contains(&n), "{n}");
    let run = dir.join(v["run_dir"].as_str().unwrap());
    let choice: Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("choice.json")).unwrap()).unwrap();
    let search = choice["search"].as_array().unwrap();
    assert!(!search.is_empty());
    assert!(search.last().unwrap()["message"].as_str().unwrap().len() > 5);
    let h = v["choice"]["heating_s"].as_f64().unwrap();
    assert!((0.0..=2.5).contains(&h));

    // An adaptive run's journal rebuilds its search: a truncated journal
    // resumes to the same specimens.
    let copy = dir.join("runs").join("truncated");
    std::fs::create_dir_all(&copy).unwrap();
    let journal = std::fs::read_to_string(run.join("journal.jsonl")).unwrap();
    let lines: Vec<&str> = journal.lines().collect();
    let cut = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.contains("\"cycle\""))
        .nth(4)
        .map(|(i, _)| i + 1)
        .unwrap();
    std::fs::write(copy.join("journal.jsonl"), lines[..cut].join("\n") + "\n").unwrap();
    let mut manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    manifest["status"] = Value::from("running");
    manifest["run_id"] = Value::from("truncated");
    std::fs::write(copy.join("manifest.json"), manifest.to_string()).unwrap();
    let resumed = json(&planrun(
        &dir,
        &["resume", copy.to_str().unwrap(), "--json"],
    ));
    assert_eq!(resumed["status"], "completed");
    let a: Vec<Value> = journal_cycles(&run).iter().map(outcome_of).collect();
    let b: Vec<Value> = journal_cycles(&copy).iter().map(outcome_of).collect();
    assert_eq!(a, b);
}

#[test]
fn an_adaptive_search_with_no_bend_in_range_says_so_and_writes_nothing() {
    let dir = scratch("adaptive-flat");
    std::fs::write(
        dir.join("cold.yaml"),
        "version: 1\nname: cold\nkind: sim\nprocess: {e50_s: 6.5}\n",
    )
    .unwrap();
    let out = planrun(
        &dir,
        &[&plan("adaptive_heating.yaml"), "--cell", "cold.yaml"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("no threshold in range"), "{text}");
    assert!(
        text.contains("left unchanged") || text.contains("no choice"),
        "{text}"
    );
    assert!(!dir.join("params").exists());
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
