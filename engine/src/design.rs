//! Designs as state machines: the interpreter asks a design for the next point
//! and feeds it each observed cycle. A static design (sweep, factorial) ignores
//! the observations; adaptive designs use them. Because the state is built
//! only from observations, a run can be replayed or resumed from its journal.

use crate::cell::Timing;
use crate::plan::{Factor, Order, Plan};
use crate::record::CycleRecord;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The parameters of one cycle as the design asks for them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CyclePoint {
    pub point: u32,
    pub replicate: u32,
    pub preheat_s: f64,
    pub heating_s: f64,
    pub beta_target_deg: f64,
    /// β to command: the target, or the target corrected by an offset table.
    pub beta_cmd_deg: f64,
}

/// A design the interpreter can drive.
pub trait DesignState {
    /// The next point to run, or `None` when the design is done. It stays
    /// the same until a cycle is observed: a cycle that never ended (a crash,
    /// its specimen scrapped) leaves its point to be run again.
    fn next_point(&mut self) -> Option<CyclePoint>;
    /// The cycle of the point `next_point` gave has ended (ok or failed).
    fn observe(&mut self, cycle: &CycleRecord);
    /// How many cycles the design will run, when known in advance.
    fn planned(&self) -> Option<usize>;
}

/// The design points of a plan's static design, in canonical order: the
/// product of the factors' levels, the last factor varying fastest.
pub fn points(plan: &Plan) -> Vec<CyclePoint> {
    let d = &plan.design;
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
    let pts = points(plan);
    let mut cycles: Vec<CyclePoint> = (0..plan.design.replicates)
        .flat_map(|r| pts.iter().map(move |p| CyclePoint { replicate: r, ..*p }))
        .collect();
    if let Order::Randomised { seed } = plan.design.order {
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

/// The design a plan runs: its static schedule or its adaptive search.
pub enum PlanDesign {
    Schedule(Schedule),
    Offset(Box<crate::offset::OffsetSearch>),
    Adaptive(Box<crate::adaptive::AdaptiveSearch>),
}

impl PlanDesign {
    pub fn new(plan: &Plan, run_seed: u64) -> Self {
        if let (Some(spec), Some(c)) = (&plan.design.adaptive, &plan.choose) {
            return PlanDesign::Adaptive(Box::new(crate::adaptive::AdaptiveSearch::new(
                spec.clone(),
                c.objective,
                c.model,
                plan.fixed_preheat_s.unwrap_or(0.0),
                plan.fixed_heating_s.unwrap_or(0.0),
                run_seed,
            )));
        }
        match &plan.design.offset {
            Some(spec) => {
                let (randomise, seed) = match plan.design.order {
                    Order::Randomised { seed } => (true, seed.unwrap_or(run_seed)),
                    Order::AsWritten => (false, run_seed),
                };
                PlanDesign::Offset(Box::new(crate::offset::OffsetSearch::new(
                    spec.clone(),
                    plan.fixed_preheat_s.unwrap_or(0.0),
                    plan.fixed_heating_s.unwrap_or(0.0),
                    randomise,
                    seed,
                )))
            }
            None => PlanDesign::Schedule(Schedule::new(plan, run_seed)),
        }
    }

    fn inner(&mut self) -> &mut dyn DesignState {
        match self {
            PlanDesign::Schedule(s) => s,
            PlanDesign::Offset(o) => o.as_mut(),
            PlanDesign::Adaptive(a) => a.as_mut(),
        }
    }
}

impl PlanDesign {
    /// What an adaptive search decided or ran into (empty for other designs).
    pub fn search_notes(&self) -> &[crate::adaptive::SearchNote] {
        match self {
            PlanDesign::Adaptive(a) => a.notes(),
            _ => &[],
        }
    }
}

impl DesignState for PlanDesign {
    fn next_point(&mut self) -> Option<CyclePoint> {
        self.inner().next_point()
    }

    fn observe(&mut self, cycle: &CycleRecord) {
        self.inner().observe(cycle)
    }

    fn planned(&self) -> Option<usize> {
        match self {
            PlanDesign::Schedule(s) => s.planned(),
            PlanDesign::Offset(o) => o.planned(),
            PlanDesign::Adaptive(a) => a.planned(),
        }
    }
}
