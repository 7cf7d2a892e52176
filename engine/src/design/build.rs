//! The one constructor of a plan's running design, [`build()`], for every
//! command that runs, resumes, simulates or shows a plan; the files a design
//! reads ([`needs`]); and the dry run as data ([`describe`]), which says what
//! the run will do for every kind of design and never fails for a validated
//! plan: where a file it needs is missing, it says so instead.

use super::adaptive::AdaptiveSearch;
use super::control::{self, ControlNight};
use super::offset::OffsetSearch;
use super::{PlanDesign, Schedule};
use crate::error::Error;
use crate::limits::Timing;
use crate::offsets::OffsetTable;
use crate::params::{ParamFile, heating_for};
use crate::plan::{
    AdaptiveSpec, ControlSpec, Design, Factor, OffsetDesign, Order, Plan, Rule, Strategy,
};
use crate::record::CyclePoint;
use serde::Serialize;
use std::fmt;

/// What a design is built from besides the plan: the run's seed and the
/// files it reads, as [`needs`] names them (read by the caller).
#[derive(Debug, Clone, Copy, Default)]
pub struct Inputs<'a> {
    pub run_seed: u64,
    pub params: Option<&'a ParamFile>,
    pub offsets: Option<&'a OffsetTable>,
}

impl Inputs<'_> {
    /// Inputs of a design that reads no file.
    pub fn seed(run_seed: u64) -> Self {
        Inputs {
            run_seed,
            params: None,
            offsets: None,
        }
    }
}

/// The files a plan's design reads, as the plan names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Needs<'a> {
    /// The parameter-file the heating times come from (required).
    pub params: Option<&'a str>,
    /// The offset table a control commands through (used when it exists).
    pub offsets: Option<&'a str>,
}

pub fn needs(plan: &Plan) -> Needs<'_> {
    match &plan.design {
        Design::Schedule(_) | Design::Adaptive(_) => Needs::default(),
        Design::OffsetTable(o) => Needs {
            params: o.spec.params.as_deref(),
            offsets: None,
        },
        Design::Control(c) => Needs {
            params: Some(&c.params),
            offsets: c.offsets.as_deref(),
        },
    }
}

/// The running design of `plan`.
pub fn build(plan: &Plan, inputs: &Inputs) -> Result<PlanDesign, Error> {
    match &plan.design {
        Design::Schedule(_) => Ok(PlanDesign::Schedule(Schedule::new(plan, inputs.run_seed))),
        Design::Adaptive(spec) => Ok(PlanDesign::Adaptive(Box::new(adaptive_search(
            plan,
            spec,
            inputs.run_seed,
        )?))),
        Design::OffsetTable(o) => {
            let mut search = offset_search(plan, o, inputs.run_seed);
            if let Some(path) = &o.spec.params {
                let params = inputs.params.ok_or_else(|| missing_params(plan, path))?;
                search
                    .use_params(params.clone())
                    .map_err(|message| Error::Input {
                        file: path.clone(),
                        message,
                    })?;
            }
            Ok(PlanDesign::Offset(Box::new(search)))
        }
        Design::Control(c) => {
            let params = inputs
                .params
                .ok_or_else(|| missing_params(plan, &c.params))?;
            let cycles =
                control::points(c, params, inputs.offsets).map_err(|message| Error::Input {
                    file: c.params.clone(),
                    message,
                })?;
            Ok(PlanDesign::Control(ControlNight {
                schedule: Schedule::from_cycles(cycles),
                spec: c.clone(),
            }))
        }
    }
}

fn adaptive_search(plan: &Plan, spec: &AdaptiveSpec, seed: u64) -> Result<AdaptiveSearch, Error> {
    // Validation refuses an adaptive design without `choose:`; a plan built
    // by hand may still lack it.
    let c = plan.choose.as_ref().ok_or_else(|| Error::Input {
        file: plan.source.file.clone(),
        message: "an adaptive design searches for the plan's choice: add a `choose:` section"
            .into(),
    })?;
    Ok(AdaptiveSearch::new(
        spec.clone(),
        c.objective,
        c.model,
        plan.fixed_preheat_s.unwrap_or(0.0),
        plan.fixed_heating_s.unwrap_or(0.0),
        seed,
    ))
}

fn offset_search(plan: &Plan, o: &OffsetDesign, run_seed: u64) -> OffsetSearch {
    let (randomise, seed) = match o.order {
        Order::Randomised { seed } => (true, seed.unwrap_or(run_seed)),
        Order::AsWritten => (false, run_seed),
    };
    OffsetSearch::new(
        o.spec.clone(),
        plan.fixed_preheat_s.unwrap_or(0.0),
        plan.fixed_heating_s.unwrap_or(0.0),
        randomise,
        seed,
    )
}

/// The parameter-file a design reads was not given (it does not exist yet):
/// say which plan makes one.
fn missing_params(plan: &Plan, path: &str) -> Error {
    let message = match &plan.design {
        Design::Control(c) => match c.recalibrate.first() {
            Some(first) => format!(
                "the nightly control `{}` needs this parameter-file (the heating times it watches) and there is none yet; its first recalibration plan makes one: run `planrun run {first}`",
                plan.name
            ),
            None => format!(
                "the nightly control `{}` needs this parameter-file (the heating times it watches) and there is none yet; run a plan whose `choose.write` names it",
                plan.name
            ),
        },
        _ => format!(
            "the offset-table search `{}` takes its heating times from this parameter-file (`design.offset_table.params`) and there is none yet; run a plan whose `choose.write` names it first",
            plan.name
        ),
    };
    Error::Input {
        file: path.into(),
        message,
    }
}

/// What a run of a plan will do, for the dry run (`planrun show`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "design", rename_all = "snake_case")]
pub enum DryRun {
    /// A sweep or factorial, cycle by cycle.
    Schedule {
        cycles: Vec<CyclePoint>,
        estimate: super::Estimate,
    },
    Adaptive(AdaptiveDryRun),
    OffsetTable(OffsetDryRun),
    Control(ControlDryRun),
}

/// One searched parameter's range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchRange {
    pub factor: Factor,
    pub from: f64,
    pub to: f64,
}

/// When a search for one target angle ends, besides its budget.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum Stop {
    /// Only at the budget.
    Budget,
    /// When the decision is known to ±`resolution_s` with `confidence`
    /// (the model strategy).
    Confidence { resolution_s: f64, confidence: f64 },
    /// When the bracket is narrower than `resolution_s` (golden section,
    /// bisection).
    Bracket { resolution_s: f64 },
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stop::Budget => write!(f, "at the budget"),
            Stop::Confidence {
                resolution_s,
                confidence,
            } => write!(
                f,
                "when the decision is known to ±{resolution_s} s with confidence {confidence}, or at the budget"
            ),
            Stop::Bracket { resolution_s } => write!(
                f,
                "when the bracket is narrower than {resolution_s} s, or at the budget"
            ),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdaptiveDryRun {
    pub strategy: Strategy,
    pub ranges: Vec<SearchRange>,
    /// Searched one after the other.
    pub targets: Vec<f64>,
    /// Most specimens per target angle.
    pub budget: u32,
    pub max_cycles: usize,
    pub stop: Stop,
    /// Tape the most specimens take, mm.
    pub tape_mm: f64,
    /// The longest cycle the search may ask for (its longest times, its
    /// largest angle), s.
    pub longest_cycle_s: f64,
    /// Cell time of the most specimens at the longest cycle, s.
    pub cell_time_max_s: f64,
}

/// A fulcrum of the offset-table search's first round.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FirstFulcrum {
    pub beta_target_deg: f64,
    /// The first round bends as commanded, to measure the error.
    pub beta_cmd_deg: f64,
    pub specimens: u32,
    /// `None` where the times come from a parameter-file that was not given
    /// (or does not cover this angle).
    pub preheat_s: Option<f64>,
    pub heating_s: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetDryRun {
    pub first_round: Vec<FirstFulcrum>,
    pub rule: Rule,
    /// Validation rounds at most, and specimens per angle in each.
    pub validation_rounds: u32,
    pub validation_replicates: u32,
    pub damping: f64,
    pub tolerance_deg: f64,
    pub midpoints: bool,
    /// Where the engine places fulcrums itself: its range and budget.
    pub fulcrum_choice: Option<crate::plan::FulcrumChoice>,
    pub max_specimens: usize,
    pub tape_mm: f64,
    /// The parameter-file the times come from, if any.
    pub params: Option<String>,
    /// Where a finished search writes the table.
    pub writes: Option<String>,
    /// Why the run would refuse to start with these inputs.
    pub refused: Option<String>,
}

/// One control specimen.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlSpecimen {
    pub beta_target_deg: f64,
    pub beta_cmd_deg: f64,
    pub replicate: u32,
    /// `None` without the parameter-file (or where it has no entry).
    pub preheat_s: Option<f64>,
    pub heating_s: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlDryRun {
    pub specimens: Vec<ControlSpecimen>,
    /// The parameter-file whose times are watched, and whether it was given.
    pub params: String,
    pub params_given: bool,
    /// The offset table commanded through, and whether it was given.
    pub offsets: Option<String>,
    pub offsets_given: bool,
    pub lambda: f64,
    pub false_alarm_rate: f64,
    pub tolerance_deg: f64,
    /// The plans a drift signal starts, in turn.
    pub recalibrate: Vec<String>,
    /// With the parameter-file: the night's totals.
    pub estimate: Option<super::Estimate>,
    /// Why the run would refuse to start with these inputs.
    pub refused: Option<String>,
}

/// The dry run of `plan` with `inputs` on a cell with `timing`.
pub fn describe(plan: &Plan, inputs: &Inputs, timing: &Timing) -> DryRun {
    match &plan.design {
        Design::Schedule(_) => {
            let s = Schedule::new(plan, inputs.run_seed);
            DryRun::Schedule {
                estimate: s.estimate(plan, timing),
                cycles: s.cycles().to_vec(),
            }
        }
        Design::Adaptive(a) => DryRun::Adaptive(describe_adaptive(plan, a, timing)),
        Design::OffsetTable(o) => DryRun::OffsetTable(describe_offset(plan, o, inputs)),
        Design::Control(c) => DryRun::Control(describe_control(plan, c, inputs, timing)),
    }
}

fn describe_adaptive(plan: &Plan, a: &AdaptiveSpec, timing: &Timing) -> AdaptiveDryRun {
    let top = |f: Factor| {
        a.factors
            .iter()
            .zip(&a.ranges)
            .find(|(g, _)| **g == f)
            .map(|(_, r)| r[1])
            .or_else(|| plan.fixed(f))
            .unwrap_or(0.0)
    };
    let s = &plan.specimen;
    let longest = timing.cycle_s(
        s.length_mm,
        top(Factor::PreheatS),
        top(Factor::HeatingS),
        a.targets.iter().fold(0.0, |m, b| b.abs().max(m)),
    );
    let stop = match (a.strategy, a.resolution_s) {
        (Strategy::Model, None) => Stop::Budget,
        (Strategy::Model, Some(r)) => Stop::Confidence {
            resolution_s: r,
            confidence: a.confidence,
        },
        // The model-free searches stop at the candidate spacing without one.
        (_, r) => Stop::Bracket {
            resolution_s: r.unwrap_or(a.step_s),
        },
    };
    let max_cycles = a.max_cycles();
    AdaptiveDryRun {
        strategy: a.strategy,
        ranges: a
            .factors
            .iter()
            .zip(&a.ranges)
            .map(|(f, r)| SearchRange {
                factor: *f,
                from: r[0],
                to: r[1],
            })
            .collect(),
        targets: a.targets.clone(),
        budget: a.budget,
        max_cycles,
        stop,
        tape_mm: max_cycles as f64 * s.length_mm,
        longest_cycle_s: longest,
        cell_time_max_s: max_cycles as f64 * longest,
    }
}

fn describe_offset(plan: &Plan, o: &OffsetDesign, inputs: &Inputs) -> OffsetDryRun {
    let spec = &o.spec;
    // The first round as the run will bend it: with the parameter-file's
    // times when it is needed and given.
    let mut search = offset_search(plan, o, inputs.run_seed);
    let mut refused = None;
    let mut times_known = spec.params.is_none();
    if let Some(path) = &spec.params {
        match inputs.params {
            None => refused = Some(missing_params(plan, path).to_string()),
            Some(p) => match search.use_params(p.clone()) {
                Ok(()) => times_known = true,
                Err(m) => refused = Some(format!("{path}: {m}")),
            },
        }
    }
    let queued = search.queued();
    let mut first_round: Vec<FirstFulcrum> = Vec::new();
    for c in &queued {
        match first_round
            .iter_mut()
            .find(|f| f.beta_target_deg == c.beta_target_deg)
        {
            Some(f) => f.specimens += 1,
            None => first_round.push(FirstFulcrum {
                beta_target_deg: c.beta_target_deg,
                beta_cmd_deg: c.beta_cmd_deg,
                specimens: 1,
                preheat_s: times_known.then_some(c.preheat_s),
                heating_s: times_known.then_some(c.heating_s),
            }),
        }
    }
    first_round.sort_by(|a, b| a.beta_target_deg.total_cmp(&b.beta_target_deg));
    let max_specimens = spec.max_cycles();
    OffsetDryRun {
        first_round,
        rule: spec.rule,
        validation_rounds: match spec.rule {
            Rule::Threshold { .. } => 1,
            Rule::Fit => spec.rounds,
        },
        validation_replicates: spec.validation_replicates,
        damping: spec.damping,
        tolerance_deg: spec.tolerance_deg,
        midpoints: spec.midpoints,
        fulcrum_choice: spec.choose.clone(),
        max_specimens,
        tape_mm: max_specimens as f64 * plan.specimen.length_mm,
        params: spec.params.clone(),
        writes: spec.write.clone(),
        refused,
    }
}

fn describe_control(
    plan: &Plan,
    c: &ControlSpec,
    inputs: &Inputs,
    timing: &Timing,
) -> ControlDryRun {
    let command = |b: f64| inputs.offsets.map(|t| t.command(b)).unwrap_or(b);
    let mut refused = None;
    let mut specimens = Vec::new();
    for r in 0..c.replicates {
        for b in &c.beta_deg {
            let times = inputs.params.and_then(|p| heating_for(p, *b));
            specimens.push(ControlSpecimen {
                beta_target_deg: *b,
                beta_cmd_deg: command(*b),
                replicate: r,
                preheat_s: times.map(|t| t.0),
                heating_s: times.map(|t| t.1),
            });
        }
    }
    let estimate = match build(plan, inputs) {
        Ok(PlanDesign::Control(night)) => Some(night.schedule.estimate(plan, timing)),
        Ok(_) => None,
        Err(e) => {
            refused = Some(e.to_string());
            None
        }
    };
    ControlDryRun {
        specimens,
        params: c.params.clone(),
        params_given: inputs.params.is_some(),
        offsets: c.offsets.clone(),
        offsets_given: inputs.offsets.is_some(),
        lambda: c.lambda,
        false_alarm_rate: c.false_alarm_rate,
        tolerance_deg: c.tolerance_deg,
        recalibrate: c.recalibrate.clone(),
        estimate,
        refused,
    }
}
