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
            false_alarm_rate: None,
            limit_sigma: None,
            tolerance_deg: None,
        });
        let tolerance = e.tolerance_deg.unwrap_or(0.5);
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            self.issue(&format!("{key}.ewma.tolerance_deg"), "cannot be negative");
            ok = false;
        }
        let lambda = e.lambda.unwrap_or(0.3);
        let rate = e.false_alarm_rate.unwrap_or(0.01);
        if !(lambda > 0.0 && lambda <= 1.0) {
            self.issue(
                &format!("{key}.ewma.lambda"),
                format!("must be in (0, 1] (got {lambda})"),
            );
            ok = false;
        }
        if !(rate > 0.0 && rate <= 0.2) {
            self.issue(
                &format!("{key}.ewma.false_alarm_rate"),
                format!("must be in (0, 0.2] (got {rate}): the chance that a night on an unchanged cell signals, e.g. 0.01"),
            );
            ok = false;
        }
        if e.limit_sigma.is_some() {
            self.issue(
                &format!("{key}.ewma.limit_sigma"),
                "is replaced by `false_alarm_rate` (the chance that a night on an unchanged cell signals, e.g. 0.01; the limits are set from it): remove `limit_sigma`",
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
            false_alarm_rate: rate,
            tolerance_deg: tolerance,
            recalibrate: c.recalibrate.clone(),
        }))
    }
}
