//! Offset tables: the correction added to a target β so that the bend lands
//! on target despite springback, and the adaptive search that builds one.
//!
//! The search bends each fulcrum angle a few times as commanded, then runs
//! validation rounds with the corrected command. Every observation at a
//! fulcrum, whatever it was commanded, estimates that fulcrum's local gain
//! (achieved ≈ s·commanded, the springback being a fraction of the bend), so
//! all rounds pool into one least-squares estimate and the needed command is
//! target/s. Updates are damped; a correction that made a fulcrum measurably
//! worse is rolled back. Between fulcrums the correction is interpolated
//! linearly, sides (β < 0, β > 0) separately, and kept monotone so that a
//! larger target never commands a smaller bend.

use crate::design::{CyclePoint, DesignState};
use crate::record::CycleRecord;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One fulcrum of a table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Fulcrum {
    pub target_deg: f64,
    /// Added to the target to give the command.
    pub correction_deg: f64,
    /// Specimens bent at this fulcrum.
    pub specimens: usize,
    /// Standard error of the correction, degrees (NaN, written as null in
    /// JSON, when no observation fixes the gain).
    #[serde(deserialize_with = "crate::serde_nan::number")]
    #[schemars(with = "crate::serde_nan::NumberOrNull")]
    pub se_deg: f64,
    /// Mean error (measured − target) commanded uncorrected.
    pub error_before_deg: Option<f64>,
    /// Mean error in the last validation round.
    pub error_after_deg: Option<f64>,
}

/// An offset table, as written to the offset-table file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OffsetTable {
    pub version: u32,
    pub material: String,
    /// The run that built it.
    pub run_id: String,
    pub created_at: String,
    /// The heating times it was built at (with `params:`, those of its
    /// first fulcrum; the others follow the parameter-file).
    pub preheat_s: f64,
    pub heating_s: f64,
    /// Why it was built (the plan that built it, a recalibration, ...).
    #[serde(default)]
    pub reason: Option<String>,
    /// Sorted by target.
    pub fulcrums: Vec<Fulcrum>,
}

impl OffsetTable {
    /// The correction for `target_deg`: interpolated between the fulcrums on
    /// its side, proportional to the angle outside them (and zero at 0°).
    pub fn correction(&self, target_deg: f64) -> f64 {
        correction(
            &self
                .fulcrums
                .iter()
                .map(|f| (f.target_deg, f.correction_deg))
                .collect::<Vec<_>>(),
            target_deg,
        )
    }

    pub fn command(&self, target_deg: f64) -> f64 {
        target_deg + self.correction(target_deg)
    }

    pub fn parse(text: &str) -> Result<Self, crate::yaml::YamlError> {
        crate::yaml::from_str(text)
    }

    pub fn to_yaml(&self) -> String {
        let body = crate::yaml::to_string(self).expect("an offset table always serialises");
        format!(
            "# planrun offset table: correction added to each target β; written by planrun, do not edit by hand\n{body}"
        )
    }
}

/// Correction at `t` from (target, correction) pairs.
pub fn correction(points: &[(f64, f64)], t: f64) -> f64 {
    if t == 0.0 {
        return 0.0;
    }
    let mut side: Vec<(f64, f64)> = points
        .iter()
        .cloned()
        .filter(|(f, _)| f.signum() == t.signum() && *f != 0.0)
        .collect();
    if side.is_empty() {
        return 0.0;
    }
    side.sort_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
    let a = t.abs();
    let first = side[0];
    let last = side[side.len() - 1];
    if a <= first.0.abs() {
        return first.1 * a / first.0.abs();
    }
    if a >= last.0.abs() {
        return last.1 * a / last.0.abs();
    }
    for w in side.windows(2) {
        let (x0, x1) = (w[0].0.abs(), w[1].0.abs());
        if a <= x1 {
            let u = (a - x0) / (x1 - x0);
            return w[0].1 + u * (w[1].1 - w[0].1);
        }
    }
    last.1
}

/// How corrections are derived.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Pooled gain fit with damped, rolled-back validation rounds.
    Fit,
    /// The source paper's rule: after the first round, correct by the mean
    /// error only where it exceeds the threshold; one validation round.
    Threshold { threshold_deg: f64 },
}

/// A validated offset-table design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetSpec {
    pub fulcrums_deg: Vec<f64>,
    pub replicates: u32,
    pub rule: Rule,
    pub validation_replicates: u32,
    pub rounds: u32,
    /// Fraction of each proposed change applied (1 = undamped).
    pub damping: f64,
    /// Validation stops early when every fulcrum's mean error is within this.
    pub tolerance_deg: f64,
    /// Also validate half-way between neighbouring fulcrums.
    pub midpoints: bool,
    pub write: Option<String>,
    /// When the engine places the fulcrums: `fulcrums_deg` is then the pilot
    /// set, refined after the first round.
    pub choose: Option<FulcrumChoice>,
    /// Heating times per angle from this parameter-file (the production
    /// times), instead of the plan's fixed ones.
    pub params: Option<String>,
}

/// The engine places fulcrums within a range and a specimen budget where the
/// error curve bends most, as long as the interpolation error a fulcrum
/// removes is worth its specimens at `cost_per_specimen_deg`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FulcrumChoice {
    pub range_deg: [f64; 2],
    pub budget: usize,
    /// Degrees of interpolation error one specimen is worth.
    pub cost_per_specimen_deg: f64,
}

/// Smallest |β| a chosen fulcrum is put at.
pub const MIN_FULCRUM_DEG: f64 = 10.0;

impl FulcrumChoice {
    /// The pilot fulcrums: each side's ends and middle.
    pub fn pilot(&self) -> Vec<f64> {
        let [lo, hi] = self.range_deg;
        let mut out = Vec::new();
        let half = |x: f64| (x * 2.0).round() / 2.0;
        if lo <= -MIN_FULCRUM_DEG {
            out.extend([lo, half((lo - MIN_FULCRUM_DEG) / 2.0), -MIN_FULCRUM_DEG]);
        }
        if hi >= MIN_FULCRUM_DEG {
            out.extend([MIN_FULCRUM_DEG, half((hi + MIN_FULCRUM_DEG) / 2.0), hi]);
        }
        out.sort_by(f64::total_cmp);
        out.dedup();
        out
    }
}

impl OffsetSpec {
    /// Most specimens the search can use.
    pub fn max_cycles(&self) -> usize {
        if let Some(c) = &self.choose {
            return c.budget;
        }
        self.cycles_for(self.fulcrums_deg.len())
    }

    /// Most specimens the first fulcrums take, before any the engine adds.
    pub fn base_cycles(&self) -> usize {
        self.cycles_for(self.fulcrums_deg.len())
    }

    /// Most specimens with `f` fulcrums (with a midpoint between each
    /// neighbouring pair on a side: at most f − 2 of them).
    fn cycles_for(&self, f: usize) -> usize {
        let mids = if self.midpoints {
            f.saturating_sub(2)
        } else {
            0
        };
        f * self.replicates as usize
            + self.rounds as usize * (f + mids) * self.validation_replicates as usize
    }
}

/// Half-way between neighbouring fulcrums of the same side.
fn midpoints(fulcrums: &[f64]) -> Vec<f64> {
    let mut f = fulcrums.to_vec();
    f.sort_by(f64::total_cmp);
    f.windows(2)
        .filter(|w| w[0].signum() == w[1].signum())
        .map(|w| (w[0] + w[1]) / 2.0)
        .collect()
}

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
    /// Measurement noise estimate from replicate scatter.
    sigma: f64,
    /// Heating times per angle, when they come from a parameter-file.
    params: Option<crate::params::ParamFile>,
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
            params: None,
        };
        s.plan_round();
        s
    }

    /// Takes each angle's heating times from `params` (the production
    /// times). Angles it does not cover are refused.
    pub fn use_params(&mut self, params: crate::params::ParamFile) -> Result<(), String> {
        for (t, _) in &self.fulcrums {
            if crate::geometry::heating_for(&params, *t).is_none() {
                return Err(format!("no parameter-file entry covers the fulcrum {t}°"));
            }
        }
        if let Some((p, h)) = self
            .fulcrums
            .first()
            .and_then(|f| crate::geometry::heating_for(&params, f.0))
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
            .and_then(|p| crate::geometry::heating_for(p, t))
            .unwrap_or((self.preheat_s, self.heating_s))
    }

    fn table_points(&self) -> Vec<(f64, f64)> {
        self.fulcrums
            .iter()
            .map(|(t, s)| (*t, s.correction))
            .collect()
    }

    fn plan_round(&mut self) {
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
    fn finish_round(&mut self) {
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
        // Pooled replicate scatter: the noise a difference is judged against.
        let (mut ss, mut dof) = (0.0, 0usize);
        for a in &angles {
            let errs: Vec<f64> = self
                .this_round
                .iter()
                .filter(|o| o.0 == a.0)
                .map(|o| o.2 - o.0)
                .collect();
            ss += errs.iter().map(|e| (e - a.2).powi(2)).sum::<f64>();
            dof += errs.len().saturating_sub(1);
        }
        if dof > 0 {
            self.sigma = (ss / dof as f64).sqrt().max(0.05);
        }
        let mut rolled_back = Vec::new();
        let validating = self.round > 0;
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
            let proposal = match self.spec.rule {
                Rule::Fit => match gain {
                    Some(g) if g > 0.2 => *t / g - *t,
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
        }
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

    /// Adds fulcrums where the first round's errors bend most, while the
    /// interpolation error removed is worth the specimens and the budget
    /// allows. Per side, the errors are fitted by e = c1·t + c2·t|t| (the
    /// springback fraction growing with the angle), whose curvature 2|c2|
    /// bounds linear interpolation's error over an interval h by 2|c2|h²/8.
    fn refine_fulcrums(&mut self) {
        let Some(choice) = self.spec.choose.clone() else {
            return;
        };
        let per_fulcrum =
            (self.spec.replicates + 2 * self.spec.rounds * self.spec.validation_replicates) as f64;
        loop {
            let mut best: Option<(f64, f64)> = None; // (gain, new angle)
            for sign in [-1.0, 1.0] {
                let side: Vec<(f64, f64)> = self
                    .fulcrums
                    .iter()
                    .filter(|(t, s)| t.signum() == sign && s.before.is_some())
                    .map(|(t, s)| (*t, s.before.unwrap_or(0.0)))
                    .collect();
                if side.len() < 2 {
                    continue;
                }
                // Least squares for (c1, c2) on x1 = t, x2 = t|t|.
                let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
                for (t, e) in &side {
                    let (x1, x2) = (*t, t * t.abs());
                    a11 += x1 * x1;
                    a12 += x1 * x2;
                    a22 += x2 * x2;
                    b1 += x1 * e;
                    b2 += x2 * e;
                }
                let det = a11 * a22 - a12 * a12;
                if det.abs() < 1e-12 {
                    continue;
                }
                let c2 = (a11 * b2 - a12 * b1) / det;
                let mut all: Vec<f64> = self
                    .fulcrums
                    .iter()
                    .map(|f| f.0)
                    .filter(|t| t.signum() == sign)
                    .collect();
                all.sort_by(f64::total_cmp);
                for w in all.windows(2) {
                    let h = w[1] - w[0];
                    let removed = 2.0 * c2.abs() * h * h / 8.0 * 0.75;
                    let gain = removed - choice.cost_per_specimen_deg * per_fulcrum;
                    if h >= 5.0 && gain > 0.0 && best.is_none_or(|b| gain > b.0) {
                        best = Some((gain, (w[0] + w[1]).round() / 2.0));
                    }
                }
            }
            let Some((_, t)) = best else { break };
            if let Some(p) = &self.params
                && crate::geometry::heating_for(p, t).is_none()
            {
                break;
            }
            if self.spec.cycles_for(self.fulcrums.len() + 1) > choice.budget {
                break;
            }
            self.fulcrums.push((t, FulcrumState::default()));
            self.fulcrums.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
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
                        // Of target/gain, by the delta method.
                        se_deg: if sxx > 0.0 {
                            self.sigma * t.abs() / sxx.sqrt()
                        } else {
                            f64::NAN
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

/// Each fulcrum's gain (achieved / commanded): its own least-squares estimate
/// from every specimen bent at it, shrunk towards the linear trend of the
/// gains over |angle| on its side by how uncertain it is against how much the
/// fulcrums really differ from the trend (an empirical-Bayes estimate). Where
/// the trend explains the fulcrums, noise is averaged over the side; where it
/// does not, each fulcrum keeps its own value.
fn pooled_gains(f: &[(f64, FulcrumState)], sigma: f64) -> Vec<Option<f64>> {
    let own: Vec<Option<(f64, f64)>> = f
        .iter()
        .map(|(_, s)| {
            let sxx: f64 = s.obs.iter().map(|o| o.0 * o.0).sum();
            let sxy: f64 = s.obs.iter().map(|o| o.0 * o.1).sum();
            (sxx > 0.0).then(|| (sxy / sxx, sigma * sigma / sxx))
        })
        .collect();
    let mut out: Vec<Option<f64>> = own.iter().map(|o| o.map(|g| g.0)).collect();
    for sign in [-1.0, 1.0] {
        let idx: Vec<usize> = (0..f.len())
            .filter(|i| f[*i].0.signum() == sign && own[*i].is_some())
            .collect();
        if idx.len() < 3 {
            continue;
        }
        // Weighted linear trend g = a + b·|t|.
        let w: Vec<f64> = idx.iter().map(|i| 1.0 / own[*i].unwrap().1).collect();
        let x: Vec<f64> = idx.iter().map(|i| f[*i].0.abs()).collect();
        let y: Vec<f64> = idx.iter().map(|i| own[*i].unwrap().0).collect();
        let sw: f64 = w.iter().sum();
        let mx = w.iter().zip(&x).map(|(w, x)| w * x).sum::<f64>() / sw;
        let my = w.iter().zip(&y).map(|(w, y)| w * y).sum::<f64>() / sw;
        let sxx: f64 = w.iter().zip(&x).map(|(w, x)| w * (x - mx).powi(2)).sum();
        let sxy: f64 = w
            .iter()
            .zip(&x)
            .zip(&y)
            .map(|((w, x), y)| w * (x - mx) * (y - my))
            .sum();
        let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let trend = |x: f64| my + b * (x - mx);
        // Between-fulcrum variance beyond the noise (method of moments).
        let q: f64 = idx
            .iter()
            .zip(&w)
            .map(|(i, w)| w * (own[*i].unwrap().0 - trend(f[*i].0.abs())).powi(2))
            .sum();
        let tau2 = ((q - (idx.len() - 2) as f64)
            / (sw - w.iter().map(|w| w * w).sum::<f64>() / sw))
            .max(0.0);
        for i in idx {
            let (g, v) = own[i].unwrap();
            let t = trend(f[i].0.abs());
            out[i] = Some(t + tau2 / (tau2 + v) * (g - t));
        }
    }
    out
}

/// Keeps target + correction increasing in |target| on each side.
fn enforce_monotone(f: &mut [(f64, FulcrumState)]) {
    for sign in [-1.0, 1.0] {
        let mut idx: Vec<usize> = (0..f.len()).filter(|i| f[*i].0.signum() == sign).collect();
        idx.sort_by(|a, b| f[*a].0.abs().total_cmp(&f[*b].0.abs()));
        let mut floor = 0.0;
        for i in idx {
            let mag = (f[i].0 + f[i].1.correction).abs();
            if mag <= floor {
                f[i].1.correction = sign * (floor + 1e-3) - f[i].0;
            }
            floor = (f[i].0 + f[i].1.correction).abs();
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

    #[test]
    fn correction_interpolates_per_side_and_scales_outside() {
        let pts = [(-60.0, -3.0), (-30.0, -1.2), (30.0, 1.0), (60.0, 2.5)];
        assert_eq!(correction(&pts, 0.0), 0.0);
        assert!((correction(&pts, -45.0) + 2.1).abs() < 1e-12);
        assert!((correction(&pts, 45.0) - 1.75).abs() < 1e-12);
        assert!(
            (correction(&pts, -15.0) + 0.6).abs() < 1e-12,
            "proportional towards 0"
        );
        assert!(
            (correction(&pts, -70.0) + 3.5).abs() < 1e-12,
            "proportional beyond"
        );
        assert_eq!(
            correction(&[(30.0, 1.0)], -20.0),
            0.0,
            "no fulcrum on that side"
        );
    }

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
