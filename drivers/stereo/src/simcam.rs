//! The simulated cell's stereo camera (`measurement: {mode: stereo}`): it
//! renders the bent specimen with the standard rig and measures it with the
//! real pipeline, so a plan on the simulated cell exercises the whole
//! measurement, its errors and its refusals. With `grabs` > 1 it renders
//! that many pairs of the still specimen, each with its own sensor noise, and
//! measures their mean, as the real camera source does. [`model`] is the
//! simulated cell's measurement model (`sim::measure::StereoModel`) that the
//! binary injects.

use super::camera::cell_measurement;
use super::pipeline::{Options, Pipeline, image_to_mat};
use super::render::{Conditions, Rig, Specimen, render_mean};
use crate::Error;
use engine::cell::Measurement;
use engine::kinematics::Bend;
use sim::MeasurementModel;

pub struct SimCamera {
    rig: Rig,
    cond: Conditions,
    pipeline: Pipeline,
    grabs: u32,
}

impl SimCamera {
    pub fn new(grabs: u32) -> Result<SimCamera, Error> {
        let rig = Rig::standard();
        let pipeline = Pipeline::new(rig.calibration(), Options::default())?;
        Ok(SimCamera {
            rig,
            cond: Conditions::default(),
            pipeline,
            grabs: grabs.max(1),
        })
    }

    /// Photographs and measures a tape of `length_mm` from the clamp edge,
    /// bent as `bend`; `seed` draws the image noise.
    pub fn measure(&mut self, bend: Bend, length_mm: f64, seed: u64) -> Measurement {
        let s = Specimen::sharp(bend, length_mm, 30.0);
        let (l, r) = render_mean(&self.rig, &s, &self.cond, seed, self.grabs);
        let result = image_to_mat(&l)
            .and_then(|lm| Ok((lm, image_to_mat(&r)?)))
            .and_then(|(lm, rm)| self.pipeline.measure(&lm, &rm, false));
        match result {
            Ok((m, _)) => cell_measurement(&m),
            Err(e) => Measurement::Failed {
                reason: format!("stereo measurement failed: {e}"),
            },
        }
    }
}

/// The simulated cell's stereo measurement, averaging `grabs` pairs per
/// specimen; its camera is set up on the first measurement.
pub fn model(grabs: u32) -> Box<dyn MeasurementModel> {
    Box::new(Lazy {
        grabs,
        camera: None,
    })
}

struct Lazy {
    grabs: u32,
    camera: Option<SimCamera>,
}

impl MeasurementModel for Lazy {
    fn measure(&mut self, s: &sim::measure::Specimen) -> Measurement {
        if self.camera.is_none() {
            match SimCamera::new(self.grabs) {
                Ok(c) => self.camera = Some(c),
                Err(e) => {
                    return Measurement::Failed {
                        reason: format!("the simulated stereo camera cannot be set up: {e}"),
                    };
                }
            }
        }
        let camera = self.camera.as_mut().expect("made above");
        camera.measure(s.bend, s.fed_mm, s.seed)
    }
}
