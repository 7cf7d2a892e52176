//! End-to-end tests of `planrun resume`: a run killed at random points, or cut
//! by an injected power failure, resumes to the uninterrupted run's cycles; an
//! adaptive run's journal rebuilds its search; a run of every design kind
//! (static, adaptive, offset table, nightly control) resumes after SIGKILL.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

mod common;
use common::{
    Background, copy_plans, journal_cycles, json, manifest, outcome_of, paced_cell, plan,
    plan_on_cell, planrun, repo, run_folders, wait_for_cycles, write_params,
};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("resume", name)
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
    let expected = uninterrupted_outcomes(&dir);
    assert_eq!(expected.len(), 60);

    let mut state = 0x9e3779b97f4a7c15u64;
    let mut scrapped = 0;
    for k in 0..20 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let at = std::time::Duration::from_millis(30 + (state >> 33) % 600);
        let Some(run) = killed_run(&dir, k, at) else {
            continue;
        };
        scrapped += resume_and_compare(&dir, &run, k, at, &expected);
    }
    eprintln!("{scrapped} specimens scrapped over 20 kills");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The arguments that run tests/plans/sixty.yaml on the paced cell into
/// the runs folder `out`.
fn sixty_args(out: &str) -> Vec<String> {
    let sixty = repo().join("tests/plans/sixty.yaml").display().to_string();
    vec![
        sixty,
        "--cell".into(),
        "paced.yaml".into(),
        "--seed".into(),
        "8".into(),
        "--out".into(),
        out.into(),
        "--json".into(),
    ]
}

/// The cycles' outcomes of the run nobody interrupts.
fn uninterrupted_outcomes(dir: &Path) -> Vec<Value> {
    let reference = json(&planrun(
        dir,
        &sixty_args("reference")
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    ));
    journal_cycles(&dir.join(reference["run_dir"].as_str().unwrap()))
        .iter()
        .map(outcome_of)
        .collect()
}

/// Run `k`, SIGKILLed `at` after its start: its run folder, or None when it
/// died before making one.
fn killed_run(dir: &Path, k: usize, at: Duration) -> Option<PathBuf> {
    let out = format!("killed-{k}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args(sixty_args(&out))
        .current_dir(dir)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(at);
    let _ = child.kill(); // SIGKILL
    let _ = child.wait();
    // A hidden folder is a run folder being made (it appears, renamed,
    // with its manifest): killed before that, there is nothing to resume.
    let run = std::fs::read_dir(dir.join(&out)).ok().and_then(|mut d| {
        d.find(|e| {
            let e = e.as_ref().unwrap();
            e.path().is_dir() && !e.file_name().to_string_lossy().starts_with('.')
        })
    })?;
    Some(run.unwrap().path())
}

/// Resumes the killed `run` and checks its cycles against the uninterrupted
/// run's: none twice, none lost, the scrap recorded with phase and reason.
/// Returns the specimens scrapped.
fn resume_and_compare(dir: &Path, run: &Path, k: usize, at: Duration, expected: &[Value]) -> usize {
    let mut scrapped = 0;
    let resumed = planrun(dir, &["resume", run.to_str().unwrap(), "--json"]);
    let finished_already = String::from_utf8_lossy(&resumed.stderr).contains("nothing to resume");
    if !finished_already {
        let j = json(&resumed);
        assert_eq!(j["status"], "completed", "kill {k} at {at:?}");
    }
    let cycles = journal_cycles(run);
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
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["status"], "completed");
    assert_eq!(manifest["cycles"].as_u64().unwrap() as usize, cycles.len());
    scrapped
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

/// A shipped plan of design kind `kind`, on a paced cell (a cycle in about
/// 0.15 s), in a scratch folder with a copy of plans/ and a parameter-file;
/// the offset table with three fulcrums and one validation round.
fn kind_on_a_paced_cell(name: &str, kind: &str) -> (PathBuf, String) {
    let dir = scratch(name);
    copy_plans(&dir);
    write_params(&dir);
    let cell = paced_cell(&dir, 0.012);
    let mut text = plan_on_cell(kind, &cell);
    if kind == "offset_table.yaml" {
        text = text
            .replace(
                "fulcrums_deg: [-70, -55, -40, -25, -10, 10, 25, 40, 60]",
                "fulcrums_deg: [-55, -25, 40]",
            )
            .replace("rounds: 3", "rounds: 1")
            .replace("midpoints: true", "midpoints: false");
    }
    let file = format!("plans/paced-{kind}");
    std::fs::write(dir.join(&file), text).unwrap();
    (dir, file)
}

/// Issue 16: a plan of every design kind, killed (SIGKILL, as the README's
/// systemd unit does after its stop timeout) in mid-run, resumes with
/// `planrun resume` to the uninterrupted run's cycles, apart from the
/// specimen heated when the process died (scrap). `resume` built the
/// nightly control's design on the path that panicked.
fn a_killed_run_of_this_kind_resumes(kind: &str) {
    let (dir, file) = kind_on_a_paced_cell(&format!("kill-{kind}"), kind);
    let run = |out: &str| {
        vec![
            file.clone(),
            "--seed".into(),
            "8".into(),
            "--out".into(),
            out.into(),
        ]
    };
    let mut reference = run("reference");
    reference.push("--json".into());
    let reference = json(&planrun(
        &dir,
        &reference.iter().map(String::as_str).collect::<Vec<_>>(),
    ));
    assert_eq!(reference["status"], "completed", "{kind}");
    let expected: Vec<Value> = journal_cycles(&dir.join(reference["run_dir"].as_str().unwrap()))
        .iter()
        .map(outcome_of)
        .collect();
    assert!(expected.len() >= 4, "{kind}: {} cycles", expected.len());
    // A night that signals drift recalibrates, which rewrites the files it
    // bends with: the killed run starts from the same files as the reference.
    std::fs::remove_dir_all(dir.join("params")).unwrap();
    write_params(&dir);

    let args = run("killed");
    let mut child = Background::start(&dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
    let Some(killed) = wait_for_cycles(&dir.join("killed"), 2, Duration::from_secs(60)) else {
        panic!("{kind}: no 2 cycles within 60 s: {}", child.stderr());
    };
    // Into the next cycle, past its feed: its specimen may be heated.
    std::thread::sleep(Duration::from_millis(60));
    child.signal("KILL");
    assert!(child.wait_for(Duration::from_secs(5)).is_some(), "{kind}");
    assert!(
        journal_cycles(&killed).len() < expected.len(),
        "{kind}: killed too late"
    );

    let resumed = planrun(&dir, &["resume", killed.to_str().unwrap(), "--json"]);
    let err = String::from_utf8_lossy(&resumed.stderr).into_owned();
    assert!(!err.contains("panicked"), "{kind}: resume panicked: {err}");
    let j = json(&resumed);
    assert_eq!(j["status"], "completed", "{kind}");
    let cycles = journal_cycles(&killed);
    let mut seqs: Vec<u64> = cycles.iter().map(|c| c["seq"].as_u64().unwrap()).collect();
    seqs.dedup();
    assert_eq!(seqs.len(), cycles.len(), "{kind}: a cycle recorded twice");
    let got: Vec<Value> = cycles
        .iter()
        .filter(|c| c["status"] != "scrap")
        .map(outcome_of)
        .collect();
    assert_eq!(
        got, expected,
        "{kind}: the resumed run differs from the uninterrupted one"
    );
    assert_eq!(manifest(&killed)["status"], "completed", "{kind}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_static_sweep_resumes() {
    a_killed_run_of_this_kind_resumes("heat_sweep.yaml");
}

#[test]
fn a_killed_adaptive_search_resumes() {
    a_killed_run_of_this_kind_resumes("adaptive_heating.yaml");
}

#[test]
fn a_killed_offset_table_resumes() {
    a_killed_run_of_this_kind_resumes("offset_table.yaml");
}

#[test]
fn a_killed_nightly_control_resumes() {
    a_killed_run_of_this_kind_resumes("nightly.yaml");
}

/// A second Ctrl-C ends the run at once, mid-cycle (exit 130), instead of
/// waiting for the cycle to end; `planrun resume` scraps the specimen that
/// was in the cell and completes the run.
#[test]
fn a_second_ctrl_c_ends_at_once_and_the_run_resumes() {
    let dir = scratch("second-ctrl-c");
    copy_plans(&dir);
    // A cycle of about 12 simulated seconds takes 6 s here: the signals
    // land mid-cycle.
    let cell = paced_cell(&dir, 0.5);
    // Three specimens: the resumed rest runs at the same pace.
    let text = plan_on_cell("heat_sweep.yaml", &cell)
        .replace("step: 0.5", "step: 1.25")
        .replace("replicates: 2", "replicates: 1");
    assert!(text.contains("step: 1.25") && text.contains("replicates: 1"));
    std::fs::write(dir.join("plans/paced.yaml"), text).unwrap();
    let mut child = Background::start(&dir, &["plans/paced.yaml", "--seed", "4"]);
    let Some(run) = wait_for_cycles(&dir.join("runs"), 1, Duration::from_secs(60)) else {
        panic!("no cycle within 60 s: {}", child.stderr());
    };
    std::thread::sleep(Duration::from_millis(500));
    child.signal("INT");
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        child.wait_for(Duration::ZERO).is_none(),
        "one Ctrl-C waits for the cycle"
    );
    child.signal("INT");
    let status = child.wait_for(Duration::from_secs(2));
    let err = child.stderr();
    let Some(status) = status else {
        panic!("still running 2 s after the second Ctrl-C: {err}");
    };
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("second stop: ending at once"), "{err}");
    let before = journal_cycles(&run).len();
    assert!(before < 3, "{before} cycles: the run was not cut short");

    let j = json(&planrun(&dir, &["resume", run.to_str().unwrap(), "--json"]));
    assert_eq!(j["status"], "completed");
    let cycles = journal_cycles(&run);
    // The specimen in the cell is scrapped if it was heated (the signal may
    // come before its lamp went on); every planned specimen is measured.
    assert!(cycles.iter().filter(|c| c["status"] == "scrap").count() <= 1);
    assert_eq!(cycles.iter().filter(|c| c["status"] != "scrap").count(), 3);
    std::fs::remove_dir_all(&dir).unwrap();
}
