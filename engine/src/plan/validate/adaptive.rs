//! The adaptive design: the searched ranges, the strategy, pilot and budget,
//! the stopping rule and the target angles.

use super::Validator;
use crate::error::Issue;
use crate::locate::nearest;
use crate::plan::raw::*;
use crate::plan::*;

const KEY: &str = "design.adaptive";

impl Validator<'_> {
    pub(super) fn adaptive(&mut self, a: &RawAdaptive) -> Option<Design> {
        let key = KEY;
        let (factors, ranges, mut ok) = self.search_ranges(a);
        if factors.is_empty() {
            self.issue(
                key,
                "searches no parameter: give `heating_s: {from, to}` and/or `preheat_s: {from, to}`",
            );
            return None;
        }
        let dims = factors.len();
        let strategy = self.strategy(a.strategy.as_deref())?;
        let pilot = a.pilot.unwrap_or(if dims == 1 { 3 } else { 6 });
        let least_pilot = if dims == 1 { 3 } else { 5 };
        if strategy == Strategy::Model && pilot < least_pilot {
            self.issue(
                &format!("{key}.pilot"),
                format!(
                    "at least {least_pilot} pilot specimens are needed to fit the first model over {dims} parameter(s)"
                ),
            );
            ok = false;
        }
        let budget = match a.budget {
            None => {
                self.issue(
                    key,
                    "an adaptive design needs a specimen budget: add `budget: N` (the most specimens per target angle)",
                );
                return None;
            }
            Some(0) => {
                self.issue(&format!("{key}.budget"), "must be at least 1");
                return None;
            }
            Some(b) => b,
        };
        if strategy == Strategy::Model && budget <= pilot {
            self.issue(
                &format!("{key}.budget"),
                format!("{budget} leaves no specimen after the {pilot} pilot specimens"),
            );
            ok = false;
        }
        let step_s = a.step_s.unwrap_or(0.05);
        if !(step_s.is_finite() && step_s > 0.0) {
            self.issue(&format!("{key}.step_s"), "must be greater than zero");
            ok = false;
        }
        let noise_deg = a.noise_deg.unwrap_or(0.8);
        if !(noise_deg.is_finite() && noise_deg > 0.0) {
            self.issue(&format!("{key}.noise_deg"), "must be greater than zero");
            ok = false;
        }
        let (resolution_s, confidence, stop_ok) = self.stop(a.stop.as_ref());
        let (targets, targets_ok) = self.targets(a.beta_deg.as_ref());
        if !(ok && stop_ok && targets_ok) {
            return None;
        }
        Some(Design::Adaptive(AdaptiveSpec {
            factors,
            ranges,
            // Filled in from the specimen when the design gives none.
            targets,
            strategy,
            budget,
            resolution_s,
            confidence,
            pilot,
            step_s,
            noise_deg,
        }))
    }

    /// The searched parameters (canonical order) and their [from, to]; false
    /// when a range is broken.
    fn search_ranges(&mut self, a: &RawAdaptive) -> (Vec<Factor>, Vec<[f64; 2]>, bool) {
        let mut ok = true;
        let mut factors = Vec::new();
        let mut ranges = Vec::new();
        for (f, span) in [
            (Factor::PreheatS, &a.preheat_s),
            (Factor::HeatingS, &a.heating_s),
        ] {
            let Some(r) = span else { continue };
            let path = format!("{KEY}.{}", f.key());
            let good = self.finite(&format!("{path}.from"), r.from)
                & self.finite(&format!("{path}.to"), r.to);
            if good && r.from < 0.0 {
                self.issue(&format!("{path}.from"), "a time cannot be negative");
                ok = false;
            } else if good && r.to <= r.from {
                self.issue(
                    &format!("{path}.to"),
                    format!("must be greater than `from` ({})", r.from),
                );
                ok = false;
            }
            ok &= good;
            factors.push(f);
            ranges.push([r.from, r.to]);
        }
        (factors, ranges, ok)
    }

    fn strategy(&mut self, key: Option<&str>) -> Option<Strategy> {
        let Some(k) = key else {
            return Some(Strategy::Model);
        };
        let s = Strategy::from_key(k);
        if s.is_none() {
            self.issues.push(Issue {
                suggestion: nearest(k, Strategy::KEYS).map(str::to_string),
                ..self.located(
                    &format!("{KEY}.strategy"),
                    format!(
                        "unknown strategy `{k}`; expected one of {}",
                        Strategy::KEYS.join(", ")
                    ),
                )
            });
        }
        s
    }

    /// The stopping rule: (resolution, confidence, whether it is valid).
    fn stop(&mut self, stop: Option<&RawStop>) -> (Option<f64>, f64, bool) {
        let Some(st) = stop else {
            return (None, 0.9, true);
        };
        let mut ok = true;
        if let Some(r) = st.resolution_s
            && !(r.is_finite() && r > 0.0)
        {
            self.issue(
                &format!("{KEY}.stop.resolution_s"),
                "must be greater than zero",
            );
            ok = false;
        }
        let c = st.confidence.unwrap_or(0.9);
        if !(c > 0.0 && c < 1.0) {
            self.issue(
                &format!("{KEY}.stop.confidence"),
                format!("must be between 0 and 1 (got {c})"),
            );
            ok = false;
        }
        if st.confidence.is_some() && st.resolution_s.is_none() {
            self.issue(
                &format!("{KEY}.stop"),
                "a confidence needs the `resolution_s` it is about",
            );
            ok = false;
        }
        (st.resolution_s, c, ok)
    }

    /// The target angles the design lists (none: the specimen's).
    fn targets(&mut self, beta: Option<&RawRange>) -> (Vec<f64>, bool) {
        let Some(r) = beta else {
            return (Vec::new(), true);
        };
        let path = format!("{KEY}.beta_deg");
        let Some(l) = self.levels(&path, Factor::BetaDeg, r) else {
            return (Vec::new(), false);
        };
        let mut ok = true;
        for b in &l {
            if b.abs() < 3.0 {
                self.issue(&path, format!("{b}° is too small a target to search for"));
                ok = false;
            }
        }
        (l, ok)
    }
}
