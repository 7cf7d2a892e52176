//! The interpreter against scripted cells: faults are recorded with the phase
//! reached and the plan's policy decides whether the run goes on; the cell is
//! always brought to a safe state; a failed recorder stops the run; a stop
//! request ends it between cycles.

use engine::cell::{
    BendCommand, BendReport, Cell, CellFault, CellInfo, CellLimits, Measurement, RecordError,
    Recorder, Timing,
};
use engine::design::Schedule;
use engine::interpreter::{NoHooks, RunHooks, RunStatus, run};
use engine::plan::{Plan, parse};
use engine::record::{CycleRecord, CycleStatus, Phase};

/// A cell that bends perfectly, except where told to fail.
struct Scripted {
    info: CellInfo,
    cycle: u32,
    fed: u32,
    clock: f64,
    fail_bend_at: Option<u32>,
    fail_measure_at: Option<u32>,
    safe_stops: u32,
    lamp_on: bool,
    last_beta: f64,
}

impl Scripted {
    fn new() -> Self {
        Scripted {
            info: CellInfo {
                name: "scripted".into(),
                kind: "test".into(),
                limits: CellLimits::default(),
                timing: Timing::default(),
            },
            cycle: 0,
            fed: 0,
            clock: 0.0,
            fail_bend_at: None,
            fail_measure_at: None,
            safe_stops: 0,
            lamp_on: false,
            last_beta: 0.0,
        }
    }
}

impl Cell for Scripted {
    fn info(&self) -> &CellInfo {
        &self.info
    }
    fn clock_s(&self) -> f64 {
        self.clock
    }
    fn feed(&mut self, _: f64) -> Result<(), CellFault> {
        // Counted at the feed, so a cycle that faults later still counts.
        self.cycle = self.fed;
        self.fed += 1;
        self.clock += 1.0;
        Ok(())
    }
    fn clamp(&mut self) -> Result<(), CellFault> {
        Ok(())
    }
    fn grip(&mut self) -> Result<(), CellFault> {
        Ok(())
    }
    fn preheat(&mut self, s: f64) -> Result<(), CellFault> {
        self.lamp_on = true;
        self.clock += s;
        Ok(())
    }
    fn bend(&mut self, cmd: &BendCommand) -> Result<BendReport, CellFault> {
        if self.fail_bend_at == Some(self.cycle) {
            return Err(CellFault {
                part: "robot".into(),
                message: "axis 3 following error".into(),
            });
        }
        self.lamp_on = false;
        self.last_beta = cmd.bend.beta_deg;
        Ok(BendReport::default())
    }
    fn release(&mut self) -> Result<(), CellFault> {
        Ok(())
    }
    fn measure(&mut self) -> Result<Measurement, CellFault> {
        if self.fail_measure_at == Some(self.cycle) {
            return Ok(Measurement::Failed {
                reason: "no bend found".into(),
            });
        }
        Ok(Measurement::Measured {
            l_mm: 60.0,
            alpha_deg: 0.0,
            beta_deg: self.last_beta,
            alpha_sd_deg: None,
            beta_sd_deg: None,
        })
    }
    fn cut(&mut self) -> Result<(), CellFault> {
        Ok(())
    }
    fn safe_stop(&mut self) {
        self.lamp_on = false;
        self.safe_stops += 1;
    }
}

fn plan(on_fault: &str) -> Plan {
    let text = format!(
        "version: 1\nname: t\nmaterial: M\nspecimen: {{length_mm: 120, l_mm: 60, beta_deg: -45}}\nfixed: {{preheat_s: 3}}\ndesign:\n  sweep: {{heating_s: {{values: [0, 1, 2, 3]}}}}\non_fault: {on_fault}\n"
    );
    parse("t.yaml", &text).unwrap()
}

fn go(plan: &Plan, cell: &mut Scripted) -> (engine::interpreter::RunSummary, Vec<CycleRecord>) {
    let mut rec = Vec::new();
    let s = run(
        plan,
        &mut Schedule::new(plan, 0),
        cell,
        &mut rec,
        &mut NoHooks,
    );
    (s, rec)
}

#[test]
fn a_fault_aborts_when_the_policy_says_so() {
    let mut cell = Scripted::new();
    cell.fail_bend_at = Some(1);
    let (s, rec) = go(&plan("abort"), &mut cell);
    assert!(
        matches!(s.status, RunStatus::Aborted(ref r) if r.contains("axis 3")),
        "{:?}",
        s.status
    );
    assert_eq!(rec.len(), 2);
    assert_eq!(rec[1].status, CycleStatus::Fault);
    assert_eq!(rec[1].phase, Phase::Preheated);
    assert!(
        rec[1]
            .reason
            .as_deref()
            .unwrap()
            .contains("robot: axis 3 following error")
    );
    assert!(rec[1].measured_beta_deg.is_none());
    assert!(!cell.lamp_on, "the lamp must be off after a fault");
    assert!(
        cell.safe_stops >= 2,
        "safe stop after the fault and at the end"
    );
}

#[test]
fn a_fault_is_recorded_and_the_run_goes_on_when_allowed() {
    let mut cell = Scripted::new();
    cell.fail_bend_at = Some(1);
    let (s, rec) = go(&plan("continue"), &mut cell);
    assert_eq!(s.status, RunStatus::Completed);
    assert_eq!((s.cycles, s.measured, s.failed), (4, 3, 1));
    assert_eq!(
        rec.iter()
            .filter(|r| r.status == CycleStatus::Fault)
            .count(),
        1
    );
}

#[test]
fn a_failed_measurement_is_recorded_without_a_number() {
    let mut cell = Scripted::new();
    cell.fail_measure_at = Some(2);
    let (s, rec) = go(&plan("abort"), &mut cell);
    assert_eq!(
        s.status,
        RunStatus::Completed,
        "a measurement failure is data, not a cell fault"
    );
    assert_eq!(rec[2].status, CycleStatus::MeasurementFailed);
    assert_eq!(rec[2].reason.as_deref(), Some("no bend found"));
    assert!(rec[2].measured_beta_deg.is_none() && rec[2].beta_error_deg.is_none());
    assert_eq!(rec[2].phase, Phase::Cut);
    assert_eq!(rec[3].beta_error_deg, Some(0.0));
}

struct FailingRecorder(usize);
impl Recorder for FailingRecorder {
    fn record(&mut self, _: &CycleRecord) -> Result<(), RecordError> {
        self.0 += 1;
        if self.0 == 2 {
            Err(RecordError("disk full".into()))
        } else {
            Ok(())
        }
    }
}

#[test]
fn a_recorder_failure_stops_the_run() {
    let plan = plan("continue");
    let mut cell = Scripted::new();
    let mut rec = FailingRecorder(0);
    let s = run(
        &plan,
        &mut Schedule::new(&plan, 0),
        &mut cell,
        &mut rec,
        &mut NoHooks,
    );
    assert!(matches!(s.status, RunStatus::RecordFailed(ref r) if r.contains("disk full")));
    assert_eq!(s.cycles, 2);
    assert!(!cell.lamp_on);
}

struct StopAfter(u32, u32);
impl RunHooks for StopAfter {
    fn cycle_done(&mut self, _: &CycleRecord) {
        self.1 += 1;
    }
    fn should_stop(&mut self) -> bool {
        self.1 >= self.0
    }
}

#[test]
fn a_stop_request_ends_the_run_between_cycles() {
    let plan = plan("abort");
    let mut cell = Scripted::new();
    let mut rec: Vec<CycleRecord> = Vec::new();
    let s = run(
        &plan,
        &mut Schedule::new(&plan, 0),
        &mut cell,
        &mut rec,
        &mut StopAfter(2, 0),
    );
    assert_eq!(s.status, RunStatus::Interrupted);
    assert_eq!(rec.len(), 2);
    assert!(
        rec.iter().all(|r| r.phase == Phase::Cut),
        "no cycle is cut short"
    );
}

#[test]
fn cycles_carry_the_cell_clock_and_commands() {
    let mut cell = Scripted::new();
    let (_, rec) = go(&plan("abort"), &mut cell);
    for (i, r) in rec.iter().enumerate() {
        assert_eq!(r.seq as usize, i);
        assert!(r.ended_s > r.started_s);
        assert_eq!(r.beta_cmd_deg, -45.0);
        assert_eq!(r.preheat_s, 3.0);
    }
    assert_eq!(
        rec.iter().map(|r| r.heating_s).collect::<Vec<_>>(),
        vec![0.0, 1.0, 2.0, 3.0]
    );
}
