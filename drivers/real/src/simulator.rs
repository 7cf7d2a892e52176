//! The cell simulator: a KukaVarProxy-compatible server (the robot running
//! krl/planrun_bend.src), a socketcand-compatible server (the CAN bus with the
//! supply unit on it) and the sim camera endpoint, on loopback, behind which
//! one [`SimCell`] bends the tape. A plan run through [`super::RemoteCell`]
//! against it makes the same calls on the simulated cell, in the same order,
//! as the in-process run, so its cycles are the same seed for seed.
//!
//! The simulated supply unit switches the lamp off by itself when the
//! driver's keep-alive has not come for `keepalive_timeout`. Fault injection
//! ([`SimFaults`]): the robot stops answering, or answers garbage, at a given
//! bend; the CAN connection drops, or an ack is not sent, at a given command.
//! Every lamp change and injected fault is an event ([`CellSimulator::events`],
//! and printed with `print_events`).
//!
//! What the simulated unit does not do: it does not time `LAMP_HEAT` or
//! `LAMP_ON`'s cap on a clock of its own (the simulated cell switches the
//! lamp off at the end of its bend, on its simulated clock); it refuses a
//! `LAMP_HEAT` that would take the on-phase beyond the cap. Its state
//! persists across connections: a run that should equal a fresh in-process
//! run needs a freshly started simulator.

use super::camera;
use super::can::{self, AckResult, CanFrame, Command, Message};
use super::kvp::{self, Request, Response};
use super::robot::{self, RobotCommand, vars};
use super::socketcand::{Element, ElementReader, is_timeout};
use engine::cell::{BendCommand, Cell};
use engine::kinematics::{Bend, HingeTrajectory};
use sim::SimCell;
use sim::cellfile::CellFile;
use std::collections::HashMap;
use std::io::{self, BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// A CAN command by name and occurrence (0-based): `lamp_heat:2` is the
/// third `LAMP_HEAT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommandAt {
    pub command: String,
    pub occurrence: u32,
}

impl std::str::FromStr for CommandAt {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (c, n) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}`: expected COMMAND:N, e.g. lamp_heat:2"))?;
        if !(1..=8).any(|op| can::opcode_name(op) == Some(c)) {
            return Err(format!(
                "`{c}` is not a supply-unit command (feed, clamp, cover, lamp_on, lamp_heat, lamp_off, cut, status)"
            ));
        }
        let occurrence = n.parse().map_err(|_| format!("`{n}` is not a count"))?;
        Ok(CommandAt {
            command: c.to_string(),
            occurrence,
        })
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimFaults {
    /// From this bend on (0-based), the robot stops answering on the
    /// connection that started it, without moving.
    pub robot_hang_at_bend: Option<u32>,
    /// This bend's start is answered with a reply that is not KukaVarProxy's
    /// (and the robot does not move).
    pub robot_garbage_at_bend: Option<u32>,
    /// The socketcand connection is closed when this command arrives.
    pub can_drop_at: Option<CommandAt>,
    /// This command is carried out but never acknowledged.
    pub can_no_ack_at: Option<CommandAt>,
}

#[derive(Debug, Clone)]
pub struct SimOptions {
    pub seed: u64,
    pub robot: String,
    pub can: String,
    pub camera: String,
    /// The bus name socketcand clients must open.
    pub bus: String,
    pub keepalive_timeout: Duration,
    pub faults: SimFaults,
    /// Print every event on standard output as it happens.
    pub print_events: bool,
    /// The models the simulated cell measures with.
    pub models: sim::Models,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            seed: 0,
            robot: "127.0.0.1:0".into(),
            can: "127.0.0.1:0".into(),
            camera: "127.0.0.1:0".into(),
            bus: "can0".into(),
            keepalive_timeout: Duration::from_secs(1),
            faults: SimFaults::default(),
            print_events: false,
            models: sim::Models::default(),
        }
    }
}

struct State {
    cell: SimCell,
    vars: HashMap<String, String>,
    /// The heating the lamp was told for the coming bend.
    heat_s: Option<f64>,
    /// The current lamp-on phase's preheat and cap, ms (the unit's limit).
    lamp_phase: Option<(u32, u16)>,
    bends: u32,
    /// CAN commands seen, by opcode.
    counts: HashMap<u8, u32>,
    clamp: bool,
    cover: bool,
    feeds: u16,
    keepalive_tripped: bool,
}

struct Shared {
    state: Mutex<State>,
    last_keepalive: Mutex<Option<Instant>>,
    events: Mutex<Vec<String>>,
    opts: SimOptions,
}

impl Shared {
    fn state(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn event(&self, e: String) {
        if self.opts.print_events {
            let mut out = io::stdout().lock();
            let _ = writeln!(out, "event: {e}");
            let _ = out.flush();
        }
        self.events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(e);
    }
}

/// Runs `f` on the simulated cell and reports a change of the lamp.
fn on_cell<T>(sh: &Shared, st: &mut State, why: &str, f: impl FnOnce(&mut SimCell) -> T) -> T {
    let before = st.cell.lamp_on();
    let r = f(&mut st.cell);
    let after = st.cell.lamp_on();
    if before != after {
        sh.event(format!("lamp {} ({why})", if after { "on" } else { "off" }));
    }
    r
}

/// A running simulator; its servers live as long as the process.
pub struct CellSimulator {
    pub robot_addr: SocketAddr,
    pub can_addr: SocketAddr,
    pub camera_addr: SocketAddr,
    shared: Arc<Shared>,
}

impl CellSimulator {
    pub fn start(cell: CellFile, opts: SimOptions) -> io::Result<CellSimulator> {
        let robot_l = TcpListener::bind(&opts.robot)?;
        let can_l = TcpListener::bind(&opts.can)?;
        let camera_l = TcpListener::bind(&opts.camera)?;
        let mut vars = HashMap::new();
        for (k, v) in [
            (vars::CMD, "0"),
            (vars::SEQ, "0"),
            (vars::DONE, "0"),
            (vars::FAULT, "0"),
            (vars::MSG, "\"\""),
            (vars::N, "0"),
            (vars::OVERHEAT, "FALSE"),
            (vars::HAS_AMBIENT, "FALSE"),
            (vars::AMBIENT, "0"),
            (vars::ABORT, "FALSE"),
            (vars::POS_ACT, "{X 0, Y 0, Z 300, A 0, B 0, C 0}"),
        ] {
            vars.insert(k.to_string(), v.to_string());
        }
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                cell: SimCell::with_models(cell, opts.seed, &opts.models),
                vars,
                heat_s: None,
                lamp_phase: None,
                bends: 0,
                counts: HashMap::new(),
                clamp: false,
                cover: false,
                feeds: 0,
                keepalive_tripped: false,
            }),
            last_keepalive: Mutex::new(None),
            events: Mutex::new(Vec::new()),
            opts,
        });
        let sim = CellSimulator {
            robot_addr: robot_l.local_addr()?,
            can_addr: can_l.local_addr()?,
            camera_addr: camera_l.local_addr()?,
            shared: shared.clone(),
        };
        let sh = shared.clone();
        kvp::serve(robot_l, Arc::new(move |r: &Request| kvp_request(&sh, r)));
        let sh = shared.clone();
        std::thread::spawn(move || {
            for s in can_l.incoming().flatten() {
                let sh = sh.clone();
                std::thread::spawn(move || can_connection(sh, s));
            }
        });
        let sh = shared.clone();
        std::thread::spawn(move || {
            for s in camera_l.incoming().flatten() {
                let sh = sh.clone();
                std::thread::spawn(move || camera_connection(&sh, s));
            }
        });
        let sh = shared;
        std::thread::spawn(move || watchdog(&sh));
        Ok(sim)
    }

    pub fn lamp_on(&self) -> bool {
        self.shared.state().cell.lamp_on()
    }

    pub fn events(&self) -> Vec<String> {
        self.shared
            .events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// The simulated clock, s.
    pub fn clock_s(&self) -> f64 {
        self.shared.state().cell.clock_s()
    }

    /// A remote cell file (YAML) for this simulator's addresses, with the
    /// simulated cell's limits and timing.
    pub fn cell_file(&self, name: &str, timeouts: &str) -> String {
        let st = self.shared.state();
        let c = st.cell.config();
        let l = &c.limits;
        let t = &c.timing;
        format!(
            "version: 1\nname: {name}\nkind: remote\n\
             limits: {{max_lamp_on_s: {}, beta_deg: {{min: {}, max: {}}}, alpha_deg: {{min: {}, max: {}}}, l_mm: {{min: {}, max: {}}}, length_mm: {{min: {}, max: {}}}}}\n\
             timing: {{feed_speed_mm_s: {}, clamp_s: {}, grip_s: {}, bend_speed_deg_s: {}, release_s: {}, measure_s: {}, cut_s: {}, return_s: {}}}\n\
             remote:\n  robot: {{address: \"{}\", clock_var: PR_CLOCK}}\n  can: {{socketcand: \"{}\", bus: {}}}\n  camera: {{sim: \"{}\"}}\n  timeouts: {{{timeouts}}}\n",
            l.max_lamp_on_s,
            l.beta_deg.min,
            l.beta_deg.max,
            l.alpha_deg.min,
            l.alpha_deg.max,
            l.l_mm.min,
            l.l_mm.max,
            l.length_mm.min,
            l.length_mm.max,
            t.feed_speed_mm_s,
            t.clamp_s,
            t.grip_s,
            t.bend_speed_deg_s,
            t.release_s,
            t.measure_s,
            t.cut_s,
            t.return_s,
            self.robot_addr,
            self.can_addr,
            self.shared.opts.bus,
            self.camera_addr,
        )
    }
}

fn value(v: String) -> Response {
    Response::Value { value: v, ok: true }
}

fn kvp_request(sh: &Arc<Shared>, r: &Request) -> Response {
    let mut st = sh.state();
    match r {
        Request::Read { name } if name == "PR_CLOCK" => value(st.cell.clock_s().to_string()),
        Request::Read { name } => match st.vars.get(name) {
            Some(v) => value(v.clone()),
            None => Response::Value {
                value: String::new(),
                ok: false,
            },
        },
        Request::Write { name, value: v } => {
            st.vars.insert(name.clone(), v.clone());
            if name == vars::ABORT && v == "TRUE" {
                sh.event("robot: abort requested".into());
                st.vars.insert(name.clone(), "FALSE".into());
            }
            if name != vars::SEQ {
                return value(v.clone());
            }
            let Some(seq) = robot::parse_int(v) else {
                return Response::Value {
                    value: v.clone(),
                    ok: false,
                };
            };
            let cmd = st
                .vars
                .get(vars::CMD)
                .and_then(|c| robot::parse_int(c))
                .and_then(RobotCommand::from_code);
            if cmd == Some(RobotCommand::Bend) {
                let n = st.bends;
                st.bends += 1;
                let f = &sh.opts.faults;
                if f.robot_hang_at_bend.is_some_and(|h| n >= h) {
                    st.cell.abandon_bend();
                    sh.event(format!("robot: stops answering at bend {n} (injected)"));
                    return Response::Silent;
                }
                if f.robot_garbage_at_bend == Some(n) {
                    st.cell.abandon_bend();
                    sh.event(format!("robot: garbage reply at bend {n} (injected)"));
                    return Response::Garbage;
                }
            }
            drop(st);
            let sh = sh.clone();
            std::thread::spawn(move || run_robot(&sh, seq, cmd));
            value(v.clone())
        }
    }
}

/// The KRL program's command loop, for one command.
fn run_robot(sh: &Shared, seq: i64, cmd: Option<RobotCommand>) {
    let mut st = sh.state();
    let result: Result<(), (i64, String)> = match cmd {
        None => Err((3, "unknown command".into())),
        Some(RobotCommand::Grip) => {
            on_cell(sh, &mut st, "grip", |c| c.grip()).map_err(|f| (1, f.to_string()))
        }
        Some(RobotCommand::Release) => {
            on_cell(sh, &mut st, "release", |c| c.release()).map_err(|f| (1, f.to_string()))
        }
        // The return motion's time is part of the simulated cut.
        Some(RobotCommand::Home) => Ok(()),
        Some(RobotCommand::Bend) => robot_bend(sh, &mut st),
    };
    let (code, msg) = match result {
        Ok(()) => (0, String::new()),
        Err((code, msg)) => (code, msg),
    };
    st.vars.insert(vars::FAULT.into(), code.to_string());
    st.vars
        .insert(vars::MSG.into(), format!("\"{}\"", msg.replace('"', "'")));
    st.vars.insert(vars::DONE.into(), seq.to_string());
}

fn robot_bend(sh: &Shared, st: &mut State) -> Result<(), (i64, String)> {
    let refuse = |m: &str| (2, format!("trajectory refused: {m}"));
    let get = |st: &State, k: &str| st.vars.get(k).cloned().unwrap_or_default();
    let n = robot::parse_int(&get(st, vars::N)).ok_or_else(|| refuse("PR_N"))?;
    if !(2..=robot::MAX_POINTS as i64).contains(&n) {
        return Err(refuse("PR_N out of range"));
    }
    let poses = (1..=n as usize)
        .map(|i| robot::parse_frame(&get(st, &vars::pt(i))))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| refuse("a point that is not a FRAME"))?;
    let real = |k: &str| robot::parse_real(&get(st, k)).ok_or_else(|| refuse(k));
    let bend = Bend {
        l_mm: real(vars::L)?,
        alpha_deg: real(vars::ALPHA)?,
        beta_deg: real(vars::BETA)?,
    };
    let Some(heating_s) = st.heat_s.take() else {
        return Err((3, "bend without LAMP_HEAT: the lamp is not heating".into()));
    };
    let last = robot::frame_text(poses.last().expect("n >= 2"));
    let cmd = BendCommand {
        bend,
        heating_s,
        trajectory: HingeTrajectory { poses },
    };
    let r = on_cell(sh, st, "end of the bend", |c| c.bend(&cmd)).map_err(|f| (1, f.to_string()))?;
    st.vars.insert(vars::POS_ACT.into(), last);
    st.vars
        .insert(vars::OVERHEAT.into(), robot::bool_text(r.overheated).into());
    st.vars.insert(
        vars::HAS_AMBIENT.into(),
        robot::bool_text(r.ambient_c.is_some()).into(),
    );
    if let Some(a) = r.ambient_c {
        st.vars.insert(vars::AMBIENT.into(), a.to_string());
    }
    Ok(())
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

type Writer = Arc<Mutex<TcpStream>>;

/// One element, in one write: python-can expects each reply in a read of
/// its own.
fn send_element(w: &Writer, e: &Element) -> io::Result<()> {
    let mut s = w.lock().unwrap_or_else(|p| p.into_inner());
    s.write_all(e.to_text().as_bytes())
}

fn send_message(w: &Writer, m: &Message) -> io::Result<()> {
    send_element(w, &Element::Frame(can::encode(m), unix_now()))
}

fn flags(st: &State) -> u8 {
    let mut f = 0;
    if st.cell.lamp_on() {
        f |= can::FLAG_LAMP;
    }
    if st.clamp {
        f |= can::FLAG_CLAMP;
    }
    if st.cover {
        f |= can::FLAG_COVER;
    }
    if st.keepalive_tripped {
        f |= can::FLAG_KEEPALIVE_TRIPPED;
    }
    f
}

fn can_connection(sh: Arc<Shared>, stream: TcpStream) {
    let _ = stream.set_nodelay(true);
    let Ok(w) = stream.try_clone() else { return };
    let w: Writer = Arc::new(Mutex::new(w));
    let mut r = ElementReader::new(stream);
    if send_element(&w, &Element::Hi).is_err() {
        return;
    }
    let mut opened = false;
    // The handshake: `open BUS`, then `rawmode`.
    loop {
        let e = match r.next_element() {
            Ok(e) => e,
            Err(_) => return,
        };
        let is_open = matches!(e, Element::Open(_));
        let reply = match e {
            Element::Open(bus) if bus == sh.opts.bus => {
                opened = true;
                Element::Ok
            }
            Element::Open(bus) => Element::Error(format!("no bus {bus}")),
            Element::RawMode if opened => Element::Ok,
            _ => Element::Error("open a bus and switch to rawmode first".into()),
        };
        let done = reply == Element::Ok && !is_open;
        if send_element(&w, &reply).is_err() {
            return;
        }
        if done {
            break;
        }
    }
    let closed = Arc::new(AtomicBool::new(false));
    {
        let (w, sh, closed) = (w.clone(), sh.clone(), closed.clone());
        std::thread::spawn(move || {
            let mut counter = 0u8;
            while !closed.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let f = flags(&sh.state());
                if send_message(&w, &Message::Heartbeat { counter, flags: f }).is_err() {
                    break;
                }
                counter = counter.wrapping_add(1);
            }
        });
    }
    loop {
        match r.next_element() {
            Ok(Element::Send(f)) => {
                if f.id == can::ID_KEEPALIVE {
                    *sh.last_keepalive.lock().unwrap_or_else(|p| p.into_inner()) =
                        Some(Instant::now());
                } else if f.id == can::ID_COMMAND && !on_command(&sh, &w, f) {
                    break;
                }
            }
            Ok(Element::Echo) => {
                let _ = send_element(&w, &Element::Echo);
            }
            Ok(_) => {}
            Err(e) if is_timeout(&e) => {}
            Err(_) => break,
        }
    }
    closed.store(true, Ordering::Relaxed);
    let s = w.lock().unwrap_or_else(|p| p.into_inner());
    let _ = s.shutdown(std::net::Shutdown::Both);
    sh.event("can: connection closed".into());
}

/// Handles one command frame; `false` closes the connection.
fn on_command(sh: &Arc<Shared>, w: &Writer, f: CanFrame) -> bool {
    let (seq, command) = match can::decode(&f) {
        Ok(Message::Command { seq, command }) => (seq, command),
        _ => {
            let seq = f.data.first().copied().unwrap_or(0);
            let op = f.data.get(1).copied().unwrap_or(0);
            let ack = Message::Ack {
                seq,
                opcode: op,
                result: AckResult::BadFrame,
                detail: can::DETAIL_UNKNOWN,
            };
            return send_message(w, &ack).is_ok();
        }
    };
    let n = {
        let mut st = sh.state();
        let c = st.counts.entry(command.opcode()).or_insert(0);
        *c += 1;
        *c - 1
    };
    let at = |a: &Option<CommandAt>| {
        a.as_ref()
            .is_some_and(|a| a.command == command.name() && a.occurrence == n)
    };
    if at(&sh.opts.faults.can_drop_at) {
        sh.event(format!(
            "can: connection dropped at {} {n} (injected)",
            command.name()
        ));
        return false;
    }
    let no_ack = at(&sh.opts.faults.can_no_ack_at);
    let (sh, w) = (sh.clone(), w.clone());
    // Long commands (a feed, a preheat) must not hold up the keep-alives.
    std::thread::spawn(move || {
        let (result, detail) = supply_command(&sh, &w, command);
        if no_ack {
            sh.event(format!("can: no ack for {} {n} (injected)", command.name()));
            return;
        }
        let _ = send_message(
            &w,
            &Message::Ack {
                seq,
                opcode: command.opcode(),
                result,
                detail,
            },
        );
    });
    true
}

fn supply_command(sh: &Shared, w: &Writer, command: Command) -> (AckResult, u8) {
    let mut st = sh.state();
    let refused = |d| (AckResult::Refused, d);
    let done = (AckResult::Done, 0);
    match command {
        Command::Feed { um } => {
            let r = on_cell(sh, &mut st, "feed", |c| c.feed(um as f64 / 1000.0));
            st.feeds = st.feeds.wrapping_add(1);
            r.map_or(refused(can::DETAIL_RANGE), |_| done)
        }
        Command::Clamp { closed } => {
            st.clamp = closed;
            if closed {
                on_cell(sh, &mut st, "clamp", |c| c.clamp())
                    .map_or(refused(can::DETAIL_STATE), |_| done)
            } else {
                done
            }
        }
        Command::Cover { closed } => {
            st.cover = closed;
            done
        }
        Command::LampOn { preheat_ms, cap_ms } => {
            if preheat_ms > cap_ms as u32 {
                return refused(can::DETAIL_LAMP_LIMIT);
            }
            st.keepalive_tripped = false;
            st.heat_s = None;
            st.lamp_phase = Some((preheat_ms, cap_ms));
            on_cell(sh, &mut st, "LAMP_ON", |c| {
                c.preheat(preheat_ms as f64 / 1000.0)
            })
            .map_or(refused(can::DETAIL_LAMP_LIMIT), |_| done)
        }
        Command::LampHeat { heat_ms } => {
            if !st.cell.lamp_on() {
                return refused(can::DETAIL_STATE);
            }
            // The unit's own limit: the whole on-phase within LAMP_ON's cap.
            if let Some((p, cap)) = st.lamp_phase
                && u64::from(p) + u64::from(heat_ms) > u64::from(cap)
            {
                return refused(can::DETAIL_LAMP_LIMIT);
            }
            st.heat_s = Some(heat_ms as f64 / 1000.0);
            done
        }
        Command::LampOff => {
            st.heat_s = None;
            on_cell(sh, &mut st, "LAMP_OFF", |c| c.safe_stop());
            done
        }
        Command::Cut => {
            st.clamp = false;
            on_cell(sh, &mut st, "cut", |c| c.cut()).map_or(refused(can::DETAIL_STATE), |_| done)
        }
        Command::Status => {
            let s = can::Status {
                flags: flags(&st),
                fault: 0,
                lamp_on_ms: 0,
                feeds: st.feeds,
            };
            let _ = send_message(w, &Message::Status(s));
            done
        }
    }
}

/// The supply unit's own safety: no keep-alive, no lamp.
fn watchdog(sh: &Shared) {
    loop {
        std::thread::sleep(Duration::from_millis(20));
        let last = *sh.last_keepalive.lock().unwrap_or_else(|p| p.into_inner());
        let expired = last.is_none_or(|t| t.elapsed() > sh.opts.keepalive_timeout);
        if !expired {
            continue;
        }
        let mut st = sh.state();
        if st.cell.lamp_on() {
            st.heat_s = None;
            st.keepalive_tripped = true;
            on_cell(sh, &mut st, "keep-alive lost", |c| c.safe_stop());
        }
    }
}

fn camera_connection(sh: &Shared, stream: TcpStream) {
    let Ok(mut w) = stream.try_clone() else {
        return;
    };
    let mut r = BufReader::new(stream);
    let mut line = String::new();
    loop {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        let reply = match line.trim() {
            "MEASURE" => {
                let mut st = sh.state();
                let m = on_cell(sh, &mut st, "measure", |c| c.measure()).map_err(|f| f.message);
                camera::measurement_line(&m)
            }
            "STATUS" => format!(
                "OK simulated camera of cell `{}`",
                sh.state().cell.config().name
            ),
            other => format!("ERROR unknown request `{other}`"),
        };
        if w.write_all(format!("{reply}\n").as_bytes()).is_err() {
            return;
        }
    }
}
