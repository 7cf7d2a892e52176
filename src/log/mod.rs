//! The log: what planrun did, as structured lines for the people and the
//! service manager that look after the cell's computer.
//!
//! Logs go to stderr; stdout stays the command's output (tables, summaries,
//! `--json`). On a terminal the lines are human-readable and, by default,
//! only warnings, errors, the scheduler's and the control night's decisions (the progress bar and
//! the summary tell the rest); `-v` adds every cycle, lamp change and
//! parameter-file change, `-vv` more. Under systemd (stderr connected to the
//! journal, as `JOURNAL_STREAM` says) or with `--log-format json`, each
//! event is one JSON object per line, at `info` by default; inside a run,
//! each carries the run's id (`"span":{"name":"run","run_id":…}`).
//! `PLANRUN_LOG` (e.g. `debug`, or `warn,planrun::lamp=info`) overrides the
//! levels.
//!
//! The events' targets, for filtering: `planrun::run` (a run's start, end and
//! what it wrote), `planrun::cycle` (each cycle's outcome), `planrun::lamp`
//! (every lamp change the cell is commanded), `planrun::fault` (every fault
//! of the cell), `planrun::params` (parameter-file and offset-table
//! changes), `planrun::schedule` (the scheduler's decisions),
//! `planrun::control` (a control night's chart point and recalibration).

mod cell;

pub use cell::LoggedCell;

use clap::{Args, ValueEnum};
use indicatif::ProgressBar;
use std::io::Write;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use tracing::level_filters::LevelFilter;
use tracing_subscriber::filter::Targets;
use tracing_subscriber::fmt::MakeWriter;
use tracing_subscriber::prelude::*;

/// The log's command-line options, on every subcommand.
#[derive(Debug, Args, Clone)]
pub struct LogArgs {
    /// Log more: every cycle, lamp change and parameter-file change (-v), details (-vv).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Log only errors, and show no progress bar.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// How to write the log: JSON lines under systemd, text on a terminal (auto).
    #[arg(long, value_enum, default_value_t = LogFormat::Auto, global = true, value_name = "FORMAT")]
    pub log_format: LogFormat,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// JSON lines when stderr goes to the systemd journal, else text.
    Auto,
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

static JSON: AtomicBool = AtomicBool::new(false);
static QUIET: AtomicBool = AtomicBool::new(false);

/// Whether the log is JSON lines (then the command's error is logged as an
/// event rather than printed as text).
pub fn is_json() -> bool {
    JSON.load(Ordering::Relaxed)
}

/// Whether `-q` was given: no progress bar.
pub fn is_quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// Installs the log for the whole process. Called once, before anything
/// logs.
pub fn init(args: &LogArgs) {
    let json = match args.log_format {
        LogFormat::Json => true,
        LogFormat::Text => false,
        LogFormat::Auto => stderr_is_journal(),
    };
    JSON.store(json, Ordering::Relaxed);
    QUIET.store(args.quiet, Ordering::Relaxed);
    let filter = std::env::var("PLANRUN_LOG")
        .ok()
        .and_then(|s| s.parse::<Targets>().ok())
        .unwrap_or_else(|| default_filter(json, args.verbose, args.quiet));
    let registry = tracing_subscriber::registry().with(filter);
    let result = if json {
        registry
            .with(
                tracing_subscriber::fmt::layer()
                    .json()
                    .with_current_span(true)
                    .with_span_list(false)
                    .with_writer(std::io::stderr),
            )
            .try_init()
    } else {
        registry
            .with(
                tracing_subscriber::fmt::layer()
                    .compact()
                    .without_time()
                    .with_target(false)
                    .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                    .with_writer(BarWriter),
            )
            .try_init()
    };
    // A second init (in a test harness) keeps the first.
    let _ = result;
}

/// The levels without `PLANRUN_LOG`.
fn default_filter(json: bool, verbose: u8, quiet: bool) -> Targets {
    let level = |l| Targets::new().with_default(l);
    if quiet {
        return level(if json {
            LevelFilter::WARN
        } else {
            LevelFilter::ERROR
        });
    }
    match (json, verbose) {
        (true, 0) | (false, 1) => level(LevelFilter::INFO),
        // What the scheduler and the control night decide was always
        // printed; it stays in view.
        (false, 0) => level(LevelFilter::WARN)
            .with_target("planrun::schedule", LevelFilter::INFO)
            .with_target("planrun::control", LevelFilter::INFO),
        (_, 2) | (true, 1) => level(LevelFilter::DEBUG),
        _ => level(LevelFilter::TRACE),
    }
}

/// Whether stderr is the systemd journal's stream: `JOURNAL_STREAM` names its
/// device and inode, and is inherited by children whose stderr is elsewhere
/// (a terminal started from a user service), so both must match.
fn stderr_is_journal() -> bool {
    use std::os::unix::fs::MetadataExt;
    let Ok(stream) = std::env::var("JOURNAL_STREAM") else {
        return false;
    };
    let Some((dev, ino)) = stream.split_once(':') else {
        return false;
    };
    let Ok(meta) = std::fs::metadata("/proc/self/fd/2") else {
        return false;
    };
    dev.parse() == Ok(meta.dev()) && ino.parse() == Ok(meta.ino())
}

/// The progress bar being drawn, which a log line must not tear.
static BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Log lines are written around this progress bar until [`drop_bar`].
pub fn set_bar(bar: &ProgressBar) {
    *BAR.lock().unwrap_or_else(|e| e.into_inner()) = Some(bar.clone());
}

pub fn drop_bar() {
    *BAR.lock().unwrap_or_else(|e| e.into_inner()) = None;
}

/// Writes each text log line to stderr with the progress bar suspended.
struct BarWriter;

impl<'a> MakeWriter<'a> for BarWriter {
    type Writer = LineWriter;
    fn make_writer(&'a self) -> LineWriter {
        LineWriter(Vec::new())
    }
}

/// One event's line, written when the formatter is done with it.
struct LineWriter(Vec<u8>);

impl Write for LineWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Drop for LineWriter {
    fn drop(&mut self) {
        let bar = BAR.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let line = std::mem::take(&mut self.0);
        let write = || {
            let _ = std::io::stderr().write_all(&line);
        };
        match bar {
            Some(bar) => bar.suspend(write),
            None => write(),
        }
    }
}
