//! End-to-end tests of the real cell's path: `planrun cell-sim` on loopback,
//! `planrun run` through the TCP robot driver and the socketcand CAN driver
//! (its cycles and choice equal the in-process simulated cell's, seed for
//! seed), faults through the processes (a robot that stops answering, a
//! killed planrun whose lamp the unit switches off), resuming a killed run
//! on the remote cell, `planrun bend`, `planrun cell check`, SIGINT and
//! SIGTERM stopping `planrun run` and `planrun schedule` with the lamp off,
//! and python-can's socketcand client talking to the simulator's CAN side.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

mod common;
use common::{planrun, python_or_skip, repo};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("remote", name)
}

/// A `planrun cell-sim` process, killed when dropped.
struct Sim {
    child: Child,
    robot: String,
    can: String,
    camera: String,
    lines: Arc<Mutex<Vec<String>>>,
}

impl Sim {
    fn start(extra: &[&str]) -> Sim {
        Self::with_seed("5", extra)
    }

    fn with_seed(seed: &str, extra: &[&str]) -> Sim {
        let any = "127.0.0.1:0";
        Self::at(seed, [any, any, any], extra)
    }

    /// A simulator on the given robot, CAN and camera addresses.
    fn at(seed: &str, addrs: [&str; 3], extra: &[&str]) -> Sim {
        let mut child = Command::new(env!("CARGO_BIN_EXE_planrun"))
            .args([
                "cell-sim", "--seed", seed, "--robot", addrs[0], "--can", addrs[1], "--camera",
                addrs[2],
            ])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("cell-sim starts");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let (mut robot, mut can, mut camera) = (String::new(), String::new(), String::new());
        loop {
            let mut line = String::new();
            assert!(out.read_line(&mut line).unwrap() > 0, "cell-sim ended");
            let w: Vec<&str> = line.split_whitespace().collect();
            match w.as_slice() {
                ["robot", a] => robot = a.to_string(),
                ["can", a, _bus] => can = a.to_string(),
                ["camera", a] => camera = a.to_string(),
                ["ready"] => break,
                _ => panic!("unexpected `{line}`"),
            }
        }
        let lines = Arc::new(Mutex::new(Vec::new()));
        let keep = lines.clone();
        std::thread::spawn(move || {
            for l in out.lines().map_while(Result::ok) {
                keep.lock().unwrap().push(l);
            }
        });
        Sim {
            child,
            robot,
            can,
            camera,
            lines,
        }
    }

    fn cell_file(&self, dir: &Path, timeouts: &str) -> String {
        let text = format!(
            "version: 1\nname: cell-sim\nkind: remote\nremote:\n  robot: {{address: \"{}\", clock_var: PR_CLOCK}}\n  can: {{socketcand: \"{}\", bus: can0}}\n  camera: {{sim: \"{}\"}}\n  timeouts: {{{timeouts}}}\n",
            self.robot, self.can, self.camera
        );
        let p = dir.join("remote.yaml");
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    }

    /// The simulator's events so far, waiting up to `wait` for `until`.
    fn events_until(&self, until: &str, wait: Duration) -> Vec<String> {
        let start = Instant::now();
        loop {
            let l = self.lines.lock().unwrap().clone();
            if l.iter().any(|e| e.contains(until)) || start.elapsed() > wait {
                return l;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

const FAST: &str =
    "connect_s: 1.0, reply_s: 0.5, ack_s: 0.5, motion_margin_s: 1.0, keepalive_period_s: 0.05";

fn only_run(dir: &Path) -> PathBuf {
    let runs: Vec<PathBuf> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs[0].clone()
}

/// The journal's cycles, without the cell's name (the cell files differ in
/// it, by design).
fn cycles(run: &Path) -> Vec<Value> {
    common::journal_cycles(run)
        .into_iter()
        .map(|mut c| {
            if let Some(o) = c.as_object_mut() {
                o.remove("cell");
            }
            c
        })
        .collect()
}

fn choice(run: &Path) -> Value {
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("choice.json")).unwrap()).unwrap();
    v
}

#[test]
fn heat_sweep_through_the_cell_simulator_equals_the_in_process_cell() {
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let local = scratch("local");
    let out = planrun(&local, &[&plan, "--seed", "5", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let sim = Sim::start(&[]);
    let remote = scratch("remote");
    let cell = sim.cell_file(&remote, "");
    let out = planrun(&remote, &[&plan, "--seed", "5", "--json", "--cell", &cell]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["status"], "completed");

    let (a, b) = (only_run(&local), only_run(&remote));
    let (ca, cb) = (cycles(&a), cycles(&b));
    assert_eq!(ca.len(), 12);
    assert_eq!(ca, cb);
    assert_eq!(choice(&a), choice(&b));
    // The same parameter-file entry, but for when and by which run.
    let params = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("params/TC960.yaml"))
            .unwrap()
            .lines()
            .filter(|l| !l.contains("run_id:") && !l.contains("updated_at:"))
            .map(String::from)
            .collect()
    };
    assert!(params(&local).iter().any(|l| l.contains("heating_s:")));
    assert_eq!(params(&local), params(&remote));
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["cell_kind"], "remote");
}

#[test]
fn a_robot_that_stops_answering_aborts_the_run_with_the_lamp_off() {
    let sim = Sim::start(&["--robot-hang-at-bend", "2"]);
    let dir = scratch("hang");
    let cell = sim.cell_file(&dir, FAST);
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let started = Instant::now();
    let out = planrun(&dir, &[&plan, "--seed", "5", "--cell", &cell]);
    assert!(started.elapsed() < Duration::from_secs(10));
    assert_eq!(
        out.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = cycles(&only_run(&dir));
    assert_eq!(c.len(), 3);
    assert_eq!(c[2]["status"], "fault");
    assert!(c[2]["reason"].as_str().unwrap().contains("no reply"));
    // An aborted run writes no parameter-file.
    assert!(!dir.join("params/TC960.yaml").exists());
    let ev = sim.events_until("lamp off (LAMP_OFF)", Duration::from_secs(2));
    let hang = ev
        .iter()
        .position(|e| e.contains("stops answering"))
        .unwrap();
    assert!(
        ev[hang..].iter().any(|e| e == "event: lamp off (LAMP_OFF)"),
        "{ev:?}"
    );
}

#[test]
fn cell_check_reports_each_part_and_an_unreachable_cell_runs_nothing() {
    let sim = Sim::start(&[]);
    let dir = scratch("check");
    let cell = sim.cell_file(&dir, FAST);
    let out = planrun(&dir, &["cell", "check", &cell, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let parts: Vec<Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let names: Vec<&str> = parts.iter().map(|p| p["part"].as_str().unwrap()).collect();
    assert_eq!(names, ["robot", "supply", "camera"]);
    assert!(parts.iter().all(|p| p["ok"] == true), "{parts:?}");
    let ev = sim.events_until("lamp on", Duration::from_millis(200));
    assert!(!ev.iter().any(|e| e.contains("lamp on")), "{ev:?}");

    drop(sim);
    let out = planrun(&dir, &["cell", "check", &cell]);
    assert_eq!(out.status.code(), Some(7));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("robot   FAIL"), "{text}");
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let out = planrun(&dir, &[&plan, "--cell", &cell]);
    assert_eq!(out.status.code(), Some(7));
    assert!(!dir.join("runs").exists());
}

#[test]
fn the_shipped_remote_cell_files_validate() {
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    for cell in ["cells/real.yaml", "cells/cell-sim.yaml"] {
        let path = repo().join(cell).display().to_string();
        let out = planrun(&repo(), &["validate", &plan, "--cell", &path]);
        assert!(
            out.status.success(),
            "{cell}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn python_cans_socketcand_client_speaks_with_the_simulator() {
    let Some(python) = python_or_skip("python_cans_socketcand_client_speaks_with_the_simulator")
    else {
        return;
    };
    let sim = Sim::start(&[]);
    let (host, port) = sim.can.rsplit_once(':').unwrap();
    let out = Command::new(python)
        .arg(repo().join("tests/socketcand_python.py"))
        .args([host, port, "can0"])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    // The unit's heartbeat came as a frame python-can parsed.
    assert_eq!(r["heartbeat_id"], 0x711);
    // A STATUS command: the status frame, then its ack (seq 9, opcode 8, done).
    assert_eq!(r["status"], serde_json::json!([0, 0, 0, 0, 0, 0]));
    assert_eq!(r["status_ack"], serde_json::json!([9, 8, 0, 0]));
    // A FEED of 120 mm is done; a frame with an unknown opcode is refused as not understood.
    assert_eq!(r["feed_ack"], serde_json::json!([10, 1, 0, 0]));
    assert_eq!(r["bad_ack"], serde_json::json!([11, 0x7F, 3, 6]));
    // The feed reached the simulated unit: its status counts it.
    assert_eq!(
        r["status_after_feed"],
        serde_json::json!([0, 0, 0, 0, 1, 0])
    );
    let ev = sim.events_until("connection closed", Duration::from_secs(2));
    assert!(
        ev.iter().any(|e| e.contains("can: connection closed")),
        "{ev:?}"
    );
}

#[test]
fn a_killed_planrun_leaves_the_lamp_to_the_units_keep_alive_watchdog() {
    // The robot never bends, so the lamp stays on while planrun waits for
    // it (up to 30 s here); planrun is then killed, with no chance to
    // switch the lamp off itself.
    let sim = Sim::start(&["--robot-hang-at-bend", "0", "--keepalive-timeout", "0.5"]);
    let dir = scratch("killed");
    let cell = sim.cell_file(
        &dir,
        "reply_s: 30.0, ack_s: 1.0, motion_margin_s: 1.0, keepalive_period_s: 0.05",
    );
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let mut run = Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args([&plan, "--seed", "5", "--cell", &cell])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ev = sim.events_until("stops answering", Duration::from_secs(10));
    assert!(ev.iter().any(|e| e.contains("stops answering")), "{ev:?}");
    assert!(ev.iter().any(|e| e == "event: lamp on (LAMP_ON)"), "{ev:?}");
    assert!(
        !ev.iter().any(|e| e.starts_with("event: lamp off")),
        "{ev:?}"
    );
    run.kill().unwrap();
    run.wait().unwrap();
    let killed = Instant::now();
    let ev = sim.events_until("lamp off", Duration::from_secs(3));
    assert!(
        ev.iter().any(|e| e == "event: lamp off (keep-alive lost)"),
        "{ev:?}"
    );
    // The unit's timeout (0.5 s) and its 20 ms check, with slack for a busy machine.
    assert!(killed.elapsed() < Duration::from_secs(2));
}

#[test]
fn a_preform_bent_through_the_cell_simulator_equals_the_in_process_cell() {
    let geometry = repo()
        .join("plans/geometry/zigzag.yaml")
        .display()
        .to_string();
    let params = "version: 1\nmaterial: TC960\nentries:\n- beta_deg: -45.0\n  preheat_s: 3.0\n  heating_s: 1.7\n  run_id: test\n  updated_at: now\n- beta_deg: 45.0\n  preheat_s: 3.0\n  heating_s: 1.7\n  run_id: test\n  updated_at: now\n";
    let bend = |dir: &Path, cell: Option<&str>| -> Vec<Value> {
        std::fs::create_dir_all(dir.join("params")).unwrap();
        std::fs::write(dir.join("params/TC960.yaml"), params).unwrap();
        let mut args = vec!["bend", &geometry, "--no-offsets", "--seed", "3", "--json"];
        if let Some(c) = cell {
            args.extend(["--cell", c]);
        }
        let out = planrun(dir, &args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        cycles(&only_run(dir))
    };
    let local = bend(&scratch("bend-local"), None);
    let sim = Sim::with_seed("3", &[]);
    let dir = scratch("bend-remote");
    let cell = sim.cell_file(&dir, "");
    let remote = bend(&dir, Some(&cell));
    assert!(local.len() >= 2, "{local:?}");
    assert_eq!(local, remote);
}

#[test]
fn a_run_killed_on_the_remote_cell_resumes_there() {
    // The robot stops answering at bend 3; planrun, waiting for it, is
    // killed with the fourth specimen heated.
    let sim = Sim::start(&["--robot-hang-at-bend", "3"]);
    let dir = scratch("resume");
    let cell = sim.cell_file(
        &dir,
        "reply_s: 30.0, ack_s: 1.0, motion_margin_s: 1.0, keepalive_period_s: 0.05",
    );
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let mut run = Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args([&plan, "--seed", "5", "--cell", &cell])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ev = sim.events_until("stops answering", Duration::from_secs(10));
    assert!(ev.iter().any(|e| e.contains("stops answering")), "{ev:?}");
    run.kill().unwrap();
    run.wait().unwrap();
    let (robot, can, camera) = (sim.robot.clone(), sim.can.clone(), sim.camera.clone());
    drop(sim);
    // The cell is back (on the same addresses, as the cell file says).
    let _sim = Sim::at("5", [&robot, &can, &camera], &[]);
    let run_dir = only_run(&dir);
    let out = planrun(&dir, &["resume", run_dir.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c = cycles(&run_dir);
    // Three bent before the kill, the heated one scrapped, then the rest:
    // every one of the 12 design cycles measured once.
    assert_eq!(c.len(), 13, "{c:?}");
    assert_eq!(c[3]["status"], "scrap");
    let measured = c.iter().filter(|c| c["status"] == "ok").count();
    assert_eq!(measured, 12);
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["status"], "completed");
}

#[test]
fn cell_check_through_socketcan_says_what_the_kernel_lacks() {
    let dir = scratch("socketcan");
    let cell = dir.join("can.yaml");
    std::fs::write(
        &cell,
        "version: 1\nname: can\nkind: remote\nremote:\n  robot: {address: \"127.0.0.1:1\"}\n  can: {socketcan: vcan0}\n  camera: {sim: \"127.0.0.1:1\"}\n  timeouts: {connect_s: 0.5, ack_s: 0.5}\n",
    )
    .unwrap();
    let out = planrun(&dir, &["cell", "check", cell.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(7));
    let supply: Value = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .find(|p| p["part"] == "supply")
        .unwrap();
    assert_eq!(supply["ok"], false);
    let state = supply["state"].as_str().unwrap();
    // This machine's kernel has no CAN (os error 97); one with a vcan0 but
    // no supply unit on it gets no ack.
    assert!(
        (state.contains("SocketCAN vcan0") && state.contains("os error"))
            || state.contains("no ack"),
        "{state}"
    );
}

#[test]
fn a_plan_is_not_simulated_on_a_remote_cell() {
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let cell = repo().join("cells/cell-sim.yaml").display().to_string();
    let dir = scratch("simulate");
    let out = planrun(
        &dir,
        &["simulate", &plan, "--cell", &cell, "--replicates", "2"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a remote cell"));
    assert!(!dir.join("runs").exists());
}

#[test]
fn ctrl_c_stops_a_remote_run_between_cycles_with_the_lamp_off() {
    let dir = scratch("sigint");
    // A paced simulated cell: a heat_sweep cycle takes about 0.6 s.
    std::fs::write(
        dir.join("paced.yaml"),
        "version: 1\nname: paced\nkind: sim\nreal_time: 0.05\n",
    )
    .unwrap();
    let paced = dir.join("paced.yaml").display().to_string();
    let sim = Sim::start(&["--cell", &paced]);
    let cell = sim.cell_file(&dir, FAST);
    let plan = repo().join("plans/heat_sweep.yaml").display().to_string();
    let mut run = Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args([&plan, "--seed", "5", "--cell", &cell])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ev = sim.events_until("lamp on", Duration::from_secs(10));
    assert!(ev.iter().any(|e| e.contains("lamp on")), "{ev:?}");
    let kill = Command::new("kill")
        .args(["-INT", &run.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let started = Instant::now();
    let status = loop {
        if let Some(s) = run.try_wait().unwrap() {
            break s;
        }
        assert!(started.elapsed() < Duration::from_secs(10), "still running");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130));
    let c = cycles(&only_run(&dir));
    assert!(!c.is_empty() && c.len() < 12, "{}", c.len());
    assert!(c.iter().all(|c| c["status"] == "ok"));
    let ev = sim.events_until("can: connection closed", Duration::from_secs(2));
    let last_lamp = ev.iter().rev().find(|e| e.contains("lamp ")).unwrap();
    assert!(last_lamp.starts_with("event: lamp off"), "{ev:?}");
}

/// Issue 16: SIGINT and SIGTERM did not stop a plan `planrun schedule` ran.
/// On the remote cell the lamp is seen: the scheduler ends the running
/// cycle, the simulator's last lamp event is "lamp off", the run is marked
/// interrupted and the scheduler exits 130.
fn a_signal_stops_a_scheduled_remote_run_with_the_lamp_off(signal: &str) {
    let dir = scratch(&format!("schedule-{signal}"));
    let paced = common::paced_cell(&dir, 0.05);
    let sim = Sim::start(&["--cell", &paced]);
    let cell = sim.cell_file(&dir, FAST);
    std::fs::create_dir_all(dir.join("sched")).unwrap();
    let plan = common::plan_on_cell("heat_sweep.yaml", &cell).replacen(
        "\ncell:",
        "\nschedule: \"0 2 * * *\"\ncell:",
        1,
    );
    std::fs::write(dir.join("sched/heat_sweep.yaml"), plan).unwrap();
    let mut scheduler = common::Background::start(&dir, &["schedule", "sched"]);
    let ev = sim.events_until("lamp on", Duration::from_secs(20));
    assert!(
        ev.iter().any(|e| e.contains("lamp on")),
        "{ev:?} {}",
        scheduler.stderr()
    );
    scheduler.signal(signal);
    let status = scheduler.wait_for(Duration::from_secs(5));
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(130),
        "SIG{signal}: the scheduler ended with {status:?} (None: still running after 5 s): {}",
        scheduler.stderr()
    );
    let ev = sim.events_until("can: connection closed", Duration::from_secs(2));
    let last_lamp = ev.iter().rev().find(|e| e.contains("lamp ")).unwrap();
    assert!(last_lamp.starts_with("event: lamp off"), "{ev:?}");
    let run = only_run(&dir);
    assert_eq!(common::manifest(&run)["status"], "interrupted");
    let c = cycles(&run);
    assert!(!c.is_empty() && c.len() < 12, "{}", c.len());
}

#[test]
fn sigint_stops_a_scheduled_remote_run_with_the_lamp_off() {
    a_signal_stops_a_scheduled_remote_run_with_the_lamp_off("INT");
}

#[test]
fn sigterm_stops_a_scheduled_remote_run_with_the_lamp_off() {
    a_signal_stops_a_scheduled_remote_run_with_the_lamp_off("TERM");
}
