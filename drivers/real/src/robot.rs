//! The robot driver: commands the KRL program krl/planrun_bend.src through
//! its global variables (krl/planrun_bend.dat) over KukaVarProxy. The driver
//! writes a command's inputs (for a bend: the hinge trajectory's poses in
//! `PR_PTS[1..PR_N]`, the bend, the motion's duration), then the command code
//! and, last, a new sequence number `PR_SEQ`; the program runs the command
//! and writes `PR_FAULT` and then `PR_DONE = PR_SEQ`. Every wait has a
//! deadline; after any error the connection is dropped and opened anew, so a
//! reply that comes late is never read as the answer to a later request.

use super::kvp::{KvpClient, KvpError};
use engine::cell::{BendCommand, CellFault};
use nalgebra::Isometry3;
use sim::cellfile::RemoteTimeouts;
use std::time::{Duration, Instant};

/// The program's variables (krl/planrun_bend.dat).
pub mod vars {
    pub const CMD: &str = "PR_CMD";
    pub const SEQ: &str = "PR_SEQ";
    pub const DONE: &str = "PR_DONE";
    pub const FAULT: &str = "PR_FAULT";
    pub const MSG: &str = "PR_MSG[]";
    pub const N: &str = "PR_N";
    pub const L: &str = "PR_L";
    pub const ALPHA: &str = "PR_ALPHA";
    pub const BETA: &str = "PR_BETA";
    pub const MOVE_S: &str = "PR_MOVE_S";
    pub const OVERHEAT: &str = "PR_OVERHEAT";
    pub const HAS_AMBIENT: &str = "PR_HAS_AMB";
    pub const AMBIENT: &str = "PR_AMBIENT";
    pub const ABORT: &str = "PR_ABORT";
    /// The robot's actual Cartesian position (a system variable).
    pub const POS_ACT: &str = "$POS_ACT";
    pub fn pt(i: usize) -> String {
        format!("PR_PTS[{i}]")
    }
}

/// Size of the program's `PR_PTS` array.
pub const MAX_POINTS: usize = 40;

/// The program's command codes (`PR_CMD`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotCommand {
    Grip = 1,
    Bend = 2,
    Release = 3,
    Home = 4,
}

impl RobotCommand {
    pub fn from_code(c: i64) -> Option<RobotCommand> {
        Some(match c {
            1 => RobotCommand::Grip,
            2 => RobotCommand::Bend,
            3 => RobotCommand::Release,
            4 => RobotCommand::Home,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            RobotCommand::Grip => "grip",
            RobotCommand::Bend => "bend",
            RobotCommand::Release => "release",
            RobotCommand::Home => "home",
        }
    }
}

/// `PR_FAULT` codes.
pub fn fault_text(code: i64) -> &'static str {
    match code {
        1 => "motion stopped",
        2 => "trajectory refused (unreachable or malformed)",
        3 => "command not allowed now",
        4 => "gripper did not close or open",
        5 => "aborted by the driver",
        _ => "unknown fault code",
    }
}

/// A pose as KRL's FRAME aggregate: X, Y, Z in mm, A, B, C in degrees
/// (rotations about z, then y, then x). Numbers are written so that they
/// read back to the same `f64`.
pub fn frame_text(p: &Isometry3<f64>) -> String {
    let t = p.translation.vector;
    let (roll, pitch, yaw) = p.rotation.euler_angles();
    // `+ 0.0` writes -0 as 0.
    let [x, y, z, a, b, c] = [
        t.x,
        t.y,
        t.z,
        yaw.to_degrees(),
        pitch.to_degrees(),
        roll.to_degrees(),
    ]
    .map(|v| v + 0.0);
    format!("{{X {x}, Y {y}, Z {z}, A {a}, B {b}, C {c}}}")
}

/// Reads a FRAME/POS/E6POS aggregate's X, Y, Z, A, B, C (others ignored).
pub fn parse_frame(s: &str) -> Option<Isometry3<f64>> {
    let inner = s.trim().strip_prefix('{')?.strip_suffix('}')?;
    // `{E6POS: X 1, ...}`: the type name is optional.
    let inner = match inner.split_once(':') {
        Some((_, rest)) => rest,
        None => inner,
    };
    let mut v = [None; 6];
    for field in inner.split(',') {
        let mut it = field.split_whitespace();
        let (Some(k), Some(x), None) = (it.next(), it.next(), it.next()) else {
            return None;
        };
        let x: f64 = x.parse().ok()?;
        let i = ["X", "Y", "Z", "A", "B", "C"].iter().position(|n| *n == k);
        if let Some(i) = i {
            v[i] = Some(x);
        }
    }
    let [x, y, z, a, b, c] = v.map(|x| x.unwrap_or(0.0));
    if v[..3].iter().any(|x| x.is_none()) {
        return None;
    }
    Some(Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::from_euler_angles(c.to_radians(), b.to_radians(), a.to_radians()),
    ))
}

/// KRL's REAL/INT/BOOL as text.
pub fn parse_real(s: &str) -> Option<f64> {
    s.trim().parse().ok().filter(|x: &f64| x.is_finite())
}

pub fn parse_int(s: &str) -> Option<i64> {
    s.trim().parse().ok()
}

pub fn parse_bool(s: &str) -> Option<bool> {
    match s.trim() {
        "TRUE" => Some(true),
        "FALSE" => Some(false),
        _ => None,
    }
}

pub fn bool_text(b: bool) -> &'static str {
    if b { "TRUE" } else { "FALSE" }
}

/// What a bend reports beyond success.
#[derive(Debug, Clone, PartialEq)]
pub struct BendResult {
    pub overheated: bool,
    pub ambient_c: Option<f64>,
}

/// The robot's state, as `planrun cell check` reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    pub position: String,
    pub done_seq: i64,
    pub fault: i64,
}

pub struct Robot {
    addr: String,
    timeouts: RemoteTimeouts,
    client: Option<KvpClient>,
    seq: i64,
    clock_var: Option<String>,
}

fn fault(message: impl Into<String>) -> CellFault {
    CellFault {
        part: "robot".into(),
        message: message.into(),
    }
}

impl Robot {
    /// Connects and takes up the program's sequence numbering.
    pub fn connect(
        addr: &str,
        clock_var: Option<String>,
        timeouts: RemoteTimeouts,
    ) -> Result<Robot, CellFault> {
        let mut r = Robot {
            addr: addr.to_string(),
            timeouts,
            client: None,
            seq: 0,
            clock_var,
        };
        r.seq = r.read_int(vars::DONE)?;
        Ok(r)
    }

    fn client(&mut self) -> Result<&mut KvpClient, CellFault> {
        if self.client.is_none() {
            let t = Duration::from_secs_f64(self.timeouts.connect_s);
            let c = KvpClient::connect_with(&self.addr, t, self.reply_timeout())
                .map_err(|e| fault(format!("cannot connect to {}: {e}", self.addr)))?;
            self.client = Some(c);
        }
        Ok(self.client.as_mut().expect("just connected"))
    }

    fn reply_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeouts.reply_s)
    }

    fn call<T>(
        &mut self,
        f: impl FnOnce(&mut KvpClient) -> Result<T, KvpError>,
    ) -> Result<T, CellFault> {
        let addr = self.addr.clone();
        let c = self.client()?;
        match f(c) {
            Ok(v) => Ok(v),
            Err(e) => {
                // The stream may hold a late reply: never read it as an answer.
                self.client = None;
                Err(fault(format!("{addr}: {e}")))
            }
        }
    }

    pub fn read(&mut self, name: &str) -> Result<String, CellFault> {
        self.call(|c| c.read(name))
    }

    pub fn write(&mut self, name: &str, value: &str) -> Result<(), CellFault> {
        self.call(|c| c.write(name, value)).map(|_| ())
    }

    fn read_int(&mut self, name: &str) -> Result<i64, CellFault> {
        let v = self.read(name)?;
        parse_int(&v).ok_or_else(|| fault(format!("{name} is `{v}`, not an INT")))
    }

    fn read_bool(&mut self, name: &str) -> Result<bool, CellFault> {
        let v = self.read(name)?;
        parse_bool(&v).ok_or_else(|| fault(format!("{name} is `{v}`, not a BOOL")))
    }

    /// The cell's clock from the controller's clock variable, if the cell
    /// file names one.
    pub fn clock_s(&mut self) -> Option<Result<f64, CellFault>> {
        let var = self.clock_var.clone()?;
        Some(self.read(&var).and_then(|v| {
            parse_real(&v).ok_or_else(|| fault(format!("{var} is `{v}`, not a REAL")))
        }))
    }

    /// Runs one command and waits for the program to report it done, at
    /// most `expected_s` plus the cell file's motion margin.
    pub fn run(&mut self, cmd: RobotCommand, expected_s: f64) -> Result<(), CellFault> {
        let r = self.run_inner(cmd, expected_s);
        if r.is_err() && self.client.is_none() {
            // The connection failed mid-command: the robot may be moving.
            self.abort();
        }
        r
    }

    fn run_inner(&mut self, cmd: RobotCommand, expected_s: f64) -> Result<(), CellFault> {
        let seq = self.seq + 1;
        self.write(vars::CMD, &(cmd as i64).to_string())?;
        // The sequence number goes last: the program starts when it changes.
        // Counted as sent even if the write's reply is lost, so that a late
        // completion of it is never taken for the next command's.
        self.seq = seq;
        self.write(vars::SEQ, &seq.to_string())?;
        let deadline = Instant::now()
            + Duration::from_secs_f64(expected_s.max(0.0) + self.timeouts.motion_margin_s);
        let mut pause = Duration::from_millis(1);
        loop {
            let done = self.read_int(vars::DONE)?;
            if done == seq {
                break;
            }
            if Instant::now() >= deadline {
                self.client = None;
                return Err(fault(format!(
                    "{} not done within {:.1} s",
                    cmd.name(),
                    expected_s + self.timeouts.motion_margin_s
                )));
            }
            std::thread::sleep(pause);
            pause = (pause * 2).min(Duration::from_millis(20));
        }
        let code = self.read_int(vars::FAULT)?;
        if code != 0 {
            let msg = self
                .read(vars::MSG)
                .ok()
                .map(|m| m.trim().trim_matches('"').trim().to_string())
                .filter(|m| !m.is_empty())
                .unwrap_or_else(|| fault_text(code).to_string());
            return Err(fault(format!("{} fault {code}: {msg}", cmd.name())));
        }
        Ok(())
    }

    /// Writes a bend's inputs (the hinge trajectory, the bend, the motion's
    /// duration) without starting it: the upload happens before the lamp
    /// goes on, so its time never adds to the heating.
    pub fn load_bend(&mut self, cmd: &BendCommand, move_s: f64) -> Result<(), CellFault> {
        let poses = &cmd.trajectory.poses;
        if poses.len() < 2 || poses.len() > MAX_POINTS {
            return Err(fault(format!(
                "a trajectory of {} poses (the program takes 2 to {MAX_POINTS})",
                poses.len()
            )));
        }
        for (i, p) in poses.iter().enumerate() {
            self.write(&vars::pt(i + 1), &frame_text(p))?;
        }
        self.write(vars::N, &poses.len().to_string())?;
        self.write(vars::L, &cmd.bend.l_mm.to_string())?;
        self.write(vars::ALPHA, &cmd.bend.alpha_deg.to_string())?;
        self.write(vars::BETA, &cmd.bend.beta_deg.to_string())?;
        self.write(vars::MOVE_S, &move_s.to_string())
    }

    /// Runs the loaded bend and reads what it reports.
    pub fn run_bend(&mut self, move_s: f64) -> Result<BendResult, CellFault> {
        self.run(RobotCommand::Bend, move_s)?;
        let overheated = self.read_bool(vars::OVERHEAT)?;
        let ambient_c = if self.read_bool(vars::HAS_AMBIENT)? {
            let v = self.read(vars::AMBIENT)?;
            Some(parse_real(&v).ok_or_else(|| fault(format!("PR_AMBIENT is `{v}`")))?)
        } else {
            None
        };
        Ok(BendResult {
            overheated,
            ambient_c,
        })
    }

    /// Asks the program to stop the current motion (best effort: the robot
    /// may be the part that stopped answering).
    pub fn abort(&mut self) {
        self.client = None;
        let keep = self.timeouts.clone();
        self.timeouts.connect_s = self.timeouts.connect_s.min(0.5);
        let _ = self.write(vars::ABORT, "TRUE");
        self.timeouts = keep;
        self.client = None;
    }

    pub fn state(&mut self) -> Result<RobotState, CellFault> {
        Ok(RobotState {
            position: self.read(vars::POS_ACT)?,
            done_seq: self.read_int(vars::DONE)?,
            fault: self.read_int(vars::FAULT)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::kinematics::{Bend, HingeTrajectory};

    #[test]
    fn poses_read_back_from_their_krl_frames() {
        let b = Bend {
            l_mm: 60.0,
            alpha_deg: 10.0,
            beta_deg: -45.0,
        };
        let t = HingeTrajectory::standard(&b, 120.0, 10.0);
        for p in &t.poses {
            let text = frame_text(p);
            let q = parse_frame(&text).unwrap();
            assert!(
                (q.translation.vector - p.translation.vector).norm() < 1e-9,
                "{text}"
            );
            assert!(q.rotation.angle_to(&p.rotation) < 1e-9, "{text}");
        }
        let first = frame_text(&t.poses[0]);
        assert_eq!(first, "{X 110, Y 0, Z 0, A 0, B 0, C 0}");
        assert!(parse_frame("{E6POS: X 1, Y 2, Z 3, A 0, B 0, C 0, S 6, T 27, E1 0}").is_some());
        assert!(parse_frame("{X 1, Y 2}").is_none());
        assert!(parse_frame("X 1, Y 2, Z 3").is_none());
    }

    #[test]
    fn krl_scalars_parse_strictly() {
        assert_eq!(parse_real(" 2.5 "), Some(2.5));
        assert_eq!(parse_real("nan"), None);
        assert_eq!(parse_int("12"), Some(12));
        assert_eq!(parse_int("1.5"), None);
        assert_eq!(parse_bool("TRUE"), Some(true));
        assert_eq!(parse_bool("true"), None);
    }
}
