//! A factor's levels: listed values, or a range from, to and step.

use super::{MAX_CYCLES, Validator};
use crate::plan::raw::*;
use crate::plan::*;

impl Validator<'_> {
    pub(super) fn levels(&mut self, path: &str, f: Factor, r: &RawRange) -> Option<Vec<f64>> {
        let ranged = r.from.is_some() || r.to.is_some() || r.step.is_some();
        let levels = match (&r.values, ranged) {
            (Some(_), true) => {
                self.issue(path, "give either `values` or `from`/`to`/`step`, not both");
                return None;
            }
            (None, false) => {
                self.issue(path, "give `values: [...]` or `from`, `to` and `step`");
                return None;
            }
            (Some(v), false) => {
                if v.is_empty() {
                    self.issue(
                        &format!("{path}.values"),
                        "is empty: give at least one value",
                    );
                    return None;
                }
                v.clone()
            }
            (None, true) => self.range(path, r)?,
        };
        let mut ok = true;
        for (i, x) in levels.iter().enumerate() {
            let p = format!("{path}.values[{i}]");
            if !self.finite(&p, *x) {
                ok = false;
            } else if f.is_time() && *x < 0.0 {
                self.issue(path, format!("a time cannot be negative (got {x} s)"));
                ok = false;
            }
        }
        let mut sorted = levels.clone();
        sorted.sort_by(f64::total_cmp);
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            self.issue(
                path,
                "lists a value twice; use `replicates` to repeat points",
            );
            ok = false;
        }
        ok.then_some(levels)
    }

    /// The levels of `from`, `to` and `step`.
    fn range(&mut self, path: &str, r: &RawRange) -> Option<Vec<f64>> {
        let (Some(from), Some(to), Some(step)) = (r.from, r.to, r.step) else {
            let missing: Vec<&str> = [("from", r.from), ("to", r.to), ("step", r.step)]
                .iter()
                .filter(|(_, x)| x.is_none())
                .map(|(k, _)| *k)
                .collect();
            self.issue(
                path,
                format!(
                    "a range needs `from`, `to` and `step`; missing {}",
                    missing.join(", ")
                ),
            );
            return None;
        };
        let ok = [("from", from), ("to", to), ("step", step)]
            .iter()
            .all(|(k, x)| self.finite(&format!("{path}.{k}"), *x));
        if !ok {
            return None;
        }
        if step == 0.0 {
            self.issue(&format!("{path}.step"), "a step of zero never reaches `to`");
            return None;
        }
        if (to - from) * step < 0.0 {
            self.issue(
                path,
                format!("the range from {from} to {to} with step {step} is empty (the step points away from `to`)"),
            );
            return None;
        }
        let n = ((to - from) / step + 1e-9).floor();
        if n + 1.0 > MAX_CYCLES as f64 {
            self.issue(
                &format!("{path}.step"),
                format!("gives {} levels; the step is too small", n + 1.0),
            );
            return None;
        }
        // Rounded so that 0.1-steps give 0.3, not 0.30000000000000004.
        Some(
            (0..=n as usize)
                .map(|i| ((from + i as f64 * step) * 1e9).round() / 1e9)
                .collect(),
        )
    }
}
