//! The stereo calibration file of docs/geometry.md: an OpenCV
//! FileStorage YAML file with the image size, both cameras' intrinsics and
//! distortion, the stereo extrinsics (X2 = R X1 + T, mm) and T_supply_cam1.
//! Read and written through OpenCV's own FileStorage (calib/file.rs), so
//! files from OpenCV tools (or cv::stereoCalibrate's caller) read as they
//! are; every missing key, wrong shape or implausible value is refused with
//! the file and key.

use crate::Error;
use nalgebra::{Matrix3, Matrix4, Vector3};

#[cfg(feature = "opencv")]
mod file;

/// One stereo calibration, as docs/geometry.md fixes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub image_width: u32,
    pub image_height: u32,
    pub k1: Matrix3<f64>,
    /// Distortion coefficients in OpenCV's order (k1, k2, p1, p2[, k3, ...]).
    pub d1: Vec<f64>,
    pub k2: Matrix3<f64>,
    pub d2: Vec<f64>,
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
    pub t_supply_cam1: Matrix4<f64>,
    /// RMS reprojection error of the calibration that made this file, px
    /// (an extra key `reprojection_error_px`, written by `planrun camera
    /// calibrate`; optional on reading).
    pub reprojection_error_px: Option<f64>,
}

pub(crate) fn bad(path: &str, message: impl Into<String>) -> Error {
    Error::Calibration {
        path: path.into(),
        message: message.into(),
    }
}

impl Calibration {
    /// Refuses images whose size is not the calibrated one.
    pub fn check_size(&self, path: &str, width: u32, height: u32) -> Result<(), Error> {
        if (width, height) != (self.image_width, self.image_height) {
            return Err(bad(
                path,
                format!(
                    "calibrated for {}x{} images, but the images are {width}x{height}",
                    self.image_width, self.image_height
                ),
            ));
        }
        Ok(())
    }
}
