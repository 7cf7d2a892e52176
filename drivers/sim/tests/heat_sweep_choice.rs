//! Whole runs of plans/heat_sweep.yaml on the simulated cell: the heating time
//! it chooses must cost, on the process model's expected β, within 2 % of the
//! compromise objective's optimum in the median over 20 seeds and within 5 %
//! for every seed.

use engine::design::Schedule;
use engine::interpreter::{NoHooks, RunStatus, run};
use engine::plan::{Objective, parse};
use engine::record::CycleRecord;
use sim::process::expected_beta;
use sim::{SimCell, load_cell};

fn plan() -> engine::plan::Plan {
    let path = "../../plans/heat_sweep.yaml";
    parse(path, &std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn chosen_heating_time_is_near_the_optimal_compromise() {
    let plan = plan();
    let cell_file = load_cell("sim").unwrap();
    let Objective::Compromise { per_deg, per_s } = plan.choose.as_ref().unwrap().objective else {
        panic!("heat_sweep uses the compromise objective")
    };
    let p = plan.fixed_preheat_s.unwrap();
    let target = plan.specimen.beta_deg;
    let true_cost = |h: f64| {
        let b = expected_beta(&cell_file.process, p, h, target, 20.0, 0.0);
        per_deg * (b - target).abs() + per_s * (p + h)
    };
    // The optimum over the swept range, on a fine grid.
    let optimum = (0..=25_000)
        .map(|i| true_cost(i as f64 * 1e-4))
        .fold(f64::INFINITY, f64::min);

    let mut ratios = Vec::new();
    for seed in 1..=20u64 {
        let mut cell = SimCell::new(cell_file.clone(), seed);
        let mut cycles: Vec<CycleRecord> = Vec::new();
        let mut design = Schedule::new(&plan, seed);
        let summary = run(&plan, &mut design, &mut cell, &mut cycles, &mut NoHooks);
        assert_eq!(summary.status, RunStatus::Completed);
        assert_eq!(cycles.len(), 12);
        let report = engine::fit::choose(&plan, &cycles, seed).unwrap();
        let chosen = &report.choices[0];
        let ratio = true_cost(chosen.value) / optimum - 1.0;
        eprintln!(
            "seed {seed}: heating_s {:.3}, cost +{:.2} %",
            chosen.value,
            100.0 * ratio
        );
        ratios.push(ratio);
    }
    ratios.sort_by(f64::total_cmp);
    let median = (ratios[9] + ratios[10]) / 2.0;
    eprintln!(
        "median +{:.2} %, worst +{:.2} %",
        100.0 * median,
        100.0 * ratios[19]
    );
    assert!(median <= 0.02, "median excess cost {median}");
    assert!(ratios[19] <= 0.05, "worst excess cost {}", ratios[19]);
}

#[test]
fn same_seed_same_run() {
    let plan = plan();
    let cell_file = load_cell("sim").unwrap();
    let go = |seed| {
        let mut cell = SimCell::new(cell_file.clone(), seed);
        let mut cycles: Vec<CycleRecord> = Vec::new();
        run(
            &plan,
            &mut Schedule::new(&plan, seed),
            &mut cell,
            &mut cycles,
            &mut NoHooks,
        );
        cycles
    };
    assert_eq!(go(3), go(3));
    assert_ne!(go(3), go(4));
}
