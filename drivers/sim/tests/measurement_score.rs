//! `simulate` scores a measurement model's stated standard errors against
//! the simulated cell's truth: a model that states its noise's sd truly is
//! scored as a normal error, one that understates it is caught, and the
//! ideal measurement, which states none, is not scored.

use engine::cell::Measurement;
use engine::plan::parse;
use sim::measure::{MeasurementModel, Specimen};
use sim::simulate::{Options, simulate, summarise};
use sim::{Models, load_cell};

/// The truth with Gaussian noise of sd 0.2° in β and 0.3° in α (from the
/// cell's own normal draws), stating `stated` times those sds.
struct Stating<const PERCENT: u32>;

impl<const PERCENT: u32> MeasurementModel for Stating<PERCENT> {
    fn measure(&mut self, s: &Specimen) -> Measurement {
        let [zl, za, zb] = s.normals;
        let stated = PERCENT as f64 / 100.0;
        Measurement::Measured {
            l_mm: s.bend.l_mm + 0.05 * zl,
            alpha_deg: s.bend.alpha_deg + 0.3 * za,
            beta_deg: s.bend.beta_deg + 0.2 * zb,
            alpha_sd_deg: Some(0.3 * stated),
            beta_sd_deg: Some(0.2 * stated),
        }
    }
}

fn true_sds(_: u32) -> Box<dyn MeasurementModel> {
    Box::new(Stating::<100>)
}

fn half_sds(_: u32) -> Box<dyn MeasurementModel> {
    Box::new(Stating::<50>)
}

fn score(stereo: Option<sim::measure::StereoModel>) -> Option<sim::simulate::MeasurementScore> {
    let path = "../../plans/heat_sweep.yaml";
    let plan = parse(path, &std::fs::read_to_string(path).unwrap()).unwrap();
    let mut cell = load_cell("sim").unwrap();
    if stereo.is_some() {
        cell.measurement.mode = sim::cellfile::MeasurementMode::Stereo;
    }
    let opts = Options {
        replicates: 40,
        seed: 5,
        vary: vec![],
        threads: 2,
        models: Models { stereo },
    };
    let outcomes = simulate(&plan, &cell, &opts, &|_| {}).unwrap();
    summarise(&outcomes).measurement
}

#[test]
fn true_standard_errors_score_as_a_normal_error() {
    let s = score(Some(true_sds)).expect("the model states its sds");
    assert_eq!(s.specimens, 40 * 12, "every specimen of 40 sweeps");
    assert_eq!(s.measured.held, s.specimens);
    for e in [&s.beta, &s.alpha] {
        // 480 draws: the median of |z| has an sd of about 0.04.
        assert!((e.z_median - 0.674).abs() < 0.12, "{e:?}");
        assert!((e.z_p95 - 1.96).abs() < 0.3, "{e:?}");
        assert!(e.within.admits(0.95), "{e:?}");
    }
}

#[test]
fn understated_standard_errors_are_caught() {
    let s = score(Some(half_sds)).expect("the model states its sds");
    for e in [&s.beta, &s.alpha] {
        assert!(e.z_median > 1.1, "{e:?}");
        assert!(!e.within.admits(0.95), "{e:?}");
    }
}

#[test]
fn the_ideal_measurement_states_nothing_to_score() {
    assert_eq!(score(None), None);
}
