//! Helpers the end-to-end test files share: the repository and its plans, a
//! fresh scratch folder, running the built `planrun` (in the foreground or
//! in the background, to signal it), the test Python or a skip, one JSON
//! object, a run's journal, manifest and folders, a paced simulated cell, a
//! parameter-file for production.
// Each test file uses its own subset of these.
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// The repository: the package's folder, where cargo runs its tests. Not
/// the compile-time `CARGO_MANIFEST_DIR`: clones that share a build folder
/// (.ci/run) may reuse a test binary built in another clone.
pub fn repo() -> PathBuf {
    std::env::current_dir().expect("the working directory")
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

/// The test Python (with Polars, pyarrow, DuckDB, jsonschema, playwright and
/// its Chromium, python-can), or None when `PLANRUN_PYTHON` is unset: the
/// caller then skips what needs it, so that `cargo test` passes on a machine
/// without them. scripts/test.sh sets `PLANRUN_REQUIRE_ALL=1`, which turns a
/// skip into a failure, so the full suite never passes with a part unrun.
pub fn python_or_skip(test: &str) -> Option<String> {
    if let Ok(p) = std::env::var("PLANRUN_PYTHON")
        && !p.is_empty()
    {
        return Some(p);
    }
    let message = format!("{test}: needs PLANRUN_PYTHON (scripts/test.sh sets it)");
    if std::env::var("PLANRUN_REQUIRE_ALL").is_ok_and(|v| v == "1") {
        panic!("PLANRUN_REQUIRE_ALL=1 but {message}");
    }
    eprintln!("skipped: {message}");
    None
}

/// The lines of a run's journal that parse (a line being written when the
/// journal is read mid-run is left out).
pub fn journal_entries(run_dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(run_dir.join("journal.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .collect()
}

/// The cycles a run started (a `progress` line) and never ended (no `cycle`
/// line): specimens left heated, or on the way to it, when the process ended.
pub fn unfinished_cycles(run_dir: &Path) -> Vec<u64> {
    let entries = journal_entries(run_dir);
    let seqs = |key: &str| -> Vec<u64> {
        entries
            .iter()
            .filter_map(|e| e.get(key)?.get("seq")?.as_u64())
            .collect()
    };
    let ended = seqs("cycle");
    let mut open: Vec<u64> = seqs("progress")
        .into_iter()
        .filter(|s| !ended.contains(s))
        .collect();
    open.dedup();
    open
}

/// A run folder's manifest.json.
pub fn manifest(run_dir: &Path) -> Value {
    let text = std::fs::read_to_string(run_dir.join("manifest.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A copy of cells/sim.yaml, written to `<dir>/paced.yaml`, that runs at
/// `real_time` wall-clock seconds per simulated second (a cycle of the
/// shipped plans is about 12 simulated seconds); its absolute path.
pub fn paced_cell(dir: &Path, real_time: f64) -> String {
    let text = std::fs::read_to_string(repo().join("cells/sim.yaml")).unwrap();
    assert!(
        text.contains("\nreal_time: 0.0\n"),
        "cells/sim.yaml changed"
    );
    let path = dir.join("paced.yaml");
    std::fs::write(
        &path,
        text.replace("\nreal_time: 0.0\n", &format!("\nreal_time: {real_time}\n")),
    )
    .unwrap();
    path.display().to_string()
}

/// A shipped plan's text, on the cell file `cell` instead of its own.
pub fn plan_on_cell(name: &str, cell: &str) -> String {
    let text = std::fs::read_to_string(plan(name)).unwrap();
    assert!(
        text.contains("\ncell: sim\n"),
        "{name} names no `cell: sim`"
    );
    text.replacen("\ncell: sim\n", &format!("\ncell: \"{cell}\"\n"), 1)
}

/// A copy of the shipped plans/ (with plans/geometry/) in `dir`, as a fresh
/// checkout has it.
pub fn copy_plans(dir: &Path) {
    for sub in ["plans", "plans/geometry"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        for e in std::fs::read_dir(repo().join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, dir.join(sub).join(p.file_name().unwrap())).unwrap();
            }
        }
    }
}

/// The one run folder under `out` whose journal has at least `n` ended
/// cycles, waiting up to `wait` for it.
pub fn wait_for_cycles(out: &Path, n: usize, wait: Duration) -> Option<PathBuf> {
    let start = Instant::now();
    loop {
        let found = std::fs::read_dir(out).ok().and_then(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .map(|e| e.path())
                .find(|p| {
                    journal_entries(p)
                        .iter()
                        .filter(|e| e.get("cycle").is_some())
                        .count()
                        >= n
                })
        });
        if found.is_some() || start.elapsed() > wait {
            return found;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A `planrun` started in the background (its stderr kept in a file),
/// killed when dropped, so a failing test leaves no process behind.
pub struct Background {
    pub child: Child,
    stderr: PathBuf,
}

impl Background {
    pub fn start(cwd: &Path, args: &[&str]) -> Background {
        static STARTED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = STARTED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let stderr = cwd.join(format!("background-{n}.stderr"));
        let child = Command::new(env!("CARGO_BIN_EXE_planrun"))
            .args(args)
            .current_dir(cwd)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .expect("planrun starts");
        Background { child, stderr }
    }

    /// Sends `signal` (INT, TERM, KILL) with the `kill` command.
    pub fn signal(&self, signal: &str) {
        let ok = Command::new("kill")
            .args([format!("-{signal}"), self.child.id().to_string()])
            .status()
            .expect("kill runs")
            .success();
        assert!(ok, "kill -{signal} failed");
    }

    /// The exit status, if the process ends within `wait`.
    pub fn wait_for(&mut self, wait: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return Some(s);
            }
            if start.elapsed() > wait {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Whether the program `tool` is on PATH; a test that needs it skips itself
/// when it is not, unless `required` and `PLANRUN_REQUIRE_ALL=1` (then the
/// skip is a failure).
pub fn tool_or_skip(test: &str, tool: &str, required: bool) -> bool {
    let found = Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if found {
        return true;
    }
    let message = format!("{test}: needs {tool}");
    if required && std::env::var("PLANRUN_REQUIRE_ALL").is_ok_and(|v| v == "1") {
        panic!("PLANRUN_REQUIRE_ALL=1 but {message}");
    }
    eprintln!("skipped: {message}");
    false
}

/// The subcommands `planrun --help` lists, with their own subcommands
/// (`cell check`, ...), as words: every command a user can run.
pub fn subcommands(prefix: &[&str]) -> Vec<Vec<String>> {
    let mut args: Vec<&str> = prefix.to_vec();
    args.push("--help");
    let help = String::from_utf8(planrun(&repo(), &args).stdout).unwrap();
    let Some(list) = help.split("Commands:\n").nth(1) else {
        return vec![prefix.iter().map(|s| s.to_string()).collect()];
    };
    list.lines()
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .flat_map(|c| {
            let mut p = prefix.to_vec();
            p.push(c);
            subcommands(&p)
        })
        .collect()
}
