//! Helpers the end-to-end test files share: the repository, a fresh scratch
//! folder, running the built `planrun`, the test Python, one JSON object.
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
