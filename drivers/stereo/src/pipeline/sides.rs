//! From the cloud to the bend: the split into the two sides (fit.rs's
//! search), the sides' planes, refitted with each point on the plane it lies
//! on, and (l, α, β) with their quality, or a status and its reason where a
//! check fails.

use super::refine::grid_points_per_window;
use super::segment::{Seg, Weighted};
use super::{FitMethod, Options, Pipeline, Quality, Sides, Status, StereoMeasurement, Timings};
use crate::fit::{self, P3, Plane, Split};
use crate::par;

/// The matcher's block and the refinement's window reach this many pixels
/// from their centre.
const SEAM_RADIUS: usize = 4;

/// The measurement with the split and the sides `--debug` shows.
type Fitted = (StereoMeasurement, Option<Split>, Option<Sides>);

/// A measurement withheld: its status and reason, and the quality so far.
fn refuse(status: Status, reason: String, q: Quality) -> StereoMeasurement {
    StereoMeasurement {
        l_mm: None,
        alpha_deg: None,
        beta_deg: None,
        status,
        reason,
        quality: q,
        timings: Timings::default(),
    }
}

/// The sides' points after the refitting rounds, each side's count of them
/// on the coarse grid, and their planes (none where a side has too few
/// points).
struct SideFit {
    fixed: Vec<Weighted>,
    free: Vec<Weighted>,
    coarse_n: [usize; 2],
    planes: Option<(Plane, Plane)>,
}

impl Pipeline {
    /// The split, the planes and (l, α, β) with their status.
    pub(super) fn fit(&self, seg: &Seg) -> Fitted {
        let o = &self.opts;
        let cloud = &seg.cloud[..];
        let mut q = Quality {
            points: cloud.len(),
            ..Quality::default()
        };
        if cloud.len() < o.min_points {
            let r = format!(
                "only {} tape points (at least {} needed): is there a tape in view?",
                cloud.len(),
                o.min_points
            );
            return (
                refuse(Status::TooFewPoints, r + &exposure(seg), q),
                None,
                None,
            );
        }
        let Some(split) = fit::find_split(cloud, 45f64.to_radians(), 1.0, o.min_side_points) else {
            let r = "no split leaves enough points on both sides".into();
            return (refuse(Status::NoSplit, r, q), None, None);
        };
        let ratio = split.error / split.single_error.max(1e-12);
        q.split_error_ratio = Some(ratio);
        // Before the sides are counted: a flat tape's best split may leave
        // one side a sliver, and "too few points" would hide that there is
        // no bend.
        if ratio > o.max_split_ratio {
            let r = format!(
                "no bend: two planes fit only {:.0}% better than one (|β| too small to resolve){}",
                (1.0 - ratio) * 100.0,
                exposure(seg)
            );
            return (refuse(Status::BetaTooSmall, r, q), Some(split), None);
        }
        let mm_per_px = self.mm_per_px(cloud);
        let sf = self.fit_sides(seg, &split, mm_per_px);
        q.fixed_points = sf.fixed.len();
        q.free_points = sf.free.len();
        let Some((p1, p2)) = sf.planes else {
            let r = format!(
                "a side has too few points (fixed {}, free {}; at least {} each)",
                sf.fixed.len(),
                sf.free.len(),
                o.min_side_points
            );
            let r = r + &exposure(seg);
            return (refuse(Status::TooFewPoints, r, q), Some(split), None);
        };
        let p1 = p1.oriented(&P3::z());
        let p2 = p2.oriented(&p1.normal);
        q.fixed_rms_mm = Some(p1.rms_mm);
        q.free_rms_mm = Some(p2.rms_mm);
        let correlated = grid_points_per_window(o.cloud_step);
        let v1 = tilt_variance(&p1, &sf.fixed, sf.coarse_n[0], correlated);
        let v2 = tilt_variance(&p2, &sf.free, sf.coarse_n[1], correlated);
        let (tilt_sd, beta_sd) = standard_errors((&p1, &p2), (&v1, &v2));
        let (clamp_tilt, clamp_tilt_sd) = fixed_tilt(&p1, &v1);
        q.fixed_tilt_deg = Some(clamp_tilt);
        q.fixed_tilt_sd_deg = Some(clamp_tilt_sd);
        let sys = systematic_variance(clamp_tilt, clamp_tilt_sd, o.clamp_tilt_allowance_deg);
        let sd = with_systematic((tilt_sd, beta_sd), sys, p1.normal.dot(&p2.normal));
        q.beta_sd_deg = Some(sd.1);
        let points = |pw: Vec<Weighted>| pw.into_iter().map(|(p, _)| p).collect();
        let sides = Some((points(sf.fixed), points(sf.free), p1, p2));
        match self.checked_bend(
            cloud,
            &split,
            &mut q,
            (&p1, &p2),
            (sd.0, sd.1, sys),
            mm_per_px,
        ) {
            Ok((l, alpha_deg, beta)) => {
                let m = StereoMeasurement {
                    l_mm: Some(l),
                    alpha_deg: Some(alpha_deg),
                    beta_deg: Some(beta),
                    status: Status::Ok,
                    reason: String::new(),
                    quality: q,
                    timings: Timings::default(),
                };
                (m, Some(split), sides)
            }
            Err((status, r)) => (refuse(status, r, q), Some(split), sides),
        }
    }

    /// The size of a pixel on the tape (mm): the cloud's distance from the
    /// left camera over its focal length.
    fn mm_per_px(&self, cloud: &[P3]) -> f64 {
        let centre = cloud.iter().sum::<P3>() / cloud.len().max(1) as f64;
        let camera = self
            .calib
            .t_supply_cam1
            .fixed_view::<3, 1>(0, 3)
            .into_owned();
        (centre - camera).norm() / self.calib.k1[(0, 0)]
    }

    /// The bend zone's half-width about the bending line (mm): where the
    /// tape curves (the largest radius's tangent length at this |β|) and
    /// where the matching windows reach over the seam. Its points are on
    /// neither side's plane.
    fn bend_zone_mm(&self, beta_rad: f64, mm_per_px: f64) -> f64 {
        let curve = self.opts.bend_radius_max_mm * (beta_rad.abs().min(1.5) / 2.0).tan();
        self.opts.band_mm.max(SEAM_RADIUS as f64 * mm_per_px) + curve
    }

    /// The sides of the split (points within the bend zone of its line,
    /// as wide as the steepest bend's, belong to neither) and their planes,
    /// refitted up to twice with each point on the plane it lies on.
    fn fit_sides(&self, seg: &Seg, split: &Split, mm_per_px: f64) -> SideFit {
        let o = &self.opts;
        let cloud = &seg.cloud[..];
        let band = self.bend_zone_mm(80f64.to_radians(), mm_per_px);
        let mdir = P3::new(split.angle.cos(), split.angle.sin(), 0.0);
        let (mut fixed, mut free): (Vec<Weighted>, Vec<Weighted>) = cloud
            .iter()
            .copied()
            .zip(seg.weight.iter().copied())
            .filter(|(p, _)| (p.dot(&mdir) - split.offset_mm).abs() > band)
            .partition(|(p, _)| p.dot(&mdir) < split.offset_mm);
        // A steep side's points are denser than the coarse grid, and their
        // windows overlap the more: its standard errors count only the
        // points on the coarse grid.
        let step = o.cloud_step.max(1);
        let mut coarse_n = [0usize; 2];
        for (p, &i) in cloud.iter().zip(&seg.pix) {
            let u = p.dot(&mdir) - split.offset_mm;
            if u.abs() > band && seg.coarse(i, step) {
                coarse_n[usize::from(u >= 0.0)] += 1;
            }
        }
        let mut planes = None;
        for round in 0..3 {
            if fixed.len() < o.min_side_points || free.len() < o.min_side_points {
                planes = None;
                break;
            }
            let (Some(p1), Some(p2)) = par::join(
                || fit_plane(o, &fixed, 11 + round),
                || fit_plane(o, &free, 23 + round),
            ) else {
                break;
            };
            planes = Some((p1, p2));
            let angle = p1.normal.angle(&p2.normal);
            let angle = angle.min(std::f64::consts::PI - angle);
            if round == 2 || angle < o.normals_min_beta_deg.to_radians() {
                break;
            }
            let zone = self.bend_zone_mm(angle, mm_per_px);
            (fixed, free, coarse_n) = reassign(seg, &p1, &p2, step, zone);
        }
        SideFit {
            fixed,
            free,
            coarse_n,
            planes,
        }
    }

    /// (l, α in degrees, β) from the oriented planes, after the checks
    /// that they are flat, explain the tape and resolve the bend; the
    /// failed check's status and reason otherwise. The standard errors are
    /// α's tilt (rad) and β's, with the sides' systematic variance (deg²)
    /// they hold.
    fn checked_bend(
        &self,
        cloud: &[P3],
        split: &Split,
        q: &mut Quality,
        (p1, p2): (&Plane, &Plane),
        (tilt_sd, beta_sd, sys): (f64, f64, f64),
        mm_per_px: f64,
    ) -> Result<(f64, f64, f64), (Status, String)> {
        let o = &self.opts;
        let cross = p1.normal.cross(&p2.normal).norm();
        let beta_rad = cross.atan2(p1.normal.dot(&p2.normal));
        let beta_mag = beta_rad.to_degrees();
        if p1.rms_mm > o.max_rms_mm || p2.rms_mm > o.max_rms_mm {
            let r = format!(
                "the sides are not flat: plane residuals {:.2} and {:.2} mm (at most {} mm)",
                p1.rms_mm, p2.rms_mm, o.max_rms_mm
            );
            return Err((Status::PoorFit, r));
        }
        // The bend zone's points lie on neither plane by the geometry.
        let zone = self.bend_zone_mm(beta_rad, mm_per_px);
        let line = p1.crossing(p2);
        let outside: Vec<&P3> = cloud
            .iter()
            .filter(|p| line.as_ref().is_none_or(|l| Plane::off_line(p, l) > zone))
            .collect();
        let correlated = grid_points_per_window(o.cloud_step);
        let explained = 1.0 - off_plane_share(&outside, p1, p2, correlated);
        if explained < o.min_explained {
            let r = format!(
                "only {:.0}% of the tape lies on either plane (at least {:.0}% expected): a side is not flat, or something else is in view",
                explained * 100.0,
                o.min_explained * 100.0
            );
            return Err((Status::PoorFit, r));
        }
        let bend = fit::bend_from_planes(p1, p2);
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
            return Err((Status::BetaTooSmall, r));
        }
        if beta_sd > o.max_beta_sd_deg {
            let limit = o.max_beta_sd_deg;
            // Where most of the variance is the clamped side's tilt, the
            // operator's remedy is another: the calibration, not the light.
            let r = if 2.0 * sys > beta_sd.powi(2) {
                format!(
                    "β's standard error is {beta_sd:.2}° (at most {limit:.2}°): the clamped side lies {:.2}° out of the supply frame's plane: the depths carry an error their residuals do not show (check the calibration, and that the tape lies flat in the clamp)",
                    q.fixed_tilt_deg.unwrap_or(0.0)
                )
            } else {
                format!(
                    "β's standard error is {beta_sd:.2}° (at most {limit:.2}°): the images are too noisy, blurred or weakly textured for a reliable β"
                )
            };
            return Err((Status::Uncertain, r));
        }
        let (l, alpha) = if beta_mag >= o.normals_min_beta_deg {
            q.direction_from = Some("normals");
            let Some((l, a, _)) = bend else {
                let r = "the planes' crossing does not meet the tape's middle axis".to_string();
                return Err((Status::NoSplit, r));
            };
            (l, a)
        } else {
            q.direction_from = Some("split_line");
            fit::bend_line_from_split(p1, split).ok_or_else(|| {
                let r = "the split line does not cross the middle axis".to_string();
                (Status::NoSplit, r)
            })?
        };
        Ok((l, alpha.to_degrees(), beta))
    }
}

/// The side of a cell (mm) in which the flatness check compares the points
/// with their plane.
const FLAT_CELL_MM: f64 = 4.0;

/// The share of the points (outside the bend zone) that lie in cells of
/// the tape off both planes. Each point is in a cell of the plane it is
/// nearer; a cell is off its plane if its points' median distance from it
/// is more than four of that median's standard errors (from the plane's
/// noise, its points counted as independent only one in `correlated`). A
/// heavy-tailed scatter of single points moves no cell's median; a side
/// that is not flat, or another surface in the cloud, moves whole cells.
fn off_plane_share(points: &[&P3], p1: &Plane, p2: &Plane, correlated: f64) -> f64 {
    use std::collections::HashMap;
    let basis = |p: &Plane| {
        let a = p
            .normal
            .cross(&P3::x())
            .try_normalize(1e-9)
            .unwrap_or_else(P3::y);
        (a, p.normal.cross(&a))
    };
    let bases = [basis(p1), basis(p2)];
    let mut cells: HashMap<(usize, i64, i64), Vec<f64>> = HashMap::new();
    for p in points {
        let (d1, d2) = (p1.distance(p), p2.distance(p));
        let (k, d, plane) = if d1.abs() <= d2.abs() {
            (0, d1, p1)
        } else {
            (1, d2, p2)
        };
        let (a, b) = bases[k];
        let q = *p - plane.point;
        let key = (
            k,
            (q.dot(&a) / FLAT_CELL_MM).floor() as i64,
            (q.dot(&b) / FLAT_CELL_MM).floor() as i64,
        );
        cells.entry(key).or_default().push(d);
    }
    let mut off = 0usize;
    for ((k, _, _), mut d) in cells {
        let n = d.len();
        if n < 4 {
            continue;
        }
        let rms = [p1.rms_mm, p2.rms_mm][k].max(0.02);
        let m = *d.select_nth_unstable_by(n / 2, f64::total_cmp).1;
        let se = 1.2533 * rms * (correlated / n as f64).sqrt();
        if m.abs() > 4.0 * se {
            off += n;
        }
    }
    off as f64 / points.len().max(1) as f64
}

/// Where the saturated pixels in view are a fifth or more of them and the
/// tape's, the reason's addition that says so: a clipped tape has no
/// texture to match.
fn exposure(seg: &Seg) -> String {
    if seg.saturated_share >= 0.2 {
        format!(
            "; {:.0}% of the view about the tape is saturated: if the tape is, lower the exposure or the projector's power",
            seg.saturated_share * 100.0
        )
    } else {
        String::new()
    }
}

/// One side's plane, by the pipeline's fit method.
fn fit_plane(o: &Options, pw: &[Weighted], seed: u64) -> Option<Plane> {
    let (pts, ws): (Vec<P3>, Vec<f64>) = pw.iter().copied().unzip();
    match o.fit {
        FitMethod::LeastSquares => fit::fit_wls(&pts, &ws),
        FitMethod::Robust => fit::fit_robust_weighted(&pts, &ws, o.ransac_threshold_mm, seed),
    }
}

/// The side of the cells whose residuals the standard errors take as one
/// (mm): about a matching window, and the flatness check's cell.
const SE_CELL_MM: f64 = FLAT_CELL_MM;

/// The bending line's direction must be known within this sd (degrees,
/// α's) for β's standard error to count on each side's spread across it.
const LINE_KNOWN_DEG: f64 = 1.0;

/// The standard errors of the planes' tilt about the bending line's
/// direction (rad; α's, before its 1/sin|β|) and of β (degrees).
///
/// β is the normals' angle in the plane across the bending line, so it is
/// pinned down by each side's spread across the line (the tape's length);
/// α by the spread along it (the tape's width). α is the line's angle in
/// the fixed side's plane: a tilt ε of the free side's normal along the line
/// turns the line there by ε/sin|β|, the same tilt of the fixed side's
/// normal by ε·cos β/sin|β| (it tilts the plane α is measured in with the
/// line). Each side's tilt variance (`tilt_variance`, `v1` and `v2`)
/// is the larger of two estimates: the noise's, from its count of points on
/// the coarse grid, of which one in `correlated` is independent, and the
/// cluster-robust one (`fit::tilt_covariance`), which also holds residuals
/// that agree over patches of the side. Where the line's direction is
/// uncertain (`LINE_KNOWN_DEG`; small bends), β takes the narrower spread,
/// and so do both where the planes are too near parallel for a line.
fn standard_errors(
    (p1, p2): (&Plane, &Plane),
    (v1, v2): (&TiltVariance, &TiltVariance),
) -> (f64, f64) {
    let narrow = v1(&p1.axes[0].0) + v2(&p2.axes[0].0);
    let cross = p1.normal.cross(&p2.normal);
    let (tilt_var, beta_var) = match cross.try_normalize(1e-3) {
        Some(d) => {
            let (fixed, free) = (v1(&d), v2(&d));
            // Where the line's direction is uncertain in either side, so is
            // which way across it each side extends.
            let known = (fixed + free).sqrt() / cross.norm() <= LINE_KNOWN_DEG.to_radians();
            let across = v1(&p1.normal.cross(&d)) + v2(&p2.normal.cross(&d));
            let cos = p1.normal.dot(&p2.normal);
            (
                cos * cos * fixed + free,
                if known { across } else { narrow },
            )
        }
        None => (narrow, narrow),
    };
    (tilt_var.sqrt(), beta_var.sqrt().to_degrees())
}

/// A side's tilt variance (rad²) towards an in-plane direction.
type TiltVariance = dyn Fn(&P3) -> f64;

/// A side's tilt variance (rad²) towards an in-plane direction: the larger
/// of the noise's, from its `n` points on the coarse grid of which one in
/// `correlated` is independent, and the cluster-robust one.
fn tilt_variance(
    p: &Plane,
    pts: &[Weighted],
    n: usize,
    correlated: f64,
) -> impl Fn(&P3) -> f64 + use<> {
    let scale = p.rms_mm.powi(2) / (n as f64 / correlated).max(1.0);
    let robust = fit::tilt_covariance(p, pts, SE_CELL_MM);
    let p = *p;
    move |u: &P3| {
        let noise = scale * p.tilt_factor(u);
        let g = nalgebra::Vector2::new(u.dot(&p.axes[0].0), u.dot(&p.axes[1].0));
        robust.map_or(noise, |v| noise.max((g.transpose() * v * g)[0]))
    }
}

/// The fixed side's angle to the clamp's plane (the supply frame's x-y
/// plane, which the clamped tape leaves in) and its standard error from the
/// side's tilt variance `v1`, both in degrees.
fn fixed_tilt(p1: &Plane, v1: &TiltVariance) -> (f64, f64) {
    let towards = p1.normal - P3::z() * p1.normal.z;
    let angle = towards.norm().min(1.0).asin().to_degrees();
    let u = towards.try_normalize(1e-12).unwrap_or(p1.axes[1].0);
    (angle, v1(&u).sqrt().to_degrees())
}

/// The variance (deg²) of a systematic error in each side's tilt, from the
/// clamped side's: that side lies in the supply frame's x-y plane (to the
/// calibration's `allowance_deg`), so its tilt beyond two of its sds and
/// the allowance is an error of the cloud that the residuals do not show
/// (a calibration's warp, a texture's bias that follows the depth). The
/// free side's is taken as large and independent of it: the variance is
/// that of the fixed side's tilt in one direction, twice over for the two
/// sides, so for β the tilt's excess squared. α takes each side's half of
/// it in its tilt variance.
fn systematic_variance(tilt_deg: f64, tilt_sd_deg: f64, allowance_deg: f64) -> f64 {
    (tilt_deg.powi(2) - (2.0 * tilt_sd_deg).powi(2) - allowance_deg.powi(2)).max(0.0)
}

/// The standard errors (α's tilt in rad, β's in degrees) with the sides'
/// systematic variance (`systematic_variance`, deg²) added, at the planes'
/// cos β.
fn with_systematic((tilt_sd, beta_sd): (f64, f64), sys_deg2: f64, cos_beta: f64) -> (f64, f64) {
    let sys_tilt = sys_deg2 * 1f64.to_radians().powi(2) * (1.0 + cos_beta.powi(2)) / 2.0;
    (
        (tilt_sd.powi(2) + sys_tilt).sqrt(),
        (beta_sd.powi(2) + sys_deg2).sqrt(),
    )
}

/// With a clear angle between the sides, each point goes to the plane it
/// lies on; the bend zone about the planes' crossing (`zone_mm`) and the
/// seam (near both) to neither. The sides' points, and their counts on the
/// coarse grid.
fn reassign(
    seg: &Seg,
    p1: &Plane,
    p2: &Plane,
    step: usize,
    zone_mm: f64,
) -> (Vec<Weighted>, Vec<Weighted>, [usize; 2]) {
    let line = p1.crossing(p2);
    let cloud = &seg.cloud[..];
    let noise = p1.rms_mm.max(p2.rms_mm).max(0.05);
    let (mut f1, mut f2) = (Vec::new(), Vec::new());
    let mut coarse_n = [0, 0];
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
        if line
            .as_ref()
            .is_some_and(|l| Plane::off_line(p, l) <= zone_mm)
        {
            return 0u8;
        }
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
                coarse_n[0] += usize::from(seg.coarse(i, step));
            }
            2 => {
                f2.push((*p, wt));
                coarse_n[1] += usize::from(seg.coarse(i, step));
            }
            _ => {}
        }
    }
    (f1, f2, coarse_n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Two sides of 1500 points each about a bending line at x = 60 mm
    /// across the tape, the free one turned by β: the oriented planes fitted
    /// to them (least squares), with their points. A point t mm from the
    /// line is moved along its side's normal by `depth(t, rng)`.
    fn bent_sides(
        beta_deg: f64,
        rng: &mut rand_chacha::ChaCha8Rng,
        depth: &dyn Fn(f64, &mut rand_chacha::ChaCha8Rng) -> f64,
    ) -> ((Plane, Vec<Weighted>), (Plane, Vec<Weighted>)) {
        let (s, c) = beta_deg.to_radians().sin_cos();
        let mut side = |at: &dyn Fn(f64, f64) -> P3, normal: P3| {
            let pts: Vec<Weighted> = (0..1500)
                .map(|_| {
                    let (t, y) = (rng.random_range(5.0..50.0), rng.random_range(-8.0..8.0));
                    (at(t, y) + normal * depth(t, rng), 1.0)
                })
                .collect();
            let (p, w): (Vec<P3>, Vec<f64>) = pts.iter().copied().unzip();
            (fit::fit_wls(&p, &w).unwrap(), pts)
        };
        let (p1, s1) = side(&|t, y| P3::new(60.0 - t, y, 0.0), P3::z());
        let (p2, s2) = side(&|t, y| P3::new(60.0 + t * c, y, t * s), P3::new(-s, 0.0, c));
        let p1 = p1.oriented(&P3::z());
        let p2 = p2.oriented(&p1.normal);
        ((p1, s1), (p2, s2))
    }

    /// The standard errors of `standard_errors` for sides whose points all
    /// count as independent, with the fixed side's tilt variance.
    fn independent_sds(
        (p1, s1): &(Plane, Vec<Weighted>),
        (p2, s2): &(Plane, Vec<Weighted>),
    ) -> ((f64, f64), impl Fn(&P3) -> f64 + use<>) {
        let v1 = tilt_variance(p1, s1, s1.len(), 1.0);
        let v2 = tilt_variance(p2, s2, s2.len(), 1.0);
        (standard_errors((p1, p2), (&v1, &v2)), v1)
    }

    fn plane(normal: P3, point: P3, rms_mm: f64) -> Plane {
        Plane {
            normal: normal.normalize(),
            point,
            rms_mm,
            n: 1000,
            axes: [(P3::x(), 100.0), (P3::y(), 400.0)],
        }
    }

    /// The stated α sd against α's spread over noise draws of two flat
    /// sides with independent noise, at β = 30° and 70°: the fixed side's
    /// tilt counts by cos β, the free side's in full.
    #[test]
    fn the_stated_alpha_sd_is_the_spread_of_alpha() {
        use rand_distr::{Distribution, Normal};
        let noise = Normal::new(0.0, 0.1).unwrap();
        for beta_deg in [30.0_f64, 70.0] {
            let s = beta_deg.to_radians().sin();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(beta_deg as u64);
            let (mut alphas, mut stated) = (Vec::new(), Vec::new());
            for _ in 0..300 {
                let (fixed, free) = bent_sides(beta_deg, &mut rng, &|_, rng| noise.sample(rng));
                let (_, alpha, _) = fit::bend_from_planes(&fixed.0, &free.0).unwrap();
                alphas.push(alpha);
                let ((tilt, _), _) = independent_sds(&fixed, &free);
                stated.push(tilt / s);
            }
            let mean = alphas.iter().sum::<f64>() / alphas.len() as f64;
            let spread = (alphas.iter().map(|a| (a - mean).powi(2)).sum::<f64>()
                / (alphas.len() - 1) as f64)
                .sqrt();
            let stated = stated.iter().sum::<f64>() / stated.len() as f64;
            // 300 draws: the spread is known to about 4 %.
            assert!(
                (stated / spread - 1.0).abs() < 0.12,
                "β {beta_deg}°: stated {stated:.2e} rad, spread {spread:.2e} rad"
            );
        }
    }

    /// A cloud whose depths are biased by a dip along the bending line
    /// (each side tilted towards it by `tilt_deg`, as a texture's bias left
    /// pair 170 of the randomised set's seed 3): the residuals do not show
    /// it, the clamped side's tilt from the supply frame's plane does, and
    /// β's stated sd then holds the error. Without the bias, the sd is the
    /// noise's.
    #[test]
    fn a_tilt_of_the_clamped_side_goes_into_the_stated_sds() {
        use rand_distr::{Distribution, Normal};
        let noise = Normal::new(0.0, 0.1).unwrap();
        let fit = |tilt_deg: f64| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
            let tilt = tilt_deg.to_radians().tan();
            // Lower towards the bending line (t = 0), on both sides.
            let depth =
                |t: f64, rng: &mut rand_chacha::ChaCha8Rng| tilt * (t - 50.0) + noise.sample(rng);
            let (fixed, free) = bent_sides(20.0, &mut rng, &depth);
            let (_, _, beta) = fit::bend_from_planes(&fixed.0, &free.0).unwrap();
            let (sd, v1) = independent_sds(&fixed, &free);
            let (t, t_sd) = fixed_tilt(&fixed.0, &v1);
            let sys = systematic_variance(t, t_sd, 0.1);
            let (_, stated) = with_systematic(sd, sys, fixed.0.normal.dot(&free.0.normal));
            ((beta.to_degrees() - 20.0).abs(), sd.1, stated)
        };
        let (error, noise_sd, stated) = fit(0.5);
        assert!(
            error > 4.0 * noise_sd,
            "the bias is {error:.3}°, {noise_sd:.3}° the noise's sd"
        );
        // The dip tilts the sides opposite ways, the worst case for a rule
        // that takes the free side's error as independent of the clamped
        // side's: β is off by twice the tilt, about two of the stated sds.
        assert!(
            error < 2.2 * stated,
            "β {error:.3}° off, stated sd {stated:.3}°"
        );
        let (error, noise_sd, stated) = fit(0.0);
        assert!(
            error < 3.0 * noise_sd && stated == noise_sd,
            "{error:.3} {noise_sd:.3} {stated:.3}"
        );
    }

    #[test]
    fn scattered_outliers_are_no_poor_fit_but_a_bump_is() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let fixed = plane(P3::z(), P3::new(30.0, 0.0, 0.0), 0.2);
        let free = plane(P3::new(-0.5, 0.0, 1.0), P3::new(90.0, 0.0, 15.0), 0.2);
        let on = |p: &Plane, x: f64, y: f64| {
            // The point of the plane above (x, y).
            let z = p.point.z
                - (p.normal.x * (x - p.point.x) + p.normal.y * (y - p.point.y)) / p.normal.z;
            P3::new(x, y, z)
        };
        let mut points = Vec::new();
        for k in 0..4000 {
            let (x, y) = (rng.random_range(0.0..55.0), rng.random_range(-15.0..15.0));
            let mut p = on(&fixed, x, y);
            p.z += 0.2 * (rng.random::<f64>() - 0.5) * 3.4;
            // One point in eight far off, anywhere: a heavy tail.
            if k % 8 == 0 {
                p.z += rng.random_range(-3.0..3.0);
            }
            points.push(p);
        }
        for _ in 0..3000 {
            let (x, y) = (rng.random_range(65.0..110.0), rng.random_range(-15.0..15.0));
            let mut p = on(&free, x, y);
            p.z += 0.2 * (rng.random::<f64>() - 0.5) * 3.4;
            points.push(p);
        }
        let refs: Vec<&P3> = points.iter().collect();
        let scattered = off_plane_share(&refs, &fixed, &free, 9.0);
        assert!(scattered < 0.05, "scattered outliers: {scattered}");
        // A 12 mm stretch of the fixed side 1 mm off its plane: the side is
        // not flat there.
        let bumped: Vec<P3> = points
            .iter()
            .map(|p| {
                let mut p = *p;
                if (20.0..32.0).contains(&p.x) {
                    p.z += 1.0;
                }
                p
            })
            .collect();
        let refs: Vec<&P3> = bumped.iter().collect();
        let bump = off_plane_share(&refs, &fixed, &free, 9.0);
        assert!(bump > 0.1, "a bump: {bump}");
    }
}
