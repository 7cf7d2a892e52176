//! When the search for one target angle ends (its budget; a strategy's own
//! rule) and where the model strategy falls back to a model-free one.

use super::{AdaptiveSearch, Mode, Step};
use crate::plan::Objective;

impl AdaptiveSearch {
    /// The next coordinate for the current target, or `None` when its search
    /// has ended (with a note saying why).
    pub(super) fn propose(&mut self) -> Option<Vec<f64>> {
        if self.obs.len() >= self.spec.budget as usize {
            self.note(format!("budget of {} specimens reached", self.spec.budget));
            return None;
        }
        match self.mode {
            Mode::Model => {
                let pilot = self.pilot_points();
                if self.obs.len() < pilot.len() {
                    return Some(pilot[self.obs.len()].clone());
                }
                match if self.dims() == 1 {
                    self.model_step_1d()
                } else {
                    self.model_step_2d()
                } {
                    Step::Probe(x) => Some(x),
                    Step::Done(why) => {
                        self.note(why);
                        None
                    }
                    Step::Fallback(why) => {
                        let mode = match self.objective {
                            Objective::FastestWithin { .. } => Mode::Bisect(None),
                            _ => Mode::Golden(None),
                        };
                        if self.dims() > 1 {
                            self.note(format!("{why}; the search stops"));
                            return None;
                        }
                        self.note(format!(
                            "{why}; continuing model-free ({})",
                            match mode {
                                Mode::Bisect(_) => "bisection",
                                _ => "golden section",
                            }
                        ));
                        self.mode = mode;
                        self.propose()
                    }
                }
            }
            Mode::Golden(_) => self.golden_step(),
            Mode::Bisect(_) => self.bisect_step(),
        }
    }
}
