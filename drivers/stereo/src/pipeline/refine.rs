//! The sub-pixel refinement of the matcher's disparities: the images it
//! reads (rectified through floating-point maps, bilinear or through the
//! images' B-splines, only on the spans its windows need) and the
//! Gauss-Newton refinement of one point's disparity.

use super::image::Grey;
use crate::bspline::{bspline_coefficients, bspline_columns, bspline_weights};
use crate::par;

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
pub(super) struct FineImages {
    pub(super) images: [[Vec<f32>; 2]; 2],
}

impl FineImages {
    /// `full` rectifies every pixel (what the spans must agree with);
    /// `sigma` is the prefilter's (`Options::prefilter_px`).
    pub(super) fn new(
        greys: &[Grey; 2],
        maps: &[(Vec<f32>, Vec<f32>); 2],
        todo: &[(usize, bool)],
        disparity: &[f32],
        w: usize,
        (full, sigma): (bool, f64),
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
        let pad = if sigma > 0.0 { PREFILTER_PAD } else { 0 };
        let left = left.map(|s| s.padded(pad));
        let right = right.map(|s| s.padded(COEFFICIENT_PAD + pad));
        let ([flat_l, steep_l], [flat_r, steep_r]) = par::join(
            || {
                [
                    blur_rows(
                        remap_bspline(&greys[0], &maps[0], &left[0]),
                        &left[0],
                        sigma,
                    ),
                    blur_rows(remap_fine(&greys[0], &maps[0], &left[1]), &left[1], sigma),
                ]
            },
            || {
                let flat = blur_rows(
                    remap_bspline(&greys[1], &maps[1], &right[0]),
                    &right[0],
                    sigma,
                );
                let steep = blur_rows(remap_fine(&greys[1], &maps[1], &right[1]), &right[1], sigma);
                [
                    row_coefficients(&flat, &right[0]),
                    row_coefficients(&steep, &right[1]),
                ]
            },
        );
        FineImages {
            images: [[flat_l, flat_r], [steep_l, steep_r]],
        }
    }
}

/// The columns a span is widened by for the prefilter's reach.
const PREFILTER_PAD: usize = 3;

/// Each span's rows smoothed along the epipolar line by a Gaussian of
/// `sigma` px (none at 0), its ends clamped (the spans are widened by
/// `PREFILTER_PAD` so that no window reads a clamped column).
fn blur_rows(mut img: Vec<f32>, spans: &Spans, sigma: f64) -> Vec<f32> {
    if sigma <= 0.0 {
        return img;
    }
    let taps: Vec<f32> = {
        let t: Vec<f64> = (-3i32..=3)
            .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
            .collect();
        let sum: f64 = t.iter().sum();
        t.iter().map(|v| (v / sum) as f32).collect()
    };
    let mut row = Vec::new();
    for r in spans.ranges() {
        row.clear();
        row.extend_from_slice(&img[r.clone()]);
        let n = row.len() as i64;
        for (j, out) in img[r].iter_mut().enumerate() {
            let mut acc = 0f32;
            for (k, t) in taps.iter().enumerate() {
                let q = (j as i64 + k as i64 - 3).clamp(0, n - 1) as usize;
                acc += t * row[q];
            }
            *out = acc;
        }
    }
    img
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
const REFINE_HX: i64 = 4;
const REFINE_HY: i64 = 4;

/// Points whose matching windows overlap share their errors: of the points
/// on a grid of every `step`th pixel, about one in this many is an
/// independent measurement, as many as a refinement window holds.
pub(super) fn grid_points_per_window(step: usize) -> f64 {
    let window_px = ((2 * REFINE_HX + 1) * (2 * REFINE_HY + 1)) as f64;
    window_px / (step.max(1) * step.max(1)) as f64
}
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
/// slopes estimated beside it) and its mismatch; `None` where the window
/// has no texture or the refinement runs away.
pub(super) fn refine_disparity(
    l: &[f32],
    r: &[f32],
    w: usize,
    h: usize,
    x: usize,
    y: usize,
    d0: f64,
) -> Option<Refined> {
    const HX: i64 = REFINE_HX;
    const HY: i64 = REFINE_HY;
    let (xi, yi) = (x as i64, y as i64);
    if yi < HY || yi + HY >= h as i64 || xi < HX || xi + HX >= w as i64 {
        return None;
    }
    // d(i, j) = d + gx i + gy j over the window's offsets (i, j), and the
    // left window ≈ gain · right + offset: the cameras see a highlight,
    // the vignetting and their own exposure differently, and a
    // disparity fitted without them is drawn towards the brighter side.
    let (mut d, mut gx, mut gy) = (d0, 0.0f64, 0.0f64);
    let (mut gain, mut offset) = (1.0f64, 0.0f64);
    let mut info = 0.0;
    for _ in 0..6 {
        // The normal equations (upper triangle) and right-hand side for
        // the unknowns (d, gx, gy, gain, offset).
        let (mut s, mut b) = (
            nalgebra::Matrix5::<f64>::zeros(),
            nalgebra::Vector5::<f64>::zeros(),
        );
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
                let e = l[row + (xi + dx) as usize] as f64 - (gain * rv + offset);
                let ag = gain * g;
                let j = [ag, ag * fx, ag * fy, -rv, -1.0];
                for p in 0..5 {
                    for q in p..5 {
                        s[(p, q)] += j[p] * j[q];
                    }
                    b[p] += j[p] * e;
                }
            }
        }
        for p in 0..5 {
            for q in 0..p {
                s[(p, q)] = s[(q, p)];
            }
        }
        if s[(0, 0)] < 50.0 {
            return None;
        }
        let inv = s.try_inverse()?;
        // The disparity's variance, with the slopes, gain and offset
        // estimated beside it.
        info = 1.0 / inv[(0, 0)].max(1e-12);
        let step = inv * (-b);
        d += step[0];
        gx = (gx + step[1]).clamp(-REFINE_MAX_GX, REFINE_MAX_GX);
        gy = (gy + step[2]).clamp(-REFINE_MAX_GY, REFINE_MAX_GY);
        gain = (gain + step[3]).clamp(0.5, 2.0);
        offset += step[4];
        if (d - d0).abs() > REFINE_MAX_SHIFT {
            return None;
        }
        if step[0].abs() < 0.003 {
            break;
        }
    }
    // How well the two windows agree at the refined disparity, up to gain
    // and offset (a highlight differs between the cameras): the left
    // window's variance the right one does not explain. For a true match
    // it is the noise's variance, whatever the texture; a window matched
    // at another surface's disparity (the matcher's smoothing carries the
    // tape's disparity into the background beside it) leaves its texture.
    let mut m = [0.0f64; 5];
    for dy in -HY..=HY {
        let row = ((yi + dy) as usize) * w;
        for dx in -HX..=HX {
            let xr = (xi + dx) as f64 - (d + gx * dx as f64 + gy * dy as f64);
            let x0 = xr.floor();
            let (wv, _) = bspline_weights(xr - x0);
            let k = row + x0 as usize;
            let rv: f64 = (0..4).map(|q| wv[q] * r[k - 1 + q] as f64).sum();
            let lv = l[row + (xi + dx) as usize] as f64;
            m[0] += lv;
            m[1] += rv;
            m[2] += lv * lv;
            m[3] += rv * rv;
            m[4] += lv * rv;
        }
    }
    let n = ((2 * HX + 1) * (2 * HY + 1)) as f64;
    let (vl, vr) = (m[2] / n - (m[0] / n).powi(2), m[3] / n - (m[1] / n).powi(2));
    let cov = m[4] / n - m[0] * m[1] / (n * n);
    let zncc = cov / (vl * vr).sqrt().max(1e-12);
    Some(Refined {
        disparity: d,
        info,
        mismatch: (1.0 - zncc.clamp(-1.0, 1.0)) * vl,
    })
}

/// A refined disparity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Refined {
    pub(super) disparity: f64,
    /// The inverse of its variance per unit noise variance.
    pub(super) info: f64,
    /// The left window's variance that the right window, at this
    /// disparity and up to gain and offset, does not explain (grey²).
    pub(super) mismatch: f64,
}

#[cfg(test)]
mod tests {
    use super::super::{Status, image_to_mat};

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
    fn the_prefilter_smooths_along_the_rows_and_keeps_the_level() {
        // One row of 20 px, a span over columns 2..18: a constant stays
        // itself (the taps sum to one, the ends clamp); a single bright
        // pixel spreads to its neighbours, its sum kept.
        let mut spans = super::Spans::new(20, 1);
        spans.cover(2, 17, 0, 0);
        let flat = super::blur_rows(vec![5.0; 20], &spans, 0.6);
        assert!(flat.iter().all(|v| (v - 5.0).abs() < 1e-5), "{flat:?}");
        let mut spike = vec![0.0f32; 20];
        spike[10] = 1.0;
        let b = super::blur_rows(spike, &spans, 0.6);
        assert!(b[10] < 0.75 && b[9] > 0.1 && b[11] > 0.1, "{b:?}");
        assert!((b.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        // Outside the span nothing changes, and sigma 0 is no filter.
        let same = super::blur_rows(vec![1.0, 2.0, 3.0], &super::Spans::new(3, 1), 0.0);
        assert_eq!(same, vec![1.0, 2.0, 3.0]);
    }
}
