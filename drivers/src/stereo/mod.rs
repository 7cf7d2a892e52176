//! The stereo measurement system (feature `stereo`, on the system OpenCV):
//! the calibration file (`calib`), the pipeline from a stereo pair to
//! (l, α, β) with its quality (`pipeline`, with the geometry in `fit`), its
//! `--debug` images (`debug`), the simulated camera (`render`, `simcam`) and
//! rendered test sets (`testset`), camera sources (`source`) and the
//! checkerboard calibration (`calibrate`), and the information bound of a
//! measurement on the simulated camera (`bound`).

pub mod bound;
pub mod calib;
pub mod calibrate;
pub mod debug;
pub mod fit;
pub mod par;
pub mod pipeline;
pub mod render;
pub mod simcam;
pub mod source;
pub mod testset;
