//! `planrun choose RUN...`: fit and choose again from the specimens of one
//! or more runs already measured (e.g. with other cost weights); it bends
//! nothing.

use crate::cli::ChooseArgs;
use crate::cmd::simulate::usage;
use crate::output;
use anyhow::Context;
use engine::plan::{self, ModelSelect};
use results::{Manifest, rundir};
use serde_json::json;

pub fn choose(args: &ChooseArgs) -> anyhow::Result<()> {
    let mut plans = Vec::new();
    let mut cycles = Vec::new();
    let mut ids = Vec::new();
    for run in &args.runs {
        let dir = crate::open::run_folder(run, &args.out)?;
        let manifest = Manifest::read(&dir.file(rundir::MANIFEST))?;
        let p = plan::parse(&manifest.plan_file, &manifest.plan_text)
            .with_context(|| format!("run {}: its plan does not parse", dir.id))?;
        let contents = results::journal::read_all(&dir.file(rundir::JOURNAL))?;
        cycles.extend(contents.cycles);
        plans.push((p, manifest.seed));
        ids.push(dir.id);
    }
    let (mut base, first_seed) = plans.swap_remove(0);
    let mut c = base.choose.clone().ok_or_else(|| {
        usage(format!(
            "run {}: its plan has no `choose:` section; give one with --objective",
            ids[0]
        ))
    })?;
    for (p, _) in &plans {
        let pc = p.choose.as_ref();
        if pc.map(|x| (x.parameter, x.surface)) != Some((c.parameter, c.surface)) {
            return Err(usage(format!(
                "plan `{}` does not choose {} as plan `{}` does: runs to pool must choose the same parameter",
                p.name, c.parameter, base.name
            )));
        }
    }
    if let Some(o) = &args.objective {
        c.objective = plan::parse_objective("--objective", o)?;
    }
    if let Some(m) = &args.model {
        c.model = ModelSelect::from_key(m).ok_or_else(|| {
            usage(format!(
                "unknown model `{m}`; expected one of {}",
                ModelSelect::KEYS.join(", ")
            ))
        })?;
    }
    if let Some(b) = args.bootstrap {
        c.bootstrap = b;
    }
    let recalibrated = (args.objective.is_some() || args.model.is_some())
        && c.calibration != plan::Calibration::NONE;
    if recalibrated {
        // A calibration is learned for the plan's own objective and model.
        c.calibration = plan::Calibration::NONE;
    }
    base.choose = Some(c.clone());
    let seed = args.seed.unwrap_or(first_seed);
    let report = engine::fit::choose(&base, &cycles, seed)?;
    if args.json {
        let choices: Vec<serde_json::Value> =
            report.choices.iter().map(output::choice_json).collect();
        println!(
            "{}",
            json!({
                "runs": ids,
                "specimens": cycles.len(),
                "objective": c.objective,
                "model": c.model,
                "choices": choices,
                "fits": report,
            })
        );
    } else {
        println!(
            "{} specimens from {} run(s): {}",
            cycles.len(),
            ids.len(),
            ids.join(", ")
        );
        for ch in &report.choices {
            println!("{}", output::choice_line(ch));
        }
        if report.choices.is_empty() {
            println!("no choice: the data could not be fitted");
        }
        if recalibrated {
            println!(
                "uncertainties as the bootstrap states them: the plan's calibration was learned for its own objective and model"
            );
        }
    }
    Ok(())
}
