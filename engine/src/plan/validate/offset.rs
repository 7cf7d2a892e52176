//! The offset-table design: its fulcrums (given, or a range and budget for
//! the engine to place them), the validation rounds and the rule.

use super::Validator;
use crate::plan::raw::*;
use crate::plan::*;

const KEY: &str = "design.offset_table";

impl Validator<'_> {
    pub(super) fn offset(&mut self, o: &RawOffsetTable) -> Option<OffsetSpec> {
        let key = KEY;
        let choice = match (&o.fulcrums_deg, &o.fulcrums) {
            (Some(_), Some(_)) | (None, None) => {
                self.issue(key, "give either `fulcrums_deg` (the angles) or `fulcrums` (a range and a budget for the engine to place them)");
                return None;
            }
            (Some(_), None) => None,
            (None, Some(c)) => Some(self.fulcrum_choice(c)?),
        };
        let fulcrums = match &choice {
            Some(c) => c.pilot(),
            None => o.fulcrums_deg.clone().unwrap_or_default(),
        };
        let (sorted, mut ok) = self.fulcrums(&fulcrums)?;
        let replicates = o.replicates.unwrap_or(3);
        if replicates == 0 {
            self.issue(&format!("{key}.replicates"), "must be at least 1");
            ok = false;
        }
        let v = o.validation.clone().unwrap_or(RawValidation {
            replicates: None,
            rounds: None,
            damping: None,
            tolerance_deg: None,
            midpoints: None,
        });
        ok &= self.validation(&v);
        let rule = self.rule(o, &mut ok);
        if let Some(w) = &o.write
            && w.trim().is_empty()
        {
            self.issue(&format!("{key}.write"), "must be a file path");
            ok = false;
        }
        let spec = OffsetSpec {
            fulcrums_deg: sorted,
            replicates,
            rule,
            validation_replicates: v.replicates.unwrap_or(3),
            rounds: v.rounds.unwrap_or(3),
            damping: v.damping.unwrap_or(1.0),
            tolerance_deg: v.tolerance_deg.unwrap_or(0.3),
            midpoints: v.midpoints.unwrap_or(true),
            write: o.write.clone(),
            choose: choice,
            params: o.params.clone(),
        };
        if let Some(c) = &spec.choose
            && spec.base_cycles() > c.budget
        {
            self.issue(
                &format!("{key}.fulcrums.budget"),
                format!(
                    "{} specimens cannot cover the pilot fulcrums and their validation ({} needed)",
                    c.budget,
                    spec.base_cycles()
                ),
            );
            ok = false;
        }
        ok.then_some(spec)
    }

    /// The range and budget within which the engine places the fulcrums.
    fn fulcrum_choice(&mut self, c: &RawFulcrumChoice) -> Option<FulcrumChoice> {
        let range = match c.range_deg.as_slice() {
            [lo, hi]
                if lo.is_finite() && hi.is_finite() && lo < hi && (*lo <= -10.0 || *hi >= 10.0) =>
            {
                [*lo, *hi]
            }
            _ => {
                self.issue(
                    &format!("{KEY}.fulcrums.range_deg"),
                    "must be [from, to] with from < to, reaching |β| ≥ 10°",
                );
                return None;
            }
        };
        let cost = c.cost_per_specimen_deg.unwrap_or(0.01);
        if !(cost.is_finite() && cost >= 0.0) {
            self.issue(
                &format!("{KEY}.fulcrums.cost_per_specimen_deg"),
                "cannot be negative",
            );
            return None;
        }
        Some(FulcrumChoice {
            range_deg: range,
            budget: c.budget as usize,
            cost_per_specimen_deg: cost,
        })
    }

    /// The first fulcrums, sorted, and whether each is a bend worth
    /// correcting; `None` when there are none.
    fn fulcrums(&mut self, fulcrums: &[f64]) -> Option<(Vec<f64>, bool)> {
        if fulcrums.is_empty() {
            self.issue(
                &format!("{KEY}.fulcrums_deg"),
                "is empty: give at least one angle",
            );
            return None;
        }
        let mut ok = true;
        let mut sorted = fulcrums.to_vec();
        sorted.sort_by(f64::total_cmp);
        for (i, t) in fulcrums.iter().enumerate() {
            let p = format!("{KEY}.fulcrums_deg[{i}]");
            if !self.finite(&p, *t) {
                ok = false;
            } else if t.abs() < 3.0 {
                self.issue(
                    &format!("{KEY}.fulcrums_deg"),
                    format!("{t}° is too small a bend to correct (|β| ≥ 3°)"),
                );
                ok = false;
            }
        }
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            self.issue(&format!("{KEY}.fulcrums_deg"), "lists an angle twice");
            ok = false;
        }
        Some((sorted, ok))
    }

    /// The validation rounds' settings; false when one is out of range.
    fn validation(&mut self, v: &RawValidation) -> bool {
        let mut ok = true;
        let damping = v.damping.unwrap_or(1.0);
        if !(damping > 0.0 && damping <= 1.0) {
            self.issue(
                &format!("{KEY}.validation.damping"),
                format!("must be in (0, 1] (got {damping})"),
            );
            ok = false;
        }
        for (k, x) in [("replicates", v.replicates), ("rounds", v.rounds)] {
            if x == Some(0) {
                self.issue(&format!("{KEY}.validation.{k}"), "must be at least 1");
                ok = false;
            }
        }
        let tolerance = v.tolerance_deg.unwrap_or(0.3);
        if !(tolerance.is_finite() && tolerance > 0.0) {
            self.issue(
                &format!("{KEY}.validation.tolerance_deg"),
                "must be greater than zero",
            );
            ok = false;
        }
        ok
    }

    fn rule(&mut self, o: &RawOffsetTable, ok: &mut bool) -> Rule {
        match (o.rule.unwrap_or(RawRule::Fit), o.threshold_deg) {
            (RawRule::Fit, Some(_)) => {
                self.issue(
                    &format!("{KEY}.threshold_deg"),
                    "applies to `rule: paper` only",
                );
                *ok = false;
                Rule::Fit
            }
            (RawRule::Fit, None) => Rule::Fit,
            (RawRule::Paper, t) => Rule::Threshold {
                threshold_deg: t.unwrap_or(1.5),
            },
        }
    }
}
