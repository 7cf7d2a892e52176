//! plans/offset_table.yaml on the simulated cell: the table it builds must
//! leave a residual error (on the process model's expected β, commanded
//! through the table) of at most 0.5° RMS over -70°..60°, and no fulcrum worse
//! after correction than before; for the default cell and for a cell with
//! stronger, sign-dependent springback. The paper's rule runs beside it.

use engine::design::{DesignState, Inputs, PlanDesign};
use engine::interpreter::{NoHooks, RunStatus, run};
use engine::offsets::OffsetTable;
use engine::plan::{Plan, parse};
use engine::record::CycleRecord;
use sim::cellfile::{CellFile, parse as parse_cell};
use sim::process::expected_beta;
use sim::{SimCell, load_cell};

#[derive(Clone, Copy, PartialEq)]
enum Variant {
    Fit,
    Paper,
    /// plans/offset_table_auto.yaml: the engine places the fulcrums.
    Auto,
}

fn plan(v: Variant) -> Plan {
    let path = match v {
        Variant::Auto => "../../plans/offset_table_auto.yaml",
        _ => "../../plans/offset_table.yaml",
    };
    let mut text = std::fs::read_to_string(path).unwrap();
    if v == Variant::Paper {
        text = text.replace("rule: fit ", "rule: paper ");
    }
    parse(path, &text).unwrap()
}

/// Runs the plan; the table, the specimens used.
fn build(plan: &Plan, cell: &CellFile, seed: u64) -> (OffsetTable, usize) {
    let mut sim = SimCell::new(cell.clone(), seed);
    let mut design = engine::design::build(plan, &Inputs::seed(seed)).unwrap();
    let mut cycles: Vec<CycleRecord> = Vec::new();
    let s = run(plan, &mut design, &mut sim, &mut cycles, &mut NoHooks);
    assert_eq!(s.status, RunStatus::Completed);
    let PlanDesign::Offset(search) = &design else {
        panic!("an offset design")
    };
    assert!(search.finished());
    assert!(design.planned().unwrap() >= cycles.len());
    let PlanDesign::Offset(search) = design else {
        unreachable!()
    };
    (search.table("TC960", "test", "now"), cycles.len())
}

/// True residual error at `t` commanded through `table` (None: uncorrected).
fn residual(cell: &CellFile, table: Option<&OffsetTable>, t: f64) -> f64 {
    let cmd = table.map(|tb| tb.command(t)).unwrap_or(t);
    expected_beta(&cell.process, 3.0, 1.7, cmd, 20.0, 0.0) - t
}

fn rms(cell: &CellFile, table: Option<&OffsetTable>) -> f64 {
    // Every whole degree of the range, skipping the unbendable |β| < 3°.
    let angles: Vec<f64> = (-70..=60)
        .filter(|a: &i32| a.abs() >= 3)
        .map(f64::from)
        .collect();
    (angles
        .iter()
        .map(|t| residual(cell, table, *t).powi(2))
        .sum::<f64>()
        / angles.len() as f64)
        .sqrt()
}

#[test]
fn the_table_corrects_springback_over_the_range() {
    let default = load_cell("sim").unwrap();
    let strong = parse_cell("strong.yaml", "version: 1\nname: strong\nkind: sim\nprocess: {springback_angle: 0.6, springback_neg_bias: 0.1}\n").unwrap();
    for (name, cell) in [("default", &default), ("strong springback", &strong)] {
        for variant in [Variant::Fit, Variant::Paper, Variant::Auto] {
            let paper = variant == Variant::Paper;
            let p = plan(variant);
            let mut fulcrums = 0;
            let mut worst = 0.0f64;
            let mut used = 0;
            for seed in 1..=5 {
                let (table, n) = build(&p, cell, seed);
                used += n;
                fulcrums += table.fulcrums.len();
                let after = rms(cell, Some(&table));
                worst = worst.max(after);
                for f in &table.fulcrums {
                    let before = residual(cell, None, f.target_deg).abs();
                    let now = residual(cell, Some(&table), f.target_deg).abs();
                    if !paper {
                        assert!(
                            now <= before,
                            "{name} seed {seed}: fulcrum {}° worse after ({now:.2}° > {before:.2}°)",
                            f.target_deg
                        );
                    }
                }
            }
            eprintln!(
                "{name}, {}: RMS before {:.2}°, after (worst of 5 seeds) {:.2}°, {:.1} specimens and {:.1} fulcrums per table",
                match variant {
                    Variant::Fit => "given fulcrums, rule fit",
                    Variant::Paper => "given fulcrums, rule paper (1.5°)",
                    Variant::Auto => "engine-placed fulcrums, rule fit",
                },
                rms(cell, None),
                worst,
                used as f64 / 5.0,
                fulcrums as f64 / 5.0
            );
            if !paper {
                assert!(
                    worst <= 0.5,
                    "{name}: RMS after correction {worst:.2}° > 0.5°"
                );
            }
        }
    }
}
