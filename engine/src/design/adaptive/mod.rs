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
//!
//! One file per part: the model strategy over one parameter (`model.rs`) and
//! over two (`surface.rs`), golden section, bisection, the stopping and
//! fallback rule (`stopping.rs`), the pilot points, the measurements so far
//! (`measured.rs`) and the notes.

mod bisection;
mod golden;
mod measured;
mod model;
mod notes;
mod pilot;
mod stopping;
mod surface;

pub use notes::SearchNote;

use crate::design::DesignState;
use crate::plan::{AdaptiveSpec, Factor, ModelSelect, Objective, Strategy};
use crate::record::{CyclePoint, CycleRecord, CycleStatus};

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

    /// Whether every target's search has ended.
    pub fn finished(&self) -> bool {
        self.target >= self.spec.targets.len()
    }

    fn target_deg(&self) -> f64 {
        self.spec.targets[self.target]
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
