//! choice.json: the fits and the choice of a run whose plan chooses, and for
//! an adaptive search the notes of what it decided. Written from the
//! engine's [`ChoiceReport`]; read back as these records, which hold what the
//! file holds (the fitted numbers and their plot samples, not the curves).
//! A number that was not finite is written as null and reads as NaN.

use super::{FORMAT_VERSION, check_version, read_json_if_any, version_1, write_json};
use crate::{Error, rundir};
use engine::design::adaptive::SearchNote;
use engine::fit::ModelKind;
use engine::fit::choose::ChoiceReport;
use engine::fit::surface::SurfaceKind;
use engine::plan::{Factor, Objective};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// choice.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(
    title = "planrun choice.json",
    description = "A run's fits and choice: per group of cycles the fitted models, per target angle the chosen parameters."
)]
pub struct ChoiceFile {
    /// 1; a file without it is of version 1.
    #[serde(default = "version_1")]
    #[schemars(range(min = 1, max = 1))]
    pub format_version: u32,
    pub parameter: Factor,
    pub objective: Objective,
    /// The fits per group of cycles with equal other parameters (empty for a
    /// choice over both times).
    pub groups: Vec<GroupFit>,
    /// A choice over both times: the surface fitted per target angle.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub surfaces: Vec<SurfaceGroup>,
    /// One per target angle: the best group's choice.
    pub choices: Vec<Chosen>,
    /// An adaptive search's notes, in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<Vec<SearchNote>>,
}

/// The chosen parameters for one target angle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Chosen {
    pub parameter: Factor,
    pub value: f64,
    pub preheat_s: f64,
    pub heating_s: f64,
    pub beta_target_deg: f64,
    /// β the fitted model expects at the chosen value.
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub expected_beta_deg: f64,
    /// expected β − target.
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub expected_deviation_deg: f64,
    /// preheat + heating.
    pub process_time_s: f64,
    /// The objective at the chosen value, on the fitted model.
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub cost: f64,
    /// 95 % bootstrap interval of the chosen value.
    pub interval: [f64; 2],
    /// For a choice over both times: the 95 % interval of preheat_s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preheat_interval: Option<[f64; 2]>,
    pub models: Vec<ModelWeight>,
    /// False when no value met the objective's tolerance.
    pub feasible: bool,
    /// For `fastest_within`: the estimated chance that the choice meets the
    /// tolerance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub within_probability: Option<f64>,
}

/// A model's weight in a choice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ModelWeight {
    pub model: ModelKind,
    pub weight: f64,
}

/// The fits of one group of cycles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroupFit {
    pub beta_target_deg: f64,
    /// The other process parameter and its value in this group.
    pub other: (Factor, f64),
    pub observations: usize,
    pub models: Vec<ModelFit>,
    /// The models the choice uses, with their weights (empty: no choice).
    pub selected: Vec<ModelWeight>,
    pub choice: Option<Chosen>,
    /// Why the group has no choice, or what limited it.
    pub note: Option<String>,
}

/// A fitted model of β against the chosen parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ModelFit {
    pub model: ModelKind,
    pub params: Vec<(String, f64)>,
    /// Root mean square residual, degrees.
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub rmse_deg: f64,
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub aicc: f64,
    /// Number of parameters and of observations.
    pub k: usize,
    pub n: usize,
    /// The fitted β sampled over the data's range: [x, β] pairs.
    pub samples: Vec<[f64; 2]>,
}

/// The fits of one target angle over both times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SurfaceGroup {
    pub beta_target_deg: f64,
    pub observations: usize,
    pub models: Vec<SurfaceFit>,
    /// The models the choice uses, with their weights.
    pub selected: Vec<(SurfaceKind, f64)>,
    pub choice: Option<Chosen>,
    pub note: Option<String>,
    /// The weight w of heating in the dose p + w·h of the heaviest model.
    pub dose_weight: Option<f64>,
    /// That model's β against the dose: [dose, β] pairs.
    pub dose_samples: Vec<[f64; 2]>,
}

/// A fitted surface of β over both times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SurfaceFit {
    pub model: SurfaceKind,
    pub params: Vec<(String, f64)>,
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub rmse_deg: f64,
    #[serde(deserialize_with = "engine::serde_nan::number")]
    #[schemars(with = "engine::serde_nan::NumberOrNull")]
    pub aicc: f64,
    pub k: usize,
    pub n: usize,
}

/// What [`ChoiceFile::write`] writes: the engine's report as it serialises,
/// so that nothing it holds is lost on the way.
#[derive(Serialize)]
struct Written<'a> {
    format_version: u32,
    #[serde(flatten)]
    report: &'a ChoiceReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    search: Option<&'a [SearchNote]>,
}

impl ChoiceFile {
    /// Writes `<run>/choice.json`: the report, and an adaptive search's notes.
    pub fn write(
        run: &Path,
        report: &ChoiceReport,
        search: Option<&[SearchNote]>,
    ) -> Result<(), Error> {
        write_json(
            &run.join(rundir::CHOICE),
            &Written {
                format_version: FORMAT_VERSION,
                report,
                search,
            },
        )
    }

    /// Reads `<run>/choice.json`; `None` when the run made no choice.
    pub fn read(run: &Path) -> Result<Option<ChoiceFile>, Error> {
        let path = run.join(rundir::CHOICE);
        let file: Option<ChoiceFile> = read_json_if_any(&path)?;
        if let Some(f) = &file {
            check_version(&path, f.format_version)?;
        }
        Ok(file)
    }
}
