//! The real cell's drivers (feature `remote`): the robot over KukaVarProxy
//! TCP, the supply unit over CAN (socketcand TCP, or SocketCAN with the
//! feature `socketcan`), the measurement source, the [`RemoteCell`] that
//! puts them behind the engine's `Cell`, and the cell simulator that stands
//! in for the real cell on loopback.

pub mod camera;
pub mod can;
pub mod cell;
pub mod kvp;
pub mod robot;
pub mod simulator;
#[cfg(feature = "socketcan")]
pub mod socketcan;
pub mod socketcand;
#[cfg(feature = "stereo")]
pub mod stereo_camera;
pub mod supply;

pub use cell::RemoteCell;
pub use simulator::{CellSimulator, SimFaults, SimOptions};
