//! `planrun runs` (the runs of a folder, with their choices), `planrun
//! report` (a run's HTML report, or the history of all runs) and `planrun
//! schema` (the JSON Schemas shipped in schema/).

use crate::cli::{ReportArgs, RunsArgs};
use crate::open;
use crate::output;
use results::rundir;

pub fn runs(args: &RunsArgs) -> anyhow::Result<()> {
    let runs = rundir::list(&args.out)?;
    // A run without a readable choice.json simply shows no choice.
    let choices: Vec<Option<serde_json::Value>> = runs
        .iter()
        .map(|(dir, _)| {
            let text = std::fs::read_to_string(dir.file(rundir::CHOICE)).ok()?;
            serde_json::from_str(&text).ok()
        })
        .collect();
    print!("{}", output::runs(&runs, &choices, args.json));
    Ok(())
}

pub fn schema(kind: crate::cli::SchemaKind) -> anyhow::Result<()> {
    let schema = match kind {
        crate::cli::SchemaKind::Plan => engine::plan::raw::schema(),
        crate::cli::SchemaKind::Cell => sim::cellfile::schema(),
        crate::cli::SchemaKind::Geometry => engine::geometry::schema(),
    };
    println!("{}", serde_json::to_string_pretty(&schema)?);
    Ok(())
}

pub fn report(args: &ReportArgs) -> anyhow::Result<()> {
    let path = if args.history {
        results::report::write_history(&args.out)?
    } else {
        let run = args
            .run
            .as_ref()
            .expect("clap requires RUN without --history");
        let dir = open::run_folder(run, &args.out)?.path;
        results::report::write(&dir)?
    };
    println!("{}", path.display());
    if args.open {
        // The desktop's opener; without one the path printed above is enough.
        if let Err(e) = std::process::Command::new("xdg-open").arg(&path).status() {
            eprintln!(
                "planrun: cannot open a browser ({e}); open {} yourself",
                path.display()
            );
        }
    }
    Ok(())
}
