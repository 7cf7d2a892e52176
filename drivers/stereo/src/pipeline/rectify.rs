//! Making a calibration ready for measuring: OpenCV's rectification, the
//! matched window the tape's region projects to (its crop and disparity
//! range), the cropped rectification maps (fixed and floating point), the
//! map from the crop's disparities to the supply frame, and the matcher.

use super::{Options, Pipeline};
use crate::Error;
use crate::calib::Calibration;
use crate::cvmat::{cv, m3, row, v3, values};
use nalgebra::{Matrix3, Matrix4, Vector4};
use opencv::calib3d::{self, StereoSGBM};
use opencv::core::{self, Mat, MatTraitConst, MatTraitConstManual, Ptr, Rect, Size};

pub(super) fn cv_size(c: &Calibration) -> Size {
    Size::new(c.image_width as i32, c.image_height as i32)
}

fn m4(m: &Mat) -> Result<Matrix4<f64>, Error> {
    let (_, _, v) = values(m)?;
    Ok(Matrix4::from_row_slice(&v))
}

fn m34(m: &Mat) -> Result<nalgebra::Matrix3x4<f64>, Error> {
    let (_, _, v) = values(m)?;
    Ok(nalgebra::Matrix3x4::from_row_slice(&v))
}

impl Pipeline {
    pub fn new(calib: Calibration, opts: Options) -> Result<Pipeline, Error> {
        let size = cv_size(&calib);
        let rect = rectification(&calib)?;
        let win = Window::of(&calib, &opts, &rect)?;
        let maps = win.maps(&rect, size)?;
        let fine_maps = win.fine_maps(&rect, size)?;
        let to_supply = win.to_supply(&calib, &rect)?;
        let sgbm = matcher(opts.block_size, win.num_disp)?;
        Ok(Pipeline {
            calib,
            opts,
            maps,
            fine_maps,
            crop: win.crop,
            min_disp: win.min_disp,
            num_disp: win.num_disp,
            to_supply,
            sgbm,
            fine_everywhere: false,
        })
    }
}

/// Each camera's floating-point rectification maps (x, y per crop pixel).
type FineMaps = [(Vec<f32>, Vec<f32>); 2];

/// The matched region of the rectified images: the left image's crop, the
/// right one's, and the disparity range.
struct Window {
    crop: Rect,
    crop_right: Rect,
    min_disp: i32,
    num_disp: i32,
}

impl Window {
    /// The region's corners in the rectified images bound the crop and
    /// the disparities.
    fn of(calib: &Calibration, opts: &Options, rect: &Rectification) -> Result<Window, Error> {
        let size = cv_size(calib);
        let (r1n, p1n, p2n) = (
            Matrix3::from_row_slice(&values(&rect.r1)?.2),
            m34(&rect.p1)?,
            m34(&rect.p2)?,
        );
        let cam1_from_supply = calib
            .t_supply_cam1
            .try_inverse()
            .ok_or_else(|| Error::OpenCv("T_supply_cam1 is singular".into()))?;
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let (mut d0, mut d1v) = (f64::INFINITY, f64::NEG_INFINITY);
        for c in opts.region.corners() {
            let x1 = cam1_from_supply * Vector4::new(c.x, c.y, c.z, 1.0);
            let xr = r1n * x1.xyz();
            if xr.z <= 1.0 {
                return Err(Error::Calibration {
                    path: "<calibration>".into(),
                    message: "the tape's region is not in front of camera 1 (check T_supply_cam1)"
                        .into(),
                });
            }
            let h = Vector4::new(xr.x, xr.y, xr.z, 1.0);
            let (a, b) = (p1n * h, p2n * h);
            let (ul, vl, ur) = (a.x / a.z, a.y / a.z, b.x / b.z);
            u0 = u0.min(ul);
            u1 = u1.max(ul);
            v0 = v0.min(vl);
            v1 = v1.max(vl);
            d0 = d0.min(ul - ur);
            d1v = d1v.max(ul - ur);
        }
        let min_disp = (d0.floor() as i32 - 2).max(0);
        let num_disp = (((d1v.ceil() as i32 + 2 - min_disp) + 15) / 16 * 16).max(16);
        let pad = opts.block_size;
        let (w, h) = (size.width, size.height);
        // The right image's crop is the left one's shifted by the smallest
        // disparity, so that the matcher searches only the region's range
        // (from 0 in crop coordinates) and skips the columns no tape can be in.
        let cx0 = ((u0.floor() as i32) - num_disp - pad).clamp(min_disp, w - 1);
        let cx1 = ((u1.ceil() as i32) + pad).clamp(cx0 + 1, w);
        let cy0 = ((v0.floor() as i32) - pad).clamp(0, h - 1);
        let cy1 = ((v1.ceil() as i32) + pad).clamp(cy0 + 1, h);
        Ok(Window {
            crop: Rect::new(cx0, cy0, cx1 - cx0, cy1 - cy0),
            crop_right: Rect::new(cx0 - min_disp, cy0, cx1 - cx0, cy1 - cy0),
            min_disp,
            num_disp,
        })
    }

    /// The fixed-point rectification maps (for cv::remap), cropped.
    fn maps(&self, rect: &Rectification, size: Size) -> Result<[(Mat, Mat); 2], Error> {
        let mut maps = rect.maps(size, core::CV_16SC2)?;
        for ((m1, m2), c) in maps.iter_mut().zip([self.crop, self.crop_right]) {
            *m1 = Mat::roi(m1, c).map_err(cv)?.try_clone().map_err(cv)?;
            *m2 = Mat::roi(m2, c).map_err(cv)?.try_clone().map_err(cv)?;
        }
        Ok(maps)
    }

    /// The floating-point maps (x, y per crop pixel), cropped.
    fn fine_maps(&self, rect: &Rectification, size: Size) -> Result<FineMaps, Error> {
        let float_maps = rect.maps(size, core::CV_32FC1)?;
        let crop_values = |m: &Mat, c: Rect| -> Result<Vec<f32>, Error> {
            let roi = Mat::roi(m, c).map_err(cv)?.try_clone().map_err(cv)?;
            Ok(roi.data_typed::<f32>().map_err(cv)?.to_vec())
        };
        let (crop, crop_right) = (self.crop, self.crop_right);
        Ok([
            (
                crop_values(&float_maps[0].0, crop)?,
                crop_values(&float_maps[0].1, crop)?,
            ),
            (
                crop_values(&float_maps[1].0, crop_right)?,
                crop_values(&float_maps[1].1, crop_right)?,
            ),
        ])
    }

    /// Homogeneous (crop column, crop row, crop disparity, 1) → supply frame.
    fn to_supply(&self, calib: &Calibration, rect: &Rectification) -> Result<Matrix4<f64>, Error> {
        let r1n = Matrix3::from_row_slice(&values(&rect.r1)?.2);
        let mut rect_back = Matrix4::identity();
        rect_back
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&r1n.transpose());
        let mut shift = Matrix4::identity();
        shift[(0, 3)] = self.crop.x as f64;
        shift[(1, 3)] = self.crop.y as f64;
        shift[(2, 3)] = self.min_disp as f64;
        Ok(calib.t_supply_cam1 * rect_back * m4(&rect.q)? * shift)
    }
}

/// The semi-global matcher over `num_disp` disparities from 0 (the crop's).
fn matcher(b: i32, num_disp: i32) -> Result<Ptr<StereoSGBM>, Error> {
    StereoSGBM::create(
        0,
        num_disp,
        b,
        8 * b * b,
        32 * b * b,
        1,
        31,
        5,
        100,
        2,
        calib3d::StereoSGBM_MODE_SGBM_3WAY,
    )
    .map_err(cv)
}

/// OpenCV's rectification of a calibration (zero disparity at infinity, the
/// calibrated image size): each camera's matrix, distortion, rectifying
/// rotation and projection, and the disparity-to-depth matrix.
pub(super) struct Rectification {
    k1: Mat,
    d1: Mat,
    k2: Mat,
    d2: Mat,
    r1: Mat,
    r2: Mat,
    p1: Mat,
    p2: Mat,
    q: Mat,
}

impl Rectification {
    /// Each camera's full-frame undistort-and-rectify maps: fixed point
    /// (`CV_16SC2`, for cv::remap) or floating point (`CV_32FC1`).
    pub(super) fn maps(&self, size: core::Size, kind: i32) -> Result<[(Mat, Mat); 2], Error> {
        let map = |k: &Mat, d: &Mat, r: &Mat, p: &Mat| -> Result<(Mat, Mat), Error> {
            let (mut m1, mut m2) = (Mat::default(), Mat::default());
            calib3d::init_undistort_rectify_map(k, d, r, p, size, kind, &mut m1, &mut m2)
                .map_err(cv)?;
            Ok((m1, m2))
        };
        Ok([
            map(&self.k1, &self.d1, &self.r1, &self.p1)?,
            map(&self.k2, &self.d2, &self.r2, &self.p2)?,
        ])
    }
}

pub(super) fn rectification(calib: &Calibration) -> Result<Rectification, Error> {
    let size = cv_size(calib);
    let (k1, d1, k2, d2) = (
        m3(&calib.k1)?,
        row(&calib.d1)?,
        m3(&calib.k2)?,
        row(&calib.d2)?,
    );
    let (r, t) = (m3(&calib.r)?, v3(&calib.t)?);
    let (mut r1, mut r2, mut p1, mut p2, mut q) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    calib3d::stereo_rectify(
        &k1,
        &d1,
        &k2,
        &d2,
        size,
        &r,
        &t,
        &mut r1,
        &mut r2,
        &mut p1,
        &mut p2,
        &mut q,
        calib3d::CALIB_ZERO_DISPARITY,
        0.0,
        size,
        None,
        None,
    )
    .map_err(cv)?;
    Ok(Rectification {
        k1,
        d1,
        k2,
        d2,
        r1,
        r2,
        p1,
        p2,
        q,
    })
}
