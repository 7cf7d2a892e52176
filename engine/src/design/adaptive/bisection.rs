//! Bisection: the shortest time whose measured |deviation| is within the
//! tolerance, for the `fastest_within` objective; no model assumed.

use super::{AdaptiveSearch, Bisect, CLEAR_Z, MAX_REPS, Mode};
use crate::plan::Objective;

impl AdaptiveSearch {
    pub(super) fn bisect_step(&mut self) -> Option<Vec<f64>> {
        let Objective::FastestWithin { tolerance_deg, .. } = self.objective else {
            self.note("bisection needs the fastest_within objective".into());
            return None;
        };
        let [lo, hi] = self.spec.ranges[0];
        let mut s = match self.mode {
            Mode::Bisect(Some(s)) => s,
            _ => Bisect {
                a: lo,
                b: hi,
                top_checked: false,
            },
        };
        let target = self.target_deg().abs();
        let resolution = self.spec.resolution_s.unwrap_or(self.spec.step_s);
        let out = loop {
            let x = if s.top_checked {
                if s.b - s.a <= resolution + 1e-9 {
                    self.note(format!(
                        "bisection bracket [{}, {}] within the resolution",
                        s.a, s.b
                    ));
                    break None;
                }
                let m = self.snap(0, 0.5 * (s.a + s.b));
                if (m - s.a).abs() < 1e-9 || (m - s.b).abs() < 1e-9 {
                    self.note(format!(
                        "bisection bracket [{}, {}] at the candidate spacing",
                        s.a, s.b
                    ));
                    break None;
                }
                m
            } else {
                s.b
            };
            match self.classify(x, target, tolerance_deg) {
                Err(tried) if tried < MAX_REPS => break Some(vec![x]),
                Err(_) => {
                    self.note(format!(
                        "no measurement at {x} after {MAX_REPS} specimens; the search stops"
                    ));
                    break None;
                }
                Ok(None) => break Some(vec![x]),
                Ok(Some(within)) if !s.top_checked => {
                    if !within {
                        self.note(format!(
                            "even {} = {hi} is not within {tolerance_deg}°: no value in range meets the tolerance",
                            self.spec.factors[0]
                        ));
                        break None;
                    }
                    s.top_checked = true;
                }
                Ok(Some(true)) => s.b = x,
                Ok(Some(false)) => s.a = x,
            }
        };
        self.mode = Mode::Bisect(Some(s));
        out
    }

    /// Within the tolerance (true), outside (false) or not yet clear (None)
    /// at `x`; how many were tried there when none was measured.
    fn classify(&self, x: f64, target: f64, tolerance_deg: f64) -> Result<Option<bool>, usize> {
        let us = self.at(x);
        if us.is_empty() {
            return Err(self.tried(x));
        }
        let m = us.iter().sum::<f64>() / us.len() as f64;
        let dev = (m - target).abs();
        let se = self.noise() / (us.len() as f64).sqrt();
        if dev <= tolerance_deg - CLEAR_Z * se {
            Ok(Some(true))
        } else if dev > tolerance_deg + CLEAR_Z * se {
            Ok(Some(false))
        } else if us.len() >= MAX_REPS {
            Ok(Some(dev <= tolerance_deg))
        } else {
            Ok(None)
        }
    }
}
