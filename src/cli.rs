//! Command-line arguments.

use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;

/// `planrun --version`: the release and the commit it was built from.
const LONG_VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("PLANRUN_COMMIT"),
    ")"
);

#[derive(Debug, Parser)]
#[command(
    name = "planrun",
    version = LONG_VERSION,
    about = "Run declarative experiment plans on a CFRP tape bending cell"
)]
#[command(
    after_help = "`planrun PLAN` is short for `planrun run PLAN`.\n\nExit codes: 0 done; 2 bad usage; 3 invalid plan, cell file, calibration or images; 4 the run was aborted by a cell fault; 5 a file could not be read or written; 6 the cell is in use by another run; 7 the cell (or a part of it) cannot be reached or is in fault; 8 a stereo pair could not be measured reliably; 130 interrupted."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    #[command(flatten)]
    pub log: crate::log::LogArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a plan: bend, measure and cut every specimen, record, fit and choose.
    Run(RunArgs),
    /// Check a plan (and its cell's limits) without running it.
    Validate(PlanArgs),
    /// Print the expanded schedule: every cycle, the specimen count, the tape and the cell time.
    Show(PlanArgs),
    /// Continue an interrupted run where its journal ends.
    Resume(ResumeArgs),
    /// The production bending program: bend a preform from a geometry-file.
    Bend(BendArgs),
    /// Geometry-files and CAD: `from-cad` makes one from a STEP file or a centre line, `export` writes a preform to STEP or STL.
    Geometry(GeometryArgs),
    /// List the runs: id, plan, start, specimens, status, choice.
    Runs(RunsArgs),
    /// The parameter-file's (or offset table's) versions: history and rollback.
    Params(ParamsArgs),
    /// Run the plans of DIR whose `schedule` (cron) has come round.
    Schedule(ScheduleArgs),
    /// Write a run's HTML report (or, with --history, the history of all runs).
    Report(ReportArgs),
    /// Run a plan many times on the simulated cell and report how good its choice is, before spending tape.
    Simulate(SimulateArgs),
    /// Fit and choose again from the specimens of one or more runs (e.g. with other cost weights); bends nothing.
    Choose(ChooseArgs),
    /// The cell: `planrun cell check CELL` connects to each part and reports its state, moving nothing.
    Cell(crate::cmd::cell::CellArgs),
    /// Serve the simulated cell on loopback over the real cell's protocols (KukaVarProxy, socketcand, a sim camera).
    CellSim(crate::cmd::cell::CellSimArgs),
    /// Measure one stereo pair: l, α, β and the measurement's quality.
    Measure(crate::cmd::stereo::MeasureArgs),
    /// Write the simulated camera's stereo pairs, their truth and its calibration (a test set).
    Render(crate::cmd::stereo::RenderArgs),
    /// The stereo camera: calibrate it from checkerboard pairs, grab pairs from two webcams.
    Camera(crate::cmd::stereo::CameraArgs),
    /// Print the JSON Schema of plan files, cell files, geometry-files or a run folder's files (as shipped in schema/).
    Schema {
        #[arg(value_enum)]
        kind: SchemaKind,
    },
    /// Print the shell completion script for SHELL (e.g. `planrun completions bash > ~/.local/share/bash-completion/completions/planrun`).
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Write the man pages (planrun.1 and one per subcommand) into DIR.
    Man {
        #[arg(value_hint = clap::ValueHint::DirPath)]
        dir: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub plan: PlanArgs,
    /// How many times to run the plan (each with its own seed).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub replicates: u32,
    /// Draw a cell parameter for each replicate uniformly from LO..HI, e.g. `e50_s=2.3..3.3` (process keys; also `measurement.KEY`, `environment.KEY`). Repeatable.
    #[arg(long = "vary", value_name = "KEY=LO..HI")]
    pub vary: Vec<String>,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// A control plan's campaigns: nights on each unchanged cell, before the drifts.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub nights: u32,
    /// Folder the simulation's folder is made in.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ChooseArgs {
    /// The runs (folders or ids under --out) whose specimens to fit; their plans must choose the same parameter.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// The objective, written as in a plan, e.g. `{compromise: {per_deg: 1, per_s: 0.25}}` or `{fastest_within: {tolerance_deg: 2}}`.
    #[arg(long)]
    pub objective: Option<String>,
    /// The model: auto, logistic, threshold_exp, threshold_hyp, shape.
    #[arg(long)]
    pub model: Option<String>,
    /// Bootstrap resamples.
    #[arg(long)]
    pub bootstrap: Option<u32>,
    /// Seed of the bootstrap (default: the first run's).
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The run: its folder, or its id under --out.
    #[arg(required_unless_present = "history")]
    pub run: Option<PathBuf>,
    /// The history of all runs under --out: choices over time with control limits, parameter changes.
    #[arg(long, conflicts_with = "run")]
    pub history: bool,
    /// Folder the runs are in.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    /// Open the report in the desktop's browser.
    #[arg(long)]
    pub open: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SchemaKind {
    /// A plan file.
    Plan,
    /// A cell file.
    Cell,
    /// A geometry-file.
    Geometry,
    /// A run's manifest.json.
    Manifest,
    /// One line of a run's journal.jsonl.
    Journal,
    /// A run's choice.json.
    Choice,
    /// An offset-table run's offsets.json.
    Offsets,
    /// A control night's control.json.
    Control,
    /// A simulation's summary.json.
    Summary,
}

#[derive(Debug, Args)]
pub struct ResumeArgs {
    /// The run: its folder, or its id under --out.
    pub run: PathBuf,
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct BendArgs {
    /// The geometry-file (YAML): bends in production order.
    #[arg(value_hint = clap::ValueHint::FilePath)]
    pub geometry: PathBuf,
    /// Cell file (default: the embedded simulated cell).
    #[arg(long, value_name = "FILE")]
    pub cell: Option<String>,
    /// Parameter-file (default: params/<material>.yaml).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Offset table (default: params/<material>.offsets.yaml if it exists).
    #[arg(long, value_name = "FILE")]
    pub offsets: Option<PathBuf>,
    /// Bend without offset corrections.
    #[arg(long, conflicts_with = "offsets")]
    pub no_offsets: bool,
    /// Print the commanded program and bend nothing.
    #[arg(long)]
    pub dry_run: bool,
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct GeometryArgs {
    #[command(subcommand)]
    pub command: GeometryCommand,
}

#[derive(Debug, Subcommand)]
pub enum GeometryCommand {
    /// A geometry-file from the tape's mid-surface in CAD: a STEP file (a sheet of planar faces) or a centre line with normals (CSV, JSON).
    FromCad(FromCadArgs),
    /// The preform of a geometry-file as CAD: its mid-surface as STEP, the tape with its thickness as STL.
    Export(ExportArgs),
}

#[derive(Debug, Args)]
pub struct FromCadArgs {
    /// The CAD file: `.step`/`.stp`, or a centre line `.csv`/`.json`.
    #[arg(value_hint = clap::ValueHint::FilePath)]
    pub input: PathBuf,
    /// The geometry-file to write.
    #[arg(long, value_name = "FILE", value_hint = clap::ValueHint::FilePath)]
    pub out: PathBuf,
    /// The tape's material (the parameter-file it is bent with: params/MATERIAL.yaml).
    #[arg(long)]
    pub material: String,
    /// The geometry's name (default: the output file's name).
    #[arg(long)]
    pub name: Option<String>,
    /// Cell file whose tape and limits the shape must fit (default: the embedded simulated cell).
    #[arg(long, value_name = "FILE")]
    pub cell: Option<String>,
    /// The STEP face (its entity number, e.g. 123 for #123) the tape starts with (default: the end face listed first).
    #[arg(long, value_name = "ID")]
    pub start: Option<u64>,
    /// How far the preform of the bends found may be from the CAD tape, mm.
    #[arg(long, default_value_t = 0.05, value_name = "MM")]
    pub tolerance_mm: f64,
    /// Also write an HTML page: the CAD tape and the preform in 3-D, the bends, the distance.
    #[arg(long, value_name = "FILE", value_hint = clap::ValueHint::FilePath)]
    pub report: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The geometry-file (YAML).
    #[arg(value_hint = clap::ValueHint::FilePath)]
    pub geometry: PathBuf,
    /// Write the preform's mid-surface as a STEP file (AP214).
    #[arg(long, value_name = "FILE", value_hint = clap::ValueHint::FilePath)]
    pub step: Option<PathBuf>,
    /// Write the preform, with the tape's thickness, as an STL file.
    #[arg(long, value_name = "FILE", value_hint = clap::ValueHint::FilePath)]
    pub stl: Option<PathBuf>,
    /// Cell file whose tape (width, thickness) the preform has (default: the embedded simulated cell).
    #[arg(long, value_name = "FILE")]
    pub cell: Option<String>,
}

#[derive(Debug, Args)]
pub struct ScheduleArgs {
    /// Folder of plans; those with a `schedule:` are run when due.
    #[arg(value_hint = clap::ValueHint::DirPath)]
    pub dir: PathBuf,
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    /// Run what is due now and exit (for a timer), instead of running as a service.
    #[arg(long)]
    pub once: bool,
    /// Take this time (RFC 3339) as now, to check a schedule.
    #[arg(long, value_name = "TIME")]
    pub now: Option<String>,
}

#[derive(Debug, Args)]
pub struct ParamsArgs {
    #[command(subcommand)]
    pub command: ParamsCommand,
}

#[derive(Debug, Subcommand)]
pub enum ParamsCommand {
    /// Every version of FILE, newest first, with the runs and reasons behind it.
    History { file: PathBuf },
    /// Put an earlier version of FILE back (default: the newest kept one).
    Rollback {
        file: PathBuf,
        /// The version's name, as `history` lists it.
        #[arg(long)]
        to: Option<String>,
    },
}

#[derive(Debug, Args)]
pub struct RunsArgs {
    /// Folder the runs are in.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    /// One JSON object per run, a line each.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The plan file (YAML).
    #[arg(value_hint = clap::ValueHint::FilePath)]
    pub plan: PathBuf,
    /// Cell file to use instead of the plan's `cell:` (`sim` for the embedded simulated cell).
    #[arg(long, value_name = "FILE")]
    pub cell: Option<String>,
    /// Seed (for `show`: of the randomised order).
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub plan: PlanArgs,
    /// Folder the run's folder is made in.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    pub out: PathBuf,
    /// Print one JSON object at the end (run id, folder, specimens, status, choice).
    #[arg(long)]
    pub json: bool,
    /// Print nothing at the end (a run started by another, e.g. a recalibration).
    #[arg(skip)]
    pub quiet: bool,
}

/// `planrun PLAN ...` means `planrun run PLAN ...`.
pub fn with_default_subcommand(args: impl Iterator<Item = OsString>) -> Vec<OsString> {
    let mut args: Vec<OsString> = args.collect();
    // The log's options may come before the plan (`planrun -v PLAN`).
    let mut at = 1;
    while let Some(a) = args.get(at).and_then(|a| a.to_str()) {
        match a {
            "--log-format" => at += 2,
            "-q" | "--quiet" | "--verbose" => at += 1,
            _ if a.starts_with("--log-format=") => at += 1,
            _ if a.len() > 1 && a.starts_with('-') && a[1..].chars().all(|c| c == 'v') => at += 1,
            _ => break,
        }
    }
    if let Some(first) = args.get(at).and_then(|a| a.to_str()) {
        // The subcommands' names, from their definitions, so a new one is
        // never mistaken for a plan file.
        let cmd = <Cli as clap::CommandFactory>::command();
        let known: Vec<&str> = cmd
            .get_subcommands()
            .map(|c| c.get_name())
            .chain(["help"])
            .collect();
        if !first.starts_with('-') && !known.contains(&first) {
            args.insert(at, "run".into());
        }
    }
    args
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expand(args: &[&str]) -> Vec<String> {
        with_default_subcommand(args.iter().map(OsString::from))
            .into_iter()
            .map(|a| a.into_string().unwrap())
            .collect()
    }

    #[test]
    fn a_plan_as_first_word_is_run_also_after_the_log_options() {
        assert_eq!(expand(&["planrun", "p.yaml"]), ["planrun", "run", "p.yaml"]);
        assert_eq!(
            expand(&[
                "planrun",
                "-vv",
                "--log-format",
                "json",
                "-q",
                "p.yaml",
                "--json"
            ]),
            [
                "planrun",
                "-vv",
                "--log-format",
                "json",
                "-q",
                "run",
                "p.yaml",
                "--json"
            ]
        );
        assert_eq!(
            expand(&["planrun", "--log-format=text", "p.yaml"]),
            ["planrun", "--log-format=text", "run", "p.yaml"]
        );
        // Subcommands and other options are left alone.
        assert_eq!(
            expand(&["planrun", "-v", "show", "p.yaml"]),
            ["planrun", "-v", "show", "p.yaml"]
        );
        assert_eq!(expand(&["planrun", "--version"]), ["planrun", "--version"]);
        // The expanded line parses.
        let cli = Cli::try_parse_from(expand(&["planrun", "-v", "p.yaml"])).unwrap();
        assert!(matches!(cli.command, Command::Run(_)));
        assert_eq!(cli.log.verbose, 1);
    }
}
