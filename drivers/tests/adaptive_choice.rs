//! Whole searches on the simulated cell, judged against its truth (the
//! process model's expected β) over 20 seeds: the two-parameter surface
//! chooses preheat and heating within 2 % of the compromise's optimal cost
//! (median), from the paper's Table 5 grid and from the adaptive design; the
//! one-parameter adaptive search does as well as the plan's sweep with fewer
//! specimens. Run with `--nocapture` for the figures.

use drivers::load_cell;
use drivers::simulate::{Options, simulate, summarise};
use engine::plan::parse;

fn plan_file(name: &str) -> String {
    let path = format!("{}/../plans/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).unwrap()
}

fn judged(name: &str, text: &str) -> drivers::simulate::Summary {
    let plan = parse(name, text).unwrap();
    let cell = load_cell("sim").unwrap();
    engine::plan::check_against_cell(&plan, &cell.limits).unwrap();
    let opts = Options {
        replicates: 20,
        seed: 1,
        vary: Vec::new(),
        threads: 2,
    };
    let outcomes = simulate(&plan, &cell, &opts, &|_| {}).unwrap();
    assert!(outcomes.iter().all(|o| o.status == "completed"));
    let s = summarise(&outcomes);
    eprintln!(
        "{name}: specimens median {}, relative regret median {:.2} % p90 {:.2} %, |error| median {:.3} s, {} choices",
        s.specimens.median,
        100.0 * s.relative_regret.median,
        100.0 * s.relative_regret.p90,
        s.abs_error_s.median,
        s.chosen
    );
    s
}

#[test]
fn surfaces_choose_both_times_within_two_percent_of_the_optimal_cost() {
    let grid = plan_file("factorial.yaml").replace(
        "  parameter: heating_s",
        "  parameter: [preheat_s, heating_s]",
    );
    assert!(grid.contains("[preheat_s, heating_s]"));
    let g = judged("Table 5 grid", &grid);
    assert_eq!(g.specimens.median, 24.0);
    assert_eq!(g.chosen, 40, "both targets chosen in every replicate");
    assert!(g.relative_regret.median <= 0.02, "{:?}", g.relative_regret);

    let a = judged("adaptive surface", &plan_file("adaptive_surface.yaml"));
    assert!(a.specimens.max <= 24.0);
    assert_eq!(a.chosen, 40);
    assert!(a.relative_regret.median <= 0.02, "{:?}", a.relative_regret);
}

#[test]
fn the_adaptive_heating_search_matches_the_sweep_with_fewer_specimens() {
    let sweep = judged("heat_sweep", &plan_file("heat_sweep.yaml"));
    let adaptive = judged("adaptive_heating", &plan_file("adaptive_heating.yaml"));
    assert!(adaptive.specimens.max <= 9.0);
    assert!(adaptive.specimens.median < sweep.specimens.median);
    assert!(
        adaptive.relative_regret.median <= 0.02,
        "{:?}",
        adaptive.relative_regret
    );
    // Within a margin of the sweep's spread of outcomes.
    assert!(
        adaptive.relative_regret.p90 <= sweep.relative_regret.p90 + 0.02,
        "adaptive {:?} vs sweep {:?}",
        adaptive.relative_regret,
        sweep.relative_regret
    );
}
