//! The engine's error family: what went wrong with a plan or a cell file, with
//! enough context (file, line, column, key path) for the user to fix it.

use std::fmt;

/// One thing wrong with an input, located as precisely as the parser allows.
#[derive(Debug, Clone, PartialEq)]
pub struct Issue {
    /// Dotted key path, e.g. `design.sweep.heating_s.step`; empty for syntax errors.
    pub path: String,
    pub line: Option<usize>,
    pub column: Option<usize>,
    pub message: String,
    /// The nearest valid key, for a misspelt one.
    pub suggestion: Option<String>,
}

impl Issue {
    pub fn at(path: impl Into<String>, message: impl Into<String>) -> Self {
        Issue {
            path: path.into(),
            line: None,
            column: None,
            message: message.into(),
            suggestion: None,
        }
    }
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{l}:{c}: ")?,
            (Some(l), None) => write!(f, "{l}: ")?,
            _ => {}
        }
        if !self.path.is_empty() {
            write!(f, "{}: ", self.path)?;
        }
        write!(f, "{}", self.message)?;
        if let Some(s) = &self.suggestion {
            write!(f, " (did you mean `{s}`?)")?;
        }
        Ok(())
    }
}

/// Errors of the engine crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The input is not valid YAML or does not have the expected types or keys.
    #[error("{file}:{}", .issues.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(&format!("\n{}:", .file)))]
    Syntax { file: String, issues: Vec<Issue> },
    /// The input parsed but breaks a rule (a zero step, a dose over the lamp limit, ...).
    #[error("{file}:{}", .issues.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(&format!("\n{}:", .file)))]
    Invalid { file: String, issues: Vec<Issue> },
    /// A fit could not be made from the data.
    #[error("fit failed: {0}")]
    Fit(String),
    /// A design needs a file it was not given, or the file cannot serve it
    /// (a parameter-file without an entry for one of its angles).
    #[error("{file}: {message}")]
    Input { file: String, message: String },
}

impl Error {
    /// The located issues of a syntax or validation error.
    pub fn issues(&self) -> &[Issue] {
        match self {
            Error::Syntax { issues, .. } | Error::Invalid { issues, .. } => issues,
            Error::Fit(_) | Error::Input { .. } => &[],
        }
    }
}
