//! Golden section: a noisy search on the measured cost, replicating the two
//! inner points until their difference is clear; no model assumed.

use super::{AdaptiveSearch, CLEAR_Z, Golden, MAX_REPS, Mode};
use crate::fit::choose::objective_cost;
use crate::plan::Objective;

impl AdaptiveSearch {
    pub(super) fn cost_at(&self, x: f64) -> Option<(f64, usize)> {
        let us = self.at(x);
        if us.is_empty() {
            return None;
        }
        let m = us.iter().sum::<f64>() / us.len() as f64;
        let dev = (m - self.target_deg().abs()).abs();
        Some((
            objective_cost(&self.objective, dev, self.time_1d(x)),
            us.len(),
        ))
    }

    pub(super) fn golden_step(&mut self) -> Option<Vec<f64>> {
        const INV_PHI: f64 = 0.618_033_988_749_895;
        let [lo, hi] = self.spec.ranges[0];
        let mut g = match self.mode {
            Mode::Golden(Some(g)) => g,
            _ => Golden {
                a: lo,
                b: hi,
                c: self.snap(0, hi - INV_PHI * (hi - lo)),
                d: self.snap(0, lo + INV_PHI * (hi - lo)),
            },
        };
        let per_deg = match self.objective {
            Objective::Compromise { per_deg, .. } => per_deg,
            _ => 1.0,
        };
        let resolution = self.spec.resolution_s.unwrap_or(self.spec.step_s);
        let out = loop {
            if g.b - g.a <= resolution + 1e-9 || (g.c - g.d).abs() < 1e-9 {
                self.note(format!(
                    "golden section bracket [{}, {}] within the resolution",
                    g.a, g.b
                ));
                break None;
            }
            let (cc, cd) = (self.cost_at(g.c), self.cost_at(g.d));
            let (tc, td) = (self.tried(g.c), self.tried(g.d));
            match (cc, cd) {
                (None, _) if tc < MAX_REPS => break Some(vec![g.c]),
                (_, None) if td < MAX_REPS => break Some(vec![g.d]),
                (Some((fc, nc)), Some((fd, nd))) => {
                    let se = per_deg * self.noise() * (1.0 / nc as f64 + 1.0 / nd as f64).sqrt();
                    if (fc - fd).abs() < CLEAR_Z * se && (nc < MAX_REPS || nd < MAX_REPS) {
                        break Some(vec![if nc <= nd { g.c } else { g.d }]);
                    }
                    if fc <= fd {
                        g.b = g.d;
                        g.d = g.c;
                        g.c = self.snap(0, g.b - INV_PHI * (g.b - g.a));
                    } else {
                        g.a = g.c;
                        g.c = g.d;
                        g.d = self.snap(0, g.a + INV_PHI * (g.b - g.a));
                    }
                    if g.c > g.d {
                        std::mem::swap(&mut g.c, &mut g.d);
                    }
                }
                _ => {
                    self.note(format!(
                        "no measurement at {} after {MAX_REPS} specimens; the search stops",
                        if cc.is_none() { g.c } else { g.d }
                    ));
                    break None;
                }
            }
        };
        self.mode = Mode::Golden(Some(g));
        out
    }
}
