//! Helpers the end-to-end test files share: the repository and its plans, a
//! fresh scratch folder, running the built `planrun`, the test Python, one
//! JSON object, a run's cycles and folders, a parameter-file for production.
// Each test file uses its own subset of these.
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// An empty folder of its own for test `name` (of the test file `file`).
pub fn scratch_for(file: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("planrun-{file}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn planrun(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("planrun runs")
}

/// The Python with Polars, pyarrow, DuckDB, jsonschema, playwright and
/// python-can that the test script sets up.
pub fn python() -> String {
    std::env::var("PLANRUN_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// The one JSON object a successful command printed.
pub fn json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

/// The ended cycles of a run's journal (its `{"cycle": ...}` lines).
pub fn journal_cycles(run_dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(run_dir.join("journal.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| {
            serde_json::from_str::<Value>(l)
                .unwrap()
                .get("cycle")
                .cloned()
        })
        .collect()
}

pub fn plan(name: &str) -> String {
    repo().join("plans").join(name).display().to_string()
}

/// The run folders under `<dir>/runs` (none if it does not exist).
pub fn run_folders(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir.join("runs"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.is_dir())
                .collect()
        })
        .unwrap_or_default()
}

/// A parameter-file covering ±45° (reaching ±25..65°) at the heating time
/// heat_sweep finds, as production would have it.
pub fn write_params(dir: &Path) {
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

/// The fields a cycle's outcome is judged by (not its number or times).
pub fn outcome_of(c: &Value) -> Value {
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
