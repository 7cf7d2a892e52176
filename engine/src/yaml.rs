//! The one place that knows the YAML crate: parsing text into serde types with
//! the error's position, and serialising values back. Swapping serde_yaml for
//! another YAML library touches this file only.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A YAML syntax or type error with where it happened.
#[derive(Debug, Clone, PartialEq)]
pub struct YamlError {
    pub message: String,
    /// 1-based line and column, when the parser knows them.
    pub line: Option<usize>,
    pub column: Option<usize>,
}

/// Parses `text` into `T`.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, YamlError> {
    serde_yaml::from_str(text).map_err(|e| {
        let loc = e.location();
        YamlError {
            // serde_yaml appends " at line L column C" to its messages; the
            // position is reported separately, so strip it from the text.
            message: strip_position(&e.to_string()),
            line: loc.as_ref().map(|l| l.line()),
            column: loc.as_ref().map(|l| l.column()),
        }
    })
}

/// Parses the text of `file` into `T`, as an [`crate::Error::Syntax`] with the
/// position and, for a misspelt key or variant, the nearest valid one.
pub fn parse_file<T: DeserializeOwned>(file: &str, text: &str) -> Result<T, crate::Error> {
    from_str(text).map_err(|e| {
        let suggestion = suggest(&e.message);
        crate::Error::Syntax {
            file: file.to_string(),
            issues: vec![crate::Issue {
                path: String::new(),
                line: e.line,
                column: e.column,
                message: e.message,
                suggestion,
            }],
        }
    })
}

/// The nearest valid name for an unknown field or variant, from serde's
/// "unknown field `x`, expected one of `a`, `b`" message.
fn suggest(message: &str) -> Option<String> {
    let (head, tail) = message.split_once("expected")?;
    let unknown = head.split('`').nth(1)?;
    let candidates: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
    crate::locate::nearest(unknown, candidates).map(str::to_string)
}

/// Serialises `value` as YAML text.
pub fn to_string<T: Serialize>(value: &T) -> Result<String, YamlError> {
    serde_yaml::to_string(value).map_err(|e| YamlError {
        message: e.to_string(),
        line: None,
        column: None,
    })
}

fn strip_position(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_string(),
        None => message.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct T {
        a: f64,
    }

    #[test]
    fn unknown_field_has_position_and_clean_message() {
        let e = from_str::<T>("a: 1\nb: 2\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.starts_with("unknown field `b`"), "{}", e.message);
        assert!(!e.message.contains(" at line "));
    }
}
