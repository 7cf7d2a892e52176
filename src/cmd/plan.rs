//! `planrun validate` and `planrun show`: a plan checked against its cell,
//! and the dry run that says what its run will do, without moving anything.

use crate::cli::PlanArgs;
use crate::open;
use crate::output;
use engine::design;

pub fn validate(args: &PlanArgs) -> anyhow::Result<()> {
    let l = open::plan_and_cell(&args.plan, args.cell.as_deref())?;
    let d = &l.plan.design;
    if let engine::plan::Design::Adaptive(a) = d {
        println!(
            "{}: ok (adaptive {} search over {}, at most {} specimens for {} target(s) on cell `{}`)",
            args.plan.display(),
            a.strategy.key(),
            a.factors
                .iter()
                .map(|f| f.key())
                .collect::<Vec<_>>()
                .join(" × "),
            d.cycles(),
            a.targets.len(),
            l.cell.name
        );
        return Ok(());
    }
    println!(
        "{}: ok ({} design points × {} replicates = {} cycles on cell `{}`)",
        args.plan.display(),
        d.points(),
        d.replicates(),
        d.cycles(),
        l.cell.name
    );
    Ok(())
}

pub fn show(args: &PlanArgs) -> anyhow::Result<()> {
    let l = open::plan_and_cell(&args.plan, args.cell.as_deref())?;
    let seed = args.seed.or(l.plan.seed).unwrap_or(0);
    let files = open::DesignFiles::read(&l.plan)?;
    let dry = design::describe(&l.plan, &files.inputs(seed), &l.cell.timing);
    print!(
        "{}",
        output::dry_run(&l.plan, &l.cell, &dry, &args.plan.display().to_string())
    );
    Ok(())
}
