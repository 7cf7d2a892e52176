//! The nightly control design: its angles, replicates and EWMA chart.

use super::Validator;
use crate::plan::raw::*;
use crate::plan::*;

impl Validator<'_> {
    pub(super) fn control(&mut self, c: &RawControl) -> Option<Design> {
        let key = "design.control";
        let mut ok = true;
        for (i, b) in c.beta_deg.iter().enumerate() {
            if !self.finite(&format!("{key}.beta_deg[{i}]"), *b) || b.abs() < 3.0 {
                self.issue(
                    &format!("{key}.beta_deg"),
                    format!("{b}° is not a control angle (|β| ≥ 3°)"),
                );
                ok = false;
            }
        }
        if c.beta_deg.is_empty() {
            self.issue(
                &format!("{key}.beta_deg"),
                "is empty: give at least one angle",
            );
            ok = false;
        }
        let e = c.ewma.clone().unwrap_or(RawEwma {
            lambda: None,
            limit_sigma: None,
            tolerance_deg: None,
        });
        let tolerance = e.tolerance_deg.unwrap_or(0.5);
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            self.issue(&format!("{key}.ewma.tolerance_deg"), "cannot be negative");
            ok = false;
        }
        let lambda = e.lambda.unwrap_or(0.3);
        let limit = e.limit_sigma.unwrap_or(3.0);
        if !(lambda > 0.0 && lambda <= 1.0) {
            self.issue(
                &format!("{key}.ewma.lambda"),
                format!("must be in (0, 1] (got {lambda})"),
            );
            ok = false;
        }
        if !(limit.is_finite() && limit > 0.0) {
            self.issue(
                &format!("{key}.ewma.limit_sigma"),
                "must be greater than zero",
            );
            ok = false;
        }
        let replicates = c.replicates.unwrap_or(3);
        if replicates == 0 {
            self.issue(&format!("{key}.replicates"), "must be at least 1");
            ok = false;
        }
        if !ok {
            return None;
        }
        Some(Design::Control(ControlSpec {
            beta_deg: c.beta_deg.clone(),
            replicates,
            params: c.params.clone(),
            offsets: c.offsets.clone(),
            lambda,
            limit_sigma: limit,
            tolerance_deg: tolerance,
            recalibrate: c.recalibrate.clone(),
        }))
    }
}
