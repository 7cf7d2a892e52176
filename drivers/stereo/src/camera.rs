//! The real cell's stereo camera as the remote cell's [`MeasurementSource`]:
//! a synchronised pair from the camera source a cell file names (two
//! webcams, or a folder of recorded pairs replayed in order), measured by the
//! stereo pipeline with the file's calibration. A pair the pipeline cannot
//! measure reliably is a failed measurement with its status and reason;
//! a camera that cannot give a pair is a camera fault.

use crate::calib::Calibration;
use crate::pipeline::{Options, Pipeline, Status, StereoMeasurement};
use crate::source::{CameraSource, FolderSource, WebcamPair};
use engine::cell::{CellFault, Measurement};
use real::MeasurementSource;
use sim::cellfile::StereoConfig;
use std::path::Path;

pub struct StereoCamera {
    source: Box<dyn CameraSource>,
    grabs: u32,
    pipeline: Pipeline,
    what: String,
}

fn fault(message: String) -> CellFault {
    CellFault {
        part: "camera".into(),
        message,
    }
}

impl StereoCamera {
    pub fn open(cfg: &StereoConfig) -> Result<StereoCamera, CellFault> {
        let calib =
            Calibration::read(Path::new(&cfg.calibration)).map_err(|e| fault(e.to_string()))?;
        let (w, h) = (calib.image_width, calib.image_height);
        let (source, what): (Box<dyn CameraSource>, String) = match (&cfg.replay, &cfg.devices[..])
        {
            (Some(dir), []) => (
                Box::new(FolderSource::open(Path::new(dir)).map_err(|e| fault(e.to_string()))?),
                format!("replaying the pairs of {dir}"),
            ),
            (None, [left, right]) => (
                Box::new(WebcamPair::open(left, right, w, h).map_err(|e| fault(e.to_string()))?),
                format!("webcams {left} and {right}"),
            ),
            _ => {
                return Err(fault(
                    "name the two camera `devices` (left, right) or a `replay` folder of pairs, not both"
                        .into(),
                ));
            }
        };
        let pipeline =
            Pipeline::new(calib, Options::default()).map_err(|e| fault(e.to_string()))?;
        Ok(StereoCamera {
            source,
            grabs: cfg.grabs(),
            pipeline,
            what: format!(
                "{what}, calibrated for {w}x{h} ({}){}",
                cfg.calibration,
                if cfg.grabs() > 1 {
                    format!(", the mean of {} grabs per specimen", cfg.grabs())
                } else {
                    String::new()
                }
            ),
        })
    }
}

/// The stereo camera as the real cell's port wants it
/// (`real::OpenStereo`).
pub fn open_source(cfg: &StereoConfig) -> Result<Box<dyn MeasurementSource>, CellFault> {
    Ok(Box::new(StereoCamera::open(cfg)?))
}

/// The pipeline's measurement as a cell's: the numbers with their stated
/// standard errors where its status is `ok`, else a failure with the status
/// and its reason.
pub fn cell_measurement(m: &StereoMeasurement) -> Measurement {
    match (m.status, m.l_mm, m.alpha_deg, m.beta_deg) {
        (Status::Ok, Some(l_mm), Some(alpha_deg), Some(beta_deg)) => Measurement::Measured {
            l_mm,
            alpha_deg,
            beta_deg,
            alpha_sd_deg: m.quality.alpha_sd_deg,
            beta_sd_deg: m.quality.beta_sd_deg,
        },
        _ => Measurement::Failed {
            reason: format!("stereo measurement {}: {}", m.status.as_str(), m.reason),
        },
    }
}

impl MeasurementSource for StereoCamera {
    fn measure(&mut self) -> Result<Measurement, CellFault> {
        let (left, right) = self
            .source
            .grab_mean(self.grabs)
            .map_err(|e| fault(e.to_string()))?;
        // Images of the wrong size are the camera's (or the file's) fault,
        // not the specimen's.
        let (m, _) = self
            .pipeline
            .measure(&left, &right, false)
            .map_err(|e| fault(e.to_string()))?;
        Ok(cell_measurement(&m))
    }

    fn check(&mut self) -> Result<String, CellFault> {
        Ok(self.what.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Conditions, Rig};
    use crate::testset::{Case, specimen, write_set};

    #[test]
    fn replayed_pairs_are_measured_in_order_and_a_missing_folder_is_a_camera_fault() {
        let dir = std::env::temp_dir().join(format!("planrun-stereo-cam-{}", std::process::id()));
        let cases = [
            Case {
                specimen: specimen(60.0, 0.0, -45.0),
                seed: 1,
            },
            Case {
                specimen: specimen(60.0, 10.0, 30.0),
                seed: 2,
            },
        ];
        write_set(&dir, &Rig::standard(), &cases, &Conditions::default()).unwrap();
        let cfg = StereoConfig {
            devices: Vec::new(),
            replay: Some(dir.display().to_string()),
            calibration: dir.join("calib.yaml").display().to_string(),
            grabs: None,
        };
        let mut cam = StereoCamera::open(&cfg).unwrap();
        assert!(cam.check().unwrap().contains("replaying"));
        for want in [-45.0, 30.0] {
            match cam.measure().unwrap() {
                Measurement::Measured { beta_deg, .. } => {
                    assert!((beta_deg - want).abs() < 1.0, "{beta_deg} vs {want}")
                }
                other => panic!("{other:?}"),
            }
        }
        std::fs::remove_dir_all(&dir).ok();
        let gone = StereoConfig {
            replay: Some(dir.join("nowhere").display().to_string()),
            ..cfg
        };
        let err = StereoCamera::open(&gone).err().expect("refused");
        assert_eq!(err.part, "camera");
    }
}
