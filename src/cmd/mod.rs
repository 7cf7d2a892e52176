//! One module per command; [`dispatch`] maps the parsed command line onto
//! them. Commands load, wire and print: the rules of what a run decides and
//! writes live in the engine and in results.

pub mod bend;
pub mod campaign;
pub mod cell;
pub mod choose;
pub mod geometry;
pub mod nightly;
pub mod params;
pub mod plan;
pub mod resume;
pub mod run;
pub mod runs;
pub mod schedule;
pub mod shell;
pub mod simulate;
pub mod stereo;

use crate::cli::Command;
use crate::stop::Stop;

/// Whether a command moves the cell, and so must end at a safe point
/// between cycles on a stop signal rather than at once.
pub fn moves_cell(command: &Command) -> bool {
    matches!(
        command,
        Command::Run(_) | Command::Resume(_) | Command::Bend(_) | Command::Schedule(_)
    )
}

pub fn dispatch(command: Command, stop: &Stop) -> anyhow::Result<()> {
    match command {
        Command::Run(a) => run::run(&a, stop),
        Command::Validate(a) => plan::validate(&a),
        Command::Show(a) => plan::show(&a),
        Command::Resume(a) => resume::resume(&a, stop),
        Command::Bend(a) => bend::bend(&a, stop),
        Command::Geometry(a) => geometry::geometry(&a),
        Command::Runs(a) => runs::runs(&a),
        Command::Params(a) => params::params(&a),
        Command::Schedule(a) => schedule::schedule(&a, stop),
        Command::Report(a) => runs::report(&a),
        Command::Simulate(a) => simulate::simulate(&a),
        Command::Choose(a) => choose::choose(&a),
        Command::Cell(a) => cell::cell(&a),
        Command::CellSim(a) => cell::cell_sim(&a),
        Command::Measure(a) => stereo::measure(&a),
        Command::Render(a) => stereo::render(&a),
        Command::Camera(a) => stereo::camera(&a),
        Command::Schema { kind } => runs::schema(kind),
        Command::Completions { shell } => shell::completions(shell),
        Command::Man { dir } => shell::man(&dir),
    }
}
