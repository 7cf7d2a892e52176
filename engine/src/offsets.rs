//! Offset tables: the correction added to a target β so that the bend lands
//! on target despite springback. This is the file's model and its
//! interpolation; the search that builds a table is
//! [`crate::design::offset::OffsetSearch`].
//!
//! Between fulcrums the correction is interpolated linearly, sides (β < 0,
//! β > 0) separately, proportional to the angle outside them and zero at 0°.

use serde::{Deserialize, Serialize};

/// One fulcrum of a table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Fulcrum {
    pub target_deg: f64,
    /// Added to the target to give the command.
    pub correction_deg: f64,
    /// Specimens bent at this fulcrum.
    pub specimens: usize,
    /// Standard error of the correction, degrees (NaN, written as null in
    /// JSON, when no observation fixes the gain).
    #[serde(deserialize_with = "crate::serde_nan::number")]
    #[schemars(with = "crate::serde_nan::NumberOrNull")]
    pub se_deg: f64,
    /// Mean error (measured − target) commanded uncorrected.
    pub error_before_deg: Option<f64>,
    /// Mean error in the last validation round.
    pub error_after_deg: Option<f64>,
}

/// An offset table, as written to the offset-table file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OffsetTable {
    pub version: u32,
    pub material: String,
    /// The run that built it.
    pub run_id: String,
    pub created_at: String,
    /// The heating times it was built at (with `params:`, those of its
    /// first fulcrum; the others follow the parameter-file).
    pub preheat_s: f64,
    pub heating_s: f64,
    /// Why it was built (the plan that built it, a recalibration, ...).
    #[serde(default)]
    pub reason: Option<String>,
    /// Sorted by target.
    pub fulcrums: Vec<Fulcrum>,
}

impl OffsetTable {
    /// The correction for `target_deg`: interpolated between the fulcrums on
    /// its side, proportional to the angle outside them (and zero at 0°).
    pub fn correction(&self, target_deg: f64) -> f64 {
        correction(
            &self
                .fulcrums
                .iter()
                .map(|f| (f.target_deg, f.correction_deg))
                .collect::<Vec<_>>(),
            target_deg,
        )
    }

    pub fn command(&self, target_deg: f64) -> f64 {
        target_deg + self.correction(target_deg)
    }

    pub fn parse(text: &str) -> Result<Self, crate::yaml::YamlError> {
        crate::yaml::from_str(text)
    }

    pub fn to_yaml(&self) -> String {
        let body = crate::yaml::to_string(self).expect("an offset table always serialises");
        format!(
            "# planrun offset table: correction added to each target β; written by planrun, do not edit by hand\n{body}"
        )
    }
}

/// Correction at `t` from (target, correction) pairs.
pub fn correction(points: &[(f64, f64)], t: f64) -> f64 {
    if t == 0.0 {
        return 0.0;
    }
    let mut side: Vec<(f64, f64)> = points
        .iter()
        .cloned()
        .filter(|(f, _)| f.signum() == t.signum() && *f != 0.0)
        .collect();
    if side.is_empty() {
        return 0.0;
    }
    side.sort_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
    let a = t.abs();
    let first = side[0];
    let last = side[side.len() - 1];
    if a <= first.0.abs() {
        return first.1 * a / first.0.abs();
    }
    if a >= last.0.abs() {
        return last.1 * a / last.0.abs();
    }
    for w in side.windows(2) {
        let (x0, x1) = (w[0].0.abs(), w[1].0.abs());
        if a <= x1 {
            let u = (a - x0) / (x1 - x0);
            return w[0].1 + u * (w[1].1 - w[0].1);
        }
    }
    last.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correction_interpolates_per_side_and_scales_outside() {
        let pts = [(-60.0, -3.0), (-30.0, -1.2), (30.0, 1.0), (60.0, 2.5)];
        assert_eq!(correction(&pts, 0.0), 0.0);
        assert!((correction(&pts, -45.0) + 2.1).abs() < 1e-12);
        assert!((correction(&pts, 45.0) - 1.75).abs() < 1e-12);
        assert!(
            (correction(&pts, -15.0) + 0.6).abs() < 1e-12,
            "proportional towards 0"
        );
        assert!(
            (correction(&pts, -70.0) + 3.5).abs() < 1e-12,
            "proportional beyond"
        );
        assert_eq!(
            correction(&[(30.0, 1.0)], -20.0),
            0.0,
            "no fulcrum on that side"
        );
    }
}
