//! The dry run of every shipped plan (plans/*.yaml at the repository root),
//! with and without the files its design reads, and the one constructor's
//! refusals when a needed parameter-file is missing.

use engine::design::{DesignState, DryRun, Inputs, PlanDesign, build, describe, needs};
use engine::limits::Timing;
use engine::offsets::{Fulcrum, OffsetTable};
use engine::params::{ParamEntry, ParamFile};
use engine::plan::{Plan, parse};

const PLANS: &[(&str, &str)] = &[
    (
        "adaptive_heating",
        include_str!("../../plans/adaptive_heating.yaml"),
    ),
    (
        "adaptive_surface",
        include_str!("../../plans/adaptive_surface.yaml"),
    ),
    ("factorial", include_str!("../../plans/factorial.yaml")),
    ("heat_sweep", include_str!("../../plans/heat_sweep.yaml")),
    (
        "heating_curve",
        include_str!("../../plans/heating_curve.yaml"),
    ),
    ("nightly", include_str!("../../plans/nightly.yaml")),
    (
        "offset_table",
        include_str!("../../plans/offset_table.yaml"),
    ),
    (
        "offset_table_auto",
        include_str!("../../plans/offset_table_auto.yaml"),
    ),
    (
        "offset_table_nightly",
        include_str!("../../plans/offset_table_nightly.yaml"),
    ),
];

fn plan(name: &str) -> Plan {
    let (_, text) = PLANS
        .iter()
        .find(|(n, _)| *n == name)
        .expect("a shipped plan");
    parse(&format!("plans/{name}.yaml"), text).expect("shipped plans validate")
}

/// A parameter-file as a heating search writes one: entries at -45° and
/// -30° (each reaching 20° on its side).
fn params() -> ParamFile {
    let mut p = ParamFile::new("TC960");
    for (beta, h) in [(-45.0, 1.7), (-30.0, 1.3)] {
        p.upsert(ParamEntry {
            beta_deg: beta,
            preheat_s: 3.0,
            heating_s: h,
            run_id: "r".into(),
            updated_at: "t".into(),
            expected_beta_deg: None,
            reason: None,
        });
    }
    p
}

fn offsets() -> OffsetTable {
    OffsetTable {
        version: 1,
        material: "TC960".into(),
        run_id: "r".into(),
        created_at: "t".into(),
        preheat_s: 3.0,
        heating_s: 1.7,
        reason: None,
        fulcrums: [(-45.0, -2.0), (-30.0, -1.2)]
            .iter()
            .map(|(t, c)| Fulcrum {
                target_deg: *t,
                correction_deg: *c,
                specimens: 3,
                se_deg: 0.1,
                error_before_deg: None,
                error_after_deg: None,
            })
            .collect(),
    }
}

fn yaml(d: &DryRun) -> String {
    engine::yaml::to_string(d).expect("a dry run serialises")
}

#[test]
fn every_shipped_plan_is_described_without_its_files() {
    for (name, _) in PLANS {
        let p = plan(name);
        let d = describe(&p, &Inputs::seed(1), &Timing::default());
        insta::assert_snapshot!(format!("dry_run_{name}"), yaml(&d));
    }
}

#[test]
fn the_designs_that_read_files_are_described_with_them() {
    let (p, o) = (params(), offsets());
    let inputs = Inputs {
        run_seed: 1,
        params: Some(&p),
        offsets: Some(&o),
    };
    for name in ["nightly", "offset_table_nightly"] {
        let d = describe(&plan(name), &inputs, &Timing::default());
        insta::assert_snapshot!(format!("dry_run_{name}_with_files"), yaml(&d));
    }
}

/// The dry run of an offset table describes the search's first round (each
/// fulcrum bent as commanded at the plan's times), not a static schedule.
#[test]
fn an_offset_tables_first_round_is_its_fulcrums() {
    let p = plan("offset_table");
    let DryRun::OffsetTable(d) = describe(&p, &Inputs::seed(1), &Timing::default()) else {
        panic!("an offset-table dry run")
    };
    let engine::plan::Design::OffsetTable(o) = &p.design else {
        panic!("an offset-table design")
    };
    let targets: Vec<f64> = d.first_round.iter().map(|f| f.beta_target_deg).collect();
    assert_eq!(targets, o.spec.fulcrums_deg);
    for f in &d.first_round {
        assert_eq!(f.beta_cmd_deg, f.beta_target_deg);
        assert_ne!(f.beta_target_deg, 0.0);
        assert_eq!(f.specimens, o.spec.replicates);
        assert_eq!(f.heating_s, p.fixed_heating_s);
    }
    assert_eq!(d.max_specimens, p.design.cycles());
}

#[test]
fn a_control_without_its_parameter_file_names_the_plan_that_makes_one() {
    let p = plan("nightly");
    assert_eq!(needs(&p).params, Some("params/TC960.yaml"));
    assert_eq!(needs(&p).offsets, Some("params/TC960.offsets.yaml"));
    let e = build(&p, &Inputs::seed(1))
        .err()
        .expect("no parameter-file: refused");
    let text = e.to_string();
    assert!(text.starts_with("params/TC960.yaml: "), "{text}");
    assert!(text.contains("plans/adaptive_heating.yaml"), "{text}");
    assert_eq!(text.matches("params/TC960.yaml").count(), 1, "{text}");

    let DryRun::Control(d) = describe(&p, &Inputs::seed(1), &Timing::default()) else {
        panic!("a control dry run")
    };
    assert!(!d.params_given && d.specimens.iter().all(|s| s.heating_s.is_none()));
    assert_eq!(d.refused.as_deref(), Some(text.as_str()));
    assert_eq!(d.specimens.len(), p.design.cycles());
}

#[test]
fn a_control_with_its_files_runs_the_parameter_files_times_through_the_table() {
    let (pf, o) = (params(), offsets());
    let p = plan("nightly");
    let inputs = Inputs {
        run_seed: 1,
        params: Some(&pf),
        offsets: Some(&o),
    };
    let Ok(PlanDesign::Control(mut night)) = build(&p, &inputs) else {
        panic!("a control night")
    };
    let first = night.schedule.next_point().expect("a first specimen");
    assert_eq!((first.beta_target_deg, first.heating_s), (-45.0, 1.7));
    assert_eq!(first.beta_cmd_deg, -47.0);
    assert_eq!(night.schedule.planned(), Some(p.design.cycles()));
    assert_eq!(night.spec.recalibrate.len(), 2);
}

#[test]
fn an_offset_search_on_the_parameter_file_needs_it_and_its_angles() {
    let p = plan("offset_table_nightly");
    assert_eq!(needs(&p).params, Some("params/TC960.yaml"));
    let e = build(&p, &Inputs::seed(1)).err().expect("refused");
    assert!(e.to_string().starts_with("params/TC960.yaml: "), "{e}");
    // -65° is beyond the reach of the -45° entry of a file without it.
    let mut short = ParamFile::new("TC960");
    short.entries = params().entries[1..].to_vec();
    let inputs = Inputs {
        run_seed: 1,
        params: Some(&short),
        offsets: None,
    };
    let e = build(&p, &inputs).err().expect("an angle not covered");
    assert!(e.to_string().contains("-65"), "{e}");
    let pf = params();
    let inputs = Inputs {
        params: Some(&pf),
        ..inputs
    };
    let Ok(PlanDesign::Offset(search)) = build(&p, &inputs) else {
        panic!("an offset search")
    };
    let q = search.queued();
    let at45 = q.iter().find(|c| c.beta_target_deg == -45.0).unwrap();
    assert_eq!((at45.preheat_s, at45.heating_s), (3.0, 1.7));
}
