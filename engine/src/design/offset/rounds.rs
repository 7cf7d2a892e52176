//! The search's rounds: what each round bends (every fulcrum as commanded
//! first, then the corrected commands, with midpoints), and what a finished
//! round does to the corrections (damped proposals, roll-back of a change
//! that made a fulcrum measurably worse).

use super::gains::{enforce_monotone, pooled_gains};
use super::{OffsetSearch, Round};
use crate::offsets::correction;
use crate::plan::Rule;
use crate::record::CyclePoint;
use rand::seq::SliceRandom;

/// Half-way between neighbouring fulcrums of the same side.
fn midpoints(fulcrums: &[f64]) -> Vec<f64> {
    let mut f = fulcrums.to_vec();
    f.sort_by(f64::total_cmp);
    f.windows(2)
        .filter(|w| w[0].signum() == w[1].signum())
        .map(|w| (w[0] + w[1]) / 2.0)
        .collect()
}

impl OffsetSearch {
    pub(super) fn plan_round(&mut self) {
        let reps = if self.round == 0 {
            self.spec.replicates
        } else {
            self.spec.validation_replicates
        };
        let mut angles: Vec<f64> = self.fulcrums.iter().map(|f| f.0).collect();
        if self.round > 0 && self.spec.midpoints {
            angles.extend(midpoints(&angles));
        }
        let table = self.table_points();
        let mut q = Vec::new();
        for (i, t) in angles.iter().enumerate() {
            // A fulcrum not bent yet (all of them in the first round, the
            // ones the engine added later) is first bent as commanded.
            let fresh = self
                .fulcrums
                .iter()
                .any(|(f, st)| f == t && st.obs.is_empty() && st.before.is_none());
            let cmd = if self.round == 0 || fresh {
                *t
            } else {
                t + correction(&table, *t)
            };
            let reps = if fresh { self.spec.replicates } else { reps };
            let (preheat_s, heating_s) = self.times(*t);
            for r in 0..reps {
                q.push(CyclePoint {
                    point: i as u32,
                    replicate: r,
                    preheat_s,
                    heating_s,
                    beta_target_deg: *t,
                    beta_cmd_deg: (cmd * 1e6).round() / 1e6,
                });
            }
        }
        if self.randomise {
            q.shuffle(&mut self.rng);
        }
        q.reverse(); // popped from the end
        self.pending = q.len();
        self.queue = q;
        self.this_round.clear();
    }

    /// Ends a round: records it, updates the corrections, plans the next.
    pub(super) fn finish_round(&mut self) {
        let angles = self.round_errors();
        self.update_noise(&angles);
        let validating = self.round > 0;
        let rolled_back = self.update_corrections(&angles, validating);
        enforce_monotone(&mut self.fulcrums);
        self.rounds.push(Round {
            index: self.round,
            angles,
            rolled_back,
        });
        // Within tolerance, or indistinguishable from no error at this noise:
        // more rounds would spend specimens to chase the noise.
        let within = self.fulcrums.iter().all(|(_, s)| {
            s.last_error
                .is_some_and(|(e, se)| e.abs() <= self.spec.tolerance_deg.max(2.0 * se))
        });
        let last = match self.spec.rule {
            Rule::Threshold { .. } => 1,
            Rule::Fit => self.spec.rounds,
        };
        if !validating && self.spec.choose.is_some() {
            self.refine_fulcrums();
        }
        self.round += 1;
        if self.round > last || (validating && within) {
            self.done = true;
        } else {
            self.plan_round();
        }
    }

    /// Each angle bent this round: (target, commanded, mean error, specimens).
    fn round_errors(&self) -> Vec<(f64, f64, f64, usize)> {
        let mut angles: Vec<(f64, f64, f64, usize)> = Vec::new();
        for (t, cmd, ach) in &self.this_round {
            match angles.iter_mut().find(|a| a.0 == *t) {
                Some(a) => {
                    a.2 += ach - t;
                    a.3 += 1;
                }
                None => angles.push((*t, *cmd, ach - t, 1)),
            }
        }
        for a in angles.iter_mut() {
            a.2 /= a.3 as f64;
        }
        angles.sort_by(|a, b| a.0.total_cmp(&b.0));
        angles
    }

    /// The noise a difference is judged against: the replicates' scatter
    /// about their angle's mean, pooled over the angles of every round so
    /// far (the scatter does not change with the command; a few replicates
    /// per angle estimate it poorly alone).
    fn update_noise(&mut self, angles: &[(f64, f64, f64, usize)]) {
        let (mut ss, mut dof) = (0.0, 0usize);
        for a in angles {
            let errs: Vec<f64> = self
                .this_round
                .iter()
                .filter(|o| o.0 == a.0)
                .map(|o| o.2 - o.0)
                .collect();
            ss += errs.iter().map(|e| (e - a.2).powi(2)).sum::<f64>();
            dof += errs.len().saturating_sub(1);
        }
        self.noise.0 += ss;
        self.noise.1 += dof;
        if self.noise.1 > 0 {
            self.sigma = (self.noise.0 / self.noise.1 as f64).sqrt().max(0.05);
        }
    }

    /// Each fulcrum's new correction (or the previous one, rolled back);
    /// the fulcrums rolled back.
    fn update_corrections(
        &mut self,
        angles: &[(f64, f64, f64, usize)],
        validating: bool,
    ) -> Vec<f64> {
        let mut rolled_back = Vec::new();
        let gains = pooled_gains(&self.fulcrums, self.sigma);
        for ((t, st), gain) in self.fulcrums.iter_mut().zip(gains) {
            let Some(a) = angles.iter().find(|a| a.0 == *t) else {
                continue;
            };
            let se = self.sigma / (a.3 as f64).sqrt();
            if st.before.is_none() && a.1 == *t {
                // Its first, uncorrected round: nothing to roll back to.
                st.before = Some(a.2);
                st.last_error = None;
                st.previous = None;
            }
            // Worse than with the previous correction, beyond the noise: back.
            if validating
                && let (Some((prev_err, prev_se)), Some(prev)) = (st.last_error, st.previous)
                && a.2.abs() > prev_err.abs() + 2.0 * (se * se + prev_se * prev_se).sqrt()
            {
                st.correction = prev;
                rolled_back.push(*t);
                st.last_error = Some((prev_err, prev_se));
                continue;
            }
            st.last_error = Some((a.2, se));
            st.previous = Some(st.correction);
            let mut se_proposal = None;
            let proposal = match self.spec.rule {
                Rule::Fit => match gain {
                    Some((g, se)) if g > 0.2 => {
                        // Of target/gain, by the delta method.
                        se_proposal = Some(t.abs() / (g * g) * se);
                        *t / g - *t
                    }
                    _ => st.correction,
                },
                Rule::Threshold { threshold_deg } => {
                    if validating {
                        st.correction
                    } else if a.2.abs() > threshold_deg {
                        -a.2
                    } else {
                        0.0
                    }
                }
            };
            st.correction += self.spec.damping * (proposal - st.correction);
            // The damped correction stops short of the estimate: that gap
            // is part of its error too.
            if let Some(se) = se_proposal {
                st.se = Some(se.hypot(st.correction - proposal));
            }
        }
        rolled_back
    }
}
