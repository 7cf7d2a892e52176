//! The `planrun` command: a thin shell that reads files, wires the engine to a
//! cell and to the recording layer, shows progress, and maps outcomes to exit
//! codes (in [`exit`], the one place that does).

mod cli;
mod cmd;
mod exit;
mod log;
mod measurement;
mod open;
mod output;
mod session;
mod stop;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse_from(cli::with_default_subcommand(std::env::args_os()));
    log::init(&args.log);
    // The one place stop signals are caught; see `stop`.
    let stop = if cmd::moves_cell(&args.command) {
        stop::Stop::install()
    } else {
        stop::Stop::never()
    };
    exit::finish(cmd::dispatch(args.command, &stop))
}
