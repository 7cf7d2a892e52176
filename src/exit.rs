//! Outcomes to exit codes, in one place; the codes are listed in `--help`.

use std::process::ExitCode;

/// Bad usage (also what clap exits with).
pub const USAGE: u8 = 2;
pub const INVALID: u8 = 3;
pub const ABORTED: u8 = 4;
pub const IO: u8 = 5;
pub const BUSY: u8 = 6;
/// The cell, or a part of it, cannot be reached or is in fault.
pub const CELL: u8 = 7;
/// A stereo pair was read but could not be measured reliably.
#[cfg(feature = "stereo")]
pub const UNMEASURED: u8 = 8;
pub const INTERRUPTED: u8 = 130;

/// A run that ended but did not complete.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct RunEnded {
    pub code: u8,
    pub message: String,
}

pub fn finish(result: anyhow::Result<()>) -> ExitCode {
    let Err(e) = result else {
        return ExitCode::SUCCESS;
    };
    let (code, message) = match e.downcast_ref::<RunEnded>() {
        Some(ended) => (ended.code, ended.message.clone()),
        None => (code_of(&e), format!("{e:#}")),
    };
    // Under a service manager the error is one more JSON line of the log.
    if crate::log::is_json() {
        tracing::error!(target: "planrun", exit_code = code, "{message}");
    } else {
        eprintln!("planrun: {message}");
    }
    ExitCode::from(code)
}

/// The exit code an error maps to (a run's own end carries its code).
pub fn code(e: &anyhow::Error) -> u8 {
    if let Some(ended) = e.downcast_ref::<RunEnded>() {
        return ended.code;
    }
    code_of(e)
}

fn code_of(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if cause.downcast_ref::<engine::Error>().is_some() {
            return INVALID;
        }
        if let Some(d) = cause.downcast_ref::<sim::Error>() {
            return match d {
                sim::Error::Read { .. } => IO,
                sim::Error::CellFile(_) | sim::Error::Unavailable { .. } => INVALID,
            };
        }
        if cause.downcast_ref::<cad::Error>().is_some() {
            return INVALID;
        }
        if let Some(real::Error::Open { .. }) = cause.downcast_ref::<real::Error>() {
            return CELL;
        }
        #[cfg(feature = "stereo")]
        if let Some(d) = cause.downcast_ref::<stereo::Error>() {
            return match d {
                stereo::Error::Calibration { .. } | stereo::Error::Images { .. } => INVALID,
                stereo::Error::Camera { .. } => IO,
                stereo::Error::OpenCv(_) => 1,
            };
        }
        if let Some(results::Error::Busy { .. }) = cause.downcast_ref::<results::Error>() {
            return BUSY;
        }
        if cause.downcast_ref::<results::Error>().is_some()
            || cause.downcast_ref::<std::io::Error>().is_some()
        {
            return IO;
        }
    }
    1
}
