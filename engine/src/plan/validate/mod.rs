//! Raw plan → validated plan. Every rule that can be checked without a cell is
//! checked here, and all broken rules are reported at once, each with its key
//! path and position. Rules that need the cell (angle limits, the lamp limit)
//! are in [`check_against_cell`], run before the first cycle. One file per
//! part of the plan: its top level, the designs (static, control, offset
//! table, adaptive), the levels of a factor, and the choice.

mod adaptive;
mod cell;
mod choose;
mod control;
mod design;
mod levels;
mod offset;
mod top;

pub use cell::check_against_cell;

use super::raw::{RawObjective, RawPlan};
use super::*;
use crate::error::{Error, Issue};
use crate::locate::issue_at;
use crate::yaml;

/// Upper bound on a design's size: far beyond any real plan, low enough that a
/// typo in a step cannot fill the disk.
pub const MAX_CYCLES: usize = 10_000_000;

/// Parses and validates plan `text` read from `file`.
pub fn parse(file: &str, text: &str) -> Result<Plan, Error> {
    let raw: RawPlan = yaml::parse_file(file, text)?;
    let mut v = Validator::new(file, text);
    let plan = v.plan(raw);
    match plan {
        Some(p) if v.issues.is_empty() => Ok(p),
        _ => Err(v.into_error()),
    }
}

/// Parses an objective written as in a plan's `choose.objective` (e.g.
/// `{compromise: {per_deg: 1, per_s: 0.25}}`), for commands that choose again.
pub fn parse_objective(what: &str, text: &str) -> Result<Objective, Error> {
    let raw: RawObjective = yaml::parse_file(what, text)?;
    let mut v = Validator::new(what, text);
    let o = v.objective(&raw, "objective");
    if v.issues.is_empty() {
        Ok(o)
    } else {
        Err(v.into_error())
    }
}

struct Validator<'a> {
    file: &'a str,
    text: &'a str,
    issues: Vec<Issue>,
}

impl<'a> Validator<'a> {
    fn new(file: &'a str, text: &'a str) -> Self {
        Validator {
            file,
            text,
            issues: Vec::new(),
        }
    }

    fn issue(&mut self, path: &str, message: impl Into<String>) {
        self.issues.push(issue_at(self.text, path, message));
    }

    fn into_error(self) -> Error {
        Error::Invalid {
            file: self.file.to_string(),
            issues: self.issues,
        }
    }

    fn finite(&mut self, path: &str, x: f64) -> bool {
        if x.is_finite() {
            true
        } else {
            self.issue(path, "must be a finite number");
            false
        }
    }

    fn time(&mut self, path: &str, x: f64) {
        if self.finite(path, x) && x < 0.0 {
            self.issue(path, format!("a time cannot be negative (got {x} s)"));
        }
    }

    fn positive(&mut self, path: &str, x: f64, unit: &str) {
        if self.finite(path, x) && x <= 0.0 {
            self.issue(path, format!("must be greater than zero (got {x}{unit})"));
        }
    }

    fn located(&self, path: &str, message: String) -> Issue {
        issue_at(self.text, path, message)
    }
}
