//! What the command prints: the dry run, the end-of-run summary table, the
//! `--json` object, the runs, the production program and its bends, the
//! parameter-file's versions. Pure formatting of what the engine and the
//! results give: nothing here decides.

mod bend;
mod plan;
mod run;
mod runs;

pub use bend::{bends, program};
pub use plan::dry_run;
pub use run::{choice_json, choice_line, json_summary, search_notes, summary};
pub use runs::{param_versions, runs};

pub(crate) fn duration(s: f64) -> String {
    let s = s.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, (s % 3600) / 60),
    }
}

pub(crate) fn num(x: f64, ok: bool) -> String {
    if ok && x.is_finite() {
        format!("{x:.2}")
    } else {
        "-".into()
    }
}
