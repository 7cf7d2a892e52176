//! The stereo measurement system (feature `stereo`).

pub mod calib;
pub mod calibrate;
pub mod debug;
pub mod fit;
pub mod pipeline;
pub mod render;
pub mod simcam;
pub mod source;
pub mod testset;
