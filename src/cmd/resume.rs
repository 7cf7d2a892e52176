//! `planrun resume RUN`: takes up an interrupted run where its journal
//! ends. The heated, unmeasured specimen is scrapped, the design is rebuilt
//! from the journal's cycles, and the simulated cell replays them so that it
//! stands where the uninterrupted run would.

use crate::cli::ResumeArgs;
use crate::cmd::run::End;
use crate::exit::RunEnded;
use crate::open;
use crate::session::Session;
use crate::stop::Stop;
use anyhow::Context;
use engine::design;
use engine::interpreter;
use engine::plan;
use engine::record::CycleRecord;
use results::{Manifest, rundir};
use sim::SimCell;

pub fn resume(args: &ResumeArgs, stop: &Stop) -> anyhow::Result<()> {
    let dir = open::run_folder(&args.run, &args.out)?;
    let manifest = Manifest::read(&dir.file(rundir::MANIFEST))?;
    if manifest.status == "completed" {
        anyhow::bail!(RunEnded {
            code: crate::exit::INVALID,
            message: format!("run {} is complete: there is nothing to resume", dir.id),
        });
    }
    let plan = plan::parse(&manifest.plan_file, &manifest.plan_text)
        .context("only plan runs can be resumed (the run's plan does not parse)")?;
    let mut cell = crate::measurement::parse(&manifest.cell_file, &manifest.cell_text)?;
    // An injected crash happens once: the resumed run is past it.
    cell.faults.crash_after_cycles = None;
    let seed = manifest.seed;
    let contents = results::journal::read_all(&dir.file(rundir::JOURNAL))?;
    let files = open::DesignFiles::read(&plan)?;
    let mut design = design::build(&plan, &files.inputs(seed))?;
    engine::resume::rebuild(&mut design, &contents.cycles)
        .map_err(|e| anyhow::anyhow!("cannot resume {}: {e}", dir.id))?;
    let mut sim = cell_where_it_stopped(&plan, &cell, seed, &contents.cycles, &dir.id)?;
    let scrapped = scrapped(&plan, &contents);
    let next_seq = contents
        .cycles
        .iter()
        .map(|c| c.seq + 1)
        .chain(contents.unfinished.iter().map(|u| u.0 + 1))
        .max()
        .unwrap_or(0);
    let done = contents.cycles.len();
    let mut session = Session::resume(dir, manifest, &cell, contents.cycles, args.json, stop)?;
    let _run = session.enter();
    for c in &scrapped {
        session.journal.add(c)?;
    }
    if !args.json {
        eprintln!(
            "resuming {} after {done} cycles{}",
            session.dir.id,
            scrapped_note(scrapped.len())
        );
    }
    let summary = interpreter::run_from(
        &plan,
        &mut design,
        &mut *sim,
        &mut session.journal,
        &mut session.hooks,
        next_seq,
    );
    let end = End {
        plan: &plan,
        seed,
        json: args.json,
        quiet: false,
        stop,
    };
    end.finish(session, &design, summary)
}

/// The cell to go on with. The simulated cell replays the ended cycles to be
/// where the uninterrupted run would be; a remote cell simply goes on.
fn cell_where_it_stopped(
    plan: &engine::plan::Plan,
    cell: &sim::CellFile,
    seed: u64,
    ended: &[CycleRecord],
    run_id: &str,
) -> anyhow::Result<Box<dyn engine::cell::Cell>> {
    Ok(match cell.kind {
        sim::cellfile::CellKind::Sim => {
            let mut sim = SimCell::with_models(cell.clone(), seed, &crate::measurement::models());
            engine::resume::replay(plan, ended, &mut sim)
                .map_err(|e| anyhow::anyhow!("cannot resume {run_id}: {e}"))?;
            // The replay is not logged: its cycles ran, and were logged, before.
            Box::new(crate::log::LoggedCell(Box::new(sim)))
        }
        sim::cellfile::CellKind::Remote => open::cell(cell, seed)?,
    })
}

/// The scrap records of the specimens that were heated and never measured.
fn scrapped(plan: &engine::plan::Plan, contents: &results::journal::Contents) -> Vec<CycleRecord> {
    let s = &plan.specimen;
    contents
        .unfinished
        .iter()
        .filter_map(|(seq, p, phase)| {
            engine::resume::scrap(*seq, p, *phase, s.length_mm, s.l_mm, s.alpha_deg)
        })
        .collect()
}

fn scrapped_note(n: usize) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" ({n} specimen(s) scrapped: heated, never measured)")
    }
}
