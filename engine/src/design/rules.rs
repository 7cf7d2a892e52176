//! The rules of what a run writes besides its own folder, as pure functions:
//! which parameter-file entries a choice sets, when and where an offset
//! table goes, and which plans a control night starts after its chart point.
//! The caller writes the files; only a completed run may touch them.

use super::control::ChartPoint;
use super::offset::OffsetSearch;
use crate::fit::ChoiceReport;
use crate::offsets::OffsetTable;
use crate::params::ParamEntry;
use crate::plan::{ControlSpec, Design, Objective, Plan};

/// The parameter-file entries a completed run's choice sets (to be written
/// to the plan's `choose.write`): one per feasible choice, the times rounded
/// to the lamp timer's millisecond, the expected β to 0.01°.
pub fn param_entries(
    plan: &Plan,
    report: &ChoiceReport,
    run_id: &str,
    at: &str,
) -> Vec<ParamEntry> {
    let Some(c) = &plan.choose else {
        return Vec::new();
    };
    report
        .choices
        .iter()
        .filter(|ch| ch.feasible)
        .map(|ch| ParamEntry {
            beta_deg: ch.beta_target_deg,
            preheat_s: round_ms(ch.preheat_s),
            heating_s: round_ms(ch.heating_s),
            run_id: run_id.into(),
            updated_at: at.into(),
            expected_beta_deg: Some((ch.expected_beta_deg * 100.0).round() / 100.0),
            reason: Some(format!(
                "{}: {} choice of {}",
                plan.name,
                objective_name(&c.objective),
                ch.parameter
            )),
        })
        .collect()
}

fn round_ms(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// How a parameter-file entry names the objective that chose it.
pub fn objective_name(o: &Objective) -> String {
    match o {
        Objective::LeastDeviation => "least-deviation".into(),
        Objective::Compromise { per_deg, per_s } => {
            format!("compromise ({per_deg}/°, {per_s}/s)")
        }
        Objective::FastestWithin { tolerance_deg, .. } => {
            format!("fastest within {tolerance_deg}°")
        }
    }
}

/// The offset table a search has built so far, with the reason it records.
pub fn offset_table(plan: &Plan, search: &OffsetSearch, run_id: &str, at: &str) -> OffsetTable {
    let mut table = search.table(&plan.material, run_id, at);
    table.reason = Some(format!(
        "{}: {} fulcrums, {} rounds",
        plan.name,
        table.fulcrums.len(),
        search.rounds().len()
    ));
    table
}

/// Where the offset table goes: the plan's `write`, only when the run
/// completed and the search finished (a cut-short search's table is kept in
/// the run folder only).
pub fn offset_table_to_write<'a>(
    plan: &'a Plan,
    search: &OffsetSearch,
    completed: bool,
) -> Option<&'a str> {
    match &plan.design {
        Design::OffsetTable(o) if completed && search.finished() => o.spec.write.as_deref(),
        _ => None,
    }
}

/// The plans a nightly run starts after its chart point, in turn: the
/// recalibration plans on a signal of a completed run, else none.
pub fn recalibration(spec: &ControlSpec, point: &ChartPoint, completed: bool) -> Vec<String> {
    if point.signal && completed {
        spec.recalibrate.clone()
    } else {
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::DesignState;
    use crate::fit::Chosen;
    use crate::plan::{Factor, parse};
    use crate::record::{CycleRecord, CycleStatus, Phase};

    const SWEEP: &str = "version: 1\nname: hs\nmaterial: TC960\nspecimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}\nfixed: {preheat_s: 3.0}\ndesign:\n  sweep: {heating_s: {from: 0, to: 2.5, step: 0.5}}\nchoose: {parameter: heating_s, objective: {compromise: {per_deg: 1, per_s: 0.25}}, write: params/TC960.yaml}\n";

    fn chosen(beta: f64, heating_s: f64, feasible: bool) -> Chosen {
        Chosen {
            parameter: Factor::HeatingS,
            value: heating_s,
            preheat_s: 3.0,
            heating_s,
            beta_target_deg: beta,
            expected_beta_deg: beta + 0.123_456,
            expected_deviation_deg: 0.123_456,
            process_time_s: 3.0 + heating_s,
            cost: 1.0,
            interval: [heating_s, heating_s],
            preheat_interval: None,
            models: Vec::new(),
            feasible,
            within_probability: None,
            uncalibrated: Default::default(),
        }
    }

    #[test]
    fn a_choice_writes_its_feasible_entries_rounded_with_the_reason() {
        let plan = parse("hs.yaml", SWEEP).unwrap();
        let report = ChoiceReport {
            parameter: Factor::HeatingS,
            objective: plan.choose.as_ref().unwrap().objective,
            groups: Vec::new(),
            surfaces: Vec::new(),
            choices: vec![chosen(-45.0, 1.234_567, true), chosen(-30.0, 2.0, false)],
        };
        let e = param_entries(&plan, &report, "run-1", "2026-01-01T00:00:00Z");
        assert_eq!(e.len(), 1, "the infeasible choice writes nothing");
        assert_eq!((e[0].beta_deg, e[0].heating_s), (-45.0, 1.235));
        assert_eq!(e[0].expected_beta_deg, Some(-44.88));
        assert_eq!(
            e[0].reason.as_deref(),
            Some("hs: compromise (1/°, 0.25/s) choice of heating_s")
        );
        assert_eq!(
            (e[0].run_id.as_str(), e[0].updated_at.as_str()),
            ("run-1", "2026-01-01T00:00:00Z")
        );
    }

    fn finish(search: &mut OffsetSearch, stop_after: Option<usize>) {
        let mut seq = 0;
        while let Some(p) = search.next_point() {
            if stop_after == Some(seq as usize) {
                return;
            }
            let b = 0.95 * p.beta_cmd_deg;
            search.observe(&CycleRecord {
                measured_beta_deg: Some(b),
                beta_error_deg: Some(b - p.beta_target_deg),
                status: CycleStatus::Ok,
                phase: Phase::Cut,
                ..CycleRecord::commanded(seq, &p, 120.0, 60.0, 0.0, 0.0)
            });
            seq += 1;
        }
    }

    #[test]
    fn an_offset_table_is_written_only_by_a_completed_finished_search() {
        let text = "version: 1\nname: ot\nmaterial: TC960\nspecimen: {length_mm: 120, l_mm: 60, alpha_deg: 0}\nfixed: {preheat_s: 3.0, heating_s: 1.7}\ndesign:\n  offset_table:\n    fulcrums_deg: [-60, -30]\n    replicates: 2\n    write: params/TC960.offsets.yaml\n";
        let plan = parse("ot.yaml", text).unwrap();
        let build = || match crate::design::build(&plan, &crate::design::Inputs::seed(1)) {
            Ok(crate::design::PlanDesign::Offset(s)) => s,
            _ => panic!("an offset search"),
        };
        let mut done = build();
        finish(&mut done, None);
        assert_eq!(
            offset_table_to_write(&plan, &done, true),
            Some("params/TC960.offsets.yaml")
        );
        assert_eq!(offset_table_to_write(&plan, &done, false), None);
        let mut cut = build();
        finish(&mut cut, Some(3));
        assert_eq!(offset_table_to_write(&plan, &cut, true), None);
        let t = offset_table(&plan, &done, "r", "now");
        assert_eq!(t.reason.as_deref(), Some("ot: 2 fulcrums, 2 rounds"));
    }

    #[test]
    fn only_a_signal_of_a_completed_night_starts_the_recalibration() {
        let spec = ControlSpec {
            beta_deg: vec![-45.0],
            replicates: 3,
            params: "p.yaml".into(),
            offsets: None,
            lambda: 0.3,
            false_alarm_rate: 0.01,
            tolerance_deg: 0.5,
            recalibrate: vec!["a.yaml".into(), "b.yaml".into()],
        };
        let point = |signal| ChartPoint {
            run_id: "r".into(),
            mean_error_deg: 1.0,
            sd_deg: 0.1,
            n: 3,
            ewma_deg: 1.0,
            limit_deg: 0.5,
            baseline_deg: None,
            drift_limit_deg: None,
            shift_limit_deg: None,
            signal,
            rule: signal.then_some(crate::design::control::Rule::Tolerance),
            recalibrated: false,
            recalibration_runs: Vec::new(),
        };
        assert_eq!(
            recalibration(&spec, &point(true), true),
            ["a.yaml", "b.yaml"]
        );
        assert!(recalibration(&spec, &point(true), false).is_empty());
        assert!(recalibration(&spec, &point(false), true).is_empty());
    }
}
