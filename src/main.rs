//! The `planrun` command: a thin shell that reads files, wires the engine to a
//! cell and to the recording layer, shows progress, and maps outcomes to exit
//! codes (in [`exit`], the one place that does).

mod cli;
mod exit;
mod measurement;
mod output;
mod remote;
mod run;
mod simulate;
mod stereo;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse_from(cli::with_default_subcommand(std::env::args_os()));
    let result = match args.command {
        cli::Command::Run(a) => run::run(&a),
        cli::Command::Validate(a) => run::validate(&a),
        cli::Command::Show(a) => run::show(&a),
        cli::Command::Resume(a) => run::resume(&a),
        cli::Command::Bend(a) => run::bend(&a),
        cli::Command::Runs(a) => run::runs(&a),
        cli::Command::Params(a) => run::params(&a),
        cli::Command::Schedule(a) => run::schedule(&a),
        cli::Command::Report(a) => run::report(&a),
        cli::Command::Simulate(a) => simulate::simulate(&a),
        cli::Command::Choose(a) => simulate::choose(&a),
        cli::Command::Cell(a) => remote::cell(&a),
        cli::Command::CellSim(a) => remote::cell_sim(&a),
        cli::Command::Measure(a) => stereo::measure(&a),
        cli::Command::Render(a) => stereo::render(&a),
        cli::Command::Camera(a) => stereo::camera(&a),
        cli::Command::Schema { kind } => run::schema(kind),
    };
    exit::finish(result)
}
