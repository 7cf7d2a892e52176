//! The stereo measurement system (feature `stereo`).

pub mod fit;
pub mod calib;
pub mod render;
pub mod pipeline;
pub mod testset;
pub mod debug;
pub mod calibrate;
pub mod source;
pub mod simcam;
