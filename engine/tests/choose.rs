//! The fits and the choice against known curves: noise-free data from a
//! known saturating curve must give back the objective's optimum on that
//! curve, for each objective.

use engine::fit::{Chosen, choose};
use engine::plan::{Plan, parse};
use engine::record::{CycleRecord, CycleStatus, Phase};

fn truth(h: f64) -> f64 {
    // A threshold-exponential curve, as a shape the models can represent.
    -43.0 * (1.0 - (-(h + 0.6f64).max(0.0) / 0.5).exp())
}

fn plan(objective: &str, model: &str) -> Plan {
    let text = format!(
        "version: 1\nname: t\nmaterial: M\nspecimen: {{length_mm: 120, l_mm: 60, beta_deg: -45}}\nfixed: {{preheat_s: 3}}\ndesign:\n  sweep: {{heating_s: {{from: 0, to: 2.5, step: 0.25}}}}\nchoose:\n  parameter: heating_s\n  objective: {objective}\n  model: {model}\n  bootstrap: 0\n"
    );
    parse("t.yaml", &text).unwrap()
}

fn cycles() -> Vec<CycleRecord> {
    (0..=10)
        .map(|i| {
            let h = 0.25 * i as f64;
            CycleRecord {
                seq: i,
                point: i,
                replicate: 0,
                started_s: 0.0,
                ended_s: 1.0,
                preheat_s: 3.0,
                heating_s: h,
                length_mm: 120.0,
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_target_deg: -45.0,
                beta_cmd_deg: -45.0,
                measured_l_mm: Some(60.0),
                measured_alpha_deg: Some(0.0),
                measured_beta_deg: Some(truth(h)),
                measured_alpha_sd_deg: None,
                measured_beta_sd_deg: None,
                beta_error_deg: Some(truth(h) + 45.0),
                ambient_c: None,
                status: CycleStatus::Ok,
                phase: Phase::Cut,
                reason: None,
                retried: false,
            }
        })
        .collect()
}

fn best_on_grid(cost: impl Fn(f64) -> f64) -> f64 {
    (0..=2500)
        .map(|i| i as f64 * 1e-3)
        .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
        .unwrap()
}

#[test]
fn compromise_optimum_of_a_known_curve() {
    let want = best_on_grid(|h| (truth(h) + 45.0).abs() + 0.5 * (3.0 + h));
    for model in ["threshold_exp", "auto"] {
        let r = choose(
            &plan("{compromise: {per_deg: 1.0, per_s: 0.5}}", model),
            &cycles(),
            1,
        )
        .unwrap();
        let c = &r.choices[0];
        assert!(
            (c.value - want).abs() < 0.02,
            "{model}: chose {} want {want}",
            c.value
        );
        assert!(
            (c.expected_beta_deg - truth(c.value)).abs() < 0.05,
            "{model}"
        );
        let exact = r.groups[0]
            .models
            .iter()
            .find(|m| m.model.as_str() == "threshold_exp")
            .unwrap();
        assert!(
            exact.rmse_deg < 1e-4,
            "the true model family fits exactly: {}",
            exact.rmse_deg
        );
    }
}

#[test]
fn least_deviation_takes_the_saturated_end() {
    let r = choose(&plan("least_deviation", "threshold_exp"), &cycles(), 1).unwrap();
    assert!((r.choices[0].value - 2.5).abs() < 1e-9);
}

#[test]
fn fastest_within_tolerance() {
    // |β + 45| ≤ 3 first holds where 43·(1 − e^{−(h+0.6)/0.5}) ≥ 42.
    let want = -0.6 - 0.5 * (1.0f64 / 43.0).ln();
    let r = choose(
        &plan("{fastest_within: {tolerance_deg: 3.0}}", "threshold_exp"),
        &cycles(),
        1,
    )
    .unwrap();
    let c = &r.choices[0];
    assert!(c.feasible);
    assert!(
        (c.value - want).abs() < 0.01,
        "chose {} want {want}",
        c.value
    );
    // A tolerance nothing meets is reported as infeasible, at least deviation.
    let r = choose(
        &plan("{fastest_within: {tolerance_deg: 0.5}}", "threshold_exp"),
        &cycles(),
        1,
    )
    .unwrap();
    assert!(!r.choices[0].feasible);
    assert!((r.choices[0].value - 2.5).abs() < 1e-9);
}

#[test]
fn the_shape_fit_stays_monotone_and_the_choice_uses_it_when_asked() {
    let r = choose(
        &plan("{compromise: {per_deg: 1.0, per_s: 0.5}}", "shape"),
        &cycles(),
        1,
    )
    .unwrap();
    let want = best_on_grid(|h| (truth(h) + 45.0).abs() + 0.5 * (3.0 + h));
    // Piecewise-linear: the choice lands on a knot next to the optimum.
    assert!(
        (r.choices[0].value - want).abs() <= 0.25 + 1e-9,
        "{}",
        r.choices[0].value
    );
}

/// Noisy measurements of the known curve (a fixed pattern, so the bootstrap
/// has scatter to draw from).
fn noisy_cycles() -> Vec<CycleRecord> {
    let mut c = cycles();
    for (i, r) in c.iter_mut().enumerate() {
        let b = r.measured_beta_deg.unwrap() + 0.8 * (2.7 * i as f64).sin();
        r.measured_beta_deg = Some(b);
        r.beta_error_deg = Some(b + 45.0);
    }
    c
}

/// The choice from the noisy cycles with a bootstrap and `calibration`.
fn calibrated_choice(objective: &str, calibration: engine::plan::Calibration) -> Chosen {
    let mut p = plan(objective, "threshold_exp");
    let c = p.choose.as_mut().unwrap();
    c.bootstrap = 100;
    c.calibration = calibration;
    choose(&p, &noisy_cycles(), 1).unwrap().choices[0].clone()
}

/// A calibration's map states the chance it maps the bootstrap's share to,
/// and the choice is the fastest whose mapped chance reaches the asked
/// confidence: the uncalibrated ladder's entry at the share that maps to it.
#[test]
fn a_calibrated_tolerance_choice_states_the_mapped_chance() {
    use engine::plan::Calibration;
    let objective = "{fastest_within: {tolerance_deg: 3.0, confidence: 0.9}}";
    let before = calibrated_choice(objective, Calibration::NONE);
    let share = before.uncalibrated.within_share.unwrap();
    assert_eq!(before.within_probability, Some(share));
    assert!(share >= 0.9);

    // Shares below q, between the choice's share and the highest, state
    // less than 0.9.
    let top = before.uncalibrated.ladder.last().unwrap().0;
    let q = (share + top) / 2.0;
    assert!(top > share + 0.01 && top < 1.0, "{share} {top}");
    let map = Calibration {
        within: vec![(0.0, 0.0), (q, 0.9), (1.0, 0.95)],
        ..Calibration::NONE
    };
    let after = calibrated_choice(objective, map.clone());
    let share = after.uncalibrated.within_share.unwrap();
    assert!(share >= q - 1e-9, "share {share}");
    assert_eq!(after.within_probability, Some(map.chance(share)));
    assert!(
        after.value > before.value,
        "{} then {}",
        before.value,
        after.value
    );
    // The same data, so the same ladder; its first entry at q is the choice.
    assert_eq!(after.uncalibrated.ladder, before.uncalibrated.ladder);
    let (_, at) = after
        .uncalibrated
        .ladder
        .iter()
        .find(|(s, _)| *s >= q - 1e-12)
        .unwrap();
    assert_eq!(at[1], after.value);
}

/// The interval's factor scales its sides about the choice, within the
/// measured range; the uncalibrated interval is kept beside it.
#[test]
fn a_calibrated_interval_scales_its_sides() {
    use engine::plan::Calibration;
    let objective = "{compromise: {per_deg: 1.0, per_s: 0.5}}";
    let a = calibrated_choice(objective, Calibration::NONE);
    let b = calibrated_choice(
        objective,
        Calibration {
            interval_scale: 1.5,
            ..Calibration::NONE
        },
    );
    assert_eq!(a.value, b.value);
    assert_eq!(a.interval, a.uncalibrated.interval);
    assert_eq!(b.uncalibrated.interval, a.interval);
    let x = a.value;
    assert!(a.interval[1] - a.interval[0] > 0.05, "{:?}", a.interval);
    let lo = (x - 1.5 * (x - a.interval[0])).max(0.0);
    let hi = (x + 1.5 * (a.interval[1] - x)).min(2.5);
    assert!((b.interval[0] - lo).abs() < 1e-12 && (b.interval[1] - hi).abs() < 1e-12);
}
