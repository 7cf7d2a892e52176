//! planrun's recording layer: the run folder and its manifest, the journal the
//! interpreter writes each cycle to as it ends, the cycle table's schema and
//! its parquet file, the typed and versioned formats of the folder's other
//! files (the fits, the offset table, the control chart, a simulation's
//! summary), the atomic update of the parameter-file, and the HTML reports.
//! It knows files and formats; it makes no decisions about the run.

pub mod formats;
pub mod journal;
pub mod manifest;
pub mod params;
pub mod preform;
pub mod report;
pub mod rundir;
pub mod simtable;
pub mod svg;
pub mod table;

pub use formats::{ChoiceFile, ControlFile, OffsetsFile, SummaryFile};
pub use journal::{Journal, SyncPolicy};
pub use manifest::Manifest;
pub use rundir::RunDir;
pub use table::{RunColumns, write_cycles};

/// Errors of the recording layer.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The io::Error is part of the message, not a source: printed with its
    /// chain, the reason would otherwise appear twice.
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path}: {message}")]
    Format { path: String, message: String },
    #[error("cell `{cell}` is in use by run {holder}")]
    Busy { cell: String, holder: String },
    #[error("parquet: {0}")]
    Parquet(#[from] polars::error::PolarsError),
}

pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::Io {
        path: path.display().to_string(),
        cause,
    }
}

/// A time as RFC 3339 UTC to the millisecond, for records. Always three
/// fractional digits, so that the strings sort as the times do (the
/// well-known format drops a zero fraction, and `38Z` sorts after `38.5Z`).
pub fn rfc3339(t: time::OffsetDateTime) -> String {
    let t = t.to_offset(time::UtcOffset::UTC);
    t.format(time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z"
    ))
    .expect("an OffsetDateTime always formats")
}
