//! Every refusal the plan language promises, data-driven: each case is a plan
//! text, the key path that must be named, a fragment of the message, and the
//! line the error must point at. Nothing of a refused plan may run, so these
//! are checked before any cell exists (parse) or before the first cycle
//! (check_against_cell).

use engine::cell::CellLimits;
use engine::plan::{check_against_cell, parse};
use engine::{Error, Issue};

const BASE: &str = "version: 1
name: t
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  sweep: {heating_s: {from: 0.0, to: 2.5, step: 0.5}}
  replicates: 2
choose:
  parameter: heating_s
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
";

/// Parses and checks against the default cell limits; the first issue.
fn first_issue(text: &str) -> (Issue, bool) {
    let err = match parse("plan.yaml", text) {
        Ok(plan) => {
            check_against_cell(&plan, &CellLimits::default()).expect_err("plan must be refused")
        }
        Err(e) => e,
    };
    let syntax = matches!(err, Error::Syntax { .. });
    (err.issues()[0].clone(), syntax)
}

struct Case {
    name: &'static str,
    from: &'static str,
    to: &'static str,
    path: &'static str,
    fragment: &'static str,
    line: usize,
    suggestion: Option<&'static str>,
}

const CASES: &[Case] = &[
    Case {
        name: "yaml syntax",
        from: "replicates: 2",
        to: "replicates: [2",
        path: "",
        fragment: "",
        line: 8,
        suggestion: None,
    },
    Case {
        name: "type error",
        from: "replicates: 2",
        to: "replicates: two",
        path: "",
        fragment: "invalid type",
        line: 8,
        suggestion: None,
    },
    Case {
        name: "unknown top-level key",
        from: "material: TC960",
        to: "material: TC960\nmaterail: X",
        path: "",
        fragment: "unknown field `materail`",
        line: 4,
        suggestion: Some("material"),
    },
    Case {
        name: "unknown factor",
        from: "sweep: {heating_s:",
        to: "sweep: {heatng_s:",
        path: "",
        fragment: "unknown field `heatng_s`",
        line: 7,
        suggestion: Some("heating_s"),
    },
    Case {
        name: "unknown range key",
        from: "step: 0.5",
        to: "stp: 0.5",
        path: "",
        fragment: "unknown field `stp`",
        line: 7,
        suggestion: Some("step"),
    },
    Case {
        name: "unknown objective",
        from: "{compromise:",
        to: "{compromize:",
        path: "",
        fragment: "unknown variant `compromize`",
        line: 11,
        suggestion: Some("compromise"),
    },
    Case {
        name: "zero step",
        from: "step: 0.5",
        to: "step: 0",
        path: "design.sweep.heating_s.step",
        fragment: "step of zero",
        line: 7,
        suggestion: None,
    },
    Case {
        name: "empty range",
        from: "from: 0.0, to: 2.5",
        to: "from: 2.5, to: 0.0",
        path: "design.sweep.heating_s",
        fragment: "is empty",
        line: 7,
        suggestion: None,
    },
    Case {
        name: "empty values",
        from: "{from: 0.0, to: 2.5, step: 0.5}",
        to: "{values: []}",
        path: "design.sweep.heating_s.values",
        fragment: "is empty",
        line: 7,
        suggestion: None,
    },
    Case {
        name: "negative level",
        from: "{from: 0.0, to: 2.5, step: 0.5}",
        to: "{values: [1.0, -0.5]}",
        path: "design.sweep.heating_s",
        fragment: "cannot be negative",
        line: 7,
        suggestion: None,
    },
    Case {
        name: "negative fixed time",
        from: "preheat_s: 3.0",
        to: "preheat_s: -1.0",
        path: "fixed.preheat_s",
        fragment: "cannot be negative",
        line: 5,
        suggestion: None,
    },
    Case {
        name: "repeated level",
        from: "{from: 0.0, to: 2.5, step: 0.5}",
        to: "{values: [1.0, 1.0]}",
        path: "design.sweep.heating_s",
        fragment: "twice",
        line: 7,
        suggestion: None,
    },
    Case {
        name: "zero replicates",
        from: "replicates: 2",
        to: "replicates: 0",
        path: "design.replicates",
        fragment: "at least 1",
        line: 8,
        suggestion: None,
    },
    Case {
        name: "fixed and varied",
        from: "fixed: {preheat_s: 3.0}",
        to: "fixed: {preheat_s: 3.0, heating_s: 1.0}",
        path: "fixed.heating_s",
        fragment: "both fixed and varied",
        line: 5,
        suggestion: None,
    },
    Case {
        name: "neither fixed nor varied",
        from: "fixed: {preheat_s: 3.0}\n",
        to: "",
        path: "fixed",
        fragment: "neither fixed nor varied",
        line: 0,
        suggestion: None,
    },
    Case {
        name: "two factors in a sweep",
        from: "sweep: {heating_s:",
        to: "sweep: {preheat_s: {values: [1]}, heating_s:",
        path: "design.sweep",
        fragment: "varies one parameter",
        line: 7,
        suggestion: None,
    },
    Case {
        name: "bending line off the strip",
        from: "l_mm: 60",
        to: "l_mm: 130",
        path: "specimen.l_mm",
        fragment: "must lie on the strip",
        line: 4,
        suggestion: None,
    },
    Case {
        name: "choose an unvaried parameter",
        from: "parameter: heating_s",
        to: "parameter: preheat_s",
        path: "choose.parameter",
        fragment: "does not vary",
        line: 10,
        suggestion: None,
    },
    Case {
        name: "choose an unknown parameter",
        from: "parameter: heating_s",
        to: "parameter: heatin_s",
        path: "choose.parameter",
        fragment: "unknown parameter",
        line: 10,
        suggestion: Some("heating_s"),
    },
    Case {
        name: "calibration scale not positive",
        from: "per_s: 0.5}}",
        to: "per_s: 0.5}}\n  calibration: {interval_scale: 0}",
        path: "choose.calibration.interval_scale",
        fragment: "greater than zero",
        line: 12,
        suggestion: None,
    },
    Case {
        name: "calibration map for an objective without a tolerance",
        from: "per_s: 0.5}}",
        to: "per_s: 0.5}}\n  calibration: {within: [[0, 0], [1, 0.9]]}",
        path: "choose.calibration.within",
        fragment: "only a `fastest_within` objective",
        line: 12,
        suggestion: None,
    },
    Case {
        name: "calibration map not from share 0 to 1",
        from: "{compromise: {per_deg: 1.0, per_s: 0.5}}",
        to: "{fastest_within: {tolerance_deg: 3}}\n  calibration: {within: [[0, 0.2], [0.9, 0.1], [1, 0.9]]}",
        path: "choose.calibration.within",
        fragment: "chances not decreasing",
        line: 12,
        suggestion: None,
    },
    Case {
        name: "negative cost",
        from: "per_s: 0.5",
        to: "per_s: -0.5",
        path: "choose.objective.compromise.per_s",
        fragment: "cannot be negative",
        line: 11,
        suggestion: None,
    },
    Case {
        name: "unsupported version",
        from: "version: 1",
        to: "version: 2",
        path: "version",
        fragment: "not supported",
        line: 1,
        suggestion: None,
    },
    // Refusals against the cell's limits (default cell: β ±90°, α ±45°, lamp 8 s).
    Case {
        name: "beta beyond the cell",
        from: "beta_deg: -45}",
        to: "beta_deg: -120}",
        path: "specimen.beta_deg",
        fragment: "outside the cell's limits",
        line: 4,
        suggestion: None,
    },
    Case {
        name: "alpha beyond the cell",
        from: "alpha_deg: 0",
        to: "alpha_deg: 60",
        path: "specimen.alpha_deg",
        fragment: "outside the cell's limits",
        line: 4,
        suggestion: None,
    },
    Case {
        name: "strip beyond the feed",
        from: "length_mm: 120",
        to: "length_mm: 400",
        path: "specimen.length_mm",
        fragment: "outside the cell's limits",
        line: 4,
        suggestion: None,
    },
    Case {
        name: "dose over the lamp limit",
        from: "preheat_s: 3.0",
        to: "preheat_s: 6.0",
        path: "design.sweep.heating_s",
        fragment: "lamp limit",
        line: 7,
        suggestion: None,
    },
];

#[test]
fn the_base_plan_is_accepted() {
    let plan = parse("plan.yaml", BASE).unwrap();
    check_against_cell(&plan, &CellLimits::default()).unwrap();
    assert_eq!(plan.design.cycles(), 12);
}

#[test]
fn every_refusal_names_its_field_and_line() {
    let mut failures = Vec::new();
    for c in CASES {
        assert!(
            BASE.contains(c.from),
            "case {}: `{}` not in the base plan",
            c.name,
            c.from
        );
        let text = BASE.replacen(c.from, c.to, 1);
        let (issue, syntax) = first_issue(&text);
        let mut bad = Vec::new();
        if issue.path != c.path {
            bad.push(format!("path `{}`", issue.path));
        }
        if !issue.message.contains(c.fragment) {
            bad.push(format!("message `{}`", issue.message));
        }
        if c.line > 0 && issue.line != Some(c.line) {
            bad.push(format!("line {:?}", issue.line));
        }
        if c.suggestion.is_some() && issue.suggestion.as_deref() != c.suggestion {
            bad.push(format!("suggestion {:?}", issue.suggestion));
        }
        if c.path.is_empty() != syntax {
            bad.push("wrong error kind".into());
        }
        if !bad.is_empty() {
            failures.push(format!("{}: {}", c.name, bad.join(", ")));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn all_issues_are_reported_at_once() {
    let text =
        BASE.replacen("step: 0.5", "step: 0", 1)
            .replacen("preheat_s: 3.0", "preheat_s: -1.0", 1);
    let err = parse("plan.yaml", &text).unwrap_err();
    let paths: Vec<&str> = err.issues().iter().map(|i| i.path.as_str()).collect();
    assert!(
        paths.contains(&"fixed.preheat_s") && paths.contains(&"design.sweep.heating_s.step"),
        "{paths:?}"
    );
    let shown = err.to_string();
    assert!(shown.starts_with("plan.yaml:5:"), "{shown}");
}

/// The control chart's limits come from a false-alarm rate; the older
/// `limit_sigma` is refused with what replaces it.
#[test]
fn a_control_plan_names_its_false_alarm_rate() {
    let control = |ewma: &str| {
        format!(
            "version: 1\nname: n\nmaterial: TC960\nspecimen: {{length_mm: 120, l_mm: 60, alpha_deg: 0}}\n\
             design:\n  control:\n    beta_deg: [-45]\n    params: p.yaml\n    ewma: {ewma}\n"
        )
    };
    let plan = parse("plan.yaml", &control("{false_alarm_rate: 0.005}")).unwrap();
    match plan.design {
        engine::plan::Design::Control(c) => assert_eq!(c.false_alarm_rate, 0.005),
        _ => panic!("a control design"),
    }
    let (issue, _) = first_issue(&control("{limit_sigma: 3.0}"));
    assert_eq!(issue.path, "design.control.ewma.limit_sigma");
    assert!(issue.message.contains("false_alarm_rate"), "{issue:?}");
    let (issue, _) = first_issue(&control("{false_alarm_rate: 0.5}"));
    assert_eq!(issue.path, "design.control.ewma.false_alarm_rate");
}
