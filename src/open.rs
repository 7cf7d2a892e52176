//! Opening what a command names: a plan with the cell it runs on (both
//! validated), a cell, a run folder, a parameter-file or an offset table.
//! Every error names the file concerned once.

use crate::measurement::{cameras, load_cell, models};
use engine::cell::Cell;
use engine::design;
use engine::offsets::OffsetTable;
use engine::params::ParamFile;
use engine::plan::{self, CellRef, Plan};
use real::RemoteCell;
use results::{RunDir, rundir};
use sim::SimCell;
use sim::cellfile::{CellFile, CellKind};
use std::path::Path;

/// A plan with the cell it runs on, both validated.
pub struct Loaded {
    pub plan: Plan,
    pub cell: CellFile,
}

/// Reads and validates a plan, the cell it names (or `cell`, which
/// overrides it) and the plan against the cell's limits.
pub fn plan_and_cell(path: &Path, cell: Option<&str>) -> anyhow::Result<Loaded> {
    let file = path.display().to_string();
    let text = read_text(path)?;
    let plan = plan::parse(&file, &text)?;
    let cell_ref = match (cell, &plan.cell) {
        (Some(c), _) => c.to_string(),
        (None, CellRef::Sim) => "sim".to_string(),
        (None, CellRef::File(p)) => p.clone(),
    };
    let cell = load_cell(&cell_ref)?;
    plan::check_against_cell(&plan, &cell.limits)?;
    Ok(Loaded { plan, cell })
}

pub fn read_text(path: &Path) -> Result<String, results::Error> {
    std::fs::read_to_string(path).map_err(|e| results::Error::Io {
        path: path.display().to_string(),
        cause: e,
    })
}

pub fn params_file(path: &Path) -> Result<ParamFile, results::Error> {
    ParamFile::parse(&read_text(path)?).map_err(|e| results::Error::Format {
        path: path.display().to_string(),
        message: format!("not a parameter-file: {}", e.message),
    })
}

pub fn offset_table(path: &Path) -> Result<OffsetTable, results::Error> {
    OffsetTable::parse(&read_text(path)?).map_err(|e| results::Error::Format {
        path: path.display().to_string(),
        message: format!("not an offset table: {}", e.message),
    })
}

/// A run folder given as a path or as an id under `out`.
pub fn run_folder(run: &Path, out: &Path) -> anyhow::Result<RunDir> {
    let path = if run.join(rundir::MANIFEST).is_file() {
        run.to_path_buf()
    } else {
        out.join(run)
    };
    if !path.join(rundir::MANIFEST).is_file() {
        anyhow::bail!(results::Error::Format {
            path: run.display().to_string(),
            message: format!("not a run folder, nor the id of a run in {}", out.display()),
        });
    }
    let id = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(RunDir { id, path })
}

/// The cell a cell file names, ready to run cycles on.
pub fn cell(cfg: &CellFile, seed: u64) -> anyhow::Result<Box<dyn Cell>> {
    let cell: Box<dyn Cell> = match cfg.kind {
        CellKind::Sim => Box::new(SimCell::with_models(cfg.clone(), seed, &models())),
        CellKind::Remote => {
            Box::new(
                RemoteCell::open(cfg, &cameras()).map_err(|fault| real::Error::Open {
                    cell: cfg.name.clone(),
                    fault,
                })?,
            )
        }
    };
    Ok(Box::new(crate::log::LoggedCell(cell)))
}

/// A seed for runs that name none; it is recorded in the manifest, so the run
/// can still be repeated with `--seed`.
pub fn clock_seed() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64 % 1_000_000)
        .unwrap_or(0)
}

/// The files a plan's design reads (`design::needs`), read for
/// `design::build` and `design::describe`. A parameter-file that does not
/// exist yet is left out, for `build` to say which plan makes one; an offset
/// table that does not exist is simply not applied.
pub struct DesignFiles {
    params: Option<ParamFile>,
    offsets: Option<OffsetTable>,
}

impl DesignFiles {
    pub fn read(plan: &Plan) -> Result<DesignFiles, results::Error> {
        let needs = design::needs(plan);
        fn existing(p: Option<&str>) -> Option<&Path> {
            p.map(Path::new).filter(|p| p.is_file())
        }
        Ok(DesignFiles {
            params: existing(needs.params).map(params_file).transpose()?,
            offsets: existing(needs.offsets).map(offset_table).transpose()?,
        })
    }

    pub fn inputs(&self, run_seed: u64) -> design::Inputs<'_> {
        design::Inputs {
            run_seed,
            params: self.params.as_ref(),
            offsets: self.offsets.as_ref(),
        }
    }
}
