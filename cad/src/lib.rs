//! The preform between CAD and geometry-files (docs/cad.md).
//!
//! - [`preform`]: the preform a geometry-file describes, as the facets of the
//!   tape's mid-surface in the supply frame (the forward model of
//!   docs/geometry.md), and the inverse: a chain of planar facets back to
//!   l, α, β, with every reason a shape cannot be bent.
//! - [`step`]: STEP files (ISO 10303-21; AP203, AP214, AP242): the sheet of
//!   planar faces read, the preform written.
//! - [`polyline`]: the same shape as a centre line with the tape's normal at
//!   each vertex (CSV or JSON), for scripted design tools.
//! - [`stl`]: the preform as a tape of its thickness, for any viewer.
//! - [`design`]: a CAD file to a geometry-file's bends, checked against the
//!   cell's tape and limits.
//!
//! Text in, text out: nothing here opens a file.

pub mod design;
mod error;
pub mod polyline;
pub mod preform;
pub mod step;
pub mod stl;

pub use error::{Error, Where};
pub use preform::{Facet, Preform, Tape};
