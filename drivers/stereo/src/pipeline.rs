//! The measurement pipeline of one stereo pair (the paper's section 4.3,
//! made reliable): rectify (only the region the tape can be in), semi-global
//! block matching over the disparity range that region implies, segmentation
//! of the dark tape by grey value and position (largest connected region,
//! median-filtered disparity), sub-pixel refinement of each point's
//! disparity, the point cloud in the supply frame, the split
//! into the two sides and the plane fits (fit.rs), and (l, α, β) with their
//! quality. A pair it cannot measure reliably gets a status and a reason
//! instead of numbers.

use super::calib::{Calibration, cv, m3, row, v3, values};
use super::fit::{self, P3, Plane, Split};
use super::par;
use super::render::Image;
use crate::Error;
use nalgebra::{Matrix3, Matrix4, Vector4};
use opencv::calib3d::{self, StereoMatcherTrait, StereoSGBM};
use opencv::core::{self, Mat, MatTraitConst, MatTraitConstManual, Ptr, Rect, Size};
use opencv::imgproc;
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
    /// Tape pixels are darker than this (grey value, on a 5x5 mean).
    pub grey_max: f64,
    pub block_size: i32,
    /// Take every Nth pixel (in rows and columns) of the tape into the cloud.
    pub cloud_step: usize,
    /// Where the disparity changes by at least this much per pixel (a side
    /// steeper than about 60°), every pixel goes into the cloud.
    pub steep_slope: f64,
    pub min_points: usize,
    pub min_side_points: usize,
    pub fit: FitMethod,
    pub ransac_threshold_mm: f64,
    /// Points this close to the split line belong to neither side.
    pub band_mm: f64,
    /// |β| below this (or below 4 standard errors) is reported as too small.
    pub min_beta_deg: f64,
    /// Below this |β|, α and l come from the split line, not the normals.
    pub normals_min_beta_deg: f64,
    /// A side whose plane residual is larger than this is no plane.
    pub max_rms_mm: f64,
    /// A split is a bend only if two planes' error is at most this fraction
    /// of one plane's.
    pub max_split_ratio: f64,
    /// At least this fraction of the tape's points must lie on one of the
    /// two planes.
    pub min_explained: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            region: Region::default(),
            grey_max: 130.0,
            block_size: 5,
            cloud_step: 2,
            steep_slope: 0.2,
            min_points: 400,
            min_side_points: 80,
            fit: FitMethod::Robust,
            ransac_threshold_mm: 0.8,
            band_mm: 2.0,
            min_beta_deg: 3.0,
            normals_min_beta_deg: 3.0,
            max_rms_mm: 1.2,
            max_split_ratio: 0.5,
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
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::TooFewPoints => "too_few_points",
            Status::NoSplit => "no_split",
            Status::BetaTooSmall => "beta_too_small",
            Status::PoorFit => "poor_fit",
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

/// The matcher's block and the refinement's window reach this many pixels
/// from their centre.
const SEAM_RADIUS: usize = 4;

/// The segmented tape: its sampled points with their pixels (crop index),
/// and every tape pixel's rough point with its pixel.
struct Seg {
    cloud: Vec<P3>,
    /// Each point's weight: its disparity's information from the
    /// refinement's normal equations, to which its error's variance is
    /// inversely proportional.
    weight: Vec<f64>,
    pix: Vec<usize>,
    rough: Vec<(usize, P3)>,
    w: usize,
    h: usize,
}

impl Seg {
    /// Whether every labelled pixel within `r` of pixel `i` has its label.
    fn uniform(&self, labels: &[u8], i: usize, r: usize) -> bool {
        let (x, y) = (i % self.w, i / self.w);
        let own = labels[i];
        for yy in y.saturating_sub(r)..(y + r + 1).min(self.h) {
            let row = &labels[yy * self.w..(yy + 1) * self.w];
            for &l in &row[x.saturating_sub(r)..(x + r + 1).min(self.w)] {
                if l != 0 && l != own {
                    return false;
                }
            }
        }
        true
    }
}

/// A point of the cloud with its weight.
type Weighted = (P3, f64);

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

fn cv_size(c: &Calibration) -> Size {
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
        let (r1n, p1n, p2n) = (
            Matrix3::from_row_slice(&values(&rect.r1)?.2),
            m34(&rect.p1)?,
            m34(&rect.p2)?,
        );
        // The region's corners in the rectified images bound the crop and
        // the disparities.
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
        let crop = Rect::new(cx0, cy0, cx1 - cx0, cy1 - cy0);
        let crop_right = Rect::new(cx0 - min_disp, cy0, cx1 - cx0, cy1 - cy0);
        let mut maps = rect.maps(size, core::CV_16SC2)?;
        for ((m1, m2), c) in maps.iter_mut().zip([crop, crop_right]) {
            *m1 = Mat::roi(m1, c).map_err(cv)?.try_clone().map_err(cv)?;
            *m2 = Mat::roi(m2, c).map_err(cv)?.try_clone().map_err(cv)?;
        }
        let float_maps = rect.maps(size, core::CV_32FC1)?;
        let crop_values = |m: &Mat, c: Rect| -> Result<Vec<f32>, Error> {
            let roi = Mat::roi(m, c).map_err(cv)?.try_clone().map_err(cv)?;
            Ok(roi.data_typed::<f32>().map_err(cv)?.to_vec())
        };
        let fine_maps = [
            (
                crop_values(&float_maps[0].0, crop)?,
                crop_values(&float_maps[0].1, crop)?,
            ),
            (
                crop_values(&float_maps[1].0, crop_right)?,
                crop_values(&float_maps[1].1, crop_right)?,
            ),
        ];
        let mut rect_back = Matrix4::identity();
        rect_back
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&r1n.transpose());
        let mut shift = Matrix4::identity();
        shift[(0, 3)] = cx0 as f64;
        shift[(1, 3)] = cy0 as f64;
        shift[(2, 3)] = min_disp as f64;
        let to_supply = calib.t_supply_cam1 * rect_back * m4(&rect.q)? * shift;
        let b = opts.block_size;
        let sgbm = StereoSGBM::create(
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
        .map_err(cv)?;
        Ok(Pipeline {
            calib,
            opts,
            maps,
            fine_maps,
            crop,
            min_disp,
            num_disp,
            to_supply,
            sgbm,
            fine_everywhere: false,
        })
    }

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

    /// Tape pixels: dark, matched, inside the region; the largest connected
    /// region of them; their points in the supply frame.
    fn segment(
        &self,
        left: &Mat,
        greys: &[Grey; 2],
        disp16: &Mat,
    ) -> Result<(Seg, Mat, Mat), Error> {
        let mut disp = Mat::default();
        disp16
            .convert_to(&mut disp, core::CV_32F, 1.0 / 16.0, 0.0)
            .map_err(cv)?;
        let mut smooth = Mat::default();
        imgproc::median_blur(&disp, &mut smooth, 5).map_err(cv)?;
        let mut mean = Mat::default();
        imgproc::blur(
            &left,
            &mut mean,
            Size::new(5, 5),
            core::Point::new(-1, -1),
            core::BORDER_REPLICATE,
        )
        .map_err(cv)?;
        let (w, h) = (left.cols() as usize, left.rows() as usize);
        let raw = disp.data_typed::<f32>().map_err(cv)?;
        let sm = smooth.data_typed::<f32>().map_err(cv)?;
        let grey = mean.data_typed::<u8>().map_err(cv)?;
        let valid_min = 0.0f32;
        let m = &self.to_supply;
        let point = |i: usize, d: f64| -> P3 {
            let hv = m * Vector4::new((i % w) as f64, (i / w) as f64, d, 1.0);
            hv.xyz() / hv.w
        };
        let mut cand = vec![0u8; w * h];
        for i in 0..w * h {
            if raw[i] < valid_min || sm[i] < valid_min || (grey[i] as f64) > self.opts.grey_max {
                continue;
            }
            if self.opts.region.contains(&point(i, sm[i] as f64)) {
                cand[i] = 255;
            }
        }
        let cand_mat = Mat::new_rows_cols_with_data(h as i32, w as i32, &cand)
            .map_err(cv)?
            .try_clone()
            .map_err(cv)?;
        let (mut labels, mut stats, mut cents) = (Mat::default(), Mat::default(), Mat::default());
        let n = imgproc::connected_components_with_stats(
            &cand_mat,
            &mut labels,
            &mut stats,
            &mut cents,
            8,
            core::CV_32S,
        )
        .map_err(cv)?;
        let mut best = (0, 0);
        for k in 1..n {
            let area = *stats.at_2d::<i32>(k, imgproc::CC_STAT_AREA).map_err(cv)?;
            if area > best.1 {
                best = (k, area);
            }
        }
        // The tape's border pixels see background in their matching windows:
        // their depths drag towards it, so only the eroded region is used.
        let mut region = Mat::default();
        core::compare(
            &labels,
            &core::Scalar::all(best.0 as f64),
            &mut region,
            core::CMP_EQ,
        )
        .map_err(cv)?;
        let mut inner = Mat::default();
        let kernel = imgproc::get_structuring_element(
            imgproc::MORPH_RECT,
            Size::new(9, 9),
            core::Point::new(-1, -1),
        )
        .map_err(cv)?;
        imgproc::erode(
            &region,
            &mut inner,
            &kernel,
            core::Point::new(-1, -1),
            1,
            core::BORDER_CONSTANT,
            core::Scalar::all(0.0),
        )
        .map_err(cv)?;
        let inner_px = inner.data_typed::<u8>().map_err(cv)?;
        let lab = labels.data_typed::<i32>().map_err(cv)?;
        let mut mask = vec![0u8; w * h];
        // Steep points are refined on the bilinear rectification
        // (`FineImages`).
        let steep_at = |i: usize| {
            let (x, y) = (i % w, i / w);
            x > 0
                && y > 0
                && x + 1 < w
                && y + 1 < h
                && 0.5 * ((sm[i + 1] - sm[i - 1]).hypot(sm[i + w] - sm[i - w])) as f64
                    >= self.opts.steep_slope
        };
        // The points to refine, and whether each is steep.
        let mut todo: Vec<(usize, bool)> = Vec::new();
        if best.0 > 0 {
            for i in 0..w * h {
                if lab[i] != best.0 {
                    continue;
                }
                mask[i] = 128;
                // Neighbouring points share most of their matching windows
                // (their errors are correlated), so a sparser grid of them
                // loses little precision and saves most of the time.
                let (x, y) = (i % w, i / w);
                // A steep side is foreshortened: each of its pixels covers
                // more of the tape, so it is sampled densely (by surface
                // rather than by pixel) to keep enough points on it.
                let steep = steep_at(i);
                let step = if steep {
                    1
                } else {
                    self.opts.cloud_step.max(1)
                };
                if x % step != 0 || y % step != 0 {
                    continue;
                }
                if inner_px[i] == 0 || (raw[i] - sm[i]).abs() > 1.0 {
                    continue;
                }
                todo.push((i, steep));
            }
        }
        let fine = FineImages::new(greys, &self.fine_maps, &todo, sm, w, self.fine_everywhere);
        let refined: Vec<Option<(f64, f64)>> = par::map(&todo, |&(i, steep)| {
            // A steep side's texture is foreshortened to about the pixel
            // pitch, where the B-spline rectification keeps the part that
            // aliases differently in the two cameras and the bilinear one
            // smooths it away.
            let [li, ri] = &fine.images[usize::from(steep)];
            // A refinement that strays from the matcher's (pixel-locked)
            // disparity has found another minimum: an outlier.
            refine_disparity(li, ri, w, h, i % w, i / w, sm[i] as f64)
                .filter(|(d, _)| (d - sm[i] as f64).abs() < 0.75)
        });
        let mut cloud = Vec::with_capacity(todo.len());
        let mut weight = Vec::with_capacity(todo.len());
        let mut pix = Vec::with_capacity(todo.len());
        for (&(i, _), r) in todo.iter().zip(refined) {
            if let Some((d, info)) = r {
                mask[i] = 255;
                cloud.push(point(i, d));
                weight.push(info);
                pix.push(i);
            }
        }
        // Every tape pixel's rough point (from the matcher's disparity), to
        // tell later which side each pixel's neighbourhood is on.
        let rough: Vec<(usize, P3)> = (0..w * h)
            .filter(|&i| mask[i] > 0)
            .map(|i| (i, point(i, sm[i] as f64)))
            .collect();
        let mask = Mat::new_rows_cols_with_data(h as i32, w as i32, &mask)
            .map_err(cv)?
            .try_clone()
            .map_err(cv)?;
        let seg = Seg {
            cloud,
            weight,
            pix,
            rough,
            w,
            h,
        };
        Ok((seg, mask, smooth))
    }

    /// The split, the planes and (l, α, β) with their status.
    fn fit(&self, seg: &Seg) -> (StereoMeasurement, Option<Split>, Option<Sides>) {
        let o = &self.opts;
        let cloud = &seg.cloud[..];
        let mut q = Quality {
            points: cloud.len(),
            ..Quality::default()
        };
        let refuse = |status: Status, reason: String, q: Quality| StereoMeasurement {
            l_mm: None,
            alpha_deg: None,
            beta_deg: None,
            status,
            reason,
            quality: q,
            timings: Timings::default(),
        };
        if cloud.len() < o.min_points {
            let r = format!(
                "only {} tape points (at least {} needed): is there a tape in view?",
                cloud.len(),
                o.min_points
            );
            return (refuse(Status::TooFewPoints, r, q), None, None);
        }
        let Some(split) = fit::find_split(cloud, 45f64.to_radians(), 1.0, o.min_side_points) else {
            return (
                refuse(
                    Status::NoSplit,
                    "no split leaves enough points on both sides".into(),
                    q,
                ),
                None,
                None,
            );
        };
        q.split_error_ratio = Some(split.error / split.single_error.max(1e-12));
        let mdir = P3::new(split.angle.cos(), split.angle.sin(), 0.0);
        let (mut fixed, mut free): (Vec<Weighted>, Vec<Weighted>) = cloud
            .iter()
            .copied()
            .zip(seg.weight.iter().copied())
            .filter(|(p, _)| (p.dot(&mdir) - split.offset_mm).abs() > o.band_mm)
            .partition(|(p, _)| p.dot(&mdir) < split.offset_mm);
        // A steep side's points are denser than the coarse grid, and their
        // windows overlap the more: its standard errors count only the
        // points on the coarse grid.
        let step = o.cloud_step.max(1);
        let coarse =
            |i: usize| (i % seg.w).is_multiple_of(step) && (i / seg.w).is_multiple_of(step);
        let mut coarse_n = [0usize; 2];
        for (p, &i) in cloud.iter().zip(&seg.pix) {
            let u = p.dot(&mdir) - split.offset_mm;
            if u.abs() > o.band_mm && coarse(i) {
                coarse_n[usize::from(u >= 0.0)] += 1;
            }
        }
        let fit_plane = |pw: &[Weighted], seed: u64| {
            let (pts, ws): (Vec<P3>, Vec<f64>) = pw.iter().copied().unzip();
            match o.fit {
                FitMethod::LeastSquares => fit::fit_wls(&pts, &ws),
                FitMethod::Robust => {
                    fit::fit_robust_weighted(&pts, &ws, o.ransac_threshold_mm, seed)
                }
            }
        };
        let mut planes = None;
        for round in 0..3 {
            if fixed.len() < o.min_side_points || free.len() < o.min_side_points {
                planes = None;
                break;
            }
            let (Some(p1), Some(p2)) = par::join(
                || fit_plane(&fixed, 11 + round),
                || fit_plane(&free, 23 + round),
            ) else {
                break;
            };
            planes = Some((p1, p2));
            let angle = p1.normal.angle(&p2.normal);
            let angle = angle.min(std::f64::consts::PI - angle);
            if round == 2 || angle < o.normals_min_beta_deg.to_radians() {
                break;
            }
            // With a clear angle between the sides, each point goes to the
            // plane it lies on; the bend's seam (near both) to neither.
            let noise = p1.rms_mm.max(p2.rms_mm).max(0.05);
            let (mut f1, mut f2) = (Vec::new(), Vec::new());
            coarse_n = [0, 0];
            // Which plane each tape pixel's rough point is nearer.
            let nearer = par::map(&seg.rough, |(_, p)| {
                if p1.distance(p).abs() <= p2.distance(p).abs() {
                    1u8
                } else {
                    2
                }
            });
            let mut labels = vec![0u8; seg.w * seg.h];
            for (&(i, _), l) in seg.rough.iter().zip(nearer) {
                labels[i] = l;
            }
            let classify = |k: usize| {
                let (p, i) = (&cloud[k], seg.pix[k]);
                // A point whose matching windows reach over the bend's seam
                // mixes both sides' depths: on a steep side that is several
                // mm of it, so such points belong to neither.
                if !seg.uniform(&labels, i, SEAM_RADIUS) {
                    return 0u8;
                }
                let (a, b) = (p1.distance(p).abs(), p2.distance(p).abs());
                if a < 4.0 * noise && b > a + 3.0 * noise {
                    1
                } else if b < 4.0 * noise && a > b + 3.0 * noise {
                    2
                } else {
                    0
                }
            };
            let side = par::ranges(cloud.len(), |r| r.map(classify).collect::<Vec<u8>>()).concat();
            for (((p, &i), &wt), s) in cloud.iter().zip(&seg.pix).zip(&seg.weight).zip(side) {
                match s {
                    1 => {
                        f1.push((*p, wt));
                        coarse_n[0] += usize::from(coarse(i));
                    }
                    2 => {
                        f2.push((*p, wt));
                        coarse_n[1] += usize::from(coarse(i));
                    }
                    _ => {}
                }
            }
            fixed = f1;
            free = f2;
        }
        q.fixed_points = fixed.len();
        q.free_points = free.len();
        let Some((p1, p2)) = planes else {
            let r = format!(
                "a side has too few points (fixed {}, free {}; at least {} each)",
                fixed.len(),
                free.len(),
                o.min_side_points
            );
            return (refuse(Status::TooFewPoints, r, q), Some(split), None);
        };
        let ratio = split.error / split.single_error.max(1e-12);
        if ratio > o.max_split_ratio {
            let r = format!(
                "no bend: two planes fit only {:.0}% better than one (|β| too small to resolve)",
                (1.0 - ratio) * 100.0
            );
            return (refuse(Status::BetaTooSmall, r, q), Some(split), None);
        }
        let p1 = p1.oriented(&P3::z());
        let p2 = p2.oriented(&p1.normal);
        q.fixed_rms_mm = Some(p1.rms_mm);
        q.free_rms_mm = Some(p2.rms_mm);
        // Points whose matching windows overlap share their errors: about
        // one in CORRELATED is an independent measurement.
        const CORRELATED: f64 = 9.0;
        let se = |p: &Plane, n: usize| {
            p.rms_mm / (p.spread_mm.max(1e-6) * (n as f64 / CORRELATED).max(1.0).sqrt())
        };
        let tilt_sd = (se(&p1, coarse_n[0]).powi(2) + se(&p2, coarse_n[1]).powi(2)).sqrt();
        let beta_sd = tilt_sd.to_degrees();
        q.beta_sd_deg = Some(beta_sd);
        let points = |pw: Vec<Weighted>| pw.into_iter().map(|(p, _)| p).collect();
        let sides = Some((points(fixed), points(free), p1, p2));
        let cross = p1.normal.cross(&p2.normal).norm();
        let beta_mag = cross.atan2(p1.normal.dot(&p2.normal)).to_degrees();
        if p1.rms_mm > o.max_rms_mm || p2.rms_mm > o.max_rms_mm {
            let r = format!(
                "the sides are not flat: plane residuals {:.2} and {:.2} mm (at most {} mm)",
                p1.rms_mm, p2.rms_mm, o.max_rms_mm
            );
            return (refuse(Status::PoorFit, r, q), Some(split), sides);
        }
        let noise = p1.rms_mm.max(p2.rms_mm);
        let explained = cloud
            .iter()
            .filter(|p| p1.distance(p).abs().min(p2.distance(p).abs()) < 4.0 * noise)
            .count() as f64
            / cloud.len() as f64;
        if explained < o.min_explained {
            let r = format!(
                "only {:.0}% of the tape's points lie on either plane (at least {:.0}% expected)",
                explained * 100.0,
                o.min_explained * 100.0
            );
            return (refuse(Status::PoorFit, r, q), Some(split), sides);
        }
        let bend = fit::bend_from_planes(&p1, &p2);
        let beta = match bend {
            Some((_, _, b)) => b.to_degrees(),
            None => 0.0,
        };
        q.beta_estimate_deg = Some(beta);
        q.alpha_sd_deg = Some((tilt_sd / beta_mag.to_radians().sin().max(1e-6)).to_degrees());
        let resolvable = o.min_beta_deg.max(4.0 * beta_sd);
        if beta_mag < resolvable {
            let r =
                format!("|β| ≈ {beta_mag:.1}° is too small to resolve (below {resolvable:.1}°)");
            return (refuse(Status::BetaTooSmall, r, q), Some(split), sides);
        }
        let (l, alpha) = if beta_mag >= o.normals_min_beta_deg {
            q.direction_from = Some("normals");
            let Some((l, a, _)) = bend else {
                let r = "the planes' crossing does not meet the tape's middle axis".to_string();
                return (refuse(Status::NoSplit, r, q), Some(split), sides);
            };
            (l, a)
        } else {
            q.direction_from = Some("split_line");
            match fit::bend_line_from_split(&p1, &split) {
                Some(v) => v,
                None => {
                    return (
                        refuse(
                            Status::NoSplit,
                            "the split line does not cross the middle axis".into(),
                            q,
                        ),
                        Some(split),
                        sides,
                    );
                }
            }
        };
        let m = StereoMeasurement {
            l_mm: Some(l),
            alpha_deg: Some(alpha.to_degrees()),
            beta_deg: Some(beta),
            status: Status::Ok,
            reason: String::new(),
            quality: q,
            timings: Timings::default(),
        };
        (m, Some(split), sides)
    }

    /// Rectifies full images (for `--debug`; the measurement rectifies only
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

/// Per row of the matched region, the columns `lo..hi` an image is needed
/// at. The refinement reads windows around a few thousand points: on the
/// timing bench's pairs an eighth of the left image's region and a fifth of
/// the right one's (its windows' reach along the rows), so rectifying only
/// those spans saves most of the rectification's time.
#[derive(Debug, Clone)]
struct Spans {
    w: usize,
    rows: Vec<(usize, usize)>,
}

impl Spans {
    fn new(w: usize, h: usize) -> Spans {
        Spans {
            w,
            rows: vec![(w, 0); h],
        }
    }

    /// Every pixel.
    fn full(w: usize, h: usize) -> Spans {
        Spans {
            w,
            rows: vec![(0, w); h],
        }
    }

    /// Adds columns `x0..=x1` of rows `y0..=y1` (clipped to the region).
    fn cover(&mut self, x0: i64, x1: i64, y0: i64, y1: i64) {
        let (x0, x1) = (
            x0.max(0) as usize,
            (x1 + 1).clamp(0, self.w as i64) as usize,
        );
        if x0 >= x1 {
            return;
        }
        let h = self.rows.len() as i64;
        for r in &mut self.rows[y0.clamp(0, h) as usize..(y1 + 1).clamp(0, h) as usize] {
            *r = (r.0.min(x0), r.1.max(x1));
        }
    }

    /// The same spans, `p` columns wider on either side.
    fn padded(&self, p: usize) -> Spans {
        let rows = self
            .rows
            .iter()
            .map(|&(lo, hi)| {
                if lo < hi {
                    (lo.saturating_sub(p), (hi + p).min(self.w))
                } else {
                    (lo, hi)
                }
            })
            .collect();
        Spans { w: self.w, rows }
    }

    /// The non-empty rows' pixel index ranges.
    fn ranges(&self) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        self.rows
            .iter()
            .enumerate()
            .filter(|(_, (lo, hi))| lo < hi)
            .map(|(y, &(lo, hi))| y * self.w + lo..y * self.w + hi)
    }
}

/// How far (in columns) the refinement may read the right image from a
/// point's column minus its matcher disparity: its window's half width,
/// the largest disparity change it accepts, the slopes' largest shifts at
/// the window's edges, and the B-spline's two taps.
const REFINE_REACH: f64 = REFINE_HX as f64
    + REFINE_MAX_SHIFT
    + REFINE_MAX_GX * REFINE_HX as f64
    + REFINE_MAX_GY * REFINE_HY as f64
    + 2.0;

/// Columns beyond a span that its row's B-spline coefficients are computed
/// over: the recursive filter's start at a cut row forgets the cut as
/// |z|^k (z = √3 − 2), below 2e-7 after 12 columns.
const COEFFICIENT_PAD: usize = 12;

/// The images the refinement reads, restricted to the spans its points
/// need: `images[0]` for the points of flat sides (both rectified through
/// the images' B-splines), `images[1]` for steep ones (bilinear); each the
/// left image's samples and the right image's row-wise B-spline
/// coefficients. Outside the spans they are zero.
struct FineImages {
    images: [[Vec<f32>; 2]; 2],
}

impl FineImages {
    /// `full` rectifies every pixel (what the spans must agree with).
    fn new(
        greys: &[Grey; 2],
        maps: &[(Vec<f32>, Vec<f32>); 2],
        todo: &[(usize, bool)],
        disparity: &[f32],
        w: usize,
        full: bool,
    ) -> FineImages {
        let h = maps[0].0.len() / w;
        let mut left = [Spans::new(w, h), Spans::new(w, h)];
        let mut right = left.clone();
        for &(i, steep) in todo {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            let s = usize::from(steep);
            left[s].cover(x - REFINE_HX, x + REFINE_HX, y - REFINE_HY, y + REFINE_HY);
            let xr = x as f64 - disparity[i] as f64;
            right[s].cover(
                (xr - REFINE_REACH).floor() as i64,
                (xr + REFINE_REACH).ceil() as i64,
                y - REFINE_HY,
                y + REFINE_HY,
            );
        }
        if full {
            left = [Spans::full(w, h), Spans::full(w, h)];
            right = left.clone();
        }
        let right = right.map(|s| s.padded(COEFFICIENT_PAD));
        let ([flat_l, steep_l], [flat_r, steep_r]) = par::join(
            || {
                [
                    remap_bspline(&greys[0], &maps[0], &left[0]),
                    remap_fine(&greys[0], &maps[0], &left[1]),
                ]
            },
            || {
                [
                    row_coefficients(&remap_bspline(&greys[1], &maps[1], &right[0]), &right[0]),
                    row_coefficients(&remap_fine(&greys[1], &maps[1], &right[1]), &right[1]),
                ]
            },
        );
        FineImages {
            images: [[flat_l, flat_r], [steep_l, steep_r]],
        }
    }
}

/// The B-spline coefficients of each span (`bspline_coefficients`), zero
/// elsewhere.
fn row_coefficients(img: &[f32], spans: &Spans) -> Vec<f32> {
    let mut out = vec![0f32; img.len()];
    for r in spans.ranges() {
        out[r.clone()].copy_from_slice(&bspline_coefficients(&img[r]));
    }
    out
}

/// An image (grey, continuous: `to_grey`'s) rectified through
/// floating-point maps, bilinear, not rounded, on `spans` (zero elsewhere),
/// for the refinement of steep sides. cv::remap quantises its maps to 1/32
/// pixel and rounds its output to 8 bits, in patterns that differ between
/// the two cameras, while the refinement resolves thousandths of a pixel.
fn remap_fine(grey: &Grey, (mx, my): &(Vec<f32>, Vec<f32>), spans: &Spans) -> Vec<f32> {
    let (w, h) = (grey.w as i64, grey.h as i64);
    let px = grey.px;
    let mut out = vec![0f32; mx.len()];
    for r in spans.ranges() {
        for k in r {
            let (x, y) = (mx[k], my[k]);
            let (x0, y0) = (x.floor(), y.floor());
            let (tx, ty) = (x - x0, y - y0);
            let (x0, y0) = (x0 as i64, y0 as i64);
            if x0 < 0 || y0 < 0 || x0 + 1 >= w || y0 + 1 >= h {
                continue;
            }
            let k0 = (y0 * w + x0) as usize;
            let (a, b) = (px[k0] as f32, px[k0 + 1] as f32);
            let (c, d) = (px[k0 + w as usize] as f32, px[k0 + w as usize + 1] as f32);
            out[k] = (a * (1.0 - tx) + b * tx) * (1.0 - ty) + (c * (1.0 - tx) + d * tx) * ty;
        }
    }
    out
}

/// The same through the image's cubic B-spline, for every other point:
/// bilinear rectification, like linear interpolation in the refinement,
/// pulls matches towards whole pixels. With the noise averaged out (16
/// grabs), the RMS α error at |β| = 10–20° was 0.30° with cv::remap, 0.26°
/// with `remap_fine` and 0.15° with this (the refinement reading the right
/// image through its B-spline in the last two). The image's coefficients
/// are computed on the bounding box of the spans' source pixels only.
fn remap_bspline(grey: &Grey, (mx, my): &(Vec<f32>, Vec<f32>), spans: &Spans) -> Vec<f32> {
    let mut out = vec![0f32; mx.len()];
    let (w, h) = (grey.w as i64, grey.h as i64);
    let px = grey.px;
    let (mut x0, mut x1, mut y0, mut y1) = (
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
    );
    for r in spans.ranges() {
        for (&x, &y) in mx[r.clone()].iter().zip(&my[r]) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !(x0 <= x1 && y0 <= y1) {
        return out;
    }
    // The box's mirrored borders are as far from every span as a cut row
    // is from its span (`COEFFICIENT_PAD`).
    let pad = COEFFICIENT_PAD as i64;
    let bx0 = ((x0.floor() as i64) - pad).clamp(0, w - 1);
    let bx1 = ((x1.ceil() as i64) + pad).clamp(0, w - 1);
    let by0 = ((y0.floor() as i64) - pad).clamp(0, h - 1);
    let by1 = ((y1.ceil() as i64) + pad).clamp(0, h - 1);
    let (bw, bh) = ((bx1 - bx0 + 1) as usize, (by1 - by0 + 1) as usize);
    let mut c = vec![0f32; bw * bh];
    let mut src_row = vec![0f32; bw];
    for (y, dst) in c.chunks_mut(bw).enumerate() {
        let src = ((by0 as usize + y) * w as usize) + bx0 as usize;
        for (v, &p) in src_row.iter_mut().zip(&px[src..src + bw]) {
            *v = p as f32;
        }
        dst.copy_from_slice(&bspline_coefficients(&src_row));
    }
    bspline_columns(&mut c, bw);
    for r in spans.ranges() {
        for k in r {
            let (x, y) = (mx[k], my[k]);
            let (fx, fy) = (x.floor(), y.floor());
            let (ix, iy) = (fx as i64 - bx0, fy as i64 - by0);
            if ix < 1 || iy < 1 || ix + 2 >= bw as i64 || iy + 2 >= bh as i64 {
                continue;
            }
            let (wx, _) = bspline_weights((x - fx) as f64);
            let (wy, _) = bspline_weights((y - fy) as f64);
            let wx = wx.map(|v| v as f32);
            let base = (iy - 1) as usize * bw + (ix - 1) as usize;
            let mut v = 0.0f32;
            for (j, &wyj) in wy.iter().enumerate() {
                let r = &c[base + j * bw..base + j * bw + 4];
                v += wyj as f32 * (wx[0] * r[0] + wx[1] * r[1] + wx[2] * r[2] + wx[3] * r[3]);
            }
            out[k] = v;
        }
    }
    out
}

/// The refinement's window: (2 `REFINE_HX` + 1) x (2 `REFINE_HY` + 1) px.
const REFINE_HX: i64 = 2;
const REFINE_HY: i64 = 3;
/// The most the refinement moves a disparity from the matcher's (px).
const REFINE_MAX_SHIFT: f64 = 1.5;
/// Its bounds on the disparity's slopes along and across the rows (px/px).
const REFINE_MAX_GX: f64 = 0.9;
const REFINE_MAX_GY: f64 = 1.5;

/// Sub-pixel disparity by Gauss-Newton on a 5x7 window (Lucas-Kanade along
/// the epipolar line, with the disparity's slope across the window: a steep
/// side's disparity changes by pixels within one window), started from the
/// matcher's disparity. SGBM's own sub-pixel interpolation locks to whole
/// pixels, which turns a slanted flat side into steps and biases its plane.
/// `l` is the left image, `r` the right one's B-spline coefficients
/// (`bspline_coefficients`, row by row). Returns the disparity and its
/// information (the inverse of its variance per unit noise variance, the
/// slopes estimated beside it); `None` where the window has no texture or
/// the refinement runs away.
fn refine_disparity(
    l: &[f32],
    r: &[f32],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
    d0: f64,
) -> Option<(f64, f64)> {
    const HX: i64 = REFINE_HX;
    const HY: i64 = REFINE_HY;
    let (xi, yi) = (x as i64, y as i64);
    if yi < HY || yi + HY >= h as i64 || xi < HX || xi + HX >= w as i64 {
        return None;
    }
    // d(i, j) = d + gx i + gy j over the window's offsets (i, j).
    let (mut d, mut gx, mut gy) = (d0, 0.0f64, 0.0f64);
    let mut info = 0.0;
    for _ in 0..5 {
        // The normal equations' six distinct entries and right-hand side,
        // for the unknowns' weights v = (1, dx, dy).
        let (mut s, mut b) = ([0.0f64; 6], [0.0f64; 3]);
        for dy in -HY..=HY {
            let row = ((yi + dy) as usize) * w;
            let fy = dy as f64;
            for dx in -HX..=HX {
                let fx = dx as f64;
                let xr = (xi + dx) as f64 - (d + gx * fx + gy * fy);
                let x0 = xr.floor();
                let (wv, wd) = bspline_weights(xr - x0);
                let x0 = x0 as i64;
                if x0 < 1 || x0 + 2 >= w as i64 {
                    return None;
                }
                let k = row + x0 as usize;
                let c = &r[k - 1..k + 3];
                let (mut rv, mut g) = (0.0, 0.0);
                for q in 0..4 {
                    rv += wv[q] * c[q] as f64;
                    g += wd[q] * c[q] as f64;
                }
                let e = l[row + (xi + dx) as usize] as f64 - rv;
                let (gg, ge) = (g * g, g * e);
                s[0] += gg;
                s[1] += fx * gg;
                s[2] += fy * gg;
                s[3] += (fx * fx) * gg;
                s[4] += (fx * fy) * gg;
                s[5] += (fy * fy) * gg;
                b[0] += ge;
                b[1] += fx * ge;
                b[2] += fy * ge;
            }
        }
        let a = nalgebra::Matrix3::new(s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5]);
        let b = nalgebra::Vector3::new(b[0], b[1], b[2]);
        if a[(0, 0)] < 50.0 {
            return None;
        }
        let inv = a.try_inverse()?;
        // The disparity's variance, with the slopes estimated beside it.
        info = 1.0 / inv[(0, 0)].max(1e-12);
        let step = inv * (-b);
        d += step.x;
        gx = (gx + step.y).clamp(-REFINE_MAX_GX, REFINE_MAX_GX);
        gy = (gy + step.z).clamp(-REFINE_MAX_GY, REFINE_MAX_GY);
        if (d - d0).abs() > REFINE_MAX_SHIFT {
            return None;
        }
        if step.x.abs() < 0.003 {
            break;
        }
    }
    Some((d, info))
}

/// The cubic B-spline coefficients that interpolate one row of samples
/// (Unser's recursive filter, mirror boundaries). The right image is read
/// through them: linear interpolation smooths it more at half-pixel shifts
/// than at whole ones, so that a match drifts towards whole pixels by up to
/// a few hundredths of a pixel, in a pattern that follows the disparity's
/// fraction across the tape and tilts the fitted planes. The B-spline's
/// drift is several times smaller.
fn bspline_coefficients(row: &[f32]) -> Vec<f32> {
    let z = 3f64.sqrt() - 2.0;
    let n = row.len();
    let mut c: Vec<f64> = row.iter().map(|&v| v as f64 * 6.0).collect();
    if n < 2 {
        return row.to_vec();
    }
    // The causal filter's start: the mirrored row's sum, to the precision
    // of f32 after 24 terms (|z|^24 < 1e-13).
    let mut zk = z;
    let mut start = c[0];
    for v in c.iter().take(n.min(24)).skip(1) {
        start += zk * v;
        zk *= z;
    }
    c[0] = start;
    for k in 1..n {
        c[k] += z * c[k - 1];
    }
    c[n - 1] = (z / (z * z - 1.0)) * (z * c[n - 2] + c[n - 1]);
    for k in (0..n - 1).rev() {
        c[k] = z * (c[k + 1] - c[k]);
    }
    c.into_iter().map(|v| v as f32).collect()
}

/// `bspline_coefficients` down every column of a row-major image, all
/// columns at once (row by row, so that the recursion runs over contiguous
/// rows).
fn bspline_columns(c: &mut [f32], w: usize) {
    let n = c.len() / w;
    if n < 2 {
        return;
    }
    let z = (3f64.sqrt() - 2.0) as f32;
    for v in c.iter_mut() {
        *v *= 6.0;
    }
    // The causal start: the first 24 rows' geometric sum.
    let mut start = c[..w].to_vec();
    let mut zk = z;
    for k in 1..n.min(24) {
        for (s, v) in start.iter_mut().zip(&c[k * w..(k + 1) * w]) {
            *s += zk * v;
        }
        zk *= z;
    }
    c[..w].copy_from_slice(&start);
    for k in 1..n {
        let (prev, cur) = c[(k - 1) * w..(k + 1) * w].split_at_mut(w);
        for (v, p) in cur.iter_mut().zip(prev.iter()) {
            *v += z * p;
        }
    }
    let g = z / (z * z - 1.0);
    let (prev, last) = c[(n - 2) * w..n * w].split_at_mut(w);
    for (v, p) in last.iter_mut().zip(prev.iter()) {
        *v = g * (z * p + *v);
    }
    for k in (0..n - 1).rev() {
        let (cur, next) = c[k * w..(k + 2) * w].split_at_mut(w);
        for (v, nx) in cur.iter_mut().zip(next.iter()) {
            *v = z * (nx - *v);
        }
    }
}

/// The cubic B-spline's weights of the coefficients at offsets -1, 0, 1, 2
/// for a point at `t` in [0, 1) past offset 0, and their derivatives.
fn bspline_weights(t: f64) -> ([f64; 4], [f64; 4]) {
    let u = 1.0 - t;
    let (t2, t3) = (t * t, t * t * t);
    (
        [
            u * u * u / 6.0,
            (4.0 - 6.0 * t2 + 3.0 * t3) / 6.0,
            (1.0 + 3.0 * t + 3.0 * t2 - 3.0 * t3) / 6.0,
            t3 / 6.0,
        ],
        [
            -0.5 * u * u,
            -2.0 * t + 1.5 * t2,
            0.5 + t - 1.5 * t2,
            0.5 * t2,
        ],
    )
}

/// A continuous 8-bit grey image's pixels (`to_grey`'s), for the Rust
/// stages that run in threads.
struct Grey<'a> {
    px: &'a [u8],
    w: usize,
    h: usize,
}

impl<'a> Grey<'a> {
    fn of(m: &'a Mat) -> Result<Grey<'a>, Error> {
        Ok(Grey {
            px: m.data_typed::<u8>().map_err(cv)?,
            w: m.cols() as usize,
            h: m.rows() as usize,
        })
    }
}

/// A new (continuous) grey copy of an image.
fn to_grey(img: &Mat) -> Result<Mat, Error> {
    match img.channels() {
        1 => img.try_clone().map_err(cv),
        3 => {
            let mut g = Mat::default();
            imgproc::cvt_color(img, &mut g, imgproc::COLOR_BGR2GRAY, 0).map_err(cv)?;
            Ok(g)
        }
        n => Err(Error::Images {
            message: format!("an image has {n} channels; grey or colour (3) expected"),
        }),
    }
}

/// OpenCV's rectification of a calibration (zero disparity at infinity, the
/// calibrated image size): each camera's matrix, distortion, rectifying
/// rotation and projection, and the disparity-to-depth matrix.
struct Rectification {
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
    fn maps(&self, size: core::Size, kind: i32) -> Result<[(Mat, Mat); 2], Error> {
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

fn rectification(calib: &Calibration) -> Result<Rectification, Error> {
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

/// A rendered image as an OpenCV matrix.
pub fn image_to_mat(img: &Image) -> Result<Mat, Error> {
    Mat::new_rows_cols_with_data(img.height as i32, img.width as i32, &img.data)
        .map_err(cv)?
        .try_clone()
        .map_err(cv)
}

/// Reads one image of a pair (8-bit, grey or colour, as the file has it).
pub fn read_image(path: &std::path::Path) -> Result<Mat, Error> {
    let m = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_UNCHANGED).map_err(cv)?;
    if m.empty() {
        return Err(Error::Images {
            message: format!(
                "cannot read image {} (missing, or not an image)",
                path.display()
            ),
        });
    }
    if m.depth() != core::CV_8U {
        return Err(Error::Images {
            message: format!("image {} is not 8-bit", path.display()),
        });
    }
    Ok(m)
}

/// Writes an image; PNG by the path's extension.
pub fn write_image(path: &std::path::Path, m: &impl core::ToInputArray) -> Result<(), Error> {
    let ok =
        opencv::imgcodecs::imwrite(path, m, &core::Vector::new()).map_err(|e| Error::Images {
            message: format!("cannot write {}: {}", path.display(), e.message),
        })?;
    if !ok {
        return Err(Error::Images {
            message: format!("cannot write {}", path.display()),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolant of `c` (B-spline coefficients) at `x`.
    fn at(c: &[f32], x: f64) -> (f64, f64) {
        let x0 = x.floor();
        let (wv, wd) = bspline_weights(x - x0);
        let k = x0 as usize;
        (0..4).fold((0.0, 0.0), |(v, g), q| {
            (
                v + wv[q] * c[k - 1 + q] as f64,
                g + wd[q] * c[k - 1 + q] as f64,
            )
        })
    }

    #[test]
    fn the_refinement_reads_only_inside_its_spans() {
        use crate::render::{Conditions, Rig, render_pair};
        use crate::testset;
        let rig = Rig::standard();
        let mut p = testset::standard_pipeline(&rig).unwrap();
        // A flat-sided bend and a steep one (refined on the bilinear images).
        for (seed, (l, a, b)) in [(5u64, (60.0, 10.0, 15.0)), (6, (60.0, -20.0, 75.0))] {
            let (left, right) = render_pair(
                &rig,
                &testset::specimen(l, a, b),
                &Conditions::default(),
                seed,
            );
            let (left, right) = (image_to_mat(&left).unwrap(), image_to_mat(&right).unwrap());
            let mut run = |everywhere: bool| {
                p.fine_everywhere = everywhere;
                p.measure(&left, &right, false).unwrap().0
            };
            let (spans, full) = (run(false), run(true));
            assert_eq!(spans.status, Status::Ok, "{}", spans.reason);
            assert_eq!(spans.quality.points, full.quality.points);
            let close = |x: Option<f64>, y: Option<f64>| (x.unwrap() - y.unwrap()).abs() < 1e-6;
            assert!(close(spans.alpha_deg, full.alpha_deg), "{spans:?} {full:?}");
            assert!(close(spans.beta_deg, full.beta_deg), "{spans:?} {full:?}");
            assert!(close(spans.l_mm, full.l_mm), "{spans:?} {full:?}");
        }
    }

    #[test]
    fn the_bspline_interpolates_the_samples_and_follows_a_fine_texture() {
        // A texture of 4 px period, as fine as the speckle's.
        let f = |x: f64| 100.0 + 60.0 * (std::f64::consts::TAU * x / 4.0 + 0.3).sin();
        let row: Vec<f32> = (0..64).map(|i| f(i as f64) as f32).collect();
        let c = bspline_coefficients(&row);
        for (i, &v) in row.iter().enumerate().take(56).skip(8) {
            assert!((at(&c, i as f64).0 - v as f64).abs() < 1e-3, "sample {i}");
        }
        // Between the samples: B-spline and linear interpolation against
        // the texture itself, in grey levels and as a shift (error / slope).
        let (mut worst_b, mut worst_lin) = (0.0f64, 0.0f64);
        for k in 0..400 {
            let x = 20.0 + k as f64 * 0.0625;
            let truth = f(x);
            let (v, g) = at(&c, x);
            let i = x.floor() as usize;
            let t = x - x.floor();
            let lin = row[i] as f64 * (1.0 - t) + row[i + 1] as f64 * t;
            worst_b = worst_b.max((v - truth).abs());
            worst_lin = worst_lin.max((lin - truth).abs());
            let slope = (f(x + 1e-4) - f(x - 1e-4)) / 2e-4;
            assert!(
                (g - slope).abs() < 0.2 * 60.0,
                "slope at {x}: {g} vs {slope}"
            );
        }
        // Down columns, all at once, the same coefficients.
        let (w, h) = (3, row.len());
        let mut img: Vec<f32> = row.iter().flat_map(|&v| [v, 2.0 * v, 0.0]).collect();
        bspline_columns(&mut img, w);
        for y in 0..h {
            assert!((img[y * w] - c[y]).abs() < 1e-2, "column 0, row {y}");
            assert!(
                (img[y * w + 1] - 2.0 * c[y]).abs() < 2e-2,
                "column 1, row {y}"
            );
        }
        // Measured: 1.5 against 15.6 grey levels of a 60 amplitude.
        assert!(
            worst_b < 0.15 * worst_lin,
            "B-spline {worst_b}, linear {worst_lin}"
        );
    }
}
