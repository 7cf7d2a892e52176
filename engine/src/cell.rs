//! The cell's ports: what the interpreter needs from a bending cell (feed,
//! clamp, grip, heat, bend, release, measure, cut), what a cell tells about
//! itself (limits, timing), and the port through which cycles are recorded.
//! Drivers implement [`Cell`]; the recording layer implements [`Recorder`].

use crate::kinematics::{Bend, HingeTrajectory};
use crate::record::CycleRecord;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A closed interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Interval {
    pub min: f64,
    pub max: f64,
}

impl Interval {
    pub fn contains(&self, x: f64) -> bool {
        x >= self.min && x <= self.max
    }
}

/// What the cell can safely do; plans are checked against these before the
/// first cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CellLimits {
    /// Longest the lamp may be on for one bend (preheat + heating), s.
    pub max_lamp_on_s: f64,
    pub beta_deg: Interval,
    pub alpha_deg: Interval,
    pub l_mm: Interval,
    pub length_mm: Interval,
}

impl Default for CellLimits {
    fn default() -> Self {
        CellLimits {
            max_lamp_on_s: 8.0,
            beta_deg: Interval {
                min: -90.0,
                max: 90.0,
            },
            alpha_deg: Interval {
                min: -45.0,
                max: 45.0,
            },
            l_mm: Interval {
                min: 20.0,
                max: 250.0,
            },
            length_mm: Interval {
                min: 40.0,
                max: 300.0,
            },
        }
    }
}

/// Durations of the standard cycle's motions, used by the simulated cell's
/// clock and by the dry run's time estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Timing {
    pub feed_speed_mm_s: f64,
    pub clamp_s: f64,
    pub grip_s: f64,
    /// Angular speed of the hinge motion, deg/s.
    pub bend_speed_deg_s: f64,
    pub release_s: f64,
    pub measure_s: f64,
    pub cut_s: f64,
    /// Robot back to its start pose, cover opened.
    pub return_s: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            feed_speed_mm_s: 100.0,
            clamp_s: 0.5,
            grip_s: 1.0,
            bend_speed_deg_s: 30.0,
            release_s: 0.5,
            measure_s: 1.5,
            cut_s: 1.0,
            return_s: 2.0,
        }
    }
}

impl Timing {
    pub fn feed_s(&self, length_mm: f64) -> f64 {
        length_mm / self.feed_speed_mm_s
    }

    /// The bending motion; heating runs during it, and a heating time longer
    /// than the motion stretches the motion to match.
    pub fn bend_s(&self, beta_cmd_deg: f64, heating_s: f64) -> f64 {
        (beta_cmd_deg.abs() / self.bend_speed_deg_s).max(heating_s)
    }

    /// One whole standard cycle.
    pub fn cycle_s(
        &self,
        length_mm: f64,
        preheat_s: f64,
        heating_s: f64,
        beta_cmd_deg: f64,
    ) -> f64 {
        self.feed_s(length_mm)
            + self.clamp_s
            + self.grip_s
            + preheat_s
            + self.bend_s(beta_cmd_deg, heating_s)
            + self.release_s
            + self.measure_s
            + self.cut_s
            + self.return_s
    }
}

/// What a cell says about itself.
#[derive(Debug, Clone, PartialEq)]
pub struct CellInfo {
    /// Name from the cell file, recorded with every cycle.
    pub name: String,
    /// `sim`, `real`, ...
    pub kind: String,
    pub limits: CellLimits,
    pub timing: Timing,
}

/// The cell refused or failed a step. The interpreter records it and applies
/// the plan's fault policy; it never panics on one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{part}: {message}")]
pub struct CellFault {
    /// Which part faulted (`robot`, `supply`, `lamp`, `camera`, ...).
    pub part: String,
    pub message: String,
}

/// What the bend step reports beyond success.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BendReport {
    /// The cell judged the dose high enough to damage the matrix.
    pub overheated: bool,
    /// Ambient temperature, if the cell has a sensor (the simulated one does).
    pub ambient_c: Option<f64>,
}

/// Result of measuring one specimen.
#[derive(Debug, Clone, PartialEq)]
pub enum Measurement {
    Measured {
        l_mm: f64,
        alpha_deg: f64,
        beta_deg: f64,
    },
    /// The measurement could not give a reliable result (no bend found, too
    /// few points, ...): never a confident wrong number.
    Failed { reason: String },
}

/// The commanded bend of one cycle, with the gripper's path.
#[derive(Debug, Clone, PartialEq)]
pub struct BendCommand {
    pub bend: Bend,
    pub heating_s: f64,
    pub trajectory: HingeTrajectory,
}

/// A bending cell. Each method blocks until the step is done (or faulted).
/// Times are the cell's: [`Cell::clock_s`] is seconds since the cell was
/// opened, on the simulated clock for a simulated cell.
pub trait Cell {
    fn info(&self) -> &CellInfo;
    fn clock_s(&self) -> f64;
    /// Feed a fresh strip of `length_mm` beyond the clamp edge.
    fn feed(&mut self, length_mm: f64) -> Result<(), CellFault>;
    fn clamp(&mut self) -> Result<(), CellFault>;
    /// The robot grips the free end.
    fn grip(&mut self) -> Result<(), CellFault>;
    /// Lamp on for `preheat_s` before the robot moves.
    fn preheat(&mut self, preheat_s: f64) -> Result<(), CellFault>;
    /// Move along the hinge trajectory with the lamp on for `heating_s` more.
    fn bend(&mut self, cmd: &BendCommand) -> Result<BendReport, CellFault>;
    fn release(&mut self) -> Result<(), CellFault>;
    fn measure(&mut self) -> Result<Measurement, CellFault>;
    fn cut(&mut self) -> Result<(), CellFault>;
    /// Bring the cell to a safe state (lamp off, robot stopped). Called after
    /// every fault and at the end of a run; must be safe to call at any time.
    fn safe_stop(&mut self);
}

/// Where the interpreter sends each cycle as it ends.
pub trait Recorder {
    fn record(&mut self, cycle: &CycleRecord) -> Result<(), RecordError>;

    /// A cycle reached `phase` (`Heating`: the lamp is about to go on), so
    /// that after a crash the journal says which specimens were heated.
    /// Recorders that cannot crash ignore it.
    fn progress(
        &mut self,
        _seq: u32,
        _point: &crate::design::CyclePoint,
        _phase: crate::record::Phase,
    ) -> Result<(), RecordError> {
        Ok(())
    }
}

/// The recorder could not keep a cycle: the run must stop, since going on
/// would lose specimens.
#[derive(Debug, thiserror::Error)]
#[error("recording failed: {0}")]
pub struct RecordError(pub String);

/// A recorder that keeps cycles in memory (tests, simulations).
impl Recorder for Vec<CycleRecord> {
    fn record(&mut self, cycle: &CycleRecord) -> Result<(), RecordError> {
        self.push(cycle.clone());
        Ok(())
    }
}
