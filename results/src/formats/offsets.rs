//! offsets.json: what an offset-table run built, the table (as the
//! offset-table file holds it) and every round it measured.

use super::{FORMAT_VERSION, check_version, read_json_if_any, version_1, write_json};
use crate::{Error, rundir};
use engine::design::offset::Round;
use engine::offsets::OffsetTable;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// offsets.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(
    title = "planrun offsets.json",
    description = "An offset-table run's table and the rounds that built it."
)]
pub struct OffsetsFile {
    /// 1; a file without it is of version 1.
    #[serde(default = "version_1")]
    #[schemars(range(min = 1, max = 1))]
    pub format_version: u32,
    pub table: OffsetTable,
    /// In order: the first bends each fulcrum as commanded, the later ones
    /// validate the corrected commands.
    pub rounds: Vec<Round>,
}

/// What [`OffsetsFile::write`] writes, borrowed.
#[derive(Serialize)]
struct Written<'a> {
    format_version: u32,
    table: &'a OffsetTable,
    rounds: &'a [Round],
}

impl OffsetsFile {
    /// Writes `<run>/offsets.json`.
    pub fn write(run: &Path, table: &OffsetTable, rounds: &[Round]) -> Result<(), Error> {
        write_json(
            &run.join(rundir::OFFSETS),
            &Written {
                format_version: FORMAT_VERSION,
                table,
                rounds,
            },
        )
    }

    /// Reads `<run>/offsets.json`; `None` when the run built no table.
    pub fn read(run: &Path) -> Result<Option<OffsetsFile>, Error> {
        let path = run.join(rundir::OFFSETS);
        let file: Option<OffsetsFile> = read_json_if_any(&path)?;
        if let Some(f) = &file {
            check_version(&path, f.format_version)?;
        }
        Ok(file)
    }
}
