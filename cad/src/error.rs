//! The crate's one error family: why a CAD shape or file cannot become a
//! geometry-file, and where in its source.

use std::fmt;

/// Where a refusal points: a STEP entity, a polyline vertex, a bend.
#[derive(Debug, Clone, PartialEq)]
pub enum Where {
    /// `#123` in a STEP file.
    Entity(u64),
    /// Two STEP entities (e.g. two faces that do not join).
    Entities(u64, u64),
    /// A polyline's vertex (0-based, as its line or array index).
    Vertex(usize),
    /// A bend of the geometry (1-based, as `planrun bend` numbers them).
    Bend(usize),
    /// The file as a whole.
    File,
}

impl fmt::Display for Where {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Where::Entity(id) => write!(f, "#{id}"),
            Where::Entities(a, b) => write!(f, "#{a} and #{b}"),
            Where::Vertex(i) => write!(f, "vertex {i}"),
            Where::Bend(i) => write!(f, "bend {i}"),
            Where::File => write!(f, "the file"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file is not what it claims (not STEP, a broken reference, a
    /// polyline that does not parse).
    #[error("{file}: {message}")]
    Format { file: String, message: String },
    /// The shape is read but cannot be bent: where, and why.
    #[error("{file}: {at}: {message}")]
    Refused {
        file: String,
        at: Where,
        message: String,
    },
}

impl Error {
    pub(crate) fn refused(file: &str, at: Where, message: impl Into<String>) -> Error {
        Error::Refused {
            file: file.into(),
            at,
            message: message.into(),
        }
    }

    pub(crate) fn format(file: &str, message: impl Into<String>) -> Error {
        Error::Format {
            file: file.into(),
            message: message.into(),
        }
    }
}
