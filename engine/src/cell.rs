//! The cell's ports: what the interpreter needs from a bending cell (feed,
//! clamp, grip, heat, bend, release, measure, cut), what a cell tells about
//! itself (limits, timing), and the port through which cycles are recorded.
//! Drivers implement [`Cell`]; the recording layer implements [`Recorder`].

pub use crate::limits::{CellLimits, Interval, Tape, Timing};

use crate::kinematics::{Bend, HingeTrajectory};
use crate::record::{CyclePoint, CycleRecord, Phase};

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
        /// The standard errors the measurement states for α and β, where it
        /// states them (the stereo pipeline's `alpha_sd_deg` and
        /// `beta_sd_deg`; the ideal model's noise).
        alpha_sd_deg: Option<f64>,
        beta_sd_deg: Option<f64>,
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
        _point: &CyclePoint,
        _phase: Phase,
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
