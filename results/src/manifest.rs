//! A run's manifest: the plan as run, the cell file, the seed, the program
//! version, the start and end times and how the run ended. Written when the
//! run starts (status `running`) and again when it ends.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(
    title = "planrun manifest.json",
    description = "A run: the plan and cell file as run, the seed, the program version, when it ran and how it ended."
)]
pub struct Manifest {
    /// 1; a manifest without it is of version 1.
    #[serde(default = "crate::formats::version_1")]
    #[schemars(range(min = 1, max = 1))]
    pub format_version: u32,
    pub run_id: String,
    pub program_version: String,
    /// The commit planrun was built from (`-modified` when its sources were
    /// not as committed; `unknown` when built without git). Absent in
    /// manifests of older versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub program_commit: Option<String>,
    pub plan_name: String,
    pub plan_file: String,
    pub plan_hash: String,
    /// The plan's text, exactly as run.
    pub plan_text: String,
    pub cell_name: String,
    pub cell_kind: String,
    pub cell_file: String,
    /// The cell file's text, exactly as used.
    pub cell_text: String,
    pub material: String,
    pub tape_batch: Option<String>,
    pub seed: u64,
    pub started_at: String,
    pub ended_at: Option<String>,
    /// `running`, then `completed`, `aborted`, `interrupted` or `record_failed`.
    pub status: String,
    pub reason: Option<String>,
    pub planned_cycles: Option<usize>,
    pub cycles: usize,
    pub measured: usize,
    pub failed: usize,
    /// The parameter-file this run updated, if any.
    pub params_written: Option<String>,
}

impl Manifest {
    pub fn write(&self, path: &std::path::Path) -> Result<(), crate::Error> {
        crate::formats::write_json(path, self)
    }

    pub fn read(path: &std::path::Path) -> Result<Manifest, crate::Error> {
        let m: Manifest = crate::formats::read_json(path)?;
        crate::formats::check_version(path, m.format_version)?;
        Ok(m)
    }
}
