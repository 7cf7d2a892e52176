//! Adaptive searches for the heating times: designs that choose each next
//! specimen from the ones measured so far, to reach the plan's decision with
//! few specimens.
//!
//! Three strategies, each a state machine fed with observations (so a run can
//! be replayed and resumed from its journal):
//! - `model`: fits the saturating models of [`crate::fit`] after a small
//!   pilot, draws a parametric bootstrap of them, and puts the next specimen
//!   where a measurement most reduces the variance of the decision (the
//!   linear-Gaussian update over the bootstrap ensemble: the candidate whose
//!   predicted β co-varies most with the decided value, relative to how
//!   uncertain that prediction plus the noise is). Replicates follow where
//!   the noise makes a point the most informative one. Over one parameter or
//!   over preheat × heating (the dose surface of [`crate::fit::surface`]).
//! - `golden`: a noisy golden-section search on the measured cost of the
//!   compromise (or deviation) objective, replicating the two inner points
//!   until their difference is clear: no model assumed.
//! - `bisection`: a noisy bisection for the shortest time whose measured
//!   |deviation| is within the tolerance (the `fastest_within` objective).
//!
//! A search stops at its budget, when the decision's bootstrap spread is
//! within the resolution at the asked confidence (`model`), or when its
//! bracket is narrower than the resolution (`golden`, `bisection`). When the
//! models cannot be fitted the model search says so and continues model-free;
//! when no specimen bends at all it stops. Every such event is kept in
//! [`AdaptiveSearch::notes`], which the run records with its choice.

use crate::design::{CyclePoint, DesignState};
use crate::fit::Data;
use crate::fit::choose::{
    decide, ensemble, fit_models, objective_cost, refit, resample, residual_variance,
};
use crate::fit::surface::{self, Data2, Region};
use crate::plan::{Factor, ModelSelect, Objective};
use crate::record::{CycleRecord, CycleStatus};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// How an adaptive design picks its next specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    Model,
    Golden,
    Bisection,
}

impl Strategy {
    pub const KEYS: [&'static str; 3] = ["model", "golden", "bisection"];

    pub fn from_key(k: &str) -> Option<Strategy> {
        match k {
            "model" => Some(Strategy::Model),
            "golden" => Some(Strategy::Golden),
            "bisection" => Some(Strategy::Bisection),
            _ => None,
        }
    }

    /// Whether the strategy can serve `objective` (with `dims` searched
    /// parameters); the reason when not.
    pub fn serves(&self, objective: &Objective, dims: usize) -> Result<(), String> {
        match (self, objective) {
            (Strategy::Model, _) => Ok(()),
            (_, _) if dims > 1 => Err(format!(
                "strategy `{}` searches one parameter; a search over preheat_s and heating_s needs `strategy: model`",
                self.key()
            )),
            (Strategy::Golden, Objective::FastestWithin { .. }) => Err(
                "strategy `golden` minimises a cost; the `fastest_within` objective needs `bisection` (or `model`)"
                    .into(),
            ),
            (Strategy::Bisection, Objective::FastestWithin { .. }) => Ok(()),
            (Strategy::Bisection, _) => Err(
                "strategy `bisection` finds the shortest time within a tolerance; this objective needs `golden` (or `model`)"
                    .into(),
            ),
            (Strategy::Golden, _) => Ok(()),
        }
    }

    pub fn key(&self) -> &'static str {
        match self {
            Strategy::Model => "model",
            Strategy::Golden => "golden",
            Strategy::Bisection => "bisection",
        }
    }
}

/// A validated adaptive design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdaptiveSpec {
    /// The searched parameters, canonical order (preheat before heating).
    pub factors: Vec<Factor>,
    /// Each searched parameter's [from, to].
    pub ranges: Vec<[f64; 2]>,
    /// Target angles, searched one after the other.
    pub targets: Vec<f64>,
    pub strategy: Strategy,
    /// Most specimens per target angle.
    pub budget: u32,
    /// Stop when the decision is known to within this many seconds.
    pub resolution_s: Option<f64>,
    /// ... with this confidence (model strategy).
    pub confidence: f64,
    /// Space-filling specimens before the first model fit.
    pub pilot: u32,
    /// Candidate spacing (the lamp timer's useful resolution), s.
    pub step_s: f64,
    /// Noise assumed until replicates measure it, degrees (model-free).
    pub noise_deg: f64,
}

impl AdaptiveSpec {
    pub fn max_cycles(&self) -> usize {
        self.budget as usize * self.targets.len()
    }
}

/// Something the search decided or ran into, for the run's record.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct SearchNote {
    pub beta_target_deg: f64,
    /// Specimens of this target measured or failed before the note.
    pub specimens: u32,
    pub message: String,
}

/// Bootstrap replicates drawn per step of the model strategy.
const BOOT_1D: usize = 48;
const BOOT_2D: usize = 32;
/// Best-model RMS error, in units of the assumed noise, beyond which the
/// model strategy stops trusting the models.
const LACK_OF_FIT: f64 = 3.0;
/// z for "clearly different" in the model-free strategies.
const CLEAR_Z: f64 = 1.0;
/// Most specimens at one point of a model-free search.
const MAX_REPS: usize = 3;

#[derive(Debug, Clone)]
struct Obs {
    p: f64,
    h: f64,
    /// Sign-normalised measured magnitude, if measured.
    u: Option<f64>,
    overheated: bool,
}

#[derive(Debug, Clone, Copy)]
struct Golden {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
}

#[derive(Debug, Clone, Copy)]
struct Bisect {
    a: f64,
    b: f64,
    top_checked: bool,
}

#[derive(Debug, Clone, Copy)]
enum Mode {
    Model,
    Golden(Option<Golden>),
    Bisect(Option<Bisect>),
}

/// An adaptive search over one or two heating times.
#[derive(Debug, Clone)]
pub struct AdaptiveSearch {
    spec: AdaptiveSpec,
    objective: Objective,
    model: ModelSelect,
    fixed_preheat_s: f64,
    fixed_heating_s: f64,
    seed: u64,
    target: usize,
    obs: Vec<Obs>,
    mode: Mode,
    pending: Option<CyclePoint>,
    /// Distinct points run so far: (preheat, heating, target, count).
    labels: Vec<(f64, f64, f64, u32)>,
    observed: u64,
    notes: Vec<SearchNote>,
}

impl AdaptiveSearch {
    pub fn new(
        spec: AdaptiveSpec,
        objective: Objective,
        model: ModelSelect,
        fixed_preheat_s: f64,
        fixed_heating_s: f64,
        seed: u64,
    ) -> Self {
        let mode = initial_mode(spec.strategy);
        AdaptiveSearch {
            spec,
            objective,
            model,
            fixed_preheat_s,
            fixed_heating_s,
            seed,
            target: 0,
            obs: Vec::new(),
            mode,
            pending: None,
            labels: Vec::new(),
            observed: 0,
            notes: Vec::new(),
        }
    }

    pub fn spec(&self) -> &AdaptiveSpec {
        &self.spec
    }

    /// What the search decided or ran into, in order.
    pub fn notes(&self) -> &[SearchNote] {
        &self.notes
    }

    /// Whether every target's search has ended.
    pub fn finished(&self) -> bool {
        self.target >= self.spec.targets.len()
    }

    fn target_deg(&self) -> f64 {
        self.spec.targets[self.target]
    }

    fn note(&mut self, message: String) {
        self.notes.push(SearchNote {
            beta_target_deg: self.target_deg(),
            specimens: self.obs.len() as u32,
            message,
        });
    }

    fn dims(&self) -> usize {
        self.spec.factors.len()
    }

    /// (preheat, heating) of a search coordinate.
    fn point_of(&self, x: &[f64]) -> [f64; 2] {
        let mut p = self.fixed_preheat_s;
        let mut h = self.fixed_heating_s;
        for (f, v) in self.spec.factors.iter().zip(x) {
            match f {
                Factor::PreheatS => p = *v,
                _ => h = *v,
            }
        }
        [p, h]
    }

    fn coord(&self, o: &Obs) -> Vec<f64> {
        self.spec
            .factors
            .iter()
            .map(|f| match f {
                Factor::PreheatS => o.p,
                _ => o.h,
            })
            .collect()
    }

    fn snap(&self, k: usize, x: f64) -> f64 {
        let [lo, hi] = self.spec.ranges[k];
        let s = self.spec.step_s;
        let v = lo + ((x - lo) / s).round() * s;
        (v.clamp(lo, hi) * 1e6).round() / 1e6
    }

    /// Candidate values of search coordinate `k`.
    fn axis(&self, k: usize, most: usize) -> Vec<f64> {
        let [lo, hi] = self.spec.ranges[k];
        let mut step = self.spec.step_s;
        while (hi - lo) / step > most as f64 {
            step *= 2.0;
        }
        let n = ((hi - lo) / step).floor() as usize;
        let mut v: Vec<f64> = (0..=n)
            .map(|i| ((lo + step * i as f64) * 1e6).round() / 1e6)
            .collect();
        if (v[v.len() - 1] - hi).abs() > 1e-9 {
            v.push(hi);
        }
        v
    }

    /// The least value of the searched parameter that overheated a specimen.
    fn overheat_cap(&self) -> Option<Vec<f64>> {
        self.obs
            .iter()
            .filter(|o| o.overheated)
            .map(|o| self.coord(o))
            .min_by(|a, b| a[0].total_cmp(&b[0]))
    }

    fn pilot_points(&self) -> Vec<Vec<f64>> {
        let n = self.spec.pilot as usize;
        let r = &self.spec.ranges;
        if self.dims() == 1 {
            (0..n)
                .map(|i| {
                    let t = if n == 1 {
                        0.5
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    vec![self.snap(0, r[0][0] + t * (r[0][1] - r[0][0]))]
                })
                .collect()
        } else {
            // The box's high-preheat edge carries the cheapest doses (preheat
            // counts fully, heating only by its weight), so it is measured
            // from the start; the low corner shows the threshold.
            let pts = [
                [1.0, 1.0],
                [1.0, 0.0],
                [0.0, 1.0],
                [0.5, 0.5],
                [1.0, 0.5],
                [0.25, 0.25],
                [0.75, 0.25],
                [0.25, 0.75],
                [0.0, 0.0],
            ];
            (0..n)
                .map(|i| {
                    let t = pts[i % pts.len()];
                    vec![
                        self.snap(0, r[0][0] + t[0] * (r[0][1] - r[0][0])),
                        self.snap(1, r[1][0] + t[1] * (r[1][1] - r[1][0])),
                    ]
                })
                .collect()
        }
    }

    /// The next coordinate for the current target, or `None` when its search
    /// has ended (with a note saying why).
    fn propose(&mut self) -> Option<Vec<f64>> {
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

    fn sign(&self) -> f64 {
        if self.target_deg() < 0.0 { -1.0 } else { 1.0 }
    }

    fn measured_1d(&self) -> Vec<(f64, f64)> {
        self.obs
            .iter()
            .filter_map(|o| o.u.map(|u| (self.coord(o)[0], u)))
            .collect()
    }

    fn time_1d(&self, x: f64) -> f64 {
        let [p, h] = self.point_of(&[x]);
        p + h
    }

    fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(
            self.seed ^ (self.observed + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        )
    }

    fn model_step_1d(&mut self) -> Step {
        let measured = self.measured_1d();
        let data = Data::new(&measured);
        let target = self.target_deg().abs();
        let [lo, hi] = self.spec.ranges[0];
        if data.x.len() < 3 {
            return Step::Probe(vec![self.largest_gap(&data.x, lo, hi)]);
        }
        let top = data.mean.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if top < 0.1 * target && data.x.last().is_some_and(|x| *x >= hi - 1e-9) {
            return Step::Done(format!(
                "no bend up to {} = {hi} (largest |β| {top:.1}°): no threshold in range; widen the range",
                self.spec.factors[0]
            ));
        }
        let fits = fit_models(&data, target);
        let ens = ensemble(&fits, self.model);
        if ens.is_empty() {
            return Step::Fallback("no model could be fitted".into());
        }
        // The shape assumption fails when even the best model misses the
        // measurements by far more than their noise (a response that falls
        // again, a step, a fault in the cell): then no model can be trusted
        // to say where to measure.
        let best_rmse = ens
            .iter()
            .map(|(f, _)| f.rmse_deg)
            .fold(f64::INFINITY, f64::min);
        if best_rmse > LACK_OF_FIT * self.spec.noise_deg {
            return Step::Fallback(format!(
                "the models miss the measurements by {best_rmse:.1}° RMS (noise ~{:.1}°): the response does not have the assumed shape",
                self.spec.noise_deg
            ));
        }
        let cap = self.overheat_cap().map(|c| c[0]).unwrap_or(f64::INFINITY);
        let cands: Vec<f64> = self.axis(0, 200).into_iter().filter(|x| *x < cap).collect();
        if cands.is_empty() {
            return Step::Done("every candidate overheats a specimen".into());
        }
        let times: Vec<f64> = cands.iter().map(|x| self.time_1d(*x)).collect();
        let mut rng = self.rng();
        // The ensemble: each fit and its bootstrap replicates, weighted.
        let mut curves = Vec::new();
        let mut sigma2 = f64::INFINITY;
        for (fit, w) in &ens {
            let s2 = self.shrunk_variance(residual_variance(fit, &data), data.total(), fit.k);
            sigma2 = sigma2.min(s2);
            let count = ((BOOT_1D as f64 * w).round() as usize).max(usize::from(*w > 0.02));
            for _ in 0..count {
                let d = resample(&fit.curve, &data, s2, &mut rng);
                if let Some(c) = refit(fit, &d, target) {
                    curves.push((c, w / count as f64));
                }
            }
        }
        if curves.len() < 4 {
            return Step::Fallback("the bootstrap of the models did not converge".into());
        }
        let sigma2 = sigma2.max(0.09);
        let devs: Vec<Vec<f64>> = curves
            .iter()
            .map(|(c, _)| cands.iter().map(|x| (c.eval(*x) - target).abs()).collect())
            .collect();
        let weights: Vec<f64> = curves.iter().map(|c| c.1).collect();
        let wsum: f64 = weights.iter().sum();
        let mean_dev: Vec<f64> = (0..cands.len())
            .map(|i| {
                devs.iter()
                    .zip(&weights)
                    .map(|(d, w)| w * d[i])
                    .sum::<f64>()
                    / wsum
            })
            .collect();
        let (best, _) = decide(&self.objective, &mean_dev, &times);
        let decisions: Vec<f64> = devs
            .iter()
            .map(|d| cands[decide(&self.objective, d, &times).0])
            .collect();
        if let Some(r) = self.spec.resolution_s {
            let within: f64 = decisions
                .iter()
                .zip(&weights)
                .filter(|(x, _)| (*x - cands[best]).abs() <= r + 1e-9)
                .map(|(_, w)| w)
                .sum::<f64>()
                / wsum;
            if within >= self.spec.confidence {
                return Step::Done(format!(
                    "decision {} = {} known to ±{r} s with confidence {:.2} (asked {})",
                    self.spec.factors[0], cands[best], within, self.spec.confidence
                ));
            }
        }
        let preds: Vec<Vec<f64>> = curves
            .iter()
            .map(|(c, _)| cands.iter().map(|x| c.eval(*x)).collect())
            .collect();
        let score = |i: usize| -> f64 {
            let y: Vec<f64> = preds.iter().map(|p| p[i]).collect();
            reduction(&[&decisions], &y, &weights, sigma2)
        };
        // Measure where the decision may plausibly lie (its bootstrap 5–95 %
        // range, widened by two candidate steps): there a specimen informs
        // the decision whatever the true curve's form, while far points
        // inform it only through the models' shape, which may be wrong.
        let (q_lo, q_hi) = weighted_range(&decisions, &weights, 0.05, 0.95);
        let margin = 2.0 * self.spec.step_s + 1e-9;
        let pick = (0..cands.len())
            .filter(|i| cands[*i] >= q_lo - margin && cands[*i] <= q_hi + margin)
            .map(|i| (i, score(i)))
            .max_by(|a, b| {
                a.1.total_cmp(&b.1).then(
                    // Ties: nearer the current decision.
                    (cands[b.0] - cands[best])
                        .abs()
                        .total_cmp(&(cands[a.0] - cands[best]).abs()),
                )
            })
            .map(|(i, s)| if s > 1e-12 { i } else { best })
            .unwrap_or(best);
        Step::Probe(vec![cands[pick]])
    }

    /// The residual variance pooled with the assumed noise as 3 prior degrees
    /// of freedom: a fit through a handful of points nearly interpolates them,
    /// and its own residuals would make the bootstrap far too confident.
    fn shrunk_variance(&self, s2: f64, n: usize, k: usize) -> f64 {
        const PRIOR_DOF: f64 = 3.0;
        let dof = n.saturating_sub(k) as f64;
        (s2 * dof + PRIOR_DOF * self.spec.noise_deg.powi(2)) / (dof + PRIOR_DOF)
    }

    fn largest_gap(&self, xs: &[f64], lo: f64, hi: f64) -> f64 {
        let mut pts: Vec<f64> = xs.to_vec();
        pts.push(lo);
        pts.push(hi);
        pts.sort_by(f64::total_cmp);
        let (a, b) = pts
            .windows(2)
            .map(|w| (w[0], w[1]))
            .max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
            .unwrap_or((lo, hi));
        self.snap(0, 0.5 * (a + b))
    }

    fn model_step_2d(&mut self) -> Step {
        let target = self.target_deg().abs();
        let obs: Vec<(f64, f64, f64)> = self
            .obs
            .iter()
            .filter_map(|o| o.u.map(|u| (o.p, o.h, u)))
            .collect();
        let d = Data2::new(&obs);
        if d.points.len() < 5 {
            // Failed pilots: more space-filling points.
            let extra = self.pilot_points_extended(self.obs.len());
            return Step::Probe(extra);
        }
        let top = d.mean.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if top < 0.1 * target {
            return Step::Done(format!(
                "no bend anywhere in the box (largest |β| {top:.1}°): no threshold in range; widen the ranges"
            ));
        }
        let ens = surface::ensemble(&d, self.model);
        if ens.is_empty() {
            return Step::Fallback("no dose surface could be fitted".into());
        }
        let mut rng = self.rng();
        let boots = surface::bootstrap(
            &ens,
            &d,
            BOOT_2D,
            Some(self.shrunk_noise_2d(&ens, &d)),
            &mut rng,
        );
        if boots.len() < 4 {
            return Step::Fallback("the bootstrap of the surfaces did not converge".into());
        }
        let sigma2 = ens
            .iter()
            .filter_map(|(f, _)| f.surface)
            .map(|s| d.sse(|p, h| s.eval(p, h)) / (d.total().saturating_sub(4).max(1)) as f64)
            .fold(f64::INFINITY, f64::min)
            .max(0.09);
        let region = Region {
            preheat: self.spec.ranges[0],
            heating: self.spec.ranges[1],
            max_lamp_on_s: f64::INFINITY,
            overheated: self
                .obs
                .iter()
                .filter(|o| o.overheated)
                .map(|o| [o.p, o.h])
                .collect(),
        };
        let ax_p = self.axis(0, 24);
        let ax_h = self.axis(1, 24);
        let grid: Vec<[f64; 2]> = ax_p
            .iter()
            .flat_map(|p| ax_h.iter().map(move |h| [*p, *h]))
            .filter(|pt| {
                !region
                    .overheated
                    .iter()
                    .any(|o| pt[0] >= o[0] - 1e-9 && pt[1] >= o[1] - 1e-9)
            })
            .collect();
        if grid.is_empty() {
            return Step::Done("every candidate overheats a specimen".into());
        }
        let (best, _, _) = surface::decide_on(&self.objective, &boots, &grid, target);
        let decided: Vec<[f64; 2]> = boots
            .iter()
            .map(|(s, _)| grid[surface::decide_on(&self.objective, &[(*s, 1.0)], &grid, target).0])
            .collect();
        let weights: Vec<f64> = boots.iter().map(|b| b.1).collect();
        let wsum: f64 = weights.iter().sum();
        if let Some(r) = self.spec.resolution_s {
            let within: f64 = decided
                .iter()
                .zip(&weights)
                .filter(|(x, _)| {
                    (x[0] - grid[best][0]).abs() <= r + 1e-9
                        && (x[1] - grid[best][1]).abs() <= r + 1e-9
                })
                .map(|(_, w)| w)
                .sum::<f64>()
                / wsum;
            if within >= self.spec.confidence {
                return Step::Done(format!(
                    "decision preheat_s = {}, heating_s = {} known to ±{r} s with confidence {within:.2} (asked {})",
                    grid[best][0], grid[best][1], self.spec.confidence
                ));
            }
        }
        let dp: Vec<f64> = decided.iter().map(|x| x[0]).collect();
        let dh: Vec<f64> = decided.iter().map(|x| x[1]).collect();
        // As over one parameter: measure where the decision may lie.
        let (p_lo, p_hi) = weighted_range(&dp, &weights, 0.05, 0.95);
        let (h_lo, h_hi) = weighted_range(&dh, &weights, 0.05, 0.95);
        let margin = 2.0 * self.spec.step_s + 1e-9;
        let near = |pt: &[f64; 2]| {
            pt[0] >= p_lo - margin
                && pt[0] <= p_hi + margin
                && pt[1] >= h_lo - margin
                && pt[1] <= h_hi + margin
        };
        let pick = (0..grid.len())
            .filter(|i| near(&grid[*i]))
            .map(|i| {
                let y: Vec<f64> = boots
                    .iter()
                    .map(|(s, _)| s.eval(grid[i][0], grid[i][1]))
                    .collect();
                (i, reduction(&[&dp, &dh], &y, &weights, sigma2))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, s)| if s > 1e-12 { i } else { best })
            .unwrap_or(best);
        Step::Probe(grid[pick].to_vec())
    }

    fn shrunk_noise_2d(&self, ens: &[(surface::SurfaceFit, f64)], d: &Data2) -> f64 {
        let best = ens
            .iter()
            .filter_map(|(f, _)| f.surface)
            .map(|s| d.sse(|p, h| s.eval(p, h)) / (d.total().saturating_sub(4).max(1)) as f64)
            .fold(f64::INFINITY, f64::min);
        self.shrunk_variance(best, d.total(), 4)
    }

    fn pilot_points_extended(&self, k: usize) -> Vec<f64> {
        let r = &self.spec.ranges;
        // A Halton sequence (bases 2, 3) continues the space filling.
        let halton = |mut i: usize, b: usize| {
            let (mut f, mut x) = (1.0, 0.0);
            while i > 0 {
                f /= b as f64;
                x += f * (i % b) as f64;
                i /= b;
            }
            x
        };
        let t = [halton(k + 1, 2), halton(k + 1, 3)];
        vec![
            self.snap(0, r[0][0] + t[0] * (r[0][1] - r[0][0])),
            self.snap(1, r[1][0] + t[1] * (r[1][1] - r[1][0])),
        ]
    }

    /// Measured magnitudes at coordinate `x` (one parameter).
    fn at(&self, x: f64) -> Vec<f64> {
        self.obs
            .iter()
            .filter(|o| (self.coord(o)[0] - x).abs() < 1e-9)
            .filter_map(|o| o.u)
            .collect()
    }

    /// Specimens tried at `x`, measured or not.
    fn tried(&self, x: f64) -> usize {
        self.obs
            .iter()
            .filter(|o| (self.coord(o)[0] - x).abs() < 1e-9)
            .count()
    }

    /// The noise of one measurement: pooled from replicates once there are
    /// some, else the plan's assumption.
    fn noise(&self) -> f64 {
        let mut groups: Vec<(f64, Vec<f64>)> = Vec::new();
        for (x, u) in self.measured_1d() {
            match groups.iter_mut().find(|g| (g.0 - x).abs() < 1e-9) {
                Some(g) => g.1.push(u),
                None => groups.push((x, vec![u])),
            }
        }
        let (mut ss, mut dof) = (0.0, 0usize);
        for (_, us) in &groups {
            if us.len() > 1 {
                let m = us.iter().sum::<f64>() / us.len() as f64;
                ss += us.iter().map(|u| (u - m).powi(2)).sum::<f64>();
                dof += us.len() - 1;
            }
        }
        if dof >= 3 {
            (ss / dof as f64).sqrt()
        } else {
            self.spec.noise_deg
        }
    }

    fn cost_at(&self, x: f64) -> Option<(f64, usize)> {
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

    fn golden_step(&mut self) -> Option<Vec<f64>> {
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

    fn bisect_step(&mut self) -> Option<Vec<f64>> {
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
        // Within (true), outside (false) or unclear (None) at x.
        let classify = |me: &Self, x: f64| -> Result<Option<bool>, usize> {
            let us = me.at(x);
            if us.is_empty() {
                return Err(me.tried(x));
            }
            let m = us.iter().sum::<f64>() / us.len() as f64;
            let dev = (m - target).abs();
            let se = me.noise() / (us.len() as f64).sqrt();
            if dev <= tolerance_deg - CLEAR_Z * se {
                Ok(Some(true))
            } else if dev > tolerance_deg + CLEAR_Z * se {
                Ok(Some(false))
            } else if us.len() >= MAX_REPS {
                Ok(Some(dev <= tolerance_deg))
            } else {
                Ok(None)
            }
        };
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
            match classify(self, x) {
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

    fn label(&mut self, pt: [f64; 2]) -> CyclePoint {
        let t = self.target_deg();
        let idx = self
            .labels
            .iter()
            .position(|l| (l.0 - pt[0]).abs() < 1e-9 && (l.1 - pt[1]).abs() < 1e-9 && l.2 == t);
        let (point, replicate) = match idx {
            Some(i) => (i as u32, self.labels[i].3),
            None => {
                self.labels.push((pt[0], pt[1], t, 0));
                ((self.labels.len() - 1) as u32, 0)
            }
        };
        CyclePoint {
            point,
            replicate,
            preheat_s: pt[0],
            heating_s: pt[1],
            beta_target_deg: t,
            beta_cmd_deg: t,
        }
    }
}

enum Step {
    Probe(Vec<f64>),
    Done(String),
    Fallback(String),
}

fn initial_mode(s: Strategy) -> Mode {
    match s {
        Strategy::Model => Mode::Model,
        Strategy::Golden => Mode::Golden(None),
        Strategy::Bisection => Mode::Bisect(None),
    }
}

/// The weighted `lo` and `hi` quantiles of `v`.
fn weighted_range(v: &[f64], w: &[f64], lo: f64, hi: f64) -> (f64, f64) {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|a, b| v[*a].total_cmp(&v[*b]));
    let total: f64 = w.iter().sum();
    let q = |p: f64| {
        let mut acc = 0.0;
        for i in &idx {
            acc += w[*i];
            if acc >= p * total {
                return v[*i];
            }
        }
        v[*idx.last().expect("non-empty")]
    };
    (q(lo), q(hi))
}

/// How much measuring y (predicted per ensemble member, plus noise σ²)
/// reduces the variance of the decisions (one slice per decided
/// coordinate), in the linear-Gaussian update: Σ Cov(d, y)² / (Var y + σ²).
fn reduction(decisions: &[&[f64]], y: &[f64], w: &[f64], sigma2: f64) -> f64 {
    let wsum: f64 = w.iter().sum();
    let mean = |v: &[f64]| v.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() / wsum;
    let my = mean(y);
    let var_y = y
        .iter()
        .zip(w)
        .map(|(a, b)| b * (a - my).powi(2))
        .sum::<f64>()
        / wsum;
    decisions
        .iter()
        .map(|d| {
            let md = mean(d);
            let cov = d
                .iter()
                .zip(y)
                .zip(w)
                .map(|((a, b), c)| c * (a - md) * (b - my))
                .sum::<f64>()
                / wsum;
            cov * cov / (var_y + sigma2)
        })
        .sum()
}

impl DesignState for AdaptiveSearch {
    fn next_point(&mut self) -> Option<CyclePoint> {
        if let Some(p) = self.pending {
            return Some(p);
        }
        while self.target < self.spec.targets.len() {
            if let Some(x) = self.propose() {
                let pt = self.point_of(&x);
                let cp = self.label(pt);
                self.pending = Some(cp);
                return Some(cp);
            }
            self.target += 1;
            self.obs.clear();
            self.mode = initial_mode(self.spec.strategy);
        }
        None
    }

    fn observe(&mut self, cycle: &CycleRecord) {
        if self.pending.take().is_none() || self.finished() {
            return;
        }
        let sign = self.sign();
        self.obs.push(Obs {
            p: cycle.preheat_s,
            h: cycle.heating_s,
            u: cycle
                .measured_beta_deg
                .filter(|_| cycle.status.measured())
                .map(|b| sign * b),
            overheated: cycle.status == CycleStatus::Overheated,
        });
        if let Some(l) = self.labels.iter_mut().find(|l| {
            (l.0 - cycle.preheat_s).abs() < 1e-9
                && (l.1 - cycle.heating_s).abs() < 1e-9
                && l.2 == cycle.beta_target_deg
        }) {
            l.3 += 1;
        }
        self.observed += 1;
    }

    fn planned(&self) -> Option<usize> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduction_prefers_informative_points() {
        // Decisions track y at the first candidate, not at the second.
        let d = [1.0, 2.0, 3.0, 4.0];
        let y1 = [10.0, 20.0, 30.0, 40.0];
        let y2 = [5.0, 5.0, 5.0, 5.0];
        let w = [1.0; 4];
        assert!(reduction(&[&d], &y1, &w, 1.0) > 1.0);
        assert_eq!(reduction(&[&d], &y2, &w, 1.0), 0.0);
    }

    #[test]
    fn strategies_refuse_objectives_they_cannot_serve() {
        let within = Objective::FastestWithin {
            tolerance_deg: 3.0,
            confidence: 0.9,
        };
        let comp = Objective::Compromise {
            per_deg: 1.0,
            per_s: 0.5,
        };
        assert!(Strategy::Golden.serves(&within, 1).is_err());
        assert!(Strategy::Bisection.serves(&comp, 1).is_err());
        assert!(Strategy::Golden.serves(&comp, 2).is_err());
        assert!(Strategy::Model.serves(&within, 2).is_ok());
        assert!(Strategy::Bisection.serves(&within, 1).is_ok());
    }
}
