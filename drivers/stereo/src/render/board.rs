//! Checkerboards for testing `planrun camera calibrate`: their poses about
//! the tape's place, and their images through the simulated cameras.

use super::camera::{Camera, Rig};
use super::{Image, render_rows};
use crate::fit::P3;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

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
