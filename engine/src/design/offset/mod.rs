//! The adaptive search that builds an offset table ([`crate::offsets`]).
//!
//! The search bends each fulcrum angle a few times as commanded, then runs
//! validation rounds with the corrected command. Every observation at a
//! fulcrum, whatever it was commanded, estimates that fulcrum's local gain
//! (achieved ≈ s·commanded, the springback being a fraction of the bend), so
//! all rounds pool into one least-squares estimate and the needed command is
//! target/s. Updates are damped; a correction that made a fulcrum measurably
//! worse is rolled back. The table is kept monotone so that a larger target
//! never commands a smaller bend.

mod gains;
mod rounds;

use crate::design::DesignState;
use crate::offsets::{Fulcrum, OffsetTable};
use crate::params::{ParamFile, heating_for};
use crate::plan::OffsetSpec;
use crate::record::{CyclePoint, CycleRecord};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// What one round measured.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct Round {
    pub index: u32,
    /// (target, commanded, mean error, specimens) per angle bent.
    pub angles: Vec<(f64, f64, f64, usize)>,
    /// Fulcrums whose correction was rolled back after this round.
    pub rolled_back: Vec<f64>,
}

#[derive(Debug, Clone, Default)]
struct FulcrumState {
    /// (commanded, achieved) of every specimen.
    obs: Vec<(f64, f64)>,
    correction: f64,
    previous: Option<f64>,
    before: Option<f64>,
    last_error: Option<(f64, f64)>, // (mean error, se)
    /// Standard error of the correction the fitted gain gives.
    se: Option<f64>,
}

/// The search as a state machine over rounds.
pub struct OffsetSearch {
    spec: OffsetSpec,
    preheat_s: f64,
    heating_s: f64,
    rng: ChaCha8Rng,
    randomise: bool,
    fulcrums: Vec<(f64, FulcrumState)>,
    queue: Vec<CyclePoint>,
    pending: usize,
    round: u32,
    /// Observations of the round in progress: (target, commanded, achieved).
    this_round: Vec<(f64, f64, f64)>,
    rounds: Vec<Round>,
    done: bool,
    /// Measurement noise estimate from replicate scatter, pooled over the
    /// rounds so far (its sum of squares and degrees of freedom).
    sigma: f64,
    noise: (f64, usize),
    /// Heating times per angle, when they come from a parameter-file.
    params: Option<ParamFile>,
}

impl OffsetSearch {
    pub fn new(
        spec: OffsetSpec,
        preheat_s: f64,
        heating_s: f64,
        randomise: bool,
        seed: u64,
    ) -> Self {
        let mut f: Vec<(f64, FulcrumState)> = spec
            .fulcrums_deg
            .iter()
            .map(|t| (*t, FulcrumState::default()))
            .collect();
        f.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut s = OffsetSearch {
            spec,
            preheat_s,
            heating_s,
            rng: ChaCha8Rng::seed_from_u64(seed),
            randomise,
            fulcrums: f,
            queue: Vec::new(),
            pending: 0,
            round: 0,
            this_round: Vec::new(),
            rounds: Vec::new(),
            done: false,
            sigma: 1.0,
            noise: (0.0, 0),
            params: None,
        };
        s.plan_round();
        s
    }

    /// Takes each angle's heating times from `params` (the production
    /// times). Angles it does not cover are refused.
    pub fn use_params(&mut self, params: ParamFile) -> Result<(), String> {
        for (t, _) in &self.fulcrums {
            if heating_for(&params, *t).is_none() {
                return Err(format!("no parameter-file entry covers the fulcrum {t}°"));
            }
        }
        if let Some((p, h)) = self
            .fulcrums
            .first()
            .and_then(|f| heating_for(&params, f.0))
        {
            self.preheat_s = p;
            self.heating_s = h;
        }
        self.params = Some(params);
        self.plan_round();
        Ok(())
    }

    fn times(&self, t: f64) -> (f64, f64) {
        self.params
            .as_ref()
            .and_then(|p| heating_for(p, t))
            .unwrap_or((self.preheat_s, self.heating_s))
    }

    fn table_points(&self) -> Vec<(f64, f64)> {
        self.fulcrums
            .iter()
            .map(|(t, s)| (*t, s.correction))
            .collect()
    }

    pub fn spec(&self) -> &OffsetSpec {
        &self.spec
    }

    /// The specimens of the round in progress still to bend, in run order
    /// (before the first cycle: the whole first round).
    pub fn queued(&self) -> Vec<CyclePoint> {
        self.queue.iter().rev().copied().collect()
    }

    pub fn rounds(&self) -> &[Round] {
        &self.rounds
    }

    pub fn finished(&self) -> bool {
        self.done
    }

    /// The table as it stands.
    pub fn table(&self, material: &str, run_id: &str, created_at: &str) -> OffsetTable {
        OffsetTable {
            version: 1,
            material: material.into(),
            run_id: run_id.into(),
            created_at: created_at.into(),
            preheat_s: self.preheat_s,
            heating_s: self.heating_s,
            reason: None,
            fulcrums: self
                .fulcrums
                .iter()
                .map(|(t, s)| {
                    let sxx: f64 = s.obs.iter().map(|o| o.0 * o.0).sum();
                    Fulcrum {
                        target_deg: *t,
                        correction_deg: (s.correction * 1e4).round() / 1e4,
                        specimens: s.obs.len(),
                        // The fitted gain's; else the fulcrum's own gain's
                        // (a rule that does not fit one), by the delta method.
                        se_deg: match s.se {
                            Some(se) => se,
                            None if sxx > 0.0 => self.sigma * t.abs() / sxx.sqrt(),
                            None => f64::NAN,
                        },
                        error_before_deg: s.before,
                        error_after_deg: if self.round > 1 {
                            s.last_error.map(|e| e.0)
                        } else {
                            None
                        },
                    }
                })
                .collect(),
        }
    }
}

impl DesignState for OffsetSearch {
    fn next_point(&mut self) -> Option<CyclePoint> {
        if self.done {
            return None;
        }
        self.queue.last().copied()
    }

    fn observe(&mut self, cycle: &CycleRecord) {
        self.queue.pop();
        self.pending = self.pending.saturating_sub(1);
        if let Some(b) = cycle.measured_beta_deg.filter(|_| cycle.status.measured()) {
            self.this_round
                .push((cycle.beta_target_deg, cycle.beta_cmd_deg, b));
            if let Some((_, st)) = self
                .fulcrums
                .iter_mut()
                .find(|(t, _)| *t == cycle.beta_target_deg)
            {
                st.obs.push((cycle.beta_cmd_deg, b));
            }
        }
        if self.pending == 0 {
            self.finish_round();
        }
    }

    fn planned(&self) -> Option<usize> {
        Some(self.spec.max_cycles())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Rule;

    /// A noise-free cell with 5 % springback: the search converges on the
    /// exact commands, and the table is monotone.
    #[test]
    fn converges_on_a_linear_springback() {
        let spec = OffsetSpec {
            fulcrums_deg: vec![-60.0, -30.0, 30.0, 60.0],
            replicates: 2,
            rule: Rule::Fit,
            validation_replicates: 2,
            rounds: 3,
            damping: 1.0,
            tolerance_deg: 0.05,
            midpoints: true,
            write: None,
            choose: None,
            params: None,
        };
        let mut s = OffsetSearch::new(spec, 3.0, 1.7, true, 1);
        let mut seq = 0;
        while let Some(p) = s.next_point() {
            let achieved = 0.95 * p.beta_cmd_deg;
            let rec = crate::record::CycleRecord {
                seq,
                point: p.point,
                replicate: p.replicate,
                started_s: 0.0,
                ended_s: 0.0,
                preheat_s: p.preheat_s,
                heating_s: p.heating_s,
                length_mm: 120.0,
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_target_deg: p.beta_target_deg,
                beta_cmd_deg: p.beta_cmd_deg,
                measured_l_mm: Some(60.0),
                measured_alpha_deg: Some(0.0),
                measured_beta_deg: Some(achieved),
                measured_alpha_sd_deg: None,
                measured_beta_sd_deg: None,
                beta_error_deg: Some(achieved - p.beta_target_deg),
                ambient_c: None,
                status: crate::record::CycleStatus::Ok,
                phase: crate::record::Phase::Cut,
                reason: None,
                retried: false,
            };
            seq += 1;
            s.observe(&rec);
        }
        assert!(s.finished());
        let t = s.table("M", "r", "now");
        for f in &t.fulcrums {
            assert!(
                (0.95 * (f.target_deg + f.correction_deg) - f.target_deg).abs() < 1e-3,
                "{f:?}"
            );
            assert!(f.error_before_deg.unwrap().abs() > 1.0);
        }
        // One validation round sufficed: the first proposal is exact here.
        assert_eq!(s.rounds().len(), 2);
        assert!(
            (t.command(-45.0) * 0.95 + 45.0).abs() < 1e-3,
            "midpoints interpolate exactly for a linear error"
        );
    }
}
