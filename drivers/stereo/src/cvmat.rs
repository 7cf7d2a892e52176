//! Conversions between nalgebra and OpenCV matrices, and OpenCV's errors
//! as the crate's.

use crate::Error;
use nalgebra::{Matrix3, Vector3};
use opencv::core::{self, Mat, MatTraitConst};

pub(crate) fn cv(e: opencv::Error) -> Error {
    Error::OpenCv(e.message)
}

pub(crate) fn mat_from<const R: usize, const C: usize>(rows: [[f64; C]; R]) -> Result<Mat, Error> {
    Mat::from_slice_2d(&rows).map_err(cv)
}

pub(crate) fn m3(m: &Matrix3<f64>) -> Result<Mat, Error> {
    mat_from([
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ])
}

pub(crate) fn v3(v: &Vector3<f64>) -> Result<Mat, Error> {
    mat_from([[v.x], [v.y], [v.z]])
}

pub(crate) fn row(v: &[f64]) -> Result<Mat, Error> {
    Mat::from_slice_2d(&[v.to_vec()]).map_err(cv)
}

/// A Mat's elements as f64, row by row, with its shape.
pub(crate) fn values(m: &Mat) -> Result<(usize, usize, Vec<f64>), Error> {
    let mut f = Mat::default();
    m.convert_to(&mut f, core::CV_64F, 1.0, 0.0).map_err(cv)?;
    let (r, c) = (f.rows() as usize, f.cols() as usize);
    let mut out = Vec::with_capacity(r * c);
    for i in 0..r {
        for j in 0..c {
            out.push(*f.at_2d::<f64>(i as i32, j as i32).map_err(cv)?);
        }
    }
    Ok((r, c, out))
}
