//! The simulated camera's optics: pinhole cameras with OpenCV's distortion
//! model, and the stereo rig with its speckle projector: the cell's standard
//! rig, or one built from its geometry (distance, baseline, toe-in, lenses,
//! misalignment) for the randomised test sets.

use crate::calib::Calibration;
use crate::fit::P3;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};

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

/// A rig's geometry, from which `Rig::from_geometry` builds its cameras: what
/// differs between one cell's camera mount and another's.
#[derive(Debug, Clone, PartialEq)]
pub struct RigGeometry {
    /// The cameras' distance below the tape (mm).
    pub distance_mm: f64,
    pub baseline_mm: f64,
    /// Where on the tape's axis the rig looks (x, mm).
    pub look_x_mm: f64,
    /// Toe-in: each camera turned inwards by this angle (0: parallel axes).
    pub toe_in_deg: f64,
    /// Focal length of both lenses (px); the right one's differs by
    /// `focal_ratio`.
    pub focal_px: f64,
    pub focal_ratio: f64,
    /// Principal points' offsets from the image centre (px), left and right.
    pub principal_offset_px: [(f64, f64); 2],
    /// OpenCV distortion (k1, k2, p1, p2, k3), left and right.
    pub dist: [[f64; 5]; 2],
    /// Each camera's mounting error: a small rotation (roll, pitch, yaw, degrees).
    pub misalign_deg: [[f64; 3]; 2],
    /// The projected dots' size on the tape (mm).
    pub dot_mm: f64,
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

    /// A 1280x720 rig of the given geometry, the projector between the
    /// cameras, 20 mm behind them.
    pub fn from_geometry(g: &RigGeometry) -> Rig {
        let size = (1280u32, 720u32);
        let z = -g.distance_mm;
        let camera = |side: usize| {
            let sign = if side == 0 { -1.0 } else { 1.0 };
            let y = sign * g.baseline_mm / 2.0;
            // Turned inwards by the toe-in: its axis meets y = 0 that far up,
            // or never (parallel).
            let aim_y = y - sign * g.distance_mm * g.toe_in_deg.to_radians().tan();
            let f = g.focal_px * if side == 0 { 1.0 } else { g.focal_ratio };
            let (ox, oy) = g.principal_offset_px[side];
            let mut cam = Camera::looking_at(
                P3::new(g.look_x_mm, y, z),
                P3::new(g.look_x_mm, aim_y, 0.0),
                [f, f, 640.0 + ox, 360.0 + oy],
                g.dist[side],
                size,
            );
            let [r, p, w] = g.misalign_deg[side].map(f64::to_radians);
            cam.pose.rotation *= UnitQuaternion::from_euler_angles(r, p, w);
            cam
        };
        let projector_z = z - 20.0;
        Rig {
            left: camera(0),
            right: camera(1),
            projector: Isometry3::from_parts(
                Translation3::new(g.look_x_mm, 0.0, projector_z),
                UnitQuaternion::identity(),
            ),
            speckle_cell: g.dot_mm / -projector_z,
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
    fn a_rig_from_its_geometry_has_that_baseline_distance_and_toe_in() {
        let g = RigGeometry {
            distance_mm: 620.0,
            baseline_mm: 64.0,
            look_x_mm: 75.0,
            toe_in_deg: 2.0,
            focal_px: 1200.0,
            focal_ratio: 1.0,
            principal_offset_px: [(0.0, 0.0); 2],
            dist: [[0.0; 5]; 2],
            misalign_deg: [[0.0; 3]; 2],
            dot_mm: 1.0,
        };
        let rig = Rig::from_geometry(&g);
        assert!((rig.calibration().t.norm() - 64.0).abs() < 1e-9);
        assert!((rig.left.center().z + 620.0).abs() < 1e-9);
        let axis = rig.left.pose.rotation * P3::z();
        assert!((axis.y.atan2(axis.z).to_degrees() - 2.0).abs() < 1e-9);
        // The tape's point under the rig images near the image centre.
        let (u, v) = rig.left.project(&P3::new(75.0, 0.0, 0.0)).unwrap();
        assert!(
            (u - 640.0).abs() < 70.0 && (v - 360.0).abs() < 1.0,
            "{u} {v}"
        );
    }
}
