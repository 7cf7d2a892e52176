//! End-to-end tests of `planrun resume`: a run killed at random points, or cut
//! by an injected power failure, resumes to the uninterrupted run's cycles; an
//! adaptive run's journal rebuilds its search.

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{journal_cycles, json, outcome_of, plan, planrun, repo, run_folders};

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
