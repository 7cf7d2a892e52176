//! Implementations of the engine's cell ports. This crate has the simulated
//! cell (the digital twin of ../shared/PROCESS_MODEL.md) and the cell-file
//! loader; the robot and CAN drivers, the remote cell and the cell simulator
//! are behind the feature `remote` (SocketCAN behind `socketcan`), the camera
//! and OpenCV measurement drivers behind their own features, so that none of
//! them is built where it is not needed.

pub mod cellfile;
#[cfg(feature = "remote")]
pub mod real;
pub mod sim;
pub mod simulate;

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
}
