//! Reading and writing the calibration file through OpenCV's FileStorage;
//! a missing key, wrong shape or implausible value is refused with the file
//! and the key.

use super::{Calibration, bad};
use crate::Error;
use crate::cvmat::{cv, m3, mat_from, row, v3, values};
use nalgebra::{Matrix3, Matrix4, Vector3};
use opencv::core::{
    self, FileNodeTraitConst, FileStorage, FileStorageTrait, FileStorageTraitConst,
};
use std::path::Path;

/// An open calibration file and its name, for the refusals.
struct Reader {
    fs: FileStorage,
    p: String,
}

impl Reader {
    fn node(&self, key: &str) -> Result<core::FileNode, Error> {
        let n = self.fs.get(key).map_err(cv)?;
        if n.empty().map_err(cv)? || n.is_none().map_err(cv)? {
            return Err(bad(&self.p, format!("key `{key}` is missing")));
        }
        Ok(n)
    }

    fn int(&self, key: &str) -> Result<u32, Error> {
        let n = self.node(key)?;
        if !n.is_int().map_err(cv)? {
            return Err(bad(&self.p, format!("`{key}` must be an integer")));
        }
        let v = n.to_i32().map_err(cv)?;
        if !(1..=100_000).contains(&v) {
            return Err(bad(
                &self.p,
                format!("`{key}` must be a positive pixel count (got {v})"),
            ));
        }
        Ok(v as u32)
    }

    /// A matrix's elements, row by row, with its shape.
    fn values(&self, key: &str) -> Result<(usize, usize, Vec<f64>), Error> {
        let p = &self.p;
        let m = self.node(key)?.mat().map_err(|e| {
            bad(
                p,
                format!("`{key}` is not an !!opencv-matrix: {}", e.message),
            )
        })?;
        values(&m).map_err(|_| bad(p, format!("`{key}` is not a numeric matrix")))
    }

    fn mat(&self, key: &str, rows: usize, cols: usize) -> Result<Vec<f64>, Error> {
        let (r, c, v) = self.values(key)?;
        if (r, c) != (rows, cols) {
            return Err(bad(
                &self.p,
                format!("`{key}` must be {rows}x{cols} (got {r}x{c})"),
            ));
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(bad(&self.p, format!("`{key}` has a non-finite value")));
        }
        Ok(v)
    }

    fn dist(&self, key: &str) -> Result<Vec<f64>, Error> {
        let (r, c, v) = self.values(key)?;
        if !(r == 1 || c == 1) || ![4, 5, 8, 12, 14].contains(&v.len()) {
            return Err(bad(
                &self.p,
                format!("`{key}` must be a vector of 4, 5, 8, 12 or 14 coefficients (got {r}x{c})"),
            ));
        }
        Ok(v)
    }

    fn k(&self, key: &str) -> Result<Matrix3<f64>, Error> {
        let v = self.mat(key, 3, 3)?;
        let k = Matrix3::from_row_slice(&v);
        if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0 && (k[(2, 2)] - 1.0).abs() < 1e-9) {
            return Err(bad(
                &self.p,
                format!("`{key}` is not a camera matrix (fx, fy > 0, last row 0 0 1)"),
            ));
        }
        Ok(k)
    }

    fn optional_real(&self, key: &str) -> Result<Option<f64>, Error> {
        Ok(match self.fs.get(key).map_err(cv)? {
            n if n.empty().map_err(cv)? || n.is_none().map_err(cv)? => None,
            n => Some(n.real().map_err(cv)?),
        })
    }
}

/// Refuses extrinsics that are no rigid motion or no baseline.
fn check_extrinsics(p: &str, c: &Calibration) -> Result<(), Error> {
    let rot_ok = |m: &Matrix3<f64>| {
        (m.transpose() * m - Matrix3::identity()).norm() < 1e-4 && m.determinant() > 0.0
    };
    if !rot_ok(&c.r) {
        return Err(bad(p, "`R` is not a rotation matrix"));
    }
    if c.t.norm() < 1e-6 {
        return Err(bad(p, "`T` is zero: the cameras have no baseline"));
    }
    let rs = c.t_supply_cam1.fixed_view::<3, 3>(0, 0).into_owned();
    let last = c.t_supply_cam1.row(3);
    if !rot_ok(&rs) || (last - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm() > 1e-9 {
        return Err(bad(
            p,
            "`T_supply_cam1` is not a rigid transform (rotation, translation, last row 0 0 0 1)",
        ));
    }
    Ok(())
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
        let f = Reader { fs, p };
        let reprojection_error_px = f.optional_real("reprojection_error_px")?;
        let c = Calibration {
            image_width: f.int("image_width")?,
            image_height: f.int("image_height")?,
            k1: f.k("K1")?,
            d1: f.dist("D1")?,
            k2: f.k("K2")?,
            d2: f.dist("D2")?,
            r: Matrix3::from_row_slice(&f.mat("R", 3, 3)?),
            t: Vector3::from_row_slice(&f.mat("T", 3, 1).or_else(|_| f.mat("T", 1, 3))?),
            t_supply_cam1: Matrix4::from_row_slice(&f.mat("T_supply_cam1", 4, 4)?),
            reprojection_error_px,
        };
        check_extrinsics(&f.p, &c)?;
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
}
