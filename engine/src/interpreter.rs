//! The cycle interpreter: asks the design for a point, drives the cell through
//! one bend-measure-cut cycle, records the cycle as it ends, and decides from
//! the plan's fault policy whether to go on. It never panics on a cell fault:
//! every failed cycle is recorded with its status, the phase it reached and
//! the reason, and the cell is brought to a safe state.

use crate::cell::{BendCommand, Cell, CellFault, Measurement, RecordError, Recorder};
use crate::design::{CyclePoint, DesignState};
use crate::kinematics::{Bend, HingeTrajectory};
use crate::plan::Plan;
use crate::record::{CycleRecord, CycleStatus, Phase};
use serde::Serialize;

/// Where the gripper holds the strip, measured in from its free tip.
pub const GRIP_INSET_MM: f64 = 10.0;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "status", content = "reason")]
pub enum RunStatus {
    /// The design ran to its end.
    Completed,
    /// A cycle failed and the fault policy said abort.
    Aborted(String),
    /// Stopped from outside (a signal) at a safe point between cycles.
    Interrupted,
    /// A cycle could not be recorded; the run stopped to lose nothing more.
    RecordFailed(String),
}

impl RunStatus {
    pub fn as_str(&self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::Aborted(_) => "aborted",
            RunStatus::Interrupted => "interrupted",
            RunStatus::RecordFailed(_) => "record_failed",
        }
    }
}

/// Hooks the shell gives the interpreter: progress and the stop request.
pub trait RunHooks {
    fn cycle_done(&mut self, _cycle: &CycleRecord) {}
    /// Checked between cycles: a run only stops at a safe point.
    fn should_stop(&mut self) -> bool {
        false
    }
}

/// No progress, never stops.
pub struct NoHooks;
impl RunHooks for NoHooks {}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub status: RunStatus,
    pub cycles: usize,
    pub measured: usize,
    pub failed: usize,
}

impl RunSummary {
    /// A run that has completed `cycles` (so far, or in all).
    pub fn of(status: RunStatus, cycles: &[CycleRecord]) -> RunSummary {
        let mut s = RunSummary {
            status,
            cycles: 0,
            measured: 0,
            failed: 0,
        };
        cycles.iter().for_each(|c| s.count(c));
        s
    }

    fn count(&mut self, c: &CycleRecord) {
        self.cycles += 1;
        if c.status.measured() {
            self.measured += 1;
        } else {
            self.failed += 1;
        }
    }
}

/// Runs `design` on `cell`, sending every cycle to `recorder`.
pub fn run(
    plan: &Plan,
    design: &mut dyn DesignState,
    cell: &mut dyn Cell,
    recorder: &mut dyn Recorder,
    hooks: &mut dyn RunHooks,
) -> RunSummary {
    run_from(plan, design, cell, recorder, hooks, 0)
}

/// Runs `design` from cycle number `first_seq` on (a resumed run continues
/// its journal's numbering).
pub fn run_from(
    plan: &Plan,
    design: &mut dyn DesignState,
    cell: &mut dyn Cell,
    recorder: &mut dyn Recorder,
    hooks: &mut dyn RunHooks,
    first_seq: u32,
) -> RunSummary {
    let mut summary = RunSummary::of(RunStatus::Completed, &[]);
    let mut seq = first_seq;
    // Failed attempts at the current point.
    let mut attempts = 0u32;
    while let Some(point) = design.next_point() {
        if hooks.should_stop() {
            summary.status = RunStatus::Interrupted;
            break;
        }
        let rec = match run_cycle(plan, seq, &point, cell, recorder) {
            Ok(rec) => rec,
            Err(e) => {
                summary.status = RunStatus::RecordFailed(e.to_string());
                break;
            }
        };
        seq += 1;
        summary.count(&rec);
        let failed = matches!(
            rec.status,
            CycleStatus::Fault | CycleStatus::MeasurementFailed
        );
        let retry = failed && attempts < plan.on_fault.retries;
        let mut rec = rec;
        if retry {
            rec.retried = true;
            attempts += 1;
        } else {
            attempts = 0;
        }
        if let Err(e) = recorder.record(&rec) {
            summary.status = RunStatus::RecordFailed(e.to_string());
            break;
        }
        // A retried cycle is not observed: the design gives its point again.
        if !retry {
            design.observe(&rec);
        }
        hooks.cycle_done(&rec);
        if !retry && rec.status == CycleStatus::Fault && plan.on_fault.abort {
            summary.status = RunStatus::Aborted(format!(
                "cycle {}: {}",
                rec.seq,
                rec.reason.as_deref().unwrap_or("fault")
            ));
            break;
        }
    }
    cell.safe_stop();
    summary
}

/// One bend-measure-cut cycle. A fault ends the cycle where it happened.
/// The recorder hears when the lamp is about to go on; if it cannot keep that
/// mark, the cycle stops before heating (a fault: nothing is heated).
pub fn run_cycle(
    plan: &Plan,
    seq: u32,
    point: &CyclePoint,
    cell: &mut dyn Cell,
    recorder: &mut dyn Recorder,
) -> Result<CycleRecord, RecordError> {
    let s = &plan.specimen;
    let bend = Bend {
        l_mm: s.l_mm,
        alpha_deg: s.alpha_deg,
        beta_deg: point.beta_cmd_deg,
    };
    let mut rec =
        CycleRecord::commanded(seq, point, s.length_mm, s.l_mm, s.alpha_deg, cell.clock_s());
    let mut journal: Option<RecordError> = None;
    let steps = cycle_steps(&mut rec, &bend, cell, &mut |phase| {
        recorder.progress(seq, point, phase).map_err(|e| {
            journal = Some(e);
            CellFault {
                part: "journal".into(),
                message: "cannot mark the heating".into(),
            }
        })
    });
    if let Err(fault) = steps {
        cell.safe_stop();
        // Nothing was heated: the run stops, as it would not be recorded.
        if let Some(e) = journal {
            return Err(e);
        }
        rec.status = CycleStatus::Fault;
        rec.reason = Some(format!("after phase {}: {fault}", rec.phase.as_str()));
    }
    rec.ended_s = cell.clock_s();
    Ok(rec)
}

fn cycle_steps(
    rec: &mut CycleRecord,
    bend: &Bend,
    cell: &mut dyn Cell,
    mark: &mut dyn FnMut(Phase) -> Result<(), CellFault>,
) -> Result<(), CellFault> {
    bend_and_measure(rec, bend, rec.length_mm, rec.length_mm, cell, mark)?;
    cell.cut()?;
    rec.phase = Phase::Cut;
    Ok(())
}

/// Feed `feed_mm`, clamp, grip, heat, bend (the gripper `reach_mm` out along
/// the tape), release and measure: a cycle, or one bend of a preform.
fn bend_and_measure(
    rec: &mut CycleRecord,
    bend: &Bend,
    feed_mm: f64,
    reach_mm: f64,
    cell: &mut dyn Cell,
    mark: &mut dyn FnMut(Phase) -> Result<(), CellFault>,
) -> Result<(), CellFault> {
    cell.feed(feed_mm)?;
    rec.phase = Phase::Fed;
    cell.clamp()?;
    rec.phase = Phase::Clamped;
    cell.grip()?;
    rec.phase = Phase::Gripped;
    mark(Phase::Heating)?;
    rec.phase = Phase::Heating;
    cell.preheat(rec.preheat_s)?;
    rec.phase = Phase::Preheated;
    let cmd = BendCommand {
        bend: *bend,
        heating_s: rec.heating_s,
        trajectory: HingeTrajectory::standard(bend, reach_mm, GRIP_INSET_MM),
    };
    let report = cell.bend(&cmd)?;
    rec.phase = Phase::Bent;
    rec.ambient_c = report.ambient_c;
    cell.release()?;
    rec.phase = Phase::Released;
    match cell.measure()? {
        Measurement::Measured {
            l_mm,
            alpha_deg,
            beta_deg,
            alpha_sd_deg,
            beta_sd_deg,
        } => {
            rec.measured_l_mm = Some(l_mm);
            rec.measured_alpha_deg = Some(alpha_deg);
            rec.measured_beta_deg = Some(beta_deg);
            rec.measured_alpha_sd_deg = alpha_sd_deg;
            rec.measured_beta_sd_deg = beta_sd_deg;
            rec.beta_error_deg = Some(beta_deg - rec.beta_target_deg);
            if report.overheated {
                rec.status = CycleStatus::Overheated;
                rec.reason = Some("dose above the overheat limit: matrix damage likely".into());
            }
        }
        Measurement::Failed { reason } => {
            rec.status = CycleStatus::MeasurementFailed;
            rec.reason = Some(reason);
        }
    }
    rec.phase = Phase::Measured;
    Ok(())
}

/// Runs a production program: every bend of one preform in turn, each
/// measured and recorded as it ends, then the tail fed and the preform cut.
/// A fault ends the preform (it is scrap): the cell is made safe and the run
/// aborted, whatever a plan's policy would say.
pub fn run_program(
    program: &crate::geometry::Program,
    cell: &mut dyn Cell,
    recorder: &mut dyn Recorder,
    hooks: &mut dyn RunHooks,
) -> RunSummary {
    let mut summary = RunSummary::of(RunStatus::Completed, &[]);
    for step in &program.steps {
        if hooks.should_stop() {
            summary.status = RunStatus::Interrupted;
            break;
        }
        let bend = Bend {
            l_mm: step.l_mm,
            alpha_deg: step.alpha_deg,
            beta_deg: step.beta_cmd_deg,
        };
        let point = CyclePoint {
            point: step.index as u32,
            replicate: 0,
            preheat_s: step.preheat_s,
            heating_s: step.heating_s,
            beta_target_deg: step.beta_target_deg,
            beta_cmd_deg: step.beta_cmd_deg,
        };
        let mut rec = CycleRecord::commanded(
            step.index as u32,
            &point,
            program.length_mm,
            step.l_mm,
            step.alpha_deg,
            cell.clock_s(),
        );
        let remaining = program.length_mm
            - program.steps[..=step.index]
                .iter()
                .map(|s| s.l_mm)
                .sum::<f64>();
        let reach = (bend.l_mm + remaining.max(0.0)).max(bend.l_mm + GRIP_INSET_MM);
        if let Err(fault) =
            bend_and_measure(&mut rec, &bend, step.l_mm, reach, cell, &mut |_| Ok(()))
        {
            cell.safe_stop();
            rec.status = CycleStatus::Fault;
            rec.reason = Some(format!("after phase {}: {fault}", rec.phase.as_str()));
        }
        rec.ended_s = cell.clock_s();
        summary.count(&rec);
        if let Err(e) = recorder.record(&rec) {
            summary.status = RunStatus::RecordFailed(e.to_string());
            break;
        }
        hooks.cycle_done(&rec);
        if rec.status == CycleStatus::Fault {
            summary.status = RunStatus::Aborted(format!(
                "bend {}: {}",
                step.index,
                rec.reason.as_deref().unwrap_or("fault")
            ));
            break;
        }
    }
    if summary.status == RunStatus::Completed
        && let Err(fault) = cell.feed(program.tail_mm.max(1.0)).and_then(|_| cell.cut())
    {
        summary.status = RunStatus::Aborted(format!("cutting the preform: {fault}"));
    }
    cell.safe_stop();
    summary
}
