//! [`RemoteCell`]: the engine's `Cell` on a cell reached over the network:
//! the robot (KukaVarProxy), the supply unit (CAN) and a measurement source.
//! Each step is one or a few commands with deadlines from the cell file's
//! timing and timeouts; a step that does not finish in time faults, and the
//! lamp is switched off after every fault and whenever the cell is dropped.
//!
//! The steps: feed (`FEED`), clamp (`CLAMP`), grip (robot `GRIP`), preheat
//! and bend (the hinge trajectory written into the robot's variables, then
//! `LAMP_ON`, acked when the preheat time has passed, `LAMP_HEAT`, and the
//! robot's `BEND` started at once), release (robot `RELEASE`), measure
//! (`COVER` closed, the measurement, `COVER` open), cut (`CUT`, robot
//! `HOME`), safe stop (`LAMP_OFF`).
//!
//! The lamp goes on only in `bend`, after the trajectory has been written:
//! writing it takes a few dozen KukaVarProxy round trips, which would
//! otherwise add to the preheat, and the process is sensitive to tenths of a
//! second of heating. So `preheat` only checks and keeps the preheat time,
//! and a lamp fault shows in a cycle's record after the phase `preheated`.

use super::camera::{Cameras, MeasurementSource, SimCamera};
use super::can::{self, CanTransport, Command};
use super::robot::{Robot, RobotCommand};
use super::socketcand::SocketcandTransport;
use super::supply::{Connect, SupplyUnit};
use engine::cell::{BendCommand, BendReport, Cell, CellFault, CellInfo, Measurement};
use sim::cellfile::{CellFile, RemoteConfig};
use sim::measure::WITHOUT_STEREO;
use std::cell::RefCell;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub struct RemoteCell {
    info: CellInfo,
    robot: RefCell<Robot>,
    supply: SupplyUnit,
    camera: Box<dyn MeasurementSource>,
    opened: Instant,
    /// The last clock reading, for when the clock cannot be read (the robot
    /// stopped answering): time never goes back.
    last_clock: std::cell::Cell<f64>,
    /// The preheat of the coming bend.
    preheat_ms: Option<u32>,
}

fn open_fault(part: &str, message: String) -> CellFault {
    CellFault {
        part: part.into(),
        message,
    }
}

/// The transport a cell file names.
pub fn can_connect(r: &RemoteConfig) -> Result<Connect, CellFault> {
    let t = Duration::from_secs_f64(r.timeouts.connect_s);
    if let Some(addr) = r.can.socketcand.clone() {
        let bus = r.can.bus.clone();
        return Ok(Box::new(move || {
            let c: Arc<dyn CanTransport> = Arc::new(SocketcandTransport::connect(&addr, &bus, t)?);
            Ok(c)
        }));
    }
    let iface = r.can.socketcan.clone().unwrap_or_default();
    #[cfg(feature = "socketcan")]
    {
        Ok(Box::new(move || {
            let c: Arc<dyn CanTransport> =
                Arc::new(super::socketcan::SocketCanTransport::open(&iface)?);
            Ok(c)
        }))
    }
    #[cfg(not(feature = "socketcan"))]
    {
        Err(open_fault(
            "supply",
            format!(
                "SocketCAN {iface}: this planrun was built without the real crate's `socketcan` feature"
            ),
        ))
    }
}

/// The measurement source a cell file names; a stereo camera through
/// `cameras`' port.
pub fn camera_for(
    r: &RemoteConfig,
    cameras: &Cameras,
) -> Result<Box<dyn MeasurementSource>, CellFault> {
    let connect = Duration::from_secs_f64(r.timeouts.connect_s);
    let reply = Duration::from_secs_f64(r.timeouts.reply_s);
    match (&r.camera.sim, &r.camera.stereo, cameras.stereo) {
        (Some(addr), _, _) => Ok(Box::new(SimCamera::new(addr, connect, reply))),
        (None, Some(stereo), Some(open)) => open(stereo),
        _ => Err(open_fault(
            "camera",
            format!(
                "remote.camera.stereo: {WITHOUT_STEREO}; or use `camera: {{sim: HOST:PORT}}` with the cell simulator"
            ),
        )),
    }
}

impl RemoteCell {
    /// Connects to every part; fails (moving nothing) if one cannot be
    /// reached. Opening sends no command, so a second planrun that finds the
    /// cell busy has touched nothing.
    pub fn open(cfg: &CellFile, cameras: &Cameras) -> Result<RemoteCell, CellFault> {
        let r = cfg
            .remote
            .as_ref()
            .ok_or_else(|| open_fault("cell", "not a remote cell".into()))?;
        let camera = camera_for(r, cameras)?;
        let robot = Robot::connect(
            &r.robot.address,
            r.robot.clock_var.clone(),
            r.timeouts.clone(),
        )?;
        let supply = SupplyUnit::open(can_connect(r)?, r.timeouts.clone())?;
        Ok(RemoteCell {
            info: CellInfo {
                name: cfg.name.clone(),
                kind: cfg.kind.as_str().into(),
                limits: cfg.limits.clone(),
                timing: cfg.timing.clone(),
            },
            robot: RefCell::new(robot),
            supply,
            camera,
            opened: Instant::now(),
            last_clock: std::cell::Cell::new(0.0),
            preheat_ms: None,
        })
    }

    fn supply(&mut self, cmd: Command, expected_s: f64) -> Result<(), CellFault> {
        self.supply.command(cmd, expected_s)
    }

    fn robot(&mut self, cmd: RobotCommand, expected_s: f64) -> Result<(), CellFault> {
        self.robot.get_mut().run(cmd, expected_s)
    }
}

fn range(part: &str, what: &str, v: Option<u32>) -> Result<u32, CellFault> {
    v.ok_or_else(|| open_fault(part, format!("{what} cannot be sent to the unit")))
}

impl Cell for RemoteCell {
    fn info(&self) -> &CellInfo {
        &self.info
    }

    fn clock_s(&self) -> f64 {
        let now = match self.robot.borrow_mut().clock_s() {
            None => self.opened.elapsed().as_secs_f64(),
            Some(Ok(t)) => t,
            Some(Err(_)) => self.last_clock.get(),
        };
        let now = now.max(self.last_clock.get());
        self.last_clock.set(now);
        now
    }

    fn feed(&mut self, length_mm: f64) -> Result<(), CellFault> {
        let um = range(
            "supply",
            &format!("a feed of {length_mm} mm"),
            can::mm_to_um(length_mm),
        )?;
        let t = self.info.timing.feed_s(length_mm);
        self.supply(Command::Feed { um }, t)
    }

    fn clamp(&mut self) -> Result<(), CellFault> {
        let t = self.info.timing.clamp_s;
        self.supply(Command::Clamp { closed: true }, t)
    }

    fn grip(&mut self) -> Result<(), CellFault> {
        let t = self.info.timing.grip_s;
        self.robot(RobotCommand::Grip, t)
    }

    fn preheat(&mut self, preheat_s: f64) -> Result<(), CellFault> {
        let preheat_ms = range(
            "lamp",
            &format!("a preheat of {preheat_s} s"),
            can::s_to_ms(preheat_s),
        )?;
        // The lamp goes on in `bend`, once the trajectory is on the
        // controller: see the module doc.
        self.preheat_ms = Some(preheat_ms);
        Ok(())
    }

    fn bend(&mut self, cmd: &BendCommand) -> Result<BendReport, CellFault> {
        let Some(preheat_ms) = self.preheat_ms.take() else {
            return Err(open_fault("lamp", "bend commanded before preheat".into()));
        };
        let heat_ms = range(
            "lamp",
            &format!("a heating of {} s", cmd.heating_s),
            can::s_to_ms(cmd.heating_s),
        )?;
        let move_s = self.info.timing.bend_s(cmd.bend.beta_deg, cmd.heating_s);
        self.robot.get_mut().load_bend(cmd, move_s)?;
        let cap_ms = (self.info.limits.max_lamp_on_s * 1000.0)
            .round()
            .min(u16::MAX as f64) as u16;
        let r = self
            .supply(
                Command::LampOn { preheat_ms, cap_ms },
                preheat_ms as f64 / 1000.0,
            )
            .and_then(|_| self.supply(Command::LampHeat { heat_ms }, 0.0))
            .and_then(|_| self.robot.get_mut().run_bend(move_s));
        match r {
            Ok(r) => Ok(BendReport {
                overheated: r.overheated,
                ambient_c: r.ambient_c,
            }),
            Err(e) => {
                // The lamp goes off at once, not only when the run gets to
                // its safe stop.
                let _ = self.supply.lamp_off();
                Err(e)
            }
        }
    }

    fn release(&mut self) -> Result<(), CellFault> {
        let t = self.info.timing.release_s;
        self.robot(RobotCommand::Release, t)
    }

    fn measure(&mut self) -> Result<Measurement, CellFault> {
        self.supply(Command::Cover { closed: true }, 0.0)?;
        let m = self.camera.measure();
        let opened = self.supply(Command::Cover { closed: false }, 0.0);
        let m = m?;
        opened?;
        Ok(m)
    }

    fn cut(&mut self) -> Result<(), CellFault> {
        let t = self.info.timing.cut_s;
        self.supply(Command::Cut, t)?;
        let t = self.info.timing.return_s;
        self.robot(RobotCommand::Home, t)
    }

    fn safe_stop(&mut self) {
        self.preheat_ms = None;
        // Best effort: if the unit cannot be reached, its own keep-alive
        // watchdog switches the lamp off.
        let _ = self.supply.lamp_off();
    }
}

/// What `planrun cell check` found on one part.
#[derive(Debug, Clone, PartialEq)]
pub struct PartCheck {
    pub part: &'static str,
    pub ok: bool,
    pub state: String,
}

/// Connects to each part of a remote cell and reads its state; moves
/// nothing and switches nothing on.
pub fn check(cfg: &CellFile, cameras: &Cameras) -> Vec<PartCheck> {
    let Some(r) = cfg.remote.as_ref() else {
        return vec![PartCheck {
            part: "cell",
            ok: false,
            state: "not a remote cell".into(),
        }];
    };
    vec![robot_check(r), supply_check(r), camera_check(r, cameras)]
}

/// The robot's state: position, last command, fault.
fn robot_check(r: &RemoteConfig) -> PartCheck {
    let robot = Robot::connect(
        &r.robot.address,
        r.robot.clock_var.clone(),
        r.timeouts.clone(),
    )
    .and_then(|mut rb| rb.state());
    match robot {
        Ok(s) => PartCheck {
            part: "robot",
            ok: s.fault == 0,
            state: format!(
                "{}: position {}, last command {}, fault {}{}",
                r.robot.address,
                s.position,
                s.done_seq,
                s.fault,
                if s.fault == 0 {
                    String::new()
                } else {
                    format!(" ({})", super::robot::fault_text(s.fault))
                }
            ),
        },
        Err(e) => PartCheck {
            part: "robot",
            ok: false,
            state: e.message,
        },
    }
}

/// The supply unit's state: lamp, clamp, cover, fault, feeds.
fn supply_check(r: &RemoteConfig) -> PartCheck {
    let supply = can_connect(r)
        .and_then(|c| SupplyUnit::open(c, r.timeouts.clone()))
        .and_then(|mut s| s.status().map(|st| (s.describe().to_string(), st)));
    match supply {
        Ok((d, s)) => PartCheck {
            part: "supply",
            ok: s.flags & can::FLAG_FAULT == 0,
            state: format!(
                "{d}: lamp {}, clamp {}, cover {}, fault {}, {} feeds",
                if s.lamp_on() { "ON" } else { "off" },
                if s.flags & can::FLAG_CLAMP != 0 {
                    "closed"
                } else {
                    "open"
                },
                if s.flags & can::FLAG_COVER != 0 {
                    "closed"
                } else {
                    "open"
                },
                s.fault,
                s.feeds
            ),
        },
        Err(e) => PartCheck {
            part: "supply",
            ok: false,
            state: e.message,
        },
    }
}

/// The measurement source's state.
fn camera_check(r: &RemoteConfig, cameras: &Cameras) -> PartCheck {
    match camera_for(r, cameras).and_then(|mut c| c.check()) {
        Ok(s) => PartCheck {
            part: "camera",
            ok: true,
            state: s,
        },
        Err(e) => PartCheck {
            part: "camera",
            ok: false,
            state: e.message,
        },
    }
}
