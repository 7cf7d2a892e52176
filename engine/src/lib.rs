//! planrun's functional core: the plan model and its validation, design
//! expansion, the cycle interpreter's decisions, the kinematic model, the fits
//! and the choice, and the ports (traits) a cell and a recorder implement.
//!
//! Nothing in this crate opens a file, a socket, a device or a clock: callers
//! hand it text, a cell and a recorder, so every decision it makes can be
//! replayed and tested without hardware.

//!
//! The modules are layered (ARCHITECTURE.md; `tests/layers.rs` keeps it so):
//! each uses only modules of its own layer or below, and none import each
//! other.
//!
//! - L0 `error`, `locate`, `yaml`, `kinematics`, `limits`, `serde_nan`
//! - L1 `params`, `offsets`
//! - L2 `plan` (with the designs' specs)
//! - L3 `record`
//! - L4 `cell`, `fit`, `geometry`
//! - L5 `design`
//! - L6 `interpreter`, `resume`

pub mod cell;
pub mod design;
pub mod error;
pub mod fit;
pub mod geometry;
pub mod interpreter;
pub mod kinematics;
pub mod limits;
pub mod locate;
pub mod offsets;
pub mod params;
pub mod plan;
pub mod record;
pub mod resume;
pub mod serde_nan;
pub mod stats;
pub mod yaml;

pub use error::{Error, Issue};
