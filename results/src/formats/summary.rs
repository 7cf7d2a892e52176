//! summary.json: what `planrun simulate` ran (the plan, the cell, the seed,
//! the parameters it drew) and the distributions of its outcomes over the
//! replicates. A statistic over no replicate is NaN, written as null.

use super::{check_version, read_json, version_1, write_json};
use crate::{Error, rundir};
use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// summary.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(
    title = "planrun summary.json",
    description = "A simulation of a plan: what was simulated and the distributions of its outcomes over the replicates."
)]
pub struct SummaryFile {
    /// 1; a file without it is of version 1.
    #[serde(default = "version_1")]
    #[schemars(range(min = 1, max = 1))]
    pub format_version: u32,
    pub plan: String,
    pub plan_file: String,
    /// SHA-256 of the plan's text, hex.
    pub plan_hash: String,
    pub cell: String,
    pub seed: u64,
    pub replicates: u32,
    /// The cell parameters drawn for each replicate.
    pub vary: Vec<Vary>,
    pub threads: usize,
    pub wall_time_s: f64,
    pub started_at: String,
    pub summary: Summary,
}

/// A cell-file parameter drawn uniformly from [lo, hi] for each replicate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Vary {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
}

/// The distributions over the replicates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Summary {
    pub replicates: usize,
    /// Replicates (× targets) that made a choice.
    pub chosen: usize,
    pub specimens: Stat,
    pub cell_time_s: Stat,
    pub regret: Stat,
    /// regret / cost at the optimum.
    pub relative_regret: Stat,
    pub abs_error_s: Stat,
    /// Share of choices that truly meet the tolerance (`fastest_within`).
    pub meets_tolerance: Option<f64>,
    /// Share of judged targets where some value in range truly meets it.
    pub attainable: Option<f64>,
    /// Share of choices meeting it where it is attainable.
    pub meets_when_attainable: Option<f64>,
    /// Share of choices that claimed the tolerance at the asked confidence,
    /// and how often those claims truly held.
    pub confident: Option<f64>,
    pub meets_when_confident: Option<f64>,
    /// How often the stated 95 % interval of the chosen value contains the
    /// true optimum, over the choices made. Absent in files written before
    /// planrun stated it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval_holds: Option<Share>,
    /// The choices that claimed the asked confidence, and how many truly met
    /// the tolerance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub claims_held: Option<Share>,
    /// The reliability table: the tolerance choices binned by their stated
    /// chance of meeting it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reliability: Vec<Bin>,
    /// The calibration these cells call for, as a plan's
    /// `choose.calibration` states it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Learned>,
    /// How the measurements' stated standard errors held, where they state
    /// them (the stereo measurement).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measurement: Option<MeasurementScore>,
}

/// The simulated measurements' errors against their stated standard errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MeasurementScore {
    /// Specimens the cell's measurement model measured.
    pub specimens: usize,
    /// How many of them it gave numbers for (the rest it declined).
    pub measured: Share,
    pub beta: ErrorScale,
    pub alpha: ErrorScale,
}

/// One quantity's errors against their stated standard errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ErrorScale {
    /// |error|, degrees.
    pub abs_error_deg: Stat,
    /// The median of |error| / stated sd (0.674 for a normal error).
    pub z_median: f64,
    /// Its 95 % sampling interval (absent in summaries written before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_median_interval: Option<[f64; 2]>,
    /// Its 95th percentile (1.960 for a normal error).
    pub z_p95: f64,
    /// Its 95 % sampling interval.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_p95_interval: Option<[f64; 2]>,
    /// The measurements within 1.96 stated sds (95 % for a normal error).
    pub within: Share,
}

/// What the simulated cells say the plan's stated uncertainties need.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Learned {
    /// The factor on the uncalibrated 95 % intervals' sides about the choice
    /// that makes 95 % of them contain the true optimum; null when none
    /// does.
    pub interval_scale: Option<f64>,
    /// The choices it was learned from.
    pub intervals: usize,
    /// For `fastest_within`: `[share, chance]` knots, the chance that a
    /// choice made at that share of the bootstrap within the tolerance truly
    /// met it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub within: Vec<[f64; 2]>,
    /// The choices the map was learned from.
    pub choices: usize,
    /// For `fastest_within`: the knots for the choices that, with `within`
    /// in place, would claim nothing, from the share at the value they take.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fallback: Vec<[f64; 2]>,
    /// The choices that map was learned from.
    #[serde(default)]
    pub fallbacks: usize,
}

/// A share with its binomial 95 % interval (Wilson's score interval).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Share {
    pub held: usize,
    pub of: usize,
    pub share: f64,
    pub lo: f64,
    pub hi: f64,
}

/// One bin of the reliability table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Bin {
    /// The bin's range of stated probabilities, [from, to) (the last bin
    /// includes 1).
    pub from: f64,
    pub to: f64,
    /// The mean stated probability of the bin's choices.
    pub claimed: f64,
    /// How many of them truly met the tolerance.
    pub held: Share,
    /// Whether `claimed` lies in `held`'s 95 % interval.
    pub calibrated: bool,
}

/// Median, 90th percentile, mean, max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Stat {
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub median: f64,
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub p90: f64,
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub mean: f64,
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub max: f64,
}

impl SummaryFile {
    /// Writes `<dir>/summary.json`.
    pub fn write(&self, dir: &Path) -> Result<(), Error> {
        write_json(&dir.join(rundir::SUMMARY), self)
    }

    /// Reads `<dir>/summary.json`.
    pub fn read(dir: &Path) -> Result<SummaryFile, Error> {
        let path = dir.join(rundir::SUMMARY);
        let file: SummaryFile = read_json(&path)?;
        check_version(&path, file.format_version)?;
        Ok(file)
    }
}

/// The simulator's own value (its summary, its drawn parameters) as this
/// file records it: the two share their serialised shape, which the
/// simulation's tests check by reading every summary they write.
pub fn record<T: DeserializeOwned>(value: &impl Serialize) -> Result<T, Error> {
    serde_json::to_value(value)
        .and_then(serde_json::from_value)
        .map_err(|e| Error::Format {
            path: rundir::SUMMARY.into(),
            message: format!("the simulator's summary does not fit the file's format: {e}"),
        })
}
