//! Segmentation of the tape: the matcher's disparity median-filtered, the
//! matched pixels whose points lie inside the tape's region (by geometry,
//! not by grey value: the tape need not be the darkest thing in view), the
//! largest connected region of them (eroded away from its border), the
//! points to refine on a grid (dense on steep sides), their refined
//! disparities, kept where the two windows agree, and the point cloud in
//! the supply frame.

use super::Pipeline;
use super::image::Grey;
use super::refine::{FineImages, Refined, refine_disparity};
use crate::Error;
use crate::cvmat::cv;
use crate::fit::P3;
use crate::par;
use nalgebra::{Matrix4, Vector4};
use opencv::core::{self, Mat, MatTraitConst, MatTraitConstManual, Size};
use opencv::imgproc;

/// The segmented tape: its sampled points with their pixels (crop index),
/// and every tape pixel's rough point with its pixel.
pub(super) struct Seg {
    pub(super) cloud: Vec<P3>,
    /// Each point's weight: its disparity's information from the
    /// refinement's normal equations, to which its error's variance is
    /// inversely proportional.
    pub(super) weight: Vec<f64>,
    pub(super) pix: Vec<usize>,
    pub(super) rough: Vec<(usize, P3)>,
    pub(super) w: usize,
    pub(super) h: usize,
    /// Saturated pixels in the matched region over those and the tape's:
    /// an over-exposed tape has no texture to match.
    pub(super) saturated_share: f64,
}

impl Seg {
    /// Whether every labelled pixel within `r` of pixel `i` has its label.
    pub(super) fn uniform(&self, labels: &[u8], i: usize, r: usize) -> bool {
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
pub(super) type Weighted = (P3, f64);

impl Seg {
    /// Whether pixel `i` lies on the coarse grid of every `step`th pixel.
    pub(super) fn coarse(&self, i: usize, step: usize) -> bool {
        (i % self.w).is_multiple_of(step) && (i / self.w).is_multiple_of(step)
    }
}

/// The point of crop pixel `i` (row-major, `w` wide) at disparity `d`.
fn to_point(m: &Matrix4<f64>, w: usize, i: usize, d: f64) -> P3 {
    let hv = m * Vector4::new((i % w) as f64, (i / w) as f64, d, 1.0);
    hv.xyz() / hv.w
}

impl Pipeline {
    /// Tape pixels: matched, not saturated, inside the region; the largest
    /// connected region of them; their points in the supply frame.
    pub(super) fn segment(
        &self,
        left: &Mat,
        greys: &[Grey; 2],
        disp16: &Mat,
    ) -> Result<(Seg, Mat, Mat), Error> {
        let (disp, smooth, mean) = smoothed(left, disp16)?;
        let (w, h) = (left.cols() as usize, left.rows() as usize);
        let raw = disp.data_typed::<f32>().map_err(cv)?;
        let sm = smooth.data_typed::<f32>().map_err(cv)?;
        let grey = mean.data_typed::<u8>().map_err(cv)?;
        let m = &self.to_supply;
        let point = |i: usize, d: f64| -> P3 { to_point(m, w, i, d) };
        let valid_min = 0.0f32;
        let mut cand = vec![0u8; w * h];
        // Saturated pixels anywhere in the matched region: the matcher
        // finds no disparity on a clipped tape, so they cannot be told
        // from the tape's by position.
        let mut saturated = 0usize;
        for i in 0..w * h {
            if (grey[i] as f64) >= self.opts.saturated {
                saturated += 1;
                continue;
            }
            if raw[i] < valid_min || sm[i] < valid_min {
                continue;
            }
            if self.opts.region.contains(&point(i, sm[i] as f64)) {
                cand[i] = 255;
            }
        }
        let (labels, best, inner) = largest_region(&cand, w, h)?;
        let inner_px = inner.data_typed::<u8>().map_err(cv)?;
        let lab = labels.data_typed::<i32>().map_err(cv)?;
        let mut mask = vec![0u8; w * h];
        let todo = self.to_refine(lab, best, inner_px, raw, sm, (w, h), &mut mask);
        let fine = FineImages::new(
            greys,
            &self.fine_maps,
            &todo,
            sm,
            w,
            (self.fine_everywhere, self.opts.prefilter_px),
        );
        let refined = refine_all(&fine, &todo, sm, w, h);
        let mut seg = gather(&todo, refined, &mut mask, sm, (w, h), point);
        let region_px = mask.iter().filter(|&&m| m > 0).count();
        seg.saturated_share = saturated as f64 / (saturated + region_px).max(1) as f64;
        let mask = Mat::new_rows_cols_with_data(h as i32, w as i32, &mask)
            .map_err(cv)?
            .try_clone()
            .map_err(cv)?;
        Ok((seg, mask, smooth))
    }

    /// The points of the tape's region to refine, and whether each is
    /// steep; marks the region's pixels in `mask` (128).
    #[allow(clippy::too_many_arguments)]
    fn to_refine(
        &self,
        lab: &[i32],
        best: i32,
        inner_px: &[u8],
        raw: &[f32],
        sm: &[f32],
        (w, h): (usize, usize),
        mask: &mut [u8],
    ) -> Vec<(usize, bool)> {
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
        let mut todo: Vec<(usize, bool)> = Vec::new();
        if best > 0 {
            for i in 0..w * h {
                if lab[i] != best {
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
        todo
    }
}

/// The matcher's disparity (px), its 5x5 median, and the left image's 5x5
/// mean grey.
fn smoothed(left: &Mat, disp16: &Mat) -> Result<(Mat, Mat, Mat), Error> {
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
    Ok((disp, smooth, mean))
}

/// The candidates' connected regions (labels), the largest one's label (0
/// if there is none) and that region eroded.
fn largest_region(cand: &[u8], w: usize, h: usize) -> Result<(Mat, i32, Mat), Error> {
    let cand_mat = Mat::new_rows_cols_with_data(h as i32, w as i32, cand)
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
    Ok((labels, best.0, inner))
}

/// Each point's refined disparity and its information, in threads; the
/// points whose windows do not match (`consistent`) left out.
fn refine_all(
    fine: &FineImages,
    todo: &[(usize, bool)],
    sm: &[f32],
    w: usize,
    h: usize,
) -> Vec<Option<(f64, f64)>> {
    let refined = par::map(todo, |&(i, steep)| {
        // A steep side's texture is foreshortened to about the pixel
        // pitch, where the B-spline rectification keeps the part that
        // aliases differently in the two cameras and the bilinear one
        // smooths it away.
        let [li, ri] = &fine.images[usize::from(steep)];
        // A refinement that strays from the matcher's (pixel-locked)
        // disparity has found another minimum: an outlier.
        refine_disparity(li, ri, w, h, i % w, i / w, sm[i] as f64)
            .filter(|r| (r.disparity - sm[i] as f64).abs() < 0.75)
    });
    consistent(refined)
}

/// How many times the pair's noise variance a window's mismatch may be:
/// a 35-pixel window's variance estimate has a relative sd of about 0.25,
/// so a true match stays below 2.5 times it but for one in a few hundred.
const MISMATCH_LIMIT: f64 = 2.5;

/// The refined points whose windows match: the pair's noise variance is
/// the median mismatch (most points are the tape's, matched), and a point
/// whose mismatch is well above it belongs to another surface or to none.
fn consistent(refined: Vec<Option<Refined>>) -> Vec<Option<(f64, f64)>> {
    let mut m: Vec<f64> = refined.iter().flatten().map(|r| r.mismatch).collect();
    if m.is_empty() {
        return vec![None; refined.len()];
    }
    let k = m.len() / 2;
    let noise = *m.select_nth_unstable_by(k, f64::total_cmp).1;
    // No pair has less noise than the 8-bit rounding's (1/12 grey²).
    let limit = MISMATCH_LIMIT * noise.max(1.0 / 12.0);
    refined
        .into_iter()
        .map(|r| {
            r.filter(|r| r.mismatch <= limit)
                .map(|r| (r.disparity, r.info))
        })
        .collect()
}

/// The refined points (marked 255 in `mask`) with their weights and
/// pixels, and every tape pixel's rough point.
fn gather(
    todo: &[(usize, bool)],
    refined: Vec<Option<(f64, f64)>>,
    mask: &mut [u8],
    sm: &[f32],
    (w, h): (usize, usize),
    point: impl Fn(usize, f64) -> P3,
) -> Seg {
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
    Seg {
        cloud,
        weight,
        pix,
        rough,
        w,
        h,
        saturated_share: 0.0,
    }
}
