//! The stereo measurement system (on the system OpenCV): the calibration
//! file (`calib`), the pipeline from a stereo pair to (l, α, β) with its
//! quality (`pipeline`, with the geometry in `fit`), its `--debug` images
//! (`debug`), the simulated camera (`render`, `simcam`) and rendered test
//! sets (`testset`), camera sources (`source`) and the checkerboard
//! calibration (`calibrate`), and the information bound of a measurement on
//! the simulated camera (`bound`).

pub mod bound;
pub mod calib;
pub mod calibrate;
pub mod debug;
pub mod fit;
pub mod par;
pub mod pipeline;
pub mod render;
pub mod simcam;
pub mod source;
pub mod testset;

/// Errors of the stereo measurement's crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A stereo calibration file that is missing, malformed or does not fit
    /// the images (../shared/GEOMETRY.md).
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
