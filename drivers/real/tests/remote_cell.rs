//! The remote cell against the cell simulator on loopback, in one process:
//! plans/heat_sweep.yaml gives the in-process simulated cell's cycles, and
//! each injected fault (the robot stops answering mid-bend, a malformed
//! reply, the CAN endpoint drops, an ack never comes) is recorded, leaves
//! the lamp off on the simulator's side, is handled as the plan's fault
//! policy says, keeps the completed cycles and ends within its timeouts.

use engine::cell::Cell;
use engine::design::{Inputs, build};
use engine::interpreter::{self, NoHooks, RunStatus};
use engine::plan::Plan;
use engine::record::{CycleRecord, CycleStatus};
use real::simulator::CommandAt;
use real::{CellSimulator, RemoteCell, SimFaults, SimOptions};
use sim::{SimCell, load_cell};
use std::time::{Duration, Instant};

const SEED: u64 = 11;
/// Short timeouts, so that a fault test ends quickly; each test also checks
/// its own duration.
const FAST: &str =
    "connect_s: 1.0, reply_s: 0.5, ack_s: 0.5, motion_margin_s: 1.0, keepalive_period_s: 0.05";

fn heat_sweep(on_fault: Option<&str>) -> Plan {
    let path = "../../plans/heat_sweep.yaml";
    let mut text = std::fs::read_to_string(path).unwrap();
    if let Some(p) = on_fault {
        text = text.replace("on_fault: abort", &format!("on_fault: {p}"));
    }
    engine::plan::parse("heat_sweep.yaml", &text).unwrap()
}

fn run_on(plan: &Plan, cell: &mut dyn Cell) -> (RunStatus, Vec<CycleRecord>) {
    let mut design = build(plan, &Inputs::seed(SEED)).unwrap();
    let mut cycles = Vec::new();
    let s = interpreter::run(plan, &mut design, cell, &mut cycles, &mut NoHooks);
    (s.status, cycles)
}

fn simulator(faults: SimFaults, keepalive: Duration) -> CellSimulator {
    CellSimulator::start(
        load_cell("sim").unwrap(),
        SimOptions {
            seed: SEED,
            keepalive_timeout: keepalive,
            faults,
            ..SimOptions::default()
        },
    )
    .unwrap()
}

fn remote(sim: &CellSimulator, timeouts: &str) -> RemoteCell {
    let text = sim.cell_file("sim", timeouts);
    let cfg = sim::cellfile::parse("remote.yaml", &text).unwrap();
    RemoteCell::open(&cfg, &real::Cameras::default()).unwrap()
}

#[test]
fn heat_sweep_through_the_simulator_equals_the_in_process_cell() {
    let plan = heat_sweep(None);
    let mut sim = SimCell::new(load_cell("sim").unwrap(), SEED);
    let (status, expected) = run_on(&plan, &mut sim);
    assert_eq!(status, RunStatus::Completed);
    assert_eq!(expected.len(), 12);

    let server = simulator(SimFaults::default(), Duration::from_secs(5));
    let mut cell = remote(&server, "");
    let (status, got) = run_on(&plan, &mut cell);
    assert_eq!(status, RunStatus::Completed);
    // Every field, bit for bit: commanded, measured, the cell's clock.
    assert_eq!(got, expected);
    assert!(got.iter().all(|c| c.status == CycleStatus::Ok));
    assert!(!server.lamp_on());
    assert_eq!(server.clock_s(), sim.clock_s());
}

/// What every fault test checks: the run's status, the kept cycles, the
/// faulted cycle's reason, the lamp off on the simulator's side.
fn faulted_run(
    faults: SimFaults,
    on_fault: Option<&str>,
) -> (RunStatus, Vec<CycleRecord>, CellSimulator, Duration) {
    let plan = heat_sweep(on_fault);
    let server = simulator(faults, Duration::from_secs(30));
    let mut cell = remote(&server, FAST);
    let started = Instant::now();
    let (status, cycles) = run_on(&plan, &mut cell);
    let took = started.elapsed();
    // Checked before the cell is dropped: the driver switched the lamp off,
    // not the Drop guard or the unit's watchdog (30 s here).
    assert!(!server.lamp_on(), "lamp left on: {:?}", server.events());
    (status, cycles, server, took)
}

fn lamp_went_off_after(events: &[String], fault: &str) -> bool {
    let at = events
        .iter()
        .position(|e| e.contains(fault))
        .unwrap_or_else(|| panic!("no `{fault}` in {events:?}"));
    events[at..].iter().any(|e| e.starts_with("lamp off"))
}

#[test]
fn the_robot_stops_answering_mid_bend() {
    let faults = SimFaults {
        robot_hang_at_bend: Some(2),
        ..SimFaults::default()
    };
    let (status, cycles, server, took) = faulted_run(faults, None);
    let RunStatus::Aborted(reason) = &status else {
        panic!("{status:?}")
    };
    assert!(reason.contains("cycle 2"), "{reason}");
    assert_eq!(cycles.len(), 3);
    assert!(cycles[..2].iter().all(|c| c.status == CycleStatus::Ok));
    assert_eq!(cycles[2].status, CycleStatus::Fault);
    let why = cycles[2].reason.as_deref().unwrap();
    assert!(why.contains("robot") && why.contains("no reply"), "{why}");
    assert!(lamp_went_off_after(&server.events(), "stops answering"));
    // One reply timeout (0.5 s) and the abort request, not more.
    assert!(took < Duration::from_secs(4), "{took:?}");
}

#[test]
fn a_malformed_reply_faults_the_cycle_and_a_retry_bends_it_again() {
    let faults = SimFaults {
        robot_garbage_at_bend: Some(1),
        ..SimFaults::default()
    };
    let (status, cycles, server, took) = faulted_run(faults, Some("{retries: 1, then: abort}"));
    assert_eq!(status, RunStatus::Completed);
    // 12 specimens, plus the faulted one that was retried.
    assert_eq!(cycles.len(), 13);
    let c = &cycles[1];
    assert_eq!(c.status, CycleStatus::Fault);
    assert!(c.retried);
    let why = c.reason.as_deref().unwrap();
    assert!(why.contains("malformed reply"), "{why}");
    assert_eq!(cycles[2].point, c.point);
    assert_eq!(cycles[2].status, CycleStatus::Ok);
    assert!(lamp_went_off_after(&server.events(), "garbage reply"));
    assert!(took < Duration::from_secs(4), "{took:?}");
}

#[test]
fn the_can_endpoint_drops() {
    let faults = SimFaults {
        can_drop_at: Some(CommandAt {
            command: "lamp_heat".into(),
            occurrence: 1,
        }),
        ..SimFaults::default()
    };
    let (status, cycles, server, took) = faulted_run(faults, None);
    assert!(matches!(status, RunStatus::Aborted(_)), "{status:?}");
    assert_eq!(cycles.len(), 2);
    assert_eq!(cycles[0].status, CycleStatus::Ok);
    assert_eq!(cycles[1].status, CycleStatus::Fault);
    let why = cycles[1].reason.as_deref().unwrap();
    assert!(
        why.contains("lamp: connection to the supply unit lost"),
        "{why}"
    );
    // The driver reconnected to switch the lamp off.
    let events = server.events();
    assert!(
        lamp_went_off_after(&events, "connection dropped"),
        "{events:?}"
    );
    assert!(took < Duration::from_secs(4), "{took:?}");
}

#[test]
fn an_ack_never_comes() {
    let faults = SimFaults {
        can_no_ack_at: Some(CommandAt {
            command: "lamp_on".into(),
            occurrence: 3,
        }),
        ..SimFaults::default()
    };
    let (status, cycles, server, took) = faulted_run(faults, Some("{retries: 0, then: skip}"));
    // Skipped: the run goes on past the faulted cycle.
    assert_eq!(status, RunStatus::Completed);
    assert_eq!(cycles.len(), 12);
    let faulted: Vec<_> = cycles
        .iter()
        .filter(|c| c.status == CycleStatus::Fault)
        .collect();
    assert_eq!(faulted.len(), 1);
    assert_eq!(faulted[0].seq, 3);
    let why = faulted[0].reason.as_deref().unwrap();
    assert!(why.contains("no ack for lamp_on"), "{why}");
    assert!(lamp_went_off_after(&server.events(), "no ack for lamp_on"));
    // The wait is the preheat (3 s) plus the ack timeout, once.
    assert!(took < Duration::from_secs(8), "{took:?}");
}

#[test]
fn the_unit_switches_the_lamp_off_when_the_keep_alive_stops() {
    use real::can::{self, CanTransport, Command, Message};
    use real::socketcand::SocketcandTransport;
    let server = simulator(SimFaults::default(), Duration::from_millis(300));
    let addr = server.can_addr.to_string();
    let t = SocketcandTransport::connect(&addr, "can0", Duration::from_secs(1)).unwrap();
    let ka = |t: &SocketcandTransport| {
        t.send(&can::encode(&Message::KeepAlive { counter: 0 }))
            .unwrap()
    };
    ka(&t);
    let feed = Message::Command {
        seq: 1,
        command: Command::Feed { um: 120_000 },
    };
    t.send(&can::encode(&feed)).unwrap();
    let lamp = Message::Command {
        seq: 2,
        command: Command::LampOn {
            preheat_ms: 100,
            cap_ms: 8000,
        },
    };
    t.send(&can::encode(&lamp)).unwrap();
    let start = Instant::now();
    while !server.lamp_on() {
        ka(&t);
        assert!(start.elapsed() < Duration::from_secs(2));
        std::thread::sleep(Duration::from_millis(10));
    }
    // Kept alive, the lamp stays on...
    for _ in 0..50 {
        ka(&t);
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(server.lamp_on());
    // ...and without keep-alives it goes off within the unit's timeout.
    let silent = Instant::now();
    while server.lamp_on() {
        assert!(silent.elapsed() < Duration::from_secs(2), "lamp still on");
        std::thread::sleep(Duration::from_millis(10));
    }
    // No lower bound on the delay: the unit times from the last keep-alive
    // it received, which on a loaded machine can be well before `silent`
    // began; that it waits while kept alive is shown above.
    assert!(
        server
            .events()
            .iter()
            .any(|e| e == "lamp off (keep-alive lost)")
    );
}

#[test]
fn dropping_the_supply_driver_or_a_panic_switches_the_lamp_off() {
    use real::can::Command;
    use real::supply::SupplyUnit;
    let server = simulator(SimFaults::default(), Duration::from_secs(30));
    let cfg = sim::cellfile::parse("remote.yaml", &server.cell_file("sim", FAST)).unwrap();
    let r = cfg.remote.clone().unwrap();
    // The remote cell's supply unit, as RemoteCell holds it.
    let open = || {
        let connect = real::cell::can_connect(&r).unwrap();
        SupplyUnit::open(connect, r.timeouts.clone()).unwrap()
    };
    let lamp_on = |s: &mut SupplyUnit| {
        s.command(Command::Feed { um: 120_000 }, 1.2).unwrap();
        let on = Command::LampOn {
            preheat_ms: 3000,
            cap_ms: 8000,
        };
        s.command(on, 3.0).unwrap();
    };
    let mut s = open();
    lamp_on(&mut s);
    assert!(server.lamp_on());
    drop(s);
    assert!(!server.lamp_on(), "{:?}", server.events());

    let mut s = Some(open());
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut s = s.take().unwrap();
        lamp_on(&mut s);
        assert!(server.lamp_on());
        panic!("a bug in the middle of a cycle");
    }));
    assert!(r.is_err());
    assert!(!server.lamp_on(), "{:?}", server.events());
}

#[test]
fn cell_check_reads_every_part_and_moves_nothing() {
    let server = simulator(SimFaults::default(), Duration::from_secs(30));
    let cfg = sim::cellfile::parse("remote.yaml", &server.cell_file("sim", FAST)).unwrap();
    let before = server.clock_s();
    let parts = real::cell::check(&cfg, &real::Cameras::default());
    let names: Vec<_> = parts.iter().map(|p| p.part).collect();
    assert_eq!(names, ["robot", "supply", "camera"]);
    assert!(parts.iter().all(|p| p.ok), "{parts:?}");
    assert!(parts[1].state.contains("lamp off"), "{}", parts[1].state);
    assert_eq!(server.clock_s(), before);
    assert!(!server.events().iter().any(|e| e.starts_with("lamp on")));

    // A cell whose parts are not there: every part says so, quickly.
    let gone = server
        .cell_file("sim", FAST)
        .replace(&server.robot_addr.to_string(), "127.0.0.1:1")
        .replace(&server.can_addr.to_string(), "127.0.0.1:1");
    let cfg = sim::cellfile::parse("gone.yaml", &gone).unwrap();
    let started = Instant::now();
    let parts = real::cell::check(&cfg, &real::Cameras::default());
    assert!(!parts[0].ok && !parts[1].ok && parts[2].ok, "{parts:?}");
    assert!(started.elapsed() < Duration::from_secs(5));
}

/// The simulated cell's own robot fault reaches the driver as the KRL
/// program's `PR_FAULT` and `PR_MSG[]`: the same cycles as in-process,
/// the fault at the same specimen, the message passed on.
#[test]
fn a_fault_the_robot_reports_is_read_and_recorded() {
    let cfg = sim::cellfile::parse(
        "faulty.yaml",
        "version: 1\nname: sim\nkind: sim\nfaults: {robot_at_specimens: [2]}\n",
    )
    .unwrap();
    let plan = heat_sweep(Some("{retries: 1, then: abort}"));
    let mut sim = SimCell::new(cfg.clone(), SEED);
    let (status, expected) = run_on(&plan, &mut sim);
    assert_eq!(status, RunStatus::Completed);

    let server = CellSimulator::start(
        cfg,
        SimOptions {
            seed: SEED,
            keepalive_timeout: Duration::from_secs(5),
            ..SimOptions::default()
        },
    )
    .unwrap();
    let mut cell = remote(&server, FAST);
    let (status, got) = run_on(&plan, &mut cell);
    assert_eq!(status, RunStatus::Completed);
    assert_eq!(got.len(), expected.len());
    assert_eq!(got.len(), 13);
    for (g, e) in got.iter().zip(&expected) {
        if e.status == CycleStatus::Fault {
            assert_eq!(g.status, CycleStatus::Fault);
            assert_eq!((g.seq, g.phase, g.retried), (e.seq, e.phase, e.retried));
            let why = g.reason.as_deref().unwrap();
            assert!(why.contains("bend fault 1"), "{why}");
            assert!(
                why.contains("injected fault: motion stopped during the bend"),
                "{why}"
            );
        } else {
            assert_eq!(g, e);
        }
    }
    assert!(!server.lamp_on());
}

#[test]
fn the_unit_refuses_heating_beyond_its_lamp_limit_and_the_lamp_goes_off() {
    use engine::cell::BendCommand;
    use engine::kinematics::{Bend, HingeTrajectory};
    let server = simulator(SimFaults::default(), Duration::from_secs(30));
    let mut cell = remote(&server, FAST);
    cell.feed(120.0).unwrap();
    cell.clamp().unwrap();
    cell.grip().unwrap();
    // 6 s + 3 s beyond the cell's 8 s: a plan would be refused before it
    // ran; the unit refuses it too.
    cell.preheat(6.0).unwrap();
    let bend = Bend {
        l_mm: 60.0,
        alpha_deg: 0.0,
        beta_deg: -45.0,
    };
    let cmd = BendCommand {
        bend,
        heating_s: 3.0,
        trajectory: HingeTrajectory::standard(&bend, 120.0, 10.0),
    };
    let e = cell.bend(&cmd).unwrap_err();
    assert_eq!(e.part, "lamp");
    assert!(
        e.message
            .contains("lamp_heat refused: lamp-on time beyond the unit's limit"),
        "{e}"
    );
    assert!(!server.lamp_on(), "{:?}", server.events());
}
