//! The stereo measurement system: the calibration file (`calib`), the
//! pipeline from a stereo pair to (l, α, β) with its quality (`pipeline`,
//! with the geometry in `fit` and the B-splines in `bspline`), its `--debug`
//! images (`debug`), the simulated camera (`render`, `simcam`) and rendered
//! test sets (`testset`), camera sources (`source`, with the folder's pairs in `pairs`) and the checkerboard
//! calibration (`calibrate`), and the information bound of a measurement on
//! the simulated camera (`bound`). The simulated camera is the simulated
//! cell's measurement model (`simcam::model`, for `measurement: {mode:
//! stereo}`), and `camera` the real cell's stereo measurement source
//! (`camera::open_source`): the binary injects them into the cells' ports.
//!
//! The feature `opencv` (on by default) builds everything that calls the
//! system OpenCV: the pipeline, reading and writing images and calibration
//! files, the cameras and the calibration, and with them the two cells'
//! ports (the sim and real crates). Without it the geometry (plane
//! fits, the split search), the B-splines, the renderer, the information
//! bound and the test sets' truth build and test on their own.

pub mod bound;
pub mod bspline;
pub mod calib;
#[cfg(feature = "opencv")]
pub mod calibrate;
#[cfg(feature = "opencv")]
pub mod camera;
#[cfg(feature = "opencv")]
mod cvmat;
#[cfg(feature = "opencv")]
pub mod debug;
pub mod fit;
pub mod pairs;
pub mod par;
#[cfg(feature = "opencv")]
pub mod pipeline;
pub mod render;
#[cfg(feature = "opencv")]
pub mod simcam;
#[cfg(feature = "opencv")]
pub mod source;
pub mod testset;

/// Errors of the stereo measurement's crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A stereo calibration file that is missing, malformed or does not fit
    /// the images (docs/geometry.md).
    #[error("calibration file {path}: {message}")]
    Calibration { path: String, message: String },
    /// A stereo pair that cannot be read or written, or whose images do not
    /// fit together.
    #[error("{message}")]
    Images { message: String },
    /// A camera that cannot be opened or grabbed from.
    #[error("camera {device}: {message}")]
    Camera { device: String, message: String },
    /// An OpenCV call failed where no input explains it.
    #[error("OpenCV: {0}")]
    OpenCv(String),
}
