//! The simulated cell and what runs on it: the cell-file loader
//! (`cellfile`, with the embedded `cells/sim.yaml`), the process model of
//! docs/process-model.md as pure functions (`process`), the simulated
//! cell [`SimCell`] that implements the engine's `Cell` port (`cell`), its
//! measurement as an injected model (`measure`), the Monte Carlo
//! simulation of a plan (`simulate`) and of a control plan's nightly
//! campaigns (`campaign`).
//!
//! The cell-file loader lives here because every cell starts from a cell
//! file and the simulated cell is the one every build has: the real cell's
//! crate and the stereo crate depend on this one, never the reverse.

pub mod campaign;
pub mod cell;
pub mod cellfile;
pub mod measure;
pub mod process;
pub mod simulate;

pub use cell::SimCell;
pub use cellfile::{CellFile, load_cell};
pub use measure::{MeasurementModel, Models};

/// Errors of the simulated cell's crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The io::Error is part of the message, not a source: printed with its
    /// chain, the reason would otherwise appear twice.
    #[error(
        "cannot read cell file {path}: {cause} (name a cell file, or `sim` for the embedded simulated cell)"
    )]
    Read { path: String, cause: std::io::Error },
    #[error(transparent)]
    CellFile(#[from] engine::Error),
    /// A measurement the cell file asks for that this build does not have.
    #[error(
        "cell file {file}: `{key}`: {}; or use {instead}",
        measure::WITHOUT_STEREO
    )]
    Unavailable {
        file: String,
        key: String,
        instead: &'static str,
    },
}
