//! The static designs (sweeps and factorials): their points in canonical
//! order, their expansion into replicate blocks or a randomised order, the
//! [`Schedule`] that runs them, and the dry run's [`Estimate`].

use super::DesignState;
use crate::limits::Timing;
use crate::plan::{Design, Factor, Order, Plan};
use crate::record::{CyclePoint, CycleRecord};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// The design points of a plan's static design, in canonical order: the
/// product of the factors' levels, the last factor varying fastest. Other
/// designs have no static points (their designs make their own).
pub fn points(plan: &Plan) -> Vec<CyclePoint> {
    let Design::Schedule(d) = &plan.design else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(d.points());
    let mut idx = vec![0usize; d.factors.len()];
    for point in 0..d.points() {
        let level = |f: Factor| {
            d.factors
                .iter()
                .zip(&idx)
                .find(|(l, _)| l.factor == f)
                .map(|(l, i)| l.levels[*i])
                .or_else(|| plan.fixed(f))
                .expect("validated plan fixes every factor it does not vary")
        };
        out.push(CyclePoint {
            point: point as u32,
            replicate: 0,
            preheat_s: level(Factor::PreheatS),
            heating_s: level(Factor::HeatingS),
            beta_target_deg: level(Factor::BetaDeg),
            beta_cmd_deg: level(Factor::BetaDeg),
        });
        for (k, l) in d.factors.iter().enumerate().rev() {
            idx[k] += 1;
            if idx[k] < l.levels.len() {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

/// Expands a static design into its cycles: replicate blocks in the order
/// written (all points once, then again), or completely randomised.
pub fn expand(plan: &Plan, run_seed: u64) -> Vec<CyclePoint> {
    let Design::Schedule(d) = &plan.design else {
        return Vec::new();
    };
    let pts = points(plan);
    let mut cycles: Vec<CyclePoint> = (0..d.replicates)
        .flat_map(|r| pts.iter().map(move |p| CyclePoint { replicate: r, ..*p }))
        .collect();
    if let Order::Randomised { seed } = d.order {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.unwrap_or(run_seed));
        cycles.shuffle(&mut rng);
    }
    cycles
}

/// A static design, run in its expanded order.
#[derive(Debug, Clone)]
pub struct Schedule {
    cycles: Vec<CyclePoint>,
    pos: usize,
}

impl Schedule {
    pub fn new(plan: &Plan, run_seed: u64) -> Self {
        Schedule {
            cycles: expand(plan, run_seed),
            pos: 0,
        }
    }

    /// A schedule of given cycles (a control night's specimens).
    pub fn from_cycles(cycles: Vec<CyclePoint>) -> Self {
        Schedule { cycles, pos: 0 }
    }

    pub fn cycles(&self) -> &[CyclePoint] {
        &self.cycles
    }

    /// The dry run's totals on a cell with `timing`.
    pub fn estimate(&self, plan: &Plan, timing: &Timing) -> Estimate {
        let s = &plan.specimen;
        Estimate {
            cycles: self.cycles.len(),
            points: plan.design.points(),
            tape_mm: s.length_mm * self.cycles.len() as f64,
            cell_time_s: self
                .cycles
                .iter()
                .map(|c| timing.cycle_s(s.length_mm, c.preheat_s, c.heating_s, c.beta_cmd_deg))
                .sum(),
        }
    }
}

impl DesignState for Schedule {
    fn next_point(&mut self) -> Option<CyclePoint> {
        self.cycles.get(self.pos).copied()
    }

    fn observe(&mut self, _cycle: &CycleRecord) {
        self.pos += 1;
    }

    fn planned(&self) -> Option<usize> {
        Some(self.cycles.len())
    }
}

/// What a static design will consume.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    pub cycles: usize,
    pub points: usize,
    pub tape_mm: f64,
    pub cell_time_s: f64,
}
