//! `planrun validate` and `planrun show`: a plan checked against its cell,
//! and the dry run that says what its run will do, without moving anything.

use crate::cli::PlanArgs;
use crate::open;
use crate::output;
use engine::design::Schedule;

pub fn validate(args: &PlanArgs) -> anyhow::Result<()> {
    let l = open::plan_and_cell(&args.plan, args.cell.as_deref())?;
    let d = &l.plan.design;
    if let Some(a) = &d.adaptive {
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
        d.replicates,
        d.cycles(),
        l.cell.name
    );
    Ok(())
}

pub fn show(args: &PlanArgs) -> anyhow::Result<()> {
    let l = open::plan_and_cell(&args.plan, args.cell.as_deref())?;
    if let Some(a) = &l.plan.design.adaptive {
        let t = &l.cell.timing;
        let s = &l.plan.specimen;
        let longest = t.cycle_s(
            s.length_mm,
            a.ranges[0][1].max(l.plan.fixed_preheat_s.unwrap_or(0.0)),
            a.ranges.last().map(|r| r[1]).unwrap_or(0.0),
            a.targets.iter().fold(0.0, |m, b| b.abs().max(m)),
        );
        println!(
            "plan {} on cell `{}`: an adaptive {} search over {} for β {:?}°; it picks each specimen from the ones measured before, so there is no fixed schedule.\nat most {} specimens ({} per target), {:.2} m of tape, cell time at most {:.0} s; `planrun simulate {}` tells what to expect",
            l.plan.name,
            l.cell.name,
            a.strategy.key(),
            a.factors
                .iter()
                .zip(&a.ranges)
                .map(|(f, r)| format!("{f} {}..{}", r[0], r[1]))
                .collect::<Vec<_>>()
                .join(" × "),
            a.targets,
            a.max_cycles(),
            a.budget,
            a.max_cycles() as f64 * s.length_mm / 1000.0,
            a.max_cycles() as f64 * longest,
            args.plan.display()
        );
        return Ok(());
    }
    let seed = args.seed.or(l.plan.seed).unwrap_or(0);
    let schedule = Schedule::new(&l.plan, seed);
    let estimate = schedule.estimate(&l.plan, &l.cell.timing);
    print!(
        "{}",
        output::schedule(&l.plan, &l.cell, &schedule, &estimate)
    );
    Ok(())
}
