//! The geometry half of the measurement, pure Rust on nalgebra: plane fits
//! (least squares and RANSAC with a least-squares refinement), the split of a
//! tape's point cloud into its two sides (the paper's iterative split, taken
//! over split lines of every direction, with the smallest normalised error),
//! and (l, α, β) from the two planes exactly as docs/geometry.md defines
//! them. Every input here is in the supply frame, in mm.

use nalgebra::{Matrix2, Matrix3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::par;

pub type P3 = Vector3<f64>;

/// A fitted plane: unit normal, a point on it (the centroid of its points),
/// its points' RMS distance and how many points it was fitted to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: P3,
    pub point: P3,
    pub rms_mm: f64,
    pub n: usize,
    /// The points' in-plane principal directions (unit) with their
    /// variances (mm²), narrower first: a tilt of the normal towards a
    /// direction is pinned down by the spread along it.
    pub axes: [(P3, f64); 2],
}

impl Plane {
    pub fn distance(&self, p: &P3) -> f64 {
        (p - self.point).dot(&self.normal)
    }
    /// The line where this plane crosses another: a point on it and its
    /// unit direction (none for parallel planes).
    pub fn crossing(&self, other: &Plane) -> Option<(P3, P3)> {
        let dir = self.normal.cross(&other.normal).try_normalize(1e-9)?;
        // The point of both planes nearest the midpoint of their points.
        let a = Matrix3::from_rows(&[
            self.normal.transpose(),
            other.normal.transpose(),
            dir.transpose(),
        ]);
        let mid = (self.point + other.point) / 2.0;
        let b = P3::new(
            self.normal.dot(&self.point),
            other.normal.dot(&other.point),
            dir.dot(&mid),
        );
        Some((a.try_inverse()? * b, dir))
    }

    /// A point's distance from the line where this plane crosses another
    /// (`crossing`'s point and unit direction).
    pub fn off_line(p: &P3, (at, dir): &(P3, P3)) -> f64 {
        let r = p - at;
        (r - dir * r.dot(dir)).norm()
    }

    /// The variance of the normal's tilt towards the in-plane unit direction
    /// `u` (rad²) per unit of the points' noise variance over their count:
    /// the least-squares plane's tilt covariance is σ²/n times the inverse
    /// of the points' in-plane covariance.
    pub fn tilt_factor(&self, u: &P3) -> f64 {
        self.axes
            .iter()
            .map(|(a, var)| a.dot(u).powi(2) / var.max(1e-12))
            .sum()
    }

    /// The same plane with its normal turned to point along `towards`.
    pub fn oriented(mut self, towards: &P3) -> Plane {
        if self.normal.dot(towards) < 0.0 {
            self.normal = -self.normal;
        }
        self
    }
}

/// Sums of the points and their products: planes of any union of groups in
/// O(1) (the split search's prefix sums). Coordinates are taken relative to a
/// fixed origin for numerical headroom.
#[derive(Debug, Clone, Copy, Default)]
pub struct Moments {
    /// The points' count and the sum of their weights.
    k: usize,
    n: f64,
    s: [f64; 3],
    ss: [f64; 6],
}

impl Moments {
    pub fn add(&mut self, p: &P3) {
        self.add_weighted(p, 1.0);
    }
    pub fn add_weighted(&mut self, p: &P3, w: f64) {
        self.k += 1;
        self.n += w;
        for i in 0..3 {
            self.s[i] += w * p[i];
        }
        self.ss[0] += w * p.x * p.x;
        self.ss[1] += w * p.x * p.y;
        self.ss[2] += w * p.x * p.z;
        self.ss[3] += w * p.y * p.y;
        self.ss[4] += w * p.y * p.z;
        self.ss[5] += w * p.z * p.z;
    }
    pub fn plus(&self, o: &Moments) -> Moments {
        let mut r = *self;
        r.k += o.k;
        r.n += o.n;
        for i in 0..3 {
            r.s[i] += o.s[i];
        }
        for i in 0..6 {
            r.ss[i] += o.ss[i];
        }
        r
    }
    pub fn minus(&self, o: &Moments) -> Moments {
        let mut r = *self;
        r.k -= o.k;
        r.n -= o.n;
        for i in 0..3 {
            r.s[i] -= o.s[i];
        }
        for i in 0..6 {
            r.ss[i] -= o.ss[i];
        }
        r
    }
    pub fn count(&self) -> usize {
        self.k
    }
    /// The (weighted) least-squares plane and its (weighted) sum of squared
    /// distances.
    pub fn plane(&self) -> Option<(Plane, f64)> {
        if self.k < 3 || self.n <= 0.0 {
            return None;
        }
        let n = self.n;
        let c = P3::new(self.s[0] / n, self.s[1] / n, self.s[2] / n);
        let ss = &self.ss;
        let cov = Matrix3::new(
            ss[0] / n - c.x * c.x,
            ss[1] / n - c.x * c.y,
            ss[2] / n - c.x * c.z,
            ss[1] / n - c.x * c.y,
            ss[3] / n - c.y * c.y,
            ss[4] / n - c.y * c.z,
            ss[2] / n - c.x * c.z,
            ss[4] / n - c.y * c.z,
            ss[5] / n - c.z * c.z,
        );
        let eig = SymmetricEigen::new(cov);
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let lmin = eig.eigenvalues[idx[0]].max(0.0);
        let lmid = eig.eigenvalues[idx[1]].max(0.0);
        let lmax = eig.eigenvalues[idx[2]].max(0.0);
        let normal = eig.eigenvectors.column(idx[0]).into_owned().normalize();
        let axis = |i: usize| eig.eigenvectors.column(idx[i]).into_owned().normalize();
        if !normal.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some((
            Plane {
                normal,
                point: c,
                rms_mm: lmin.sqrt(),
                n: self.count(),
                axes: [(axis(1), lmid), (axis(2), lmax)],
            },
            lmin * n,
        ))
    }
}

/// The weighted least-squares plane of `points`: a point's weight is the
/// inverse of its error's variance, up to a common factor. Its `rms_mm` is
/// the weighted RMS distance.
pub fn fit_wls(points: &[P3], weights: &[f64]) -> Option<Plane> {
    let mut m = Moments::default();
    for (p, &w) in points.iter().zip(weights) {
        m.add_weighted(p, w);
    }
    m.plane().map(|(p, _)| p)
}

/// A robust plane: RANSAC on three-point samples (scored on at most 4000
/// points), then least squares on the inliers, twice.
pub fn fit_robust(points: &[P3], threshold_mm: f64, seed: u64) -> Option<Plane> {
    fit_robust_weighted(points, &vec![1.0; points.len()], threshold_mm, seed)
}

/// `fit_robust` with the inliers' least squares weighted (`fit_wls`).
pub fn fit_robust_weighted(
    points: &[P3],
    weights: &[f64],
    threshold_mm: f64,
    seed: u64,
) -> Option<Plane> {
    if points.len() < 10 {
        return fit_wls(points, weights);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let stride = (points.len() / 4000).max(1);
    let probe: Vec<&P3> = points.iter().step_by(stride).collect();
    let mut best: Option<(usize, P3, P3)> = None;
    for _ in 0..150 {
        let a = points[rng.random_range(0..points.len())];
        let b = points[rng.random_range(0..points.len())];
        let c = points[rng.random_range(0..points.len())];
        let n = (b - a).cross(&(c - a));
        let norm = n.norm();
        if norm < 1e-6 {
            continue;
        }
        let n = n / norm;
        let count = probe
            .iter()
            .filter(|p| (**p - a).dot(&n).abs() < threshold_mm)
            .count();
        if best.as_ref().is_none_or(|(k, _, _)| count > *k) {
            best = Some((count, n, a));
        }
    }
    let (_, mut normal, mut point) = best?;
    let mut plane = None;
    // The consensus threshold only finds the plane. The inliers are then
    // the points within three of the cloud's own noise sd of it (from the
    // residuals' median, which the outliers barely move), so that a noisy
    // pair keeps its true points and a clean one drops the near outliers.
    let mut inlier_mm = threshold_mm;
    for _ in 0..3 {
        let mut m = Moments::default();
        for (p, &w) in points.iter().zip(weights) {
            if (p - point).dot(&normal).abs() < inlier_mm {
                m.add_weighted(p, w);
            }
        }
        let Some((p, _)) = m.plane() else { break };
        normal = p.normal;
        point = p.point;
        plane = Some(p);
        let mut r: Vec<f64> = probe
            .iter()
            .map(|q| (**q - point).dot(&normal).abs())
            .collect();
        let k = r.len() / 2;
        let sd = 1.4826 * *r.select_nth_unstable_by(k, f64::total_cmp).1;
        inlier_mm = (3.0 * sd).clamp(MIN_INLIER_MM, 1.5 * threshold_mm);
    }
    plane
}

/// The covariance (rad²) of a plane's tilt towards its in-plane axes
/// (`Plane::axes`), from its points' residuals summed over square cells of
/// `cell_mm` (a cluster-robust, sandwich estimate of the weighted least
/// squares). Residuals that share a cell's sign (the matching windows'
/// overlap, a texture's or a highlight's bias over a patch, a warp of the
/// cloud) count as one, so the estimate holds what the points' own scatter,
/// taken as independent, would not, as long as they agree over less than
/// a cell (neighbouring cells' residuals are taken as independent). Points
/// beyond three of the plane's RMS are left out, as the robust fit leaves
/// them. `None` with fewer than 8 cells.
pub fn tilt_covariance(plane: &Plane, points: &[(P3, f64)], cell_mm: f64) -> Option<Matrix2<f64>> {
    use std::collections::HashMap;
    let band = (3.0 * plane.rms_mm).max(MIN_INLIER_MM);
    let (a1, a2) = (plane.axes[0].0, plane.axes[1].0);
    let mut bread = Matrix3::<f64>::zeros();
    let mut cells: HashMap<(i64, i64), Vector3<f64>> = HashMap::new();
    for (p, w) in points {
        let q = p - plane.point;
        let r = q.dot(&plane.normal);
        if r.abs() > band {
            continue;
        }
        let x = Vector3::new(1.0, q.dot(&a1), q.dot(&a2));
        bread += *w * x * x.transpose();
        let key = (
            (x[1] / cell_mm).floor() as i64,
            (x[2] / cell_mm).floor() as i64,
        );
        *cells.entry(key).or_insert_with(Vector3::zeros) += *w * r * x;
    }
    let g = cells.len();
    if g < 8 {
        return None;
    }
    let meat: Matrix3<f64> = cells.values().map(|s| s * s.transpose()).sum();
    let inv = bread.try_inverse()?;
    let v = inv * meat * inv * (g as f64 / (g - 1) as f64);
    Some(v.fixed_view::<2, 2>(1, 1).into_owned())
}

/// The narrowest inlier band (mm): below it, the 8-bit images' depth
/// quantisation, not the noise, sets the residuals.
const MIN_INLIER_MM: f64 = 0.1;

/// (split position mm, normalised error mm²) pairs.
pub type Curve = Vec<(f64, f64)>;

/// The best split line of a cloud: direction, offset and the error curve.
#[derive(Debug, Clone)]
pub struct Split {
    /// Angle of the split line's normal m = (cos a, sin a, 0) in the supply
    /// frame, rad: the line is {p : p·m = offset}.
    pub angle: f64,
    pub offset_mm: f64,
    /// Normalised error (mean squared plane distance of both sides, mm²) of
    /// the best split over the offsets, for the chosen angle: the paper's
    /// Fig. 8.
    pub curve: Vec<(f64, f64)>,
    pub error: f64,
    /// The normalised error of one plane through all points.
    pub single_error: f64,
}

/// Searches split lines over directions within ±`max_angle` and offsets in
/// `bin_mm` steps, each side keeping at least `min_side` points.
pub fn find_split(points: &[P3], max_angle: f64, bin_mm: f64, min_side: usize) -> Option<Split> {
    if points.len() < 2 * min_side {
        return None;
    }
    let origin = points.iter().sum::<P3>() / points.len() as f64;
    let local: Vec<P3> = points.iter().map(|p| p - origin).collect();
    let mut all = Moments::default();
    for p in &local {
        all.add(p);
    }
    let (_, sse_all) = all.plane()?;
    let total = points.len() as f64;
    let search = SplitSearch {
        local,
        all,
        origin,
        total,
        bin_mm,
        min_side,
    };
    // The directions are independent: searched at once, then taken in
    // order (the first of equal errors wins).
    let errors = |angles: &[f64]| par::map(angles, |&a| search.eval(a, false).map(|(e, _, _)| e));
    let coarse = 5f64.to_radians();
    let steps = (max_angle / coarse).round() as i32;
    let angles: Vec<f64> = (-steps..=steps).map(|k| k as f64 * coarse).collect();
    let mut best: Option<(f64, f64)> = None; // (error, angle)
    for (&a, e) in angles.iter().zip(errors(&angles)) {
        if let Some(e) = e
            && best.is_none_or(|(be, _)| e < be)
        {
            best = Some((e, a));
        }
    }
    let (_, a0) = best?;
    let fine = 0.5f64.to_radians();
    let angles: Vec<f64> = (-5..=5).map(|k| a0 + k as f64 * fine).collect();
    let mut best_fine = (f64::INFINITY, a0);
    for (&a, e) in angles.iter().zip(errors(&angles)) {
        if let Some(e) = e
            && e < best_fine.0
        {
            best_fine = (e, a);
        }
    }
    let angle = best_fine.1;
    let (error, offset_mm, curve) = search.eval(angle, true)?;
    Some(Split {
        angle,
        offset_mm,
        curve,
        error,
        single_error: sse_all / total,
    })
}

/// The split search's cloud, centred on its mean, with its moments.
struct SplitSearch {
    local: Vec<P3>,
    all: Moments,
    origin: P3,
    total: f64,
    bin_mm: f64,
    min_side: usize,
}

impl SplitSearch {
    /// The best split along the direction at `angle`: its normalised
    /// error, its offset and (if `keep_curve`) the error curve.
    fn eval(&self, angle: f64, keep_curve: bool) -> Option<(f64, f64, Curve)> {
        let m = P3::new(angle.cos(), angle.sin(), 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &self.local {
            let u = p.dot(&m);
            lo = lo.min(u);
            hi = hi.max(u);
        }
        let bins = (((hi - lo) / self.bin_mm).ceil() as usize).max(1);
        let mut hist = vec![Moments::default(); bins];
        for p in &self.local {
            let i = (((p.dot(&m) - lo) / self.bin_mm) as usize).min(bins - 1);
            hist[i].add(p);
        }
        let mut prefix = Moments::default();
        let mut best: Option<(f64, f64)> = None;
        let mut curve = Vec::new();
        for (i, h) in hist.iter().enumerate().take(bins - 1) {
            prefix = prefix.plus(h);
            let suffix = self.all.minus(&prefix);
            if prefix.count() < self.min_side || suffix.count() < self.min_side {
                continue;
            }
            let (Some((_, a)), Some((_, b))) = (prefix.plane(), suffix.plane()) else {
                continue;
            };
            let e = (a + b) / self.total;
            let at = lo + (i + 1) as f64 * self.bin_mm + self.origin.dot(&m);
            if keep_curve {
                curve.push((at, e));
            }
            if best.is_none_or(|(be, _)| e < be) {
                best = Some((e, at));
            }
        }
        best.map(|(e, at)| (e, at, curve))
    }
}

/// (l, α, β) from the fixed side's and the free side's planes, per
/// docs/geometry.md. `None` where the planes are (numerically) parallel.
pub fn bend_from_planes(fixed: &Plane, free: &Plane) -> Option<(f64, f64, f64)> {
    let z = P3::z();
    let x = P3::x();
    let n1 = fixed.normal * fixed.normal.dot(&z).signum();
    let n2 = free.normal * free.normal.dot(&n1).signum();
    let xp = (x - n1 * x.dot(&n1)).try_normalize(1e-9)?;
    let yp = n1.cross(&xp);
    let c = n1.cross(&n2);
    let mut d = c.try_normalize(1e-12)?;
    if d.dot(&yp) < 0.0 {
        d = -d;
    }
    let beta = (-c.dot(&d)).atan2(n1.dot(&n2));
    let alpha = (-d.dot(&xp)).atan2(d.dot(&yp));
    let l = l_on_axis(fixed, &n1, &xp, free.point, &n2)?;
    Some((l, alpha, beta))
}

/// Where the line {p in the fixed plane : p·n = n·q} crosses the middle axis
/// (the supply origin projected onto the fixed plane, along x'), measured
/// along x'.
fn l_on_axis(fixed: &Plane, n1: &P3, xp: &P3, q: P3, n: &P3) -> Option<f64> {
    let o = -n1 * (-fixed.point).dot(n1);
    let den = n.dot(xp);
    if den.abs() < 1e-9 {
        return None;
    }
    Some((q - o).dot(n) / den)
}

/// (l, α) from a split line {p·m = offset} instead of the planes' crossing:
/// for small |β|, where the normals cannot carry the bending line's direction.
pub fn bend_line_from_split(fixed: &Plane, split: &Split) -> Option<(f64, f64)> {
    let z = P3::z();
    let n1 = fixed.normal * fixed.normal.dot(&z).signum();
    let xp = (P3::x() - n1 * n1.x).try_normalize(1e-9)?;
    let yp = n1.cross(&xp);
    let m = P3::new(split.angle.cos(), split.angle.sin(), 0.0);
    // The line's direction in the fixed plane: normal to m and to n1.
    let mut d = n1.cross(&m).try_normalize(1e-9)?;
    if d.dot(&yp) < 0.0 {
        d = -d;
    }
    let alpha = (-d.dot(&xp)).atan2(d.dot(&yp));
    let q = m * split.offset_mm;
    let l = l_on_axis(fixed, &n1, &xp, q, &m)?;
    Some((l, alpha))
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::kinematics;

    #[test]
    fn the_robust_plane_keeps_the_points_within_the_clouds_own_noise() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // A plane z = 0.1 x with noise sd `sd`, and a tenth of the points
        // `off` mm beside it: a nearby surface's.
        let cloud = |sd: f64, off: f64, rng: &mut rand_chacha::ChaCha8Rng| -> Vec<P3> {
            (0..3000)
                .map(|i| {
                    let (x, y) = (rng.random_range(0.0..50.0), rng.random_range(-15.0..15.0));
                    let noise: f64 = sd
                        * (rng.random::<f64>() + rng.random::<f64>() + rng.random::<f64>() - 1.5)
                        * 2.0;
                    let z = 0.1 * x + noise + if i % 10 == 0 { off } else { 0.0 };
                    P3::new(x, y, z)
                })
                .collect()
        };
        let tilt = |p: &Plane| (p.normal.x / p.normal.z).abs();
        // A clean cloud: the points 0.5 mm off are left out, where a fixed
        // 0.8 mm band kept them and tilted the plane towards them.
        let clean = cloud(0.03, 0.5, &mut rng);
        let w = vec![1.0; clean.len()];
        let p = fit_robust_weighted(&clean, &w, 0.8, 1).unwrap();
        assert!((tilt(&p) - 0.1).abs() < 2e-4, "tilt {}", tilt(&p));
        assert!(p.rms_mm < 0.06, "rms {}", p.rms_mm);
        // A noisy cloud keeps its true points: its rms is the noise's.
        let noisy = cloud(0.4, 0.0, &mut rng);
        let p = fit_robust_weighted(&noisy, &w, 0.8, 1).unwrap();
        assert!(p.rms_mm > 0.3, "rms {}", p.rms_mm);
    }

    fn bent_cloud(l: f64, alpha_deg: f64, beta_deg: f64, noise: f64) -> Vec<P3> {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let bend = kinematics::Bend {
            l_mm: l,
            alpha_deg,
            beta_deg,
        };
        let mut out = Vec::new();
        for i in 0..240 {
            for j in 0..30 {
                let p = nalgebra::Point3::new(i as f64 * 0.5, j as f64 - 14.5, 0.0);
                let e: f64 = rng.random_range(-1.0..1.0);
                out.push(bend.apply(&p).coords + P3::new(0.0, 0.0, noise * e));
            }
        }
        out
    }

    #[test]
    fn planes_give_the_bend_back() {
        for &(l, a, b) in &[
            (60.0, 0.0, 45.0),
            (60.0, 20.0, -60.0),
            (50.0, -30.0, 80.0),
            (70.0, 10.0, -20.0),
        ] {
            let pts = bent_cloud(l, a, b, 0.05);
            let split = find_split(&pts, 45f64.to_radians(), 1.0, 100).unwrap();
            let m = P3::new(split.angle.cos(), split.angle.sin(), 0.0);
            let (fixed, free): (Vec<P3>, Vec<P3>) = pts
                .iter()
                .filter(|p| (p.dot(&m) - split.offset_mm).abs() > 3.0)
                .partition(|p| p.dot(&m) < split.offset_mm);
            let p1 = fit_robust(&fixed, 0.3, 1).unwrap();
            let p2 = fit_robust(&free, 0.3, 2).unwrap();
            let (lm, am, bm) = bend_from_planes(&p1, &p2).unwrap();
            assert!(
                (bm.to_degrees() - b).abs() < 0.2,
                "{b}: {}",
                bm.to_degrees()
            );
            assert!(
                (am.to_degrees() - a).abs() < 0.3,
                "{a}: {}",
                am.to_degrees()
            );
            assert!((lm - l).abs() < 0.5, "{l}: {lm}");
            assert!((split.angle.to_degrees() - a).abs() < 3.0);
        }
    }

    #[test]
    fn a_flat_tape_has_no_split_to_speak_of() {
        let pts = bent_cloud(60.0, 0.0, 0.0, 0.05);
        let split = find_split(&pts, 45f64.to_radians(), 1.0, 100).unwrap();
        assert!(split.error > 0.5 * split.single_error);
    }

    /// A 60 × 30 mm patch z = 0.05 x with noise: independent per point
    /// (sd `sd`), plus, where `patch` > 0, an offset of that sd shared by
    /// each 2 mm square (a bias that agrees over a patch of the side).
    fn patch_cloud(sd: f64, patch: f64, rng: &mut ChaCha8Rng) -> Vec<(P3, f64)> {
        let offsets: Vec<f64> = (0..450).map(|_| patch * normal(rng)).collect();
        let mut out = Vec::new();
        for i in 0..120 {
            for j in 0..60 {
                let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
                let cell = (x / 2.0) as usize * 15 + (y / 2.0) as usize;
                let z = 0.05 * x + sd * normal(rng) + offsets[cell];
                out.push((P3::new(x, y, z), 1.0));
            }
        }
        out
    }

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        rng.sample::<f64, _>(rand_distr::StandardNormal)
    }

    #[test]
    fn the_tilts_stated_sds_are_the_ones_repeated_fits_show() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (ux, uy) = (P3::x(), P3::y());
        let slope = |p: &Plane, u: &P3| -p.normal.dot(u) / p.normal.z;
        for patch in [0.0, 0.05] {
            let (mut sx, mut sy) = (Vec::new(), Vec::new());
            let mut stated = Vec::new();
            for _ in 0..200 {
                let pts = patch_cloud(0.1, patch, &mut rng);
                let (xyz, w): (Vec<P3>, Vec<f64>) = pts.iter().copied().unzip();
                let p = fit_wls(&xyz, &w).unwrap();
                sx.push(slope(&p, &ux));
                sy.push(slope(&p, &uy));
                let v = tilt_covariance(&p, &pts, 4.0).unwrap();
                let along = |u: &P3| {
                    let g = nalgebra::Vector2::new(u.dot(&p.axes[0].0), u.dot(&p.axes[1].0));
                    (g.transpose() * v * g)[0].sqrt()
                };
                let naive =
                    |u: &P3| (p.rms_mm.powi(2) / pts.len() as f64 * p.tilt_factor(u)).sqrt();
                stated.push([along(&ux), along(&uy), naive(&ux), naive(&uy)]);
            }
            let sd = |v: &[f64]| {
                let m = v.iter().sum::<f64>() / v.len() as f64;
                (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
            };
            let mean = |k: usize| stated.iter().map(|s| s[k]).sum::<f64>() / stated.len() as f64;
            let (true_x, true_y) = (sd(&sx), sd(&sy));
            // The long direction pins the tilt down twice as well.
            assert!(true_x < 0.6 * true_y, "{true_x} {true_y}");
            for (k, truth) in [(0, true_x), (1, true_y)] {
                let r = mean(k) / truth;
                assert!(
                    (0.8..1.25).contains(&r),
                    "patch {patch}, axis {k}: cluster-robust/true {r}"
                );
            }
            let naive_ratio = mean(3) / true_y;
            if patch == 0.0 {
                assert!(
                    (0.85..1.2).contains(&naive_ratio),
                    "independent: naive/true {naive_ratio}"
                );
            } else {
                assert!(naive_ratio < 0.6, "patches: naive/true {naive_ratio}");
            }
        }
    }
}
