//! Implementations of the engine's cell ports. This crate has the simulated
//! cell (the digital twin of docs/process-model.md) and the cell-file
//! loader; the robot and CAN drivers, the remote cell and the cell simulator
//! are behind the feature `remote` (SocketCAN behind `socketcan`), the camera
//! and OpenCV measurement drivers behind their own features, so that none of
//! them is built where it is not needed.

pub mod cellfile;
#[cfg(feature = "remote")]
pub mod real;
pub mod sim;
pub mod simulate;
#[cfg(feature = "stereo")]
pub mod stereo;

pub use cellfile::{CellFile, load_cell};
pub use sim::SimCell;

/// Errors of the drivers crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read cell file {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    CellFile(#[from] engine::Error),
    /// A remote cell (or one of its parts) could not be reached.
    #[error("cannot open cell `{cell}`: {fault}")]
    Open {
        cell: String,
        fault: engine::cell::CellFault,
    },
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
