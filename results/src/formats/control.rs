//! control.json: a nightly control run's point on its control chart.

use super::{FORMAT_VERSION, check_version, read_json_if_any, version_1, write_json};
use crate::{Error, rundir};
use engine::design::control::ChartPoint;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// control.json: the format version and the chart point's fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(
    title = "planrun control.json",
    description = "A control night on its chart: the night's mean error, the EWMA and its limit, and any recalibration it started."
)]
pub struct ControlFile {
    /// 1; a file without it is of version 1.
    #[serde(default = "version_1")]
    #[schemars(range(min = 1, max = 1))]
    pub format_version: u32,
    #[serde(flatten)]
    pub point: ChartPoint,
}

impl ControlFile {
    /// Writes `<run>/control.json`.
    pub fn write(run: &Path, point: &ChartPoint) -> Result<(), Error> {
        #[derive(Serialize)]
        struct Written<'a> {
            format_version: u32,
            #[serde(flatten)]
            point: &'a ChartPoint,
        }
        write_json(
            &run.join(rundir::CONTROL),
            &Written {
                format_version: FORMAT_VERSION,
                point,
            },
        )
    }

    /// Reads `<run>/control.json`; `None` when the run is not a control night.
    pub fn read(run: &Path) -> Result<Option<ControlFile>, Error> {
        let path = run.join(rundir::CONTROL);
        let file: Option<ControlFile> = read_json_if_any(&path)?;
        if let Some(f) = &file {
            check_version(&path, f.format_version)?;
        }
        Ok(file)
    }
}
