//! Adaptive searches without a cell: each search is fed observations of a
//! known response (with a fixed noise sequence), so what it asks for next,
//! when it stops and what it notes can be checked exactly; and the plan
//! language's refusals of adaptive designs, each naming its field.

use engine::cell::CellLimits;
use engine::design::{DesignState, Inputs, PlanDesign, build};
use engine::plan::Strategy;
use engine::plan::{check_against_cell, parse};
use engine::record::{CycleRecord, CycleStatus};
use std::fmt::Write;

const BASE: &str = "version: 1
name: t
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  adaptive:
    heating_s: {from: 0.0, to: 2.5}
    strategy: model
    budget: 9
choose:
  parameter: heating_s
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
";

/// A saturating response like the process model's: β (signed) for preheat
/// p, heating h and target b.
fn response(p: f64, h: f64, b: f64) -> f64 {
    let e = p + 0.8 * h - 2.75;
    let phi = 1.0 / (1.0 + (-e / 0.18).exp());
    let k = 0.044 + 0.116 * (-e.max(0.0) / 0.6).exp();
    b * phi * (1.0 - k)
}

/// Runs a plan's design against `f` with a fixed noise sequence; the
/// cycles in order.
fn drive(
    plan_text: &str,
    f: impl Fn(f64, f64, f64) -> f64,
    seed: u64,
) -> (Vec<CycleRecord>, PlanDesign) {
    let plan = parse("plan.yaml", plan_text).unwrap();
    let mut d = build(&plan, &Inputs::seed(seed)).unwrap();
    let noise = [0.4, -0.7, 0.1, 0.9, -0.3, -0.5, 0.6, -0.1, 0.2, -0.8];
    let mut cycles = Vec::new();
    let mut seq = 0u32;
    while let Some(p) = d.next_point() {
        // Asking again before observing gives the same point.
        assert_eq!(d.next_point(), Some(p));
        let mut c = CycleRecord::commanded(seq, &p, 120.0, 60.0, 0.0, 0.0);
        let b = f(p.preheat_s, p.heating_s, p.beta_target_deg) + noise[seq as usize % noise.len()];
        c.status = CycleStatus::Ok;
        c.measured_beta_deg = Some(b);
        c.beta_error_deg = Some(b - p.beta_target_deg);
        d.observe(&c);
        cycles.push(c);
        seq += 1;
        assert!(seq < 1000, "the search does not end");
    }
    (cycles, d)
}

fn render(cycles: &[CycleRecord], d: &PlanDesign) -> String {
    let mut o = String::new();
    for c in cycles {
        writeln!(
            o,
            "{} {} {} p={} h={} β_target={} β={:.2}",
            c.seq,
            c.point,
            c.replicate,
            c.preheat_s,
            c.heating_s,
            c.beta_target_deg,
            c.measured_beta_deg.unwrap()
        )
        .unwrap();
    }
    for n in d.search_notes() {
        writeln!(
            o,
            "note β={} after {}: {}",
            n.beta_target_deg, n.specimens, n.message
        )
        .unwrap();
    }
    o
}

#[test]
fn model_search_stays_in_range_on_the_candidate_grid_and_within_budget() {
    let (cycles, d) = drive(BASE, response, 1);
    assert_eq!(cycles.len(), 9, "{}", render(&cycles, &d));
    for c in &cycles {
        assert!((0.0..=2.5).contains(&c.heating_s));
        assert_eq!(c.preheat_s, 3.0);
        let steps = c.heating_s / 0.05;
        assert!((steps - steps.round()).abs() < 1e-6, "{}", c.heating_s);
    }
    // The pilot spans the range.
    let pilot: Vec<f64> = cycles[..3].iter().map(|c| c.heating_s).collect();
    assert_eq!(pilot, vec![0.0, 1.25, 2.5]);
    assert!(d.search_notes()[0].message.contains("budget"));
}

#[test]
fn searches_match_their_snapshots() {
    let cases = [
        ("model", BASE.to_string()),
        (
            "golden",
            BASE.replace("strategy: model", "strategy: golden"),
        ),
        (
            "bisection",
            BASE.replace("strategy: model", "strategy: bisection")
                .replace(
                    "{compromise: {per_deg: 1.0, per_s: 0.5}}",
                    "{fastest_within: {tolerance_deg: 3.0}}",
                ),
        ),
        (
            "model_stop",
            BASE.replace(
                "budget: 9",
                "budget: 20\n    stop: {resolution_s: 0.15, confidence: 0.8}",
            ),
        ),
    ];
    for (name, text) in cases {
        let (cycles, d) = drive(&text, response, 1);
        insta::assert_snapshot!(format!("adaptive_{name}"), render(&cycles, &d));
    }
}

#[test]
fn a_search_rebuilt_from_its_cycles_asks_for_the_same_next_point() {
    let plan = parse("plan.yaml", &BASE.replace("budget: 9", "budget: 12")).unwrap();
    let (cycles, _) = drive(&BASE.replace("budget: 9", "budget: 12"), response, 7);
    // Interrupted after 6 cycles: a fresh design fed those asks what the
    // uninterrupted one asked for next.
    let mut fresh = build(&plan, &Inputs::seed(7)).unwrap();
    engine::resume::rebuild(&mut fresh, &cycles[..6]).unwrap();
    let next = fresh.next_point().unwrap();
    assert_eq!(next.heating_s, cycles[6].heating_s);
    assert_eq!(next.point, cycles[6].point);
}

#[test]
fn no_bend_in_range_stops_the_search_and_says_so() {
    let (cycles, d) = drive(BASE, |_, _, _| 0.0, 1);
    assert!(
        cycles.len() < 9,
        "it stopped early: {}",
        render(&cycles, &d)
    );
    let notes = d.search_notes();
    assert!(
        notes
            .iter()
            .any(|n| n.message.contains("no threshold in range")),
        "{notes:?}"
    );
}

#[test]
fn a_response_without_the_assumed_shape_sends_the_search_model_free() {
    // β rises, then falls again (say, a damaged matrix): no saturating model
    // fits, so the search says so and goes on by golden section.
    let (cycles, d) = drive(
        BASE,
        |_, h, b| {
            b * if h <= 1.3 {
                0.7 + 0.25 * h
            } else {
                1.0 - 0.5 * (h - 1.3)
            }
        },
        1,
    );
    let notes: Vec<&str> = d
        .search_notes()
        .iter()
        .map(|n| n.message.as_str())
        .collect();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("does not have the assumed shape")
                && n.contains("continuing model-free (golden section)")),
        "{notes:?}\n{}",
        render(&cycles, &d)
    );
    assert!(cycles.len() <= 9);
}

#[test]
fn golden_section_brackets_the_compromise_optimum() {
    // Noise-free: the bracket must close around the true optimum.
    let text = BASE
        .replace("strategy: model", "strategy: golden")
        .replace("budget: 9", "budget: 30\n    stop: {resolution_s: 0.1}");
    let plan = parse("plan.yaml", &text).unwrap();
    let mut d = build(&plan, &Inputs::seed(1)).unwrap();
    let mut seq = 0;
    while let Some(p) = d.next_point() {
        let mut c = CycleRecord::commanded(seq, &p, 120.0, 60.0, 0.0, 0.0);
        c.status = CycleStatus::Ok;
        c.measured_beta_deg = Some(response(p.preheat_s, p.heating_s, -45.0));
        d.observe(&c);
        seq += 1;
    }
    let cost = |h: f64| (response(3.0, h, -45.0) + 45.0).abs() + 0.5 * (3.0 + h);
    let opt = (0..=2500)
        .map(|i| i as f64 * 1e-3)
        .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
        .unwrap();
    let note = &d.search_notes().last().unwrap().message;
    let nums: Vec<f64> = note
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter_map(|t| t.parse().ok())
        .collect();
    assert!(
        nums.len() >= 2 && nums[0] <= opt + 0.05 && nums[1] >= opt - 0.05,
        "{note} vs optimum {opt}"
    );
}

#[test]
fn two_parameter_search_covers_both_targets() {
    let text = "version: 1
name: t
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0}
design:
  adaptive:
    preheat_s: {from: 1.0, to: 3.0}
    heating_s: {from: 0.0, to: 3.0}
    beta_deg: {values: [-30, -45]}
    budget: 8
    step_s: 0.1
choose:
  parameter: [preheat_s, heating_s]
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
";
    let (cycles, d) = drive(text, response, 3);
    let n30 = cycles.iter().filter(|c| c.beta_target_deg == -30.0).count();
    let n45 = cycles.iter().filter(|c| c.beta_target_deg == -45.0).count();
    assert_eq!((n30, n45), (8, 8), "{}", render(&cycles, &d));
    assert!(
        cycles
            .iter()
            .all(|c| (1.0..=3.0).contains(&c.preheat_s) && (0.0..=3.0).contains(&c.heating_s))
    );
}

struct Refusal {
    name: &'static str,
    from: &'static str,
    to: &'static str,
    path: &'static str,
    fragment: &'static str,
}

const REFUSALS: &[Refusal] = &[
    Refusal {
        name: "no budget",
        from: "    budget: 9\n",
        to: "",
        path: "design.adaptive",
        fragment: "needs a specimen budget",
    },
    Refusal {
        name: "range past the lamp limit",
        from: "to: 2.5}",
        to: "to: 6.0}",
        path: "design.adaptive.heating_s",
        fragment: "lamp limit",
    },
    Refusal {
        name: "unknown strategy",
        from: "strategy: model",
        to: "strategy: modle",
        path: "design.adaptive.strategy",
        fragment: "unknown strategy",
    },
    Refusal {
        name: "budget within the pilot",
        from: "budget: 9",
        to: "budget: 3",
        path: "design.adaptive.budget",
        fragment: "pilot",
    },
    Refusal {
        name: "empty range",
        from: "to: 2.5}",
        to: "to: 0.0}",
        path: "design.adaptive.heating_s.to",
        fragment: "greater than",
    },
    Refusal {
        name: "choose what is not searched",
        from: "  parameter: heating_s",
        to: "  parameter: [preheat_s, heating_s]",
        path: "choose.parameter",
        fragment: "does not vary preheat_s",
    },
    Refusal {
        name: "no choose section",
        from: "choose:\n  parameter: heating_s\n  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}\n",
        to: "",
        path: "design.adaptive",
        fragment: "choose",
    },
    Refusal {
        name: "replicates beside an adaptive design",
        from: "    budget: 9\n",
        to: "    budget: 9\n  replicates: 2\n",
        path: "design.replicates",
        fragment: "decides its own replicates",
    },
    Refusal {
        name: "fixed and searched",
        from: "fixed: {preheat_s: 3.0}",
        to: "fixed: {preheat_s: 3.0, heating_s: 1.0}",
        path: "fixed.heating_s",
        fragment: "both fixed and varied",
    },
    Refusal {
        name: "confidence without resolution",
        from: "    budget: 9\n",
        to: "    budget: 9\n    stop: {confidence: 0.9}\n",
        path: "design.adaptive.stop",
        fragment: "resolution_s",
    },
];

fn first_issue(text: &str) -> engine::Issue {
    let err = match parse("plan.yaml", text) {
        Ok(plan) => {
            check_against_cell(&plan, &CellLimits::default()).expect_err("plan must be refused")
        }
        Err(e) => e,
    };
    err.issues()[0].clone()
}

#[test]
fn the_base_plan_is_accepted() {
    let plan = parse("plan.yaml", BASE).unwrap();
    check_against_cell(&plan, &CellLimits::default()).unwrap();
    assert_eq!(plan.design.cycles(), 9);
    let engine::plan::Design::Adaptive(a) = &plan.design else {
        panic!("an adaptive design: {:?}", plan.design)
    };
    assert_eq!(a.strategy, Strategy::Model);
    assert_eq!(a.targets, vec![-45.0]);
}

#[test]
fn every_adaptive_refusal_names_its_field_and_line() {
    let mut failures = Vec::new();
    for c in REFUSALS.iter().filter(|c| !c.path.is_empty()) {
        assert!(
            BASE.contains(c.from),
            "case {}: `{}` not in the base",
            c.name,
            c.from
        );
        let issue = first_issue(&BASE.replacen(c.from, c.to, 1));
        if issue.path != c.path || !issue.message.contains(c.fragment) || issue.line.is_none() {
            failures.push(format!(
                "{}: {} {:?}: {}",
                c.name, issue.path, issue.line, issue.message
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn strategies_that_cannot_serve_the_objective_are_refused() {
    let cases = [
        (
            "golden",
            "{fastest_within: {tolerance_deg: 3.0}}",
            "needs `bisection`",
        ),
        (
            "bisection",
            "{compromise: {per_deg: 1.0, per_s: 0.5}}",
            "needs `golden`",
        ),
    ];
    for (strategy, objective, fragment) in cases {
        let text = BASE
            .replace("strategy: model", &format!("strategy: {strategy}"))
            .replace("{compromise: {per_deg: 1.0, per_s: 0.5}}", objective);
        let issue = first_issue(&text);
        assert_eq!(issue.path, "design.adaptive.strategy", "{strategy}");
        assert!(issue.message.contains(fragment), "{}", issue.message);
    }
    // Model-free strategies search one parameter.
    let two = BASE
        .replace("fixed: {preheat_s: 3.0}\n", "")
        .replace(
            "    heating_s: {from: 0.0, to: 2.5}",
            "    preheat_s: {from: 1.0, to: 3.0}\n    heating_s: {from: 0.0, to: 2.5}",
        )
        .replace("strategy: model", "strategy: golden")
        .replace(
            "  parameter: heating_s",
            "  parameter: [preheat_s, heating_s]",
        );
    let issue = first_issue(&two);
    assert!(
        issue.message.contains("searches one parameter"),
        "{}",
        issue.message
    );
}
