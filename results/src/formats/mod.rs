//! The run folder's JSON files as types, one module each, every file with a
//! top-level `format_version`: manifest.json ([`crate::Manifest`]), each line
//! of journal.jsonl ([`crate::journal::Line`]), choice.json ([`ChoiceFile`]),
//! offsets.json ([`OffsetsFile`]), control.json ([`ControlFile`]) and a
//! simulation's summary.json ([`SummaryFile`]). Each has one function that
//! writes it into a run folder and one that reads it back; their JSON
//! Schemas ([`schema`]) ship in schema/.
//!
//! Files written before the formats had versions carry none: they read as
//! version 1, whose shape is today's. A file of a newer version than this
//! program knows is refused with a message saying so, rather than misread.

pub mod choice;
pub mod control;
pub mod offsets;
pub mod summary;

pub use choice::ChoiceFile;
pub use control::ControlFile;
pub use offsets::OffsetsFile;
pub use summary::SummaryFile;

use crate::{Error, io, rundir};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::Path;

/// The version every file is written with.
pub const FORMAT_VERSION: u32 = 1;

/// A file without `format_version` predates the versions: version 1.
pub(crate) fn version_1() -> u32 {
    1
}

/// The formats whose schemas ship in schema/, by the name `planrun schema`
/// takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Manifest,
    Journal,
    Choice,
    Offsets,
    Control,
    Summary,
}

impl Format {
    pub const ALL: [Format; 6] = [
        Format::Manifest,
        Format::Journal,
        Format::Choice,
        Format::Offsets,
        Format::Control,
        Format::Summary,
    ];

    /// The name of `planrun schema NAME` and of `schema/NAME.schema.json`.
    pub fn name(&self) -> &'static str {
        match self {
            Format::Manifest => "manifest",
            Format::Journal => "journal",
            Format::Choice => "choice",
            Format::Offsets => "offsets",
            Format::Control => "control",
            Format::Summary => "summary",
        }
    }
}

/// The JSON Schema of a format, generated from its type. The journal's
/// describes one line.
pub fn schema(format: Format) -> schemars::Schema {
    match format {
        Format::Manifest => schemars::schema_for!(crate::Manifest),
        Format::Journal => schemars::schema_for!(crate::journal::Line),
        Format::Choice => schemars::schema_for!(ChoiceFile),
        Format::Offsets => schemars::schema_for!(OffsetsFile),
        Format::Control => schemars::schema_for!(ControlFile),
        Format::Summary => schemars::schema_for!(SummaryFile),
    }
}

/// Refuses a file newer than this program.
pub(crate) fn check_version(path: &Path, version: u32) -> Result<(), Error> {
    match newer(version) {
        Some(message) => Err(Error::Format {
            path: path.display().to_string(),
            message,
        }),
        None => Ok(()),
    }
}

/// What to say of a format version newer than this program reads.
pub(crate) fn newer(version: u32) -> Option<String> {
    (version > FORMAT_VERSION).then(|| {
        format!(
            "format_version {version} is newer than this planrun reads (up to {FORMAT_VERSION}): read it with a newer planrun"
        )
    })
}

/// Reads a JSON file into its type.
pub(crate) fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, Error> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|e| Error::Format {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Reads a JSON file that a run folder may lack: `None` when it is absent.
pub(crate) fn read_json_if_any<T: DeserializeOwned>(path: &Path) -> Result<Option<T>, Error> {
    match path.try_exists() {
        Ok(false) => Ok(None),
        _ => read_json(path).map(Some),
    }
}

/// Writes a value as pretty JSON with a final newline, atomically.
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), Error> {
    let mut text = serde_json::to_vec_pretty(value).map_err(|e| Error::Format {
        path: path.display().to_string(),
        message: format!("serialising: {e}"),
    })?;
    text.push(b'\n');
    rundir::write_atomic(path, &text)
}
