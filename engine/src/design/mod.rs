//! Designs as state machines: the interpreter asks a design for the next point
//! and feeds it each observed cycle. A static design (sweep, factorial) ignores
//! the observations; adaptive designs use them. Because the state is built
//! only from observations, a run can be replayed or resumed from its journal.
//! [`build()`] is the one place a plan's running design is made.

pub mod adaptive;
mod build;
pub mod control;
pub mod offset;
pub mod rules;
mod schedule;

pub use crate::record::CyclePoint;
pub use build::{
    AdaptiveDryRun, ControlDryRun, ControlSpecimen, DryRun, FirstFulcrum, Inputs, Needs,
    OffsetDryRun, SearchRange, Stop, build, describe, needs,
};
pub use schedule::{Estimate, Schedule, expand, points};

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

/// The design a plan runs, built by [`build()`]: its static schedule, its
/// adaptive search, its offset-table search or its control night.
pub enum PlanDesign {
    Schedule(Schedule),
    Offset(Box<offset::OffsetSearch>),
    Adaptive(Box<adaptive::AdaptiveSearch>),
    Control(control::ControlNight),
}

impl PlanDesign {
    fn inner(&mut self) -> &mut dyn DesignState {
        match self {
            PlanDesign::Schedule(s) => s,
            PlanDesign::Offset(o) => o.as_mut(),
            PlanDesign::Adaptive(a) => a.as_mut(),
            PlanDesign::Control(c) => &mut c.schedule,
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
            PlanDesign::Control(c) => c.schedule.planned(),
        }
    }
}
