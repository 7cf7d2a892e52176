//! The measurement pipeline of one stereo pair (the paper's section 4.3,
//! made reliable): rectify (only the region the tape can be in), semi-global
//! block matching over the disparity range that region implies, segmentation
//! of the tape by position (the matched points inside the region, the
//! largest connected region of them, median-filtered disparity), sub-pixel
//! refinement of each point's disparity, the point cloud in the supply
//! frame, the split
//! into the two sides and the plane fits (fit.rs), and (l, α, β) with their
//! quality. A pair it cannot measure reliably gets a status and a reason
//! instead of numbers.
//!
//! This module has the pipeline's settings, results and its top-level
//! `measure`; `rectify` makes a calibration ready (maps, window, matcher),
//! `segment` finds the tape's points, `refine` refines their disparities,
//! `sides` fits the sides and the bend, `image` reads and writes images.

mod image;
mod rectify;
mod refine;
mod segment;
mod sides;

pub(crate) use image::{encode, mat_of};
pub use image::{image_to_mat, read_image, write_image};

use crate::Error;
use crate::calib::Calibration;
use crate::cvmat::cv;
use crate::fit::{P3, Plane, Split};
use image::{Grey, to_grey};
use nalgebra::Matrix4;
use opencv::calib3d::{StereoMatcherTrait, StereoSGBM};
use opencv::core::{self, Mat, MatTraitConst, Ptr, Rect};
use opencv::imgproc;
use rectify::{cv_size, rectification};
use std::time::Instant;

/// The box (supply frame, mm) the tape can be in: the "known geometry" that
/// limits the matching region and the disparity range, and the segmentation's
/// distance test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    pub x_mm: (f64, f64),
    pub y_mm: (f64, f64),
    pub z_mm: (f64, f64),
}

impl Default for Region {
    fn default() -> Self {
        Region {
            x_mm: (2.0, 140.0),
            y_mm: (-55.0, 55.0),
            z_mm: (-70.0, 70.0),
        }
    }
}

impl Region {
    fn contains(&self, p: &P3) -> bool {
        p.x >= self.x_mm.0
            && p.x <= self.x_mm.1
            && p.y >= self.y_mm.0
            && p.y <= self.y_mm.1
            && p.z >= self.z_mm.0
            && p.z <= self.z_mm.1
    }
    fn corners(&self) -> Vec<P3> {
        let mut out = Vec::new();
        for x in [self.x_mm.0, self.x_mm.1] {
            for y in [self.y_mm.0, self.y_mm.1] {
                for z in [self.z_mm.0, self.z_mm.1] {
                    out.push(P3::new(x, y, z));
                }
            }
        }
        out
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitMethod {
    LeastSquares,
    /// RANSAC, then least squares on the inliers.
    Robust,
}

/// The pipeline's settings; the defaults suit the cell's camera at 500 mm.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub region: Region,
    /// Pixels whose 5x5 mean grey is at least this are saturated (a
    /// highlight without texture) and left out.
    pub saturated: f64,
    pub block_size: i32,
    /// Take every Nth pixel (in rows and columns) of the tape into the cloud.
    pub cloud_step: usize,
    /// Where the disparity changes by at least this much per pixel (a side
    /// steeper than about 60°), every pixel goes into the cloud.
    pub steep_slope: f64,
    pub min_points: usize,
    /// A side needs this many points: by default ten independent
    /// measurements' worth (`MIN_INDEPENDENT`), so that its residuals, and
    /// with them its stated sd, are known to about a quarter. Whether the
    /// side pins β down is the standard error's test (`max_beta_sd_deg`).
    pub min_side_points: usize,
    pub fit: FitMethod,
    pub ransac_threshold_mm: f64,
    /// Points this close to the bending line belong to neither side, and
    /// those of the bend zone (`bend_radius_max_mm`) beyond it.
    pub band_mm: f64,
    /// The largest radius the cell's bends have (mm; the heated zone makes
    /// the tape curve over radius·|β|): the bend zone about the bending
    /// line, whose points lie on neither side, is this radius's tangent
    /// length at the measured |β| wide on each side, plus the matching
    /// windows' reach.
    pub bend_radius_max_mm: f64,
    /// |β| below this (or below 4 standard errors) is reported as too small.
    pub min_beta_deg: f64,
    /// A measurement whose β standard error is above this is declined as
    /// uncertain: four standard errors must stay within the 1° that no
    /// measurement may miss by (three would let one in a few hundred
    /// measurements miss it, and a cell measures thousands).
    pub max_beta_sd_deg: f64,
    /// Below this |β|, α and l come from the split line, not the normals.
    pub normals_min_beta_deg: f64,
    /// How far the clamped side may lie from the supply frame's x-y plane
    /// without a fault of the cloud (degrees): the calibration's supply
    /// frame is known to about this. A larger tilt, beyond its own noise,
    /// is a systematic error of the depths (a calibration's warp, a
    /// texture's bias) that the residuals do not show, and it goes into
    /// the stated standard errors (`sides::systematic_variance`).
    pub clamp_tilt_allowance_deg: f64,
    /// The refinement's images are smoothed along their rows by a Gaussian
    /// of this sd (px) first. A sharp lens leaves the finest texture
    /// aliased, differently in the two cameras, and the sub-pixel
    /// refinement's interpolation then errs systematically, by a pattern
    /// that follows the disparity's fraction of a pixel over a side; the
    /// smoothing removes the aliased band and costs a blurred image little.
    pub prefilter_px: f64,
    /// A side whose plane residual is larger than this is no plane.
    pub max_rms_mm: f64,
    /// A split is a bend only if two planes' error is at most this fraction
    /// of one plane's: a sanity floor. Whether the bend is resolved is β's
    /// test against its standard error (`min_beta_deg`), which follows the
    /// pair's noise where a fixed ratio does not.
    pub max_split_ratio: f64,
    /// At least this fraction of the tape's points (outside the bend zone)
    /// must lie in cells of the tape that are on one of the two planes
    /// (`sides::off_plane_share`).
    pub min_explained: f64,
}

/// The independent measurements a side's points must hold (their windows
/// overlap: see `refine::grid_points_per_window`).
const MIN_INDEPENDENT: f64 = 10.0;

/// The cloud's default grid (px): `Options::cloud_step`.
const DEFAULT_CLOUD_STEP: usize = 3;

impl Default for Options {
    fn default() -> Self {
        Options {
            region: Region::default(),
            saturated: 250.0,
            block_size: 5,
            cloud_step: DEFAULT_CLOUD_STEP,
            steep_slope: 0.2,
            min_points: 400,
            min_side_points: (MIN_INDEPENDENT * refine::grid_points_per_window(DEFAULT_CLOUD_STEP))
                .ceil() as usize,
            fit: FitMethod::Robust,
            ransac_threshold_mm: 0.8,
            band_mm: 2.0,
            bend_radius_max_mm: 5.0,
            min_beta_deg: 3.0,
            max_beta_sd_deg: 0.25,
            normals_min_beta_deg: 3.0,
            clamp_tilt_allowance_deg: 0.1,
            prefilter_px: 0.6,
            max_rms_mm: 1.2,
            max_split_ratio: 0.8,
            min_explained: 0.9,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Ok,
    TooFewPoints,
    NoSplit,
    BetaTooSmall,
    PoorFit,
    Uncertain,
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::TooFewPoints => "too_few_points",
            Status::NoSplit => "no_split",
            Status::BetaTooSmall => "beta_too_small",
            Status::PoorFit => "poor_fit",
            Status::Uncertain => "uncertain",
        }
    }
}

/// How good a measurement is.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Quality {
    pub points: usize,
    pub fixed_points: usize,
    pub free_points: usize,
    pub fixed_rms_mm: Option<f64>,
    pub free_rms_mm: Option<f64>,
    /// Standard error of β from the two planes' fits, degrees.
    pub beta_sd_deg: Option<f64>,
    /// Standard error of α from the normals, degrees: it grows as 1/sin|β|.
    pub alpha_sd_deg: Option<f64>,
    /// The fixed side's angle to the clamp's plane (the supply frame's
    /// x-y plane), degrees, and its standard error.
    pub fixed_tilt_deg: Option<f64>,
    pub fixed_tilt_sd_deg: Option<f64>,
    /// The best two-plane split's normalised error over one plane's.
    pub split_error_ratio: Option<f64>,
    /// β as estimated, also when the status withholds it.
    pub beta_estimate_deg: Option<f64>,
    /// Where α and l come from: "normals" or "split_line".
    pub direction_from: Option<&'static str>,
}

/// Milliseconds per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Timings {
    /// The 8-bit rectification the matcher reads.
    pub rectify_ms: f64,
    pub matching_ms: f64,
    /// Segmentation, the refinement (with its float rectification on the
    /// spans its windows read) and the point cloud.
    pub segmentation_ms: f64,
    pub fit_ms: f64,
}

impl Timings {
    pub fn total_ms(&self) -> f64 {
        self.rectify_ms + self.matching_ms + self.segmentation_ms + self.fit_ms
    }
}

/// One pair's result: the bend only where the status is `ok`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StereoMeasurement {
    pub l_mm: Option<f64>,
    pub alpha_deg: Option<f64>,
    pub beta_deg: Option<f64>,
    pub status: Status,
    pub reason: String,
    pub quality: Quality,
    pub timings: Timings,
}

/// The fixed side's and the free side's points and planes.
pub type Sides = (Vec<P3>, Vec<P3>, Plane, Plane);

/// What `--debug` shows: the intermediate images and the fit.
pub struct DebugData {
    /// The matched region, rectified (left, right), its disparity (px) and mask.
    pub left: Mat,
    pub right: Mat,
    pub disparity: Mat,
    pub mask: Mat,
    pub split: Option<Split>,
    pub sides: Option<Sides>,
}

/// A calibration made ready for measuring: rectification maps for the
/// region, its crop, the disparity range and the matcher.
pub struct Pipeline {
    pub calib: Calibration,
    pub opts: Options,
    maps: [(Mat, Mat); 2],
    /// The same maps in floating point (x, y per crop pixel), for the
    /// sub-pixel refinement's images.
    fine_maps: [(Vec<f32>, Vec<f32>); 2],
    crop: Rect,
    min_disp: i32,
    num_disp: i32,
    /// Homogeneous (crop column, crop row, crop disparity, 1) → supply frame.
    to_supply: Matrix4<f64>,
    sgbm: Ptr<StereoSGBM>,
    /// Rectify the refinement's images at every pixel of the region, not
    /// only on the spans its points need (for the test that they suffice).
    fine_everywhere: bool,
}

impl Pipeline {
    /// The matched region of the rectified images, and the disparity range.
    pub fn matching_window(&self) -> (Rect, i32, i32) {
        (self.crop, self.min_disp, self.num_disp)
    }

    /// Measures one pair (8-bit grey or BGR images, of the calibrated size).
    pub fn measure(
        &mut self,
        left: &Mat,
        right: &Mat,
        want_debug: bool,
    ) -> Result<(StereoMeasurement, Option<DebugData>), Error> {
        let (ls, rs) = (left.size().map_err(cv)?, right.size().map_err(cv)?);
        if ls != rs {
            return Err(Error::Images {
                message: format!(
                    "the left image is {}x{} but the right one is {}x{}",
                    ls.width, ls.height, rs.width, rs.height
                ),
            });
        }
        self.calib
            .check_size("<calibration>", ls.width as u32, ls.height as u32)?;
        let t0 = Instant::now();
        let mut rect = [Mat::default(), Mat::default()];
        let greys = [to_grey(left)?, to_grey(right)?];
        let views = [Grey::of(&greys[0])?, Grey::of(&greys[1])?];
        for (i, grey) in greys.iter().enumerate() {
            imgproc::remap(
                grey,
                &mut rect[i],
                &self.maps[i].0,
                &self.maps[i].1,
                imgproc::INTER_LINEAR,
                core::BORDER_CONSTANT,
                core::Scalar::all(0.0),
            )
            .map_err(cv)?;
        }
        let t1 = Instant::now();
        let mut disp16 = Mat::default();
        self.sgbm
            .compute(&rect[0], &rect[1], &mut disp16)
            .map_err(cv)?;
        let t2 = Instant::now();
        let (seg, mask, disp) = self.segment(&rect[0], &views, &disp16)?;
        let t3 = Instant::now();
        let (mut result, split, sides) = self.fit(&seg);
        let t4 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1000.0;
        result.timings = Timings {
            rectify_ms: ms(t0, t1),
            matching_ms: ms(t1, t2),
            segmentation_ms: ms(t2, t3),
            fit_ms: ms(t3, t4),
        };
        let debug = want_debug.then(|| {
            let [l, r] = rect;
            DebugData {
                left: l,
                right: r,
                disparity: disp,
                mask,
                split,
                sides,
            }
        });
        Ok((result, debug))
    }

    /// the matched region).
    pub fn rectify_full(&self, left: &Mat, right: &Mat) -> Result<(Mat, Mat), Error> {
        let size = cv_size(&self.calib);
        let maps = rectification(&self.calib)?.maps(size, core::CV_16SC2)?;
        let mut out = [Mat::default(), Mat::default()];
        for (i, (img, (m1, m2))) in [left, right].into_iter().zip(&maps).enumerate() {
            imgproc::remap(
                &to_grey(img)?,
                &mut out[i],
                m1,
                m2,
                imgproc::INTER_LINEAR,
                core::BORDER_CONSTANT,
                core::Scalar::all(0.0),
            )
            .map_err(cv)?;
        }
        let [a, b] = out;
        Ok((a, b))
    }
}
