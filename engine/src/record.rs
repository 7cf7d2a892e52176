//! One cycle's record: what was commanded, what was measured, and how the cycle
//! ended. The journal, the tables and the fits all read this one type. The
//! point a design asks for ([`CyclePoint`]) lives here too, since a record is
//! made from one and the recording port reports progress on one.

use serde::{Deserialize, Serialize};

/// The parameters of one cycle as the design asks for them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CyclePoint {
    pub point: u32,
    pub replicate: u32,
    pub preheat_s: f64,
    pub heating_s: f64,
    pub beta_target_deg: f64,
    /// β to command: the target, or the target corrected by an offset table.
    pub beta_cmd_deg: f64,
}

/// How a cycle ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CycleStatus {
    /// Bent, measured and cut.
    Ok,
    /// Measured, but the dose was high enough to damage the matrix.
    Overheated,
    /// Bent and cut, but the measurement gave no reliable result.
    MeasurementFailed,
    /// The cell faulted during the cycle.
    Fault,
    /// Heated but never measured: the run stopped (a crash, power loss)
    /// during the cycle. The specimen is never heated again.
    Scrap,
}

impl CycleStatus {
    pub fn as_str(&self) -> &'static str {
        match self {
            CycleStatus::Ok => "ok",
            CycleStatus::Overheated => "overheated",
            CycleStatus::MeasurementFailed => "measurement_failed",
            CycleStatus::Fault => "fault",
            CycleStatus::Scrap => "scrap",
        }
    }

    /// Whether the cycle produced a measured β.
    pub fn measured(&self) -> bool {
        matches!(self, CycleStatus::Ok | CycleStatus::Overheated)
    }
}

/// The last phase of the cycle that completed.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Started,
    Fed,
    Clamped,
    Gripped,
    /// The lamp is about to go on: from here the specimen counts as heated.
    Heating,
    Preheated,
    Bent,
    Released,
    Measured,
    Cut,
}

impl Phase {
    pub fn as_str(&self) -> &'static str {
        match self {
            Phase::Started => "started",
            Phase::Heating => "heating",
            Phase::Fed => "fed",
            Phase::Clamped => "clamped",
            Phase::Gripped => "gripped",
            Phase::Preheated => "preheated",
            Phase::Bent => "bent",
            Phase::Released => "released",
            Phase::Measured => "measured",
            Phase::Cut => "cut",
        }
    }
}

/// One cycle, one specimen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CycleRecord {
    /// 0-based position in the run.
    pub seq: u32,
    /// Index of the design point (distinct parameter combination).
    pub point: u32,
    /// 0-based replicate of that point.
    pub replicate: u32,
    /// Seconds on the cell's clock since the run began.
    pub started_s: f64,
    pub ended_s: f64,
    pub preheat_s: f64,
    pub heating_s: f64,
    pub length_mm: f64,
    pub l_mm: f64,
    pub alpha_deg: f64,
    pub beta_target_deg: f64,
    /// β sent to the cell (target plus any offset correction).
    pub beta_cmd_deg: f64,
    pub measured_l_mm: Option<f64>,
    pub measured_alpha_deg: Option<f64>,
    pub measured_beta_deg: Option<f64>,
    /// The standard errors the measurement stated for α and β (none where
    /// it states none; journals before they were kept have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measured_alpha_sd_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measured_beta_sd_deg: Option<f64>,
    /// measured β − target β.
    pub beta_error_deg: Option<f64>,
    pub ambient_c: Option<f64>,
    pub status: CycleStatus,
    pub phase: Phase,
    pub reason: Option<String>,
    /// This failed cycle's point was run again (the fault policy's retries).
    #[serde(default)]
    pub retried: bool,
}

impl CycleRecord {
    /// A cycle about to start: what is commanded, nothing measured yet.
    pub fn commanded(
        seq: u32,
        p: &CyclePoint,
        length_mm: f64,
        l_mm: f64,
        alpha_deg: f64,
        started_s: f64,
    ) -> Self {
        CycleRecord {
            seq,
            point: p.point,
            replicate: p.replicate,
            started_s,
            ended_s: started_s,
            preheat_s: p.preheat_s,
            heating_s: p.heating_s,
            length_mm,
            l_mm,
            alpha_deg,
            beta_target_deg: p.beta_target_deg,
            beta_cmd_deg: p.beta_cmd_deg,
            measured_l_mm: None,
            measured_alpha_deg: None,
            measured_beta_deg: None,
            measured_alpha_sd_deg: None,
            measured_beta_sd_deg: None,
            beta_error_deg: None,
            ambient_c: None,
            status: CycleStatus::Ok,
            phase: Phase::Started,
            reason: None,
            retried: false,
        }
    }

    /// The value of a factor in this cycle.
    pub fn factor(&self, f: crate::plan::Factor) -> f64 {
        use crate::plan::Factor;
        match f {
            Factor::PreheatS => self.preheat_s,
            Factor::HeatingS => self.heating_s,
            Factor::BetaDeg => self.beta_target_deg,
        }
    }
}
