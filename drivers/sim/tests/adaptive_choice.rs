//! Whole searches on the simulated cell, judged against its truth (the
//! process model's expected β) over 20 seeds: the two-parameter surface
//! chooses preheat and heating within 2 % of the compromise's optimal cost
//! (median), from the paper's Table 5 grid and from the adaptive design; the
//! one-parameter adaptive search does as well as the plan's sweep with fewer
//! specimens; a tolerance choice over both parameters takes the asked
//! confidence. Run with `--nocapture` for the figures.

use engine::plan::parse;
use sim::load_cell;
use sim::simulate::{Options, simulate, summarise};

fn plan_file(name: &str) -> String {
    let path = format!("../../plans/{name}");
    std::fs::read_to_string(path).unwrap()
}

fn outcomes(name: &str, text: &str) -> Vec<sim::simulate::Outcome> {
    let plan = parse(name, text).unwrap();
    let cell = load_cell("sim").unwrap();
    engine::plan::check_against_cell(&plan, &cell.limits).unwrap();
    let opts = Options {
        replicates: 20,
        seed: 1,
        vary: Vec::new(),
        threads: 2,
        models: sim::Models::default(),
    };
    let outcomes = simulate(&plan, &cell, &opts, &|_| {}).unwrap();
    assert!(outcomes.iter().all(|o| o.status == "completed"));
    outcomes
}

fn judged(name: &str, text: &str) -> sim::simulate::Summary {
    let s = summarise(&outcomes(name, text));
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

#[test]
fn a_tolerance_choice_over_both_parameters_takes_the_asked_confidence() {
    let grid = |confidence: f64| {
        plan_file("factorial.yaml")
            .replace(
                "  parameter: heating_s",
                "  parameter: [preheat_s, heating_s]",
            )
            .replace(
                "{compromise: {per_deg: 1.0, per_s: 0.5}}",
                &format!("{{fastest_within: {{tolerance_deg: 3.0, confidence: {confidence}}}}}"),
            )
    };
    assert!(grid(0.5).contains("fastest_within"));
    // The same seeds measure the same specimens: only the choice differs.
    let bold = outcomes("confidence 0.5", &grid(0.5));
    let safe = outcomes("confidence 0.95", &grid(0.95));
    let mut claimed = 0;
    for (b, s) in bold.iter().zip(&safe) {
        for (tb, ts) in b.targets.iter().zip(&s.targets) {
            let (pb, ps) = (
                tb.within_probability.unwrap(),
                ts.within_probability.unwrap(),
            );
            assert!(
                ts.cost_chosen.unwrap() >= tb.cost_chosen.unwrap() - 1e-9 || ps < 0.95,
                "replicate {}: asking more confidence chose a shorter time",
                b.replicate
            );
            assert_eq!(ts.confident, Some(ps >= 0.95 - 1e-12));
            assert_eq!(tb.confident, Some(pb >= 0.5 - 1e-12));
            claimed += usize::from(ts.confident == Some(true));
        }
    }
    assert!(claimed > 0, "some choices reach 95 %");
    let (sb, ss) = (summarise(&bold), summarise(&safe));
    eprintln!(
        "tolerance over both times: within at confidence 0.5 {:?}, at 0.95 {:?} (claimed {:?}, of those within {:?})",
        sb.meets_tolerance, ss.meets_tolerance, ss.confident, ss.meets_when_confident
    );
    assert!(ss.meets_tolerance.unwrap() >= sb.meets_tolerance.unwrap());
}
