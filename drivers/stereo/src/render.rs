//! The simulated stereo camera: a pure-Rust ray caster that renders what the
//! cell's camera would see of a bent specimen, from its own camera model
//! (pinhole with OpenCV's distortion model, two toed-in cameras 500 mm below
//! the tape). The scene is the two flat sides of the tape bent per
//! docs/geometry.md (engine's `kinematics::Bend`), black, lit by a
//! speckle projector beside the cameras; the supply unit (a grey block behind
//! the clamp edge) and a grey background far behind. Images get sensor noise
//! (`render_mean` averages several grabs of one still specimen).
//! The rig's calibration is exactly what a calibration of these cameras
//! should find, in the docs/geometry.md file format. Checkerboards are rendered
//! for testing `planrun camera calibrate`.

use super::calib::Calibration;
use super::fit::P3;
use super::par;
use engine::kinematics::Bend;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// An 8-bit grey image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

/// One camera: intrinsics, OpenCV distortion (k1, k2, p1, p2, k3) and its pose
/// (camera frame → supply frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
    pub width: u32,
    pub height: u32,
    pub pose: Isometry3<f64>,
}

impl Camera {
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The pixel a supply-frame point images to (with distortion), if it is
    /// in front of the camera.
    pub fn project(&self, p: &P3) -> Option<(f64, f64)> {
        let q = self.pose.inverse_transform_point(&Point3::from(*p));
        if q.z <= 1e-6 {
            return None;
        }
        let (xd, yd) = self.distort(q.x / q.z, q.y / q.z);
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// The unit ray (in the supply frame) through a pixel position.
    pub(crate) fn ray(&self, u: f64, v: f64) -> P3 {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        // Invert the distortion by fixed-point iteration, as cv::undistortPoints.
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let (dx, dy) = self.distort(x, y);
            x += xd - dx;
            y += yd - dy;
            if (xd - dx).abs() + (yd - dy).abs() < 1e-12 {
                break;
            }
        }
        (self.pose.rotation * P3::new(x, y, 1.0)).normalize()
    }

    pub(crate) fn center(&self) -> P3 {
        self.pose.translation.vector
    }

    /// A camera at `center` looking at `target`, its image x-axis along the
    /// supply frame's y (the baseline runs across the tape).
    pub fn looking_at(
        center: P3,
        target: P3,
        k: [f64; 4],
        dist: [f64; 5],
        size: (u32, u32),
    ) -> Camera {
        let z = (target - center).normalize();
        let hint = P3::y();
        let x = (hint - z * hint.dot(&z)).normalize();
        let y = z.cross(&x);
        let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
        Camera {
            fx: k[0],
            fy: k[1],
            cx: k[2],
            cy: k[3],
            dist,
            width: size.0,
            height: size.1,
            pose: Isometry3::from_parts(
                Translation3::from(center),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
        }
    }
}

/// The stereo rig with its speckle projector.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    pub left: Camera,
    pub right: Camera,
    /// Projector frame → supply frame; it projects along its +z.
    pub projector: Isometry3<f64>,
    /// Speckle cell size in the projector's normalised image coordinates.
    pub speckle_cell: f64,
}

impl Rig {
    /// The simulated cell's camera: 1280x720, f = 1100 px, 50 mm baseline
    /// across the tape, 500 mm below it, looking at x = 70 mm, with mild
    /// barrel distortion and slightly different cameras.
    pub fn standard() -> Rig {
        let size = (1280, 720);
        let left = Camera::looking_at(
            P3::new(70.0, -25.0, -500.0),
            P3::new(70.0, 0.0, 0.0),
            [1100.0, 1100.0, 643.2, 357.9],
            [-0.12, 0.09, 0.0004, -0.0003, 0.0],
            size,
        );
        let right = Camera::looking_at(
            P3::new(70.4, 25.0, -500.3),
            P3::new(71.5, 0.3, 0.0),
            [1104.0, 1103.0, 636.8, 362.4],
            [-0.11, 0.08, -0.0002, 0.0005, 0.0],
            size,
        );
        Rig {
            left,
            right,
            projector: Isometry3::from_parts(
                Translation3::new(70.0, 0.0, -520.0),
                UnitQuaternion::identity(),
            ),
            speckle_cell: 1.1 / 520.0,
        }
    }

    /// The calibration these cameras have, as a calibration file states it.
    pub fn calibration(&self) -> Calibration {
        let rel = self.right.pose.inverse() * self.left.pose;
        Calibration {
            image_width: self.left.width,
            image_height: self.left.height,
            k1: self.left.k(),
            d1: self.left.dist.to_vec(),
            k2: self.right.k(),
            d2: self.right.dist.to_vec(),
            r: rel.rotation.to_rotation_matrix().into_inner(),
            t: rel.translation.vector,
            t_supply_cam1: self.left.pose.to_homogeneous(),
            reprojection_error_px: None,
        }
    }
}

/// A specimen as the camera sees it: one bend of a straight tape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specimen {
    pub bend: Bend,
    /// The tape's length from the clamp edge, mm.
    pub length_mm: f64,
    pub width_mm: f64,
}

/// Image conditions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditions {
    /// Sensor noise, grey levels (sd).
    pub noise_sd: f64,
    /// Reflectance of the black tape, of the supply unit, of the background.
    pub tape_albedo: f64,
    pub supply_albedo: f64,
    pub background_albedo: f64,
    /// Light other than the projector's, as a fraction of the projector's.
    pub ambient: f64,
    /// Exposure: set for the black tape, so brighter things saturate.
    pub exposure: f64,
}

impl Default for Conditions {
    fn default() -> Self {
        Conditions {
            noise_sd: 2.0,
            tape_albedo: 0.22,
            supply_albedo: 0.65,
            background_albedo: 0.9,
            ambient: 0.12,
            exposure: 2.5,
        }
    }
}

fn hash(i: i64, j: i64, seed: u64) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// The projected pattern: smooth value noise, contrast-stretched into dots.
fn speckle(u: f64, v: f64) -> f64 {
    let (i, j) = (u.floor(), v.floor());
    let (fu, fv) = (u - i, v - j);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (su, sv) = (s(fu), s(fv));
    let (i, j) = (i as i64, j as i64);
    let a = hash(i, j, 7) * (1.0 - su) + hash(i + 1, j, 7) * su;
    let b = hash(i, j + 1, 7) * (1.0 - su) + hash(i + 1, j + 1, 7) * su;
    let n = a * (1.0 - sv) + b * sv;
    ((n - 0.5) * 1.8 + 0.5).clamp(0.0, 1.0)
}

/// The supply unit's block: behind the clamp edge, around the tape.
const SUPPLY_MIN: [f64; 3] = [-90.0, -50.0, -25.0];
const SUPPLY_MAX: [f64; 3] = [0.0, 50.0, 25.0];
const BACKGROUND_Z: f64 = 200.0;

fn hit_box(o: &P3, d: &P3) -> Option<(f64, P3)> {
    let (mut t0, mut t1) = (1e-6, f64::INFINITY);
    let mut normal = P3::zeros();
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k] < SUPPLY_MIN[k] || o[k] > SUPPLY_MAX[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((SUPPLY_MIN[k] - o[k]) / d[k], (SUPPLY_MAX[k] - o[k]) / d[k]);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        if near > t0 {
            t0 = near;
            normal = P3::zeros();
            normal[k] = 1.0;
        }
        t1 = t1.min(far);
    }
    (t0 <= t1 && t0 > 1e-6).then_some((t0, normal))
}

/// A specimen's geometry, computed once per image.
pub(crate) struct Scene {
    c: P3,
    m: P3,
    n2: P3,
    /// The free side's rotation, inverted: bent points back to the flat tape.
    unbend: UnitQuaternion<f64>,
    length_mm: f64,
    half_width_mm: f64,
}

impl Scene {
    pub(crate) fn new(s: &Specimen) -> Scene {
        let b = &s.bend;
        Scene {
            c: b.line_point().coords,
            m: b.free_direction(),
            n2: b.free_normal(),
            unbend: b.rotation(b.beta_deg.to_radians()).inverse(),
            length_mm: s.length_mm,
            half_width_mm: s.width_mm / 2.0,
        }
    }
}

/// What a ray meets first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Surface {
    FixedSide,
    FreeSide,
    Supply,
    Background,
}

/// The nearest surface along a ray: distance, albedo, unit normal, which.
fn trace(s: &Scene, c: &Conditions, o: &P3, d: &P3) -> Option<(f64, f64, P3, Surface)> {
    let (cpt, m) = (s.c, s.m);
    let on_tape = |p: &P3| p.x >= 0.0 && p.x <= s.length_mm && p.y.abs() <= s.half_width_mm;
    let mut best: Option<(f64, f64, P3, Surface)> = None;
    let mut take = |t: f64, albedo: f64, n: P3, what: Surface| {
        if t > 1e-6 && best.is_none_or(|(bt, ..)| t < bt) {
            best = Some((t, albedo, n, what));
        }
    };
    if d.z.abs() > 1e-12 {
        let t = -o.z / d.z;
        let p = o + d * t;
        if on_tape(&p) && (p - cpt).dot(&m) <= 0.0 {
            take(t, c.tape_albedo, P3::z(), Surface::FixedSide);
        }
    }
    let n2 = s.n2;
    let den = d.dot(&n2);
    if den.abs() > 1e-12 {
        let t = (cpt - o).dot(&n2) / den;
        let p = o + d * t;
        let flat = cpt + s.unbend * (p - cpt);
        if on_tape(&flat) && (flat - cpt).dot(&m) > 0.0 {
            take(t, c.tape_albedo, n2, Surface::FreeSide);
        }
    }
    if let Some((t, n)) = hit_box(o, d) {
        take(t, c.supply_albedo, n, Surface::Supply);
    }
    if d.z > 1e-12 {
        take(
            (BACKGROUND_Z - o.z) / d.z,
            c.background_albedo,
            P3::z(),
            Surface::Background,
        );
    }
    best
}

/// The surface the ray through a pixel position meets first.
pub(crate) fn surface_at(
    s: &Scene,
    c: &Conditions,
    cam: &Camera,
    u: f64,
    v: f64,
) -> Option<Surface> {
    trace(s, c, &cam.center(), &cam.ray(u, v)).map(|h| h.3)
}

/// A camera's noiseless grey value at a pixel position (not rounded): the
/// mean over 2x2 samples, since a sensor pixel integrates the light on its
/// area, and the speckle must not alias differently in the two cameras.
pub(crate) fn shade(rig: &Rig, s: &Scene, c: &Conditions, cam: &Camera, u: f64, v: f64) -> f64 {
    let proj_inv = rig.projector.inverse();
    let proj_center = rig.projector.translation.vector;
    let o = cam.center();
    let mut grey = 0.0;
    for k in 0..4 {
        let (du, dv) = ((k % 2) as f64 * 0.5 - 0.25, (k / 2) as f64 * 0.5 - 0.25);
        let d = cam.ray(u + du, v + dv);
        if let Some((t, albedo, n, _)) = trace(s, c, &o, &d) {
            let p = o + d * t;
            let q = proj_inv.transform_point(&Point3::from(p));
            let to_light = proj_center - p;
            let dist = to_light.norm();
            let cos = n.dot(&to_light).abs() / dist;
            let pattern = if q.z > 0.0 {
                speckle(q.x / q.z / rig.speckle_cell, q.y / q.z / rig.speckle_cell)
            } else {
                0.0
            };
            let falloff = (520.0 / dist).powi(2);
            grey += 0.25
                * 255.0
                * c.exposure
                * albedo
                * (c.ambient + (1.0 - c.ambient) * pattern * cos * falloff);
        }
    }
    grey
}

/// A camera's noiseless image from a function of the pixel, its rows split
/// over the cores (`par`).
fn noiseless(cam: &Camera, grey_at: impl Fn(u32, u32) -> f64 + Sync) -> Vec<f64> {
    let w = cam.width;
    let grey_at = &grey_at;
    par::ranges(cam.height as usize, |rows| {
        rows.flat_map(|v| (0..w).map(move |u| grey_at(u, v as u32)))
            .collect::<Vec<f64>>()
    })
    .concat()
}

/// One grab of a noiseless image: sensor noise, rounded to 8 bits. Each
/// row's noise has its own seed, so the image does not depend on threads.
fn grab(cam: &Camera, grey: &[f64], seed: u64, noise_sd: f64) -> Image {
    let w = cam.width as usize;
    let mut data = vec![0u8; grey.len()];
    for (v, (out, g)) in data.chunks_mut(w).zip(grey.chunks(w)).enumerate() {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (v as u64).wrapping_mul(0x2545_F491_4F6C_DD1D));
        for (px, &g) in out.iter_mut().zip(g) {
            let z: f64 = StandardNormal.sample(&mut rng);
            *px = (g + noise_sd * z).round().clamp(0.0, 255.0) as u8;
        }
    }
    Image {
        width: cam.width,
        height: cam.height,
        data,
    }
}

/// An image from a function of the pixel (its noiseless grey value), with
/// sensor noise.
fn render_rows(
    cam: &Camera,
    seed: u64,
    noise_sd: f64,
    grey_at: impl Fn(u32, u32) -> f64 + Sync,
) -> Image {
    grab(cam, &noiseless(cam, grey_at), seed, noise_sd)
}

fn render_noiseless(rig: &Rig, cam: &Camera, s: &Specimen, c: &Conditions) -> Vec<f64> {
    let scene = Scene::new(s);
    noiseless(cam, |u, v| shade(rig, &scene, c, cam, u as f64, v as f64))
}

/// Renders one camera's image of a specimen.
pub fn render(rig: &Rig, cam: &Camera, s: &Specimen, c: &Conditions, seed: u64) -> Image {
    grab(cam, &render_noiseless(rig, cam, s, c), seed, c.noise_sd)
}

/// Renders the left and right images of a specimen.
pub fn render_pair(rig: &Rig, s: &Specimen, c: &Conditions, seed: u64) -> (Image, Image) {
    render_mean(rig, s, c, seed, 1)
}

/// The mean of `grabs` renderings of one still specimen, each with its own
/// sensor noise (grab g draws with `seed` + g), rounded to 8 bits as a
/// camera source's mean is. The scene is traced once: only the noise differs
/// between grabs.
pub fn render_mean(
    rig: &Rig,
    s: &Specimen,
    cond: &Conditions,
    seed: u64,
    grabs: u32,
) -> (Image, Image) {
    let n = grabs.max(1);
    let mean = |cam: &Camera, seed_of: &dyn Fn(u64) -> u64| {
        let grey = render_noiseless(rig, cam, s, cond);
        let mut sum = vec![0u32; grey.len()];
        let mut last = None;
        for g in 0..n as u64 {
            let img = grab(cam, &grey, seed_of(seed.wrapping_add(g)), cond.noise_sd);
            for (a, &b) in sum.iter_mut().zip(&img.data) {
                *a += b as u32;
            }
            last = Some(img);
        }
        let mut img = last.expect("at least one grab");
        if n > 1 {
            for (px, &a) in img.data.iter_mut().zip(&sum) {
                *px = ((a + n / 2) / n) as u8;
            }
        }
        img
    };
    (mean(&rig.left, &|s| s), mean(&rig.right, &|s| s ^ 0x5EED))
}

/// A planar checkerboard of `cols` x `rows` squares (board frame: x, y in the
/// board, z its normal; origin at a corner), posed in the supply frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Board {
    pub cols: u32,
    pub rows: u32,
    pub square_mm: f64,
    pub pose: Isometry3<f64>,
}

impl Board {
    /// The inner corners in the board frame, row by row (as
    /// cv::findChessboardCorners orders them for a board seen unrotated).
    pub fn inner_corners(&self) -> Vec<P3> {
        let mut out = Vec::new();
        for r in 1..self.rows {
            for c in 1..self.cols {
                out.push(P3::new(
                    c as f64 * self.square_mm,
                    r as f64 * self.square_mm,
                    0.0,
                ));
            }
        }
        out
    }
}

/// Renders a checkerboard, 3x3 supersampled so that corners are sub-pixel
/// accurate, with sensor noise.
pub fn render_board(cam: &Camera, b: &Board, noise_sd: f64, seed: u64) -> Image {
    let inv = b.pose.inverse();
    let ob = inv.transform_point(&Point3::from(cam.center())).coords;
    let (w, h) = (b.cols as f64 * b.square_mm, b.rows as f64 * b.square_mm);
    let margin = b.square_mm * 0.8;
    render_rows(cam, seed, noise_sd, |u, v| {
        let mut sum = 0.0;
        for k in 0..9 {
            let (du, dv) = (
                (k % 3) as f64 / 3.0 - 1.0 / 3.0,
                (k / 3) as f64 / 3.0 - 1.0 / 3.0,
            );
            let d = inv.rotation * cam.ray(u as f64 + du, v as f64 + dv);
            let mut grey = 40.0;
            if d.z.abs() > 1e-12 {
                let t = -ob.z / d.z;
                let p = ob + d * t;
                if t > 0.0
                    && p.x >= -margin
                    && p.x <= w + margin
                    && p.y >= -margin
                    && p.y <= h + margin
                {
                    let inside = p.x >= 0.0 && p.x < w && p.y >= 0.0 && p.y < h;
                    let dark = inside
                        && ((p.x / b.square_mm).floor() as i64
                            + (p.y / b.square_mm).floor() as i64)
                            % 2
                            == 0;
                    grey = if dark { 30.0 } else { 210.0 };
                }
            }
            sum += grey;
        }
        sum / 9.0
    })
}

/// Checkerboard poses for calibrating the standard rig: the first lies in
/// the supply frame (its first inner corner at the origin), the others tilt
/// and shift about the tape's place.
pub fn calibration_boards() -> Vec<Board> {
    let s = 20.0;
    let mut poses = vec![Isometry3::from_parts(
        Translation3::new(-s, -s, 0.0),
        UnitQuaternion::identity(),
    )];
    for (i, (rx, ry, rz)) in [
        (0.3, 0.0, 0.0),
        (-0.3, 0.1, 0.1),
        (0.0, 0.35, -0.1),
        (0.1, -0.35, 0.2),
        (0.25, 0.25, 0.0),
        (-0.2, -0.25, -0.2),
    ]
    .into_iter()
    .enumerate()
    {
        let t = Translation3::new(
            -40.0 + 10.0 * i as f64,
            -90.0 + 12.0 * i as f64,
            20.0 * (i as f64 - 2.5),
        );
        poses.push(Isometry3::from_parts(
            t,
            UnitQuaternion::from_euler_angles(rx, ry, rz),
        ));
    }
    poses
        .into_iter()
        .map(|pose| Board {
            cols: 10,
            rows: 7,
            square_mm: s,
            pose,
        })
        .collect()
}

/// `n` checkerboard poses: the seven of `calibration_boards` (pair 0 in the
/// supply frame), then poses drawn from a fixed seed, each kept only if the
/// whole board, with a square's margin, is in view of both cameras of `rig`
/// (a real calibration set has 15-25 pairs: this lets the timing of
/// `planrun camera calibrate` be measured on such a set).
pub fn calibration_boards_n(rig: &Rig, n: usize) -> Vec<Board> {
    use rand::Rng;
    let mut boards = calibration_boards();
    boards.truncate(n);
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    let in_view = |b: &Board| {
        let m = b.square_mm;
        let (w, h) = (b.cols as f64 * m, b.rows as f64 * m);
        let corners = [(-m, -m), (w + m, -m), (-m, h + m), (w + m, h + m)];
        [&rig.left, &rig.right].iter().all(|cam| {
            corners.iter().all(|&(x, y)| {
                let p = b.pose.transform_point(&Point3::new(x, y, 0.0)).coords;
                cam.project(&p).is_some_and(|(u, v)| {
                    u > 10.0
                        && v > 10.0
                        && u < cam.width as f64 - 10.0
                        && v < cam.height as f64 - 10.0
                })
            })
        })
    };
    while boards.len() < n {
        let pose = Isometry3::from_parts(
            Translation3::new(
                rng.random_range(-60.0..20.0),
                rng.random_range(-110.0..-10.0),
                rng.random_range(-80.0..80.0),
            ),
            UnitQuaternion::from_euler_angles(
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.25..0.25),
            ),
        );
        let b = Board {
            cols: 10,
            rows: 7,
            square_mm: 20.0,
            pose,
        };
        if in_view(&b) {
            boards.push(b);
        }
    }
    boards
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ray_of_a_projected_point_goes_back_through_it() {
        let rig = Rig::standard();
        for p in [
            P3::new(60.0, 5.0, 0.0),
            P3::new(0.0, -40.0, 20.0),
            P3::new(150.0, 30.0, -50.0),
        ] {
            for cam in [&rig.left, &rig.right] {
                let (u, v) = cam.project(&p).unwrap();
                let d = cam.ray(u, v);
                let to_p = (p - cam.center()).normalize();
                assert!((d - to_p).norm() < 1e-7, "{p:?}");
            }
        }
    }

    #[test]
    fn the_rig_calibration_maps_camera_1_to_camera_2() {
        let rig = Rig::standard();
        let c = rig.calibration();
        let p = P3::new(60.0, 5.0, 10.0);
        let x1 = rig
            .left
            .pose
            .inverse_transform_point(&Point3::from(p))
            .coords;
        let x2 = rig
            .right
            .pose
            .inverse_transform_point(&Point3::from(p))
            .coords;
        assert!((c.r * x1 + c.t - x2).norm() < 1e-9);
        let back = c.t_supply_cam1 * nalgebra::Vector4::new(x1.x, x1.y, x1.z, 1.0);
        assert!((back.xyz() - p).norm() < 1e-9);
        assert!((c.t.norm() - 50.0).abs() < 1.0);
    }

    #[test]
    fn the_tape_is_dark_and_textured_and_the_supply_unit_is_not() {
        let rig = Rig::standard();
        let s = Specimen {
            bend: Bend {
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_deg: 45.0,
            },
            length_mm: 120.0,
            width_mm: 30.0,
        };
        let c = Conditions::default();
        let img = render(&rig, &rig.left, &s, &c, 1);
        let at = |p: P3| {
            let (u, v) = rig.left.project(&p).unwrap();
            let (u, v) = (u.round() as i64, v.round() as i64);
            let mut vals = Vec::new();
            for dv in -3..=3 {
                for du in -3..=3 {
                    vals.push(
                        img.data[((v + dv) as u32 * img.width + (u + du) as u32) as usize] as f64,
                    );
                }
            }
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let sd =
                (vals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
            (mean, sd)
        };
        let (tape, tape_sd) = at(P3::new(30.0, 0.0, 0.0));
        let (supply, _) = at(P3::new(-30.0, 0.0, -25.0));
        assert!(tape < 100.0, "{tape}");
        assert!(tape_sd > 10.0, "{tape_sd}");
        assert!(supply > 180.0, "{supply}");
    }
}
