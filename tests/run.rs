//! End-to-end tests of `planrun run`, `validate` and `show`: a plan runs on the
//! simulated cell and leaves its results; the same seed gives the same
//! specimens; bad plans are refused with their position and the right exit
//! code; a fault aborts the run and leaves the parameter-file alone; a held
//! cell refuses a second run; an adaptive search without a bend in range says so.

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{journal_cycles, json, plan, planrun, repo, run_folders};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("run", name)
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
