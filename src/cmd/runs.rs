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
    let choices: Vec<Option<results::ChoiceFile>> = runs
        .iter()
        .map(|(dir, _)| results::ChoiceFile::read(&dir.path).ok().flatten())
        .collect();
    print!("{}", output::runs(&runs, &choices, args.json));
    Ok(())
}

pub fn schema(kind: crate::cli::SchemaKind) -> anyhow::Result<()> {
    use results::formats::Format;
    let schema = match kind {
        crate::cli::SchemaKind::Plan => engine::plan::raw::schema(),
        crate::cli::SchemaKind::Cell => sim::cellfile::schema(),
        crate::cli::SchemaKind::Geometry => engine::geometry::schema(),
        crate::cli::SchemaKind::Manifest => results::formats::schema(Format::Manifest),
        crate::cli::SchemaKind::Journal => results::formats::schema(Format::Journal),
        crate::cli::SchemaKind::Choice => results::formats::schema(Format::Choice),
        crate::cli::SchemaKind::Offsets => results::formats::schema(Format::Offsets),
        crate::cli::SchemaKind::Control => results::formats::schema(Format::Control),
        crate::cli::SchemaKind::Summary => results::formats::schema(Format::Summary),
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
