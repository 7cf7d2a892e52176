//! Designs as state machines: the interpreter asks a design for the next point
//! and feeds it each observed cycle. A static design (sweep, factorial) ignores
//! the observations; adaptive designs use them. Because the state is built
//! only from observations, a run can be replayed or resumed from its journal.

pub mod adaptive;
pub mod control;
pub mod offset;
mod schedule;

pub use crate::record::CyclePoint;
pub use schedule::{Estimate, Schedule, expand, points};

use crate::plan::{Order, Plan};
use crate::record::CycleRecord;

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

/// The design a plan runs: its static schedule or its adaptive search.
pub enum PlanDesign {
    Schedule(Schedule),
    Offset(Box<offset::OffsetSearch>),
    Adaptive(Box<adaptive::AdaptiveSearch>),
}

impl PlanDesign {
    pub fn new(plan: &Plan, run_seed: u64) -> Self {
        if let (Some(spec), Some(c)) = (&plan.design.adaptive, &plan.choose) {
            return PlanDesign::Adaptive(Box::new(adaptive::AdaptiveSearch::new(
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
                PlanDesign::Offset(Box::new(offset::OffsetSearch::new(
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
    pub fn search_notes(&self) -> &[adaptive::SearchNote] {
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
