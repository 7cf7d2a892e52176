//! `planrun run PLAN` (also `planrun PLAN`): a plan's cycles on its cell,
//! then what the run writes: the fits and the choice, the offset table, the
//! parameter-file, the nightly chart point and the report. What each file
//! gets is decided by `engine::design::rules`; this module writes it.

use crate::cli::RunArgs;
use crate::cmd::nightly;
use crate::open::{self, DesignFiles, Loaded};
use crate::output;
use crate::session::{self, Session, Source};
use crate::stop::Stop;
use engine::design::{self, PlanDesign, rules};
use engine::fit::ChoiceReport;
use engine::interpreter::{self, RunStatus, RunSummary};
use engine::plan::Plan;
use engine::record::CycleRecord;
use results::{Manifest, RunDir};
use std::path::Path;

pub fn run(args: &RunArgs, stop: &Stop) -> anyhow::Result<()> {
    let Loaded { plan, cell } = open::plan_and_cell(&args.plan.plan, args.plan.cell.as_deref())?;
    let seed = args
        .plan
        .seed
        .or(plan.seed)
        .unwrap_or_else(open::clock_seed);
    let src = Source {
        name: &plan.name,
        file: &plan.source.file,
        hash: &plan.source.hash,
        text: &plan.source.text,
        material: &plan.material,
        tape_batch: plan.tape_batch.as_deref(),
        planned: Some(plan.design.cycles()),
    };
    let files = DesignFiles::read(&plan)?;
    let mut design = design::build(&plan, &files.inputs(seed))?;
    // Opened before the run folder: a cell that cannot be reached leaves none.
    let mut sim = open::cell(&cell, seed)?;
    let mut session = Session::start(&args.out, &src, &cell, seed, args.json, stop)?;
    let _run = session.enter();
    let summary = interpreter::run(
        &plan,
        &mut design,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
    );
    let end = End {
        plan: &plan,
        seed,
        json: args.json,
        quiet: args.quiet,
        stop,
    };
    end.finish(session, &design, summary)
}

/// How a plan run (new or resumed) ends.
pub struct End<'a> {
    pub plan: &'a Plan,
    pub seed: u64,
    pub json: bool,
    pub quiet: bool,
    pub stop: &'a Stop,
}

impl End<'_> {
    /// The cycle table, the fits and the choice, the offset table, the
    /// parameter-file, the nightly chart, the manifest and the report; then
    /// the summary and what the run's end means as the command's result.
    pub fn finish(
        &self,
        session: Session,
        design: &PlanDesign,
        summary: RunSummary,
    ) -> anyhow::Result<()> {
        let plan = self.plan;
        let (dir, mut manifest, cycles, lock) = session.record_cycles()?;
        // A resumed run's summary counts every cycle of its journal.
        let summary = RunSummary::of(summary.status, &cycles);
        let report = self.choice(&dir, design, &cycles, &summary)?;

        // Only a completed run may touch the parameter-file or the offset table.
        let ended = time::OffsetDateTime::now_utc();
        let at = results::rfc3339(ended);
        let completed = summary.status == RunStatus::Completed;
        if let PlanDesign::Offset(search) = design {
            let table = rules::offset_table(plan, search, &dir.id, &at);
            results::OffsetsFile::write(&dir.path, &table, search.rounds())?;
            if let Some(target) = rules::offset_table_to_write(plan, search, completed) {
                let up = results::params::write_offsets(Path::new(target), &table, &dir.id)?;
                log_written("offset table", &up, &dir.id);
                manifest.params_written = Some(up.path.display().to_string());
            }
        }
        if completed {
            write_params(plan, report.as_ref(), &dir, &at, &mut manifest)?;
        }
        let mut recalibration = Ok(());
        if let PlanDesign::Control(night) = design {
            // The recalibration runs take the cell themselves.
            drop(lock);
            recalibration = nightly::after_control_night(
                &night.spec,
                &dir,
                &manifest,
                &cycles,
                &summary,
                self.stop,
            );
        }
        // The night's own run is closed whatever its recalibration did.
        session::close(&dir, &mut manifest, &summary, ended)?;
        recalibration?;
        self.print(design, &dir, &summary, &cycles, report.as_ref(), &manifest);
        session::outcome(&dir, &summary)
    }

    /// Fits and chooses (when the plan chooses and a specimen was measured)
    /// and writes choice.json.
    fn choice(
        &self,
        dir: &RunDir,
        design: &PlanDesign,
        cycles: &[CycleRecord],
        summary: &RunSummary,
    ) -> anyhow::Result<Option<ChoiceReport>> {
        if self.plan.choose.is_none() || summary.measured == 0 {
            return Ok(None);
        }
        let r = engine::fit::choose(self.plan, cycles, self.seed)?;
        let search = match design {
            PlanDesign::Adaptive(a) => Some(a.notes()),
            _ => None,
        };
        results::ChoiceFile::write(&dir.path, &r, search)?;
        Ok(Some(r))
    }

    fn print(
        &self,
        design: &PlanDesign,
        dir: &RunDir,
        summary: &RunSummary,
        cycles: &[CycleRecord],
        report: Option<&ChoiceReport>,
        manifest: &Manifest,
    ) {
        match (self.quiet, self.json) {
            (true, _) => {}
            (false, true) => println!("{}", output::json_summary(dir, summary, report, manifest)),
            (false, false) => print!(
                "{}{}",
                output::search_notes(design.search_notes()),
                output::summary(self.plan, dir, summary, cycles, report, manifest)
            ),
        }
    }
}

/// The parameter-file entries a completed run's choice writes, if its plan
/// names a file.
fn write_params(
    plan: &Plan,
    report: Option<&ChoiceReport>,
    dir: &RunDir,
    at: &str,
    manifest: &mut Manifest,
) -> anyhow::Result<()> {
    let (Some(c), Some(r)) = (&plan.choose, report) else {
        return Ok(());
    };
    let Some(target) = &c.write else {
        return Ok(());
    };
    let entries = rules::param_entries(plan, r, &dir.id, at);
    if !entries.is_empty() {
        let up = results::params::update(Path::new(target), &plan.material, entries, &dir.id)?;
        log_written("parameter-file", &up, &dir.id);
        manifest.params_written = Some(up.path.display().to_string());
    }
    Ok(())
}

/// A parameter-file or offset table changed: the production program bends
/// with it from now on.
fn log_written(what: &str, up: &results::params::Updated, run_id: &str) {
    tracing::info!(
        target: "planrun::params",
        file = %up.path.display(),
        previous = up.previous.as_ref().map(|p| p.display().to_string()),
        run_id,
        "{what} {} written by run {run_id}",
        up.path.display()
    );
}
