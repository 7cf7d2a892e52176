//! Run reports: one self-contained HTML page per run (inline SVG plots and
//! CSS, no script, nothing fetched), built from the run's manifest, journal
//! and typed files, so that it can be rendered while the run is still going
//! (the page then reloads itself); and a history page over all runs.
//!
//! [`run`] lays out a run's page, [`plots`] draws its plots, [`history`] the
//! history page, [`simulation`] a simulation's page, [`html`] holds what the
//! pages share.

mod history;
mod html;
mod plots;
mod preform;
mod run;
mod simulation;

pub use history::write_history;
pub use preform::from_cad_page;
pub use run::render;
pub use simulation::{reliability_plot, write_simulation};

use crate::formats::{ChoiceFile, ControlFile, OffsetsFile};
use crate::{Error, Manifest, rundir};
use engine::record::CycleRecord;
use std::path::{Path, PathBuf};

pub const REPORT: &str = "report.html";
pub const HISTORY: &str = "history.html";

/// What a report is made from.
pub struct RunData {
    /// The run's folder.
    pub run_dir: PathBuf,
    pub manifest: Manifest,
    pub cycles: Vec<CycleRecord>,
    /// choice.json of a run whose plan chooses.
    pub choice: Option<ChoiceFile>,
    /// offsets.json of an offset-table run.
    pub offsets: Option<OffsetsFile>,
    /// control.json of a control night.
    pub control: Option<ControlFile>,
}

/// Reads what a report shows from a run folder.
pub fn load(run: &Path) -> Result<RunData, Error> {
    Ok(RunData {
        run_dir: run.to_path_buf(),
        manifest: Manifest::read(&run.join(rundir::MANIFEST))?,
        cycles: crate::journal::read(&run.join(rundir::JOURNAL))?,
        choice: ChoiceFile::read(run)?,
        offsets: OffsetsFile::read(run)?,
        control: ControlFile::read(run)?,
    })
}

/// Writes `<run>/report.html` and returns its path.
pub fn write(run: &Path) -> Result<PathBuf, Error> {
    let data = load(run)?;
    let path = run.join(REPORT);
    rundir::write_atomic(&path, render(&data).as_bytes())?;
    Ok(path)
}
