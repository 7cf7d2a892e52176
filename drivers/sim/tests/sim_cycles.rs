//! Whole cycles against the simulated cell: with scatter and noise off, what
//! it measures is exactly the process model; its clock advances by the cycle's
//! durations; the environment and the tape batches move the threshold; an
//! overdosed specimen is marked; a fault leaves the lamp off.

use engine::design::Schedule;
use engine::interpreter::{NoHooks, run};
use engine::plan::parse;
use engine::record::{CycleRecord, CycleStatus};
use sim::cellfile::parse as parse_cell;
use sim::process::expected_beta;
use sim::{CellFile, SimCell};

const QUIET: &str = "version: 1\nname: quiet\nkind: sim\nprocess: {scatter_deg: 0, alpha_scatter_deg: 0, feed_scatter_mm: 0}\nmeasurement: {beta_noise_deg: 0, alpha_noise_deg: 0, l_noise_mm: 0}\n";

fn cell(extra: &str) -> CellFile {
    parse_cell("quiet.yaml", &format!("{QUIET}{extra}")).unwrap()
}

fn run_plan(design: &str, fixed: &str, cell_file: &CellFile) -> Vec<CycleRecord> {
    let text = format!(
        "version: 1\nname: t\nmaterial: M\nspecimen: {{length_mm: 120, l_mm: 60, alpha_deg: 5, beta_deg: -45}}\nfixed: {fixed}\ndesign:\n{design}\non_fault: continue\n"
    );
    let plan = parse("t.yaml", &text).unwrap();
    engine::plan::check_against_cell(&plan, &cell_file.limits).unwrap();
    let mut sim = SimCell::new(cell_file.clone(), 1);
    let mut rec = Vec::new();
    run(
        &plan,
        &mut Schedule::new(&plan, 1),
        &mut sim,
        &mut rec,
        &mut NoHooks,
    );
    rec
}

#[test]
fn noise_free_measurements_are_the_process_model() {
    let c = cell("");
    let rec = run_plan(
        "  sweep: {heating_s: {from: 0, to: 3, step: 0.5}}",
        "{preheat_s: 2.5}",
        &c,
    );
    assert_eq!(rec.len(), 7);
    for r in &rec {
        let want = expected_beta(&c.process, 2.5, r.heating_s, -45.0, 20.0, 0.0);
        assert!((r.measured_beta_deg.unwrap() - want).abs() < 1e-12, "{r:?}");
        assert_eq!(r.measured_alpha_deg, Some(5.0));
        assert_eq!(r.measured_l_mm, Some(60.0));
        assert_eq!(r.ambient_c, Some(20.0));
        assert_eq!(r.status, CycleStatus::Ok);
        // The simulated clock advances by exactly the cycle's durations.
        let t = c.timing.cycle_s(120.0, 2.5, r.heating_s, -45.0);
        assert!((r.ended_s - r.started_s - t).abs() < 1e-9);
    }
    assert!(rec.windows(2).all(|w| w[1].started_s >= w[0].ended_s));
}

#[test]
fn a_tape_batch_shifts_the_threshold_from_its_specimen_on() {
    let c = cell(
        "batches: [{after_specimens: 3, e50_offset_s: 0.3}, {after_specimens: 5, e50_offset_s: 0.1}]\n",
    );
    let rec = run_plan(
        "  sweep: {heating_s: {values: [0.5]}}\n  replicates: 7",
        "{preheat_s: 2.5}",
        &c,
    );
    for r in &rec {
        let offset = match r.seq {
            0..=2 => 0.0,
            3 | 4 => 0.3,
            _ => 0.4,
        };
        let want = expected_beta(&c.process, 2.5, 0.5, -45.0, 20.0, offset);
        assert!(
            (r.measured_beta_deg.unwrap() - want).abs() < 1e-12,
            "specimen {}",
            r.seq
        );
    }
}

#[test]
fn the_daily_ambient_peaks_at_three_in_the_afternoon() {
    let c = cell("environment: {ambient_c: 20, ambient_daily_c: 5, start_hour: 15}\n");
    let rec = run_plan(
        "  sweep: {heating_s: {values: [0.5]}}",
        "{preheat_s: 2.5}",
        &c,
    );
    // The bend happens a few seconds after the start: still at the peak.
    assert!(
        (rec[0].ambient_c.unwrap() - 25.0).abs() < 1e-3,
        "{:?}",
        rec[0].ambient_c
    );
    let want = expected_beta(&c.process, 2.5, 0.5, -45.0, rec[0].ambient_c.unwrap(), 0.0);
    assert!((rec[0].measured_beta_deg.unwrap() - want).abs() < 1e-12);
}

#[test]
fn an_overdose_is_marked_overheated() {
    let c = cell("");
    let rec = run_plan(
        "  sweep: {preheat_s: {values: [6.5, 7.5]}}",
        "{heating_s: 0.0}",
        &c,
    );
    assert_eq!(rec[0].status, CycleStatus::Ok);
    assert_eq!(rec[1].status, CycleStatus::Overheated);
    assert!(rec[1].measured_beta_deg.is_some());
}

#[test]
fn an_injected_robot_fault_leaves_the_lamp_off_and_the_run_goes_on() {
    let c = cell("faults: {robot_at_specimens: [1]}\n");
    let text = "version: 1\nname: t\nmaterial: M\nspecimen: {length_mm: 120, l_mm: 60, beta_deg: -45}\nfixed: {preheat_s: 3}\ndesign:\n  sweep: {heating_s: {values: [0, 1, 2]}}\non_fault: continue\n";
    let plan = parse("t.yaml", text).unwrap();
    let mut sim = SimCell::new(c, 1);
    let mut rec: Vec<CycleRecord> = Vec::new();
    run(
        &plan,
        &mut Schedule::new(&plan, 1),
        &mut sim,
        &mut rec,
        &mut NoHooks,
    );
    assert!(!sim.lamp_on());
    let statuses: Vec<CycleStatus> = rec.iter().map(|r| r.status).collect();
    assert_eq!(
        statuses,
        vec![CycleStatus::Ok, CycleStatus::Fault, CycleStatus::Ok]
    );
}

/// With 5 % robot faults and 5 % measurement failures, a plan that retries
/// still finishes with every point measured, and every fault is recorded.
#[test]
fn retries_carry_a_plan_through_random_faults() {
    let c = cell("faults: {robot_rate: 0.05, measurement_rate: 0.05}\n");
    let text = "version: 1\nname: t\nmaterial: M\nspecimen: {length_mm: 120, l_mm: 60, beta_deg: -45}\nfixed: {preheat_s: 3}\ndesign:\n  sweep: {heating_s: {from: 0, to: 2.5, step: 0.5}}\n  replicates: 10\non_fault: {retries: 3, then: abort}\n";
    let plan = parse("t.yaml", text).unwrap();
    for seed in 1..=5 {
        let mut sim = SimCell::new(c.clone(), seed);
        let mut rec: Vec<CycleRecord> = Vec::new();
        let s = run(
            &plan,
            &mut Schedule::new(&plan, seed),
            &mut sim,
            &mut rec,
            &mut NoHooks,
        );
        assert_eq!(
            s.status,
            engine::interpreter::RunStatus::Completed,
            "seed {seed}"
        );
        let measured = rec.iter().filter(|r| r.status.measured()).count();
        assert_eq!(measured, 60, "seed {seed}: every point measured");
        let failed: Vec<&CycleRecord> = rec.iter().filter(|r| !r.status.measured()).collect();
        assert!(!failed.is_empty(), "seed {seed}: 10 % faults in 60+ cycles");
        assert!(
            failed.iter().any(|r| r.status == CycleStatus::Fault)
                && failed
                    .iter()
                    .any(|r| r.status == CycleStatus::MeasurementFailed)
        );
        for f in &failed {
            assert!(f.retried && f.reason.is_some(), "{f:?}");
        }
        assert!(!sim.lamp_on());
        // Each point's replicates are all there, once each.
        for p in 0..6 {
            let mut reps: Vec<u32> = rec
                .iter()
                .filter(|r| r.point == p && r.status.measured())
                .map(|r| r.replicate)
                .collect();
            reps.sort();
            assert_eq!(reps, (0..10).collect::<Vec<_>>());
        }
    }
}
