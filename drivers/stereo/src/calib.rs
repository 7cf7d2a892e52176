//! The stereo calibration file of docs/geometry.md: an OpenCV
//! FileStorage YAML file with the image size, both cameras' intrinsics and
//! distortion, the stereo extrinsics (X2 = R X1 + T, mm) and T_supply_cam1.
//! Read and written through OpenCV's own FileStorage, so files from OpenCV
//! tools (or cv::stereoCalibrate's caller) read as they are; every missing
//! key, wrong shape or implausible value is refused with the file and key.

use crate::Error;
use nalgebra::{Matrix3, Matrix4, Vector3};
use opencv::core::{
    self, FileNodeTraitConst, FileStorage, FileStorageTrait, FileStorageTraitConst, Mat,
    MatTraitConst,
};
use std::path::Path;

/// One stereo calibration, as docs/geometry.md fixes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub image_width: u32,
    pub image_height: u32,
    pub k1: Matrix3<f64>,
    /// Distortion coefficients in OpenCV's order (k1, k2, p1, p2[, k3, ...]).
    pub d1: Vec<f64>,
    pub k2: Matrix3<f64>,
    pub d2: Vec<f64>,
    pub r: Matrix3<f64>,
    pub t: Vector3<f64>,
    pub t_supply_cam1: Matrix4<f64>,
    /// RMS reprojection error of the calibration that made this file, px
    /// (an extra key `reprojection_error_px`, written by `planrun camera
    /// calibrate`; optional on reading).
    pub reprojection_error_px: Option<f64>,
}

fn bad(path: &str, message: impl Into<String>) -> Error {
    Error::Calibration {
        path: path.into(),
        message: message.into(),
    }
}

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

impl Calibration {
    /// Reads and checks a calibration file.
    pub fn read(path: &Path) -> Result<Calibration, Error> {
        let p = path.display().to_string();
        if !path.is_file() {
            return Err(bad(&p, "no such file"));
        }
        let fs = FileStorage::new(path, core::FileStorage_READ, "")
            .map_err(|e| bad(&p, format!("not an OpenCV FileStorage file: {}", e.message)))?;
        if !fs.is_opened().map_err(cv)? {
            return Err(bad(&p, "OpenCV cannot open it as a FileStorage file"));
        }
        let node = |key: &str| -> Result<core::FileNode, Error> {
            let n = fs.get(key).map_err(cv)?;
            if n.empty().map_err(cv)? || n.is_none().map_err(cv)? {
                return Err(bad(&p, format!("key `{key}` is missing")));
            }
            Ok(n)
        };
        let int = |key: &str| -> Result<u32, Error> {
            let n = node(key)?;
            if !n.is_int().map_err(cv)? {
                return Err(bad(&p, format!("`{key}` must be an integer")));
            }
            let v = n.to_i32().map_err(cv)?;
            if !(1..=100_000).contains(&v) {
                return Err(bad(
                    &p,
                    format!("`{key}` must be a positive pixel count (got {v})"),
                ));
            }
            Ok(v as u32)
        };
        let mat = |key: &str, rows: usize, cols: usize| -> Result<Vec<f64>, Error> {
            let n = node(key)?;
            let m = n.mat().map_err(|e| {
                bad(
                    &p,
                    format!("`{key}` is not an !!opencv-matrix: {}", e.message),
                )
            })?;
            let (r, c, v) =
                values(&m).map_err(|_| bad(&p, format!("`{key}` is not a numeric matrix")))?;
            if (r, c) != (rows, cols) {
                return Err(bad(
                    &p,
                    format!("`{key}` must be {rows}x{cols} (got {r}x{c})"),
                ));
            }
            if !v.iter().all(|x| x.is_finite()) {
                return Err(bad(&p, format!("`{key}` has a non-finite value")));
            }
            Ok(v)
        };
        let dist = |key: &str| -> Result<Vec<f64>, Error> {
            let n = node(key)?;
            let m = n.mat().map_err(|e| {
                bad(
                    &p,
                    format!("`{key}` is not an !!opencv-matrix: {}", e.message),
                )
            })?;
            let (r, c, v) =
                values(&m).map_err(|_| bad(&p, format!("`{key}` is not a numeric matrix")))?;
            if !(r == 1 || c == 1) || ![4, 5, 8, 12, 14].contains(&v.len()) {
                return Err(bad(
                    &p,
                    format!(
                        "`{key}` must be a vector of 4, 5, 8, 12 or 14 coefficients (got {r}x{c})"
                    ),
                ));
            }
            Ok(v)
        };
        let k = |key: &str| -> Result<Matrix3<f64>, Error> {
            let v = mat(key, 3, 3)?;
            let k = Matrix3::from_row_slice(&v);
            if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0 && (k[(2, 2)] - 1.0).abs() < 1e-9) {
                return Err(bad(
                    &p,
                    format!("`{key}` is not a camera matrix (fx, fy > 0, last row 0 0 1)"),
                ));
            }
            Ok(k)
        };
        let reprojection_error_px = match fs.get("reprojection_error_px").map_err(cv)? {
            n if n.empty().map_err(cv)? || n.is_none().map_err(cv)? => None,
            n => Some(n.real().map_err(cv)?),
        };
        let c = Calibration {
            image_width: int("image_width")?,
            image_height: int("image_height")?,
            k1: k("K1")?,
            d1: dist("D1")?,
            k2: k("K2")?,
            d2: dist("D2")?,
            r: Matrix3::from_row_slice(&mat("R", 3, 3)?),
            t: Vector3::from_row_slice(&mat("T", 3, 1).or_else(|_| mat("T", 1, 3))?),
            t_supply_cam1: Matrix4::from_row_slice(&mat("T_supply_cam1", 4, 4)?),
            reprojection_error_px,
        };
        let rot_ok = |m: &Matrix3<f64>| {
            (m.transpose() * m - Matrix3::identity()).norm() < 1e-4 && m.determinant() > 0.0
        };
        if !rot_ok(&c.r) {
            return Err(bad(&p, "`R` is not a rotation matrix"));
        }
        if c.t.norm() < 1e-6 {
            return Err(bad(&p, "`T` is zero: the cameras have no baseline"));
        }
        let rs = c.t_supply_cam1.fixed_view::<3, 3>(0, 0).into_owned();
        let last = c.t_supply_cam1.row(3);
        if !rot_ok(&rs) || (last - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm() > 1e-9 {
            return Err(bad(
                &p,
                "`T_supply_cam1` is not a rigid transform (rotation, translation, last row 0 0 0 1)",
            ));
        }
        Ok(c)
    }

    /// Writes the file as cv::FileStorage does (`%YAML:1.0`, `!!opencv-matrix`).
    pub fn write(&self, path: &Path) -> Result<(), Error> {
        let p = path.display().to_string();
        let io = |e: opencv::Error| bad(&p, format!("cannot write: {}", e.message));
        let mut fs = FileStorage::new(path, core::FileStorage_WRITE, "").map_err(io)?;
        if !fs.is_opened().map_err(cv)? {
            return Err(bad(&p, "cannot open it for writing"));
        }
        fs.write_i32("image_width", self.image_width as i32)
            .map_err(io)?;
        fs.write_i32("image_height", self.image_height as i32)
            .map_err(io)?;
        fs.write_mat("K1", &m3(&self.k1)?).map_err(io)?;
        fs.write_mat("D1", &row(&self.d1)?).map_err(io)?;
        fs.write_mat("K2", &m3(&self.k2)?).map_err(io)?;
        fs.write_mat("D2", &row(&self.d2)?).map_err(io)?;
        fs.write_mat("R", &m3(&self.r)?).map_err(io)?;
        fs.write_mat("T", &v3(&self.t)?).map_err(io)?;
        let t = &self.t_supply_cam1;
        let rows: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| t[(i, j)]));
        fs.write_mat("T_supply_cam1", &mat_from(rows)?)
            .map_err(io)?;
        if let Some(e) = self.reprojection_error_px {
            fs.write_f64("reprojection_error_px", e).map_err(io)?;
        }
        fs.release().map_err(io)?;
        Ok(())
    }

    /// Refuses images whose size is not the calibrated one.
    pub fn check_size(&self, path: &str, width: u32, height: u32) -> Result<(), Error> {
        if (width, height) != (self.image_width, self.image_height) {
            return Err(bad(
                path,
                format!(
                    "calibrated for {}x{} images, but the images are {width}x{height}",
                    self.image_width, self.image_height
                ),
            ));
        }
        Ok(())
    }
}
