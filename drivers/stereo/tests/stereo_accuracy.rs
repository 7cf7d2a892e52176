//! The stereo measurement's accuracy on a small rendered set (the fast
//! sibling of `benches/stereo_accuracy.rs`, which reports the whole grid):
//! rendered pairs at 500 mm with sensor noise, measured by the pipeline,
//! against the bounds. A flat tape must be refused, not measured.

use stereo::pipeline::Status;
use stereo::render::{Conditions, Rig};
use stereo::testset::{self, Case};

fn case(l: f64, alpha: f64, beta: f64, seed: u64) -> Case {
    Case {
        specimen: testset::specimen(l, alpha, beta),
        seed,
    }
}

#[test]
fn rendered_bends_are_measured_within_the_bounds() {
    let rig = Rig::standard();
    let cond = Conditions::default();
    let mut p = testset::standard_pipeline(&rig).unwrap();
    // The paper's Table 3 angles at its α = 10°, both ends of the range and
    // other α.
    let mut big = Vec::new();
    for (i, b) in [-70.0, -50.0, -30.0, -20.0, 20.0, 40.0, 60.0]
        .into_iter()
        .enumerate()
    {
        big.push(case(60.0, 10.0, b, 10 + i as u64));
    }
    big.extend([
        case(58.0, 0.0, -80.0, 31),
        case(62.0, 0.0, 80.0, 32),
        case(57.0, -20.0, 45.0, 33),
        case(63.0, 25.0, -60.0, 34),
        case(60.0, -30.0, 30.0, 35),
    ]);
    let mut beta_err = Vec::new();
    for c in &big {
        let b = c.specimen.bend;
        let m = testset::measure_case(&rig, &mut p, c, &cond, 1).unwrap();
        assert_eq!(m.status, Status::Ok, "{b:?}: {}", m.reason);
        let eb = (m.beta_deg.unwrap() - b.beta_deg).abs();
        let ea = (m.alpha_deg.unwrap() - b.alpha_deg).abs();
        let el = (m.l_mm.unwrap() - b.l_mm).abs();
        assert!(eb <= 1.0, "{b:?}: |β error| {eb:.3}°");
        assert!(ea <= 0.5, "{b:?}: |α error| {ea:.3}°");
        assert!(el <= 1.0, "{b:?}: |l error| {el:.3} mm");
        beta_err.push(eb);
    }
    beta_err.sort_by(f64::total_cmp);
    let median = beta_err[beta_err.len() / 2];
    assert!(median <= 0.5, "median |β error| {median:.3}°");

    // 3° ≤ |β| < 10°: within 1.5° or refused as too small.
    for c in [
        case(60.0, 10.0, -5.0, 41),
        case(61.0, -15.0, 7.0, 42),
        case(59.0, 0.0, 3.0, 43),
    ] {
        let b = c.specimen.bend;
        let m = testset::measure_case(&rig, &mut p, &c, &cond, 1).unwrap();
        match m.status {
            Status::Ok => {
                let e = (m.beta_deg.unwrap() - b.beta_deg).abs();
                assert!(e <= 1.5, "{b:?}: |β error| {e:.3}°");
            }
            Status::BetaTooSmall => {}
            s => panic!("{b:?}: {s:?}: {}", m.reason),
        }
    }

    // A flat tape has no bend to measure.
    let m = testset::measure_case(&rig, &mut p, &case(60.0, 0.0, 0.0, 44), &cond, 1).unwrap();
    assert_eq!(m.status, Status::BetaTooSmall, "{m:?}");
    assert!(m.beta_deg.is_none() && m.alpha_deg.is_none());
}

/// The mean of several grabs of a still specimen divides the sensor noise:
/// the sides' points scatter less about their planes, and α, at small |β|
/// the most noise-bound figure, scatters less over noise draws (by less
/// than the points do: not all of α's scatter over draws is the points'
/// noise).
#[test]
fn averaging_grabs_lowers_the_alpha_scatter_at_small_beta() {
    let rig = Rig::standard();
    let cond = Conditions::default();
    let mut p = testset::standard_pipeline(&rig).unwrap();
    let draws: Vec<_> = (0..8)
        .map(|k| case(58.0, 0.0, 10.0, 50_061 + 10 * k))
        .collect();
    // α's sd over the draws and the fixed side's mean rms about its plane.
    let spread = |grabs: u32, p: &mut stereo::pipeline::Pipeline| {
        let (mut a, mut rms) = (Vec::new(), 0.0);
        for c in &draws {
            let m = testset::measure_case(&rig, p, c, &cond, grabs).unwrap();
            assert_eq!(m.status, Status::Ok, "{:?}: {}", c.specimen.bend, m.reason);
            a.push(m.alpha_deg.unwrap());
            rms += m.quality.fixed_rms_mm.unwrap() / draws.len() as f64;
        }
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let sd = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (a.len() - 1) as f64).sqrt();
        (sd, rms)
    };
    let ((one, rms1), (four, rms4)) = (spread(1, &mut p), spread(4, &mut p));
    eprintln!(
        "over 8 noise draws at β 10°: α sd one grab {one:.3}°, mean of four {four:.3}°; \
         fixed side rms {rms1:.4} / {rms4:.4} mm"
    );
    // Each rms is over hundreds of points, so it tells the averaging
    // apart from a draw's luck; α's sd over 8 draws is itself uncertain
    // by a quarter, so it is only asked to fall.
    assert!(
        rms4 < 0.75 * rms1,
        "fixed side rms {rms1:.4} / {rms4:.4} mm"
    );
    assert!(four < one, "one grab {one:.3}°, four {four:.3}°");
}
