//! The real cell's drivers: the robot over KukaVarProxy TCP (`kvp`,
//! `robot`), the supply unit over CAN (`can`, `supply`; socketcand TCP, or
//! SocketCAN with the feature `socketcan`), the measurement source
//! (`camera`), the [`RemoteCell`] that puts them behind the engine's `Cell`,
//! and the cell simulator that stands in for the real cell on loopback.

pub mod camera;
pub mod can;
pub mod cell;
pub mod kvp;
pub mod robot;
pub mod simulator;
#[cfg(feature = "socketcan")]
pub mod socketcan;
pub mod socketcand;
pub mod supply;

pub use camera::{Cameras, MeasurementSource, OpenStereo};
pub use cell::RemoteCell;
pub use simulator::{CellSimulator, SimFaults, SimOptions};

/// Errors of the real cell's crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A remote cell (or one of its parts) could not be reached.
    #[error("cannot open cell `{cell}`: {fault}")]
    Open {
        cell: String,
        fault: engine::cell::CellFault,
    },
}
