//! The simulated cell's measurement, an injected model: the cell bends the
//! specimen and hands its truth to a [`MeasurementModel`]. The cell file's
//! `ideal` measurement ([`Noisy`]: the truth with Gaussian noise) is always
//! there; the stereo measurement (rendered pairs measured by the stereo
//! pipeline) lives in the stereo crate, which the binary injects through
//! [`Models`] when it is built with it.

use crate::Error;
use crate::cellfile::{CellFile, MeasurementConfig, MeasurementMode};
use engine::cell::Measurement;
use engine::kinematics::Bend;

/// A bent specimen as a measurement model sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specimen {
    /// The bend as the process made it (the truth).
    pub bend: Bend,
    /// The tape fed for this specimen, mm (what a camera sees).
    pub fed_mm: f64,
    /// This specimen's own seed, for a model's noise of its own (images).
    pub seed: u64,
    /// The cell's standard normal draws for this measurement (l, α, β):
    /// the cell draws them for every model, so that a seed bends the same
    /// specimens whichever model measures them.
    pub normals: [f64; 3],
}

/// A measurement beside the truth it measured: what `planrun simulate`
/// judges a measurement's stated standard errors by.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    pub truth: Bend,
    pub measurement: Measurement,
}

/// Measures a bent specimen.
pub trait MeasurementModel: Send {
    fn measure(&mut self, s: &Specimen) -> Measurement;
}

/// The truth with Gaussian noise of the cell file's standard deviations
/// (`measurement: {mode: ideal}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noisy {
    pub l_noise_mm: f64,
    pub alpha_noise_deg: f64,
    pub beta_noise_deg: f64,
}

impl Noisy {
    pub fn of(m: &MeasurementConfig) -> Noisy {
        Noisy {
            l_noise_mm: m.l_noise_mm,
            alpha_noise_deg: m.alpha_noise_deg,
            beta_noise_deg: m.beta_noise_deg,
        }
    }
}

impl MeasurementModel for Noisy {
    fn measure(&mut self, s: &Specimen) -> Measurement {
        let [zl, za, zb] = s.normals;
        Measurement::Measured {
            l_mm: s.bend.l_mm + self.l_noise_mm * zl,
            alpha_deg: s.bend.alpha_deg + self.alpha_noise_deg * za,
            beta_deg: s.bend.beta_deg + self.beta_noise_deg * zb,
            // The cell file's noise is the simulation's, not a measured
            // uncertainty: nothing is stated, so nothing is judged.
            alpha_sd_deg: None,
            beta_sd_deg: None,
        }
    }
}

/// Makes the stereo model that averages `grabs` rendered pairs per specimen.
pub type StereoModel = fn(grabs: u32) -> Box<dyn MeasurementModel>;

/// What planrun says where the stereo measurement is asked for and this
/// build does not have it.
pub const WITHOUT_STEREO: &str = "this planrun was built without the stereo measurement \
    (cargo feature `stereo`, on by default): build it with the default features \
    (`cargo build --release`)";

/// The measurement models a build has: the ideal one always, the stereo
/// one where the binary injects it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Models {
    pub stereo: Option<StereoModel>,
}

/// Where the stereo model is missing: every measurement fails and says why
/// (a build refuses such a cell file first, with [`Models::check`]).
struct Unavailable;

impl MeasurementModel for Unavailable {
    fn measure(&mut self, _: &Specimen) -> Measurement {
        Measurement::Failed {
            reason: WITHOUT_STEREO.into(),
        }
    }
}

impl Models {
    /// The model a cell file's `measurement` names.
    pub fn model(&self, m: &MeasurementConfig) -> Box<dyn MeasurementModel> {
        match (m.mode, self.stereo) {
            (MeasurementMode::Ideal, _) => Box::new(Noisy::of(m)),
            (MeasurementMode::Stereo, Some(make)) => make(m.grabs),
            (MeasurementMode::Stereo, None) => Box::new(Unavailable),
        }
    }

    /// Refuses a cell file (`file`) whose measurement this build does not
    /// have.
    pub fn check(&self, file: &str, cfg: &CellFile) -> Result<(), Error> {
        if cfg.measurement.mode == MeasurementMode::Stereo && self.stereo.is_none() {
            return Err(Error::Unavailable {
                file: file.into(),
                key: "measurement.mode".into(),
                instead: "`measurement: {mode: ideal}`",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stereo_cell_is_refused_where_the_build_has_no_stereo_model() {
        let mut cfg = crate::cellfile::parse("sim.yaml", crate::cellfile::DEFAULT_SIM).unwrap();
        assert!(Models::default().check("sim.yaml", &cfg).is_ok());
        cfg.measurement.mode = MeasurementMode::Stereo;
        let e = Models::default()
            .check("sim.yaml", &cfg)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sim.yaml") && e.contains("measurement.mode"),
            "{e}"
        );
        assert!(e.contains("built without the stereo measurement"), "{e}");
        assert!(e.contains("cargo build --release"), "{e}");
        assert!(e.contains("or use `measurement: {mode: ideal}`"), "{e}");
        let s = Specimen {
            bend: Bend {
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_deg: 20.0,
            },
            fed_mm: 120.0,
            seed: 1,
            normals: [0.0; 3],
        };
        let Measurement::Failed { reason } = Models::default().model(&cfg.measurement).measure(&s)
        else {
            panic!("a stereo cell without the stereo model measured");
        };
        assert!(reason.contains("built without the stereo measurement"));
        fn fake(_: u32) -> Box<dyn MeasurementModel> {
            Box::new(Noisy {
                l_noise_mm: 0.0,
                alpha_noise_deg: 0.0,
                beta_noise_deg: 0.0,
            })
        }
        let with = Models { stereo: Some(fake) };
        assert!(with.check("sim.yaml", &cfg).is_ok());
        assert!(matches!(
            with.model(&cfg.measurement).measure(&s),
            Measurement::Measured { beta_deg, .. } if beta_deg == 20.0
        ));
    }
}
