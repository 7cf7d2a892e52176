//! What a cell can safely do and how long its motions take: the limits a
//! plan is checked against and the timing of the dry run's estimate. Plain
//! data at the bottom of the engine, so the plan's checks need no ports.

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

/// The tape a cell is loaded with, its cross-section in mm: what a CAD
/// shape's width must match and exported preforms have.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Tape {
    /// Default 30 (the source paper's UD tape).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub width_mm: f64,
    /// Default 0.25.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub thickness_mm: f64,
}

impl Default for Tape {
    fn default() -> Self {
        Tape {
            width_mm: 30.0,
            thickness_mm: 0.25,
        }
    }
}
