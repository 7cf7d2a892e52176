//! The kinematic model of one bend (docs/geometry.md): the bending line,
//! the rotation of the free side about it, and the gripper's path, a sequence
//! of poses turning about the bending line from flat to the commanded β.
//! Angles are radians inside, degrees in the public fields named `_deg`.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// One bend in the supply frame S: l (mm), α and β (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bend {
    pub l_mm: f64,
    pub alpha_deg: f64,
    pub beta_deg: f64,
}

impl Bend {
    /// c: where the bending line crosses the middle axis.
    pub fn line_point(&self) -> Point3<f64> {
        Point3::new(self.l_mm, 0.0, 0.0)
    }

    /// d = (-sin α, cos α, 0): the bending line's direction.
    pub fn line_direction(&self) -> Unit<Vector3<f64>> {
        let a = self.alpha_deg.to_radians();
        Unit::new_unchecked(Vector3::new(-a.sin(), a.cos(), 0.0))
    }

    /// m = (cos α, sin α, 0): in the tape plane, normal to the line, towards
    /// the free side.
    pub fn free_direction(&self) -> Vector3<f64> {
        let a = self.alpha_deg.to_radians();
        Vector3::new(a.cos(), a.sin(), 0.0)
    }

    /// R: rotation by `beta_rad` about -d (right-hand rule).
    pub fn rotation(&self, beta_rad: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&-self.line_direction(), beta_rad)
    }

    /// The rigid motion of the free side at bend angle `beta_rad`.
    pub fn motion(&self, beta_rad: f64) -> Isometry3<f64> {
        let c = self.line_point().coords;
        Translation3::from(c)
            * Isometry3::from_parts(Translation3::identity(), self.rotation(beta_rad))
            * Translation3::from(-c)
    }

    pub fn is_free_side(&self, p: &Point3<f64>) -> bool {
        (p - self.line_point()).dot(&self.free_direction()) > 0.0
    }

    /// Where a point of the flat tape lies after the bend.
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        if self.is_free_side(p) {
            self.motion(self.beta_deg.to_radians()) * p
        } else {
            *p
        }
    }

    /// Normal of the free part after the bend: n2 = z cos β − m sin β.
    pub fn free_normal(&self) -> Vector3<f64> {
        let b = self.beta_deg.to_radians();
        Vector3::z() * b.cos() - self.free_direction() * b.sin()
    }
}

/// The gripper's path for one bend: poses in S, from the grip pose on the flat
/// tape to the pose at the commanded β, equally spaced in angle.
#[derive(Debug, Clone, PartialEq)]
pub struct HingeTrajectory {
    pub poses: Vec<Isometry3<f64>>,
}

/// Angular spacing of the trajectory's poses.
pub const TRAJECTORY_STEP_DEG: f64 = 5.0;

impl HingeTrajectory {
    /// The path of a gripper that holds the free end with `grip` (its pose on
    /// the flat tape, in S).
    pub fn new(bend: &Bend, grip: &Isometry3<f64>) -> Self {
        let n = ((bend.beta_deg.abs() / TRAJECTORY_STEP_DEG).ceil() as usize).max(1);
        let beta = bend.beta_deg.to_radians();
        let poses = (0..=n)
            .map(|i| bend.motion(beta * i as f64 / n as f64) * grip)
            .collect();
        HingeTrajectory { poses }
    }

    /// The standard grip: on the middle axis at the free end of a strip of
    /// `length_mm`, `inset_mm` in from its tip, aligned with S.
    pub fn standard(bend: &Bend, length_mm: f64, inset_mm: f64) -> Self {
        let grip = Isometry3::translation(length_mm - inset_mm, 0.0, 0.0);
        Self::new(bend, &grip)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Point3<f64>, b: Point3<f64>) {
        assert!((a - b).norm() < 1e-4, "{a} != {b}");
    }

    /// The test vectors of docs/geometry.md, at a few values of l.
    #[test]
    fn geometry_test_vectors() {
        for l in [0.0, 60.0, 123.4] {
            let b = |alpha, beta| Bend {
                l_mm: l,
                alpha_deg: alpha,
                beta_deg: beta,
            };
            close(
                b(0.0, 90.0).apply(&Point3::new(l + 10.0, 0.0, 0.0)),
                Point3::new(l, 0.0, 10.0),
            );
            close(
                b(0.0, -45.0).apply(&Point3::new(l + 10.0, 0.0, 0.0)),
                Point3::new(l + 7.0711, 0.0, -7.0711),
            );
            close(
                b(30.0, 60.0).apply(&Point3::new(l + 8.6603, 5.0, 0.0)),
                Point3::new(l + 4.3301, 2.5, 8.6603),
            );
            let on_line = Point3::new(l - 2.5, 4.3301, 0.0);
            let bend = b(30.0, 60.0);
            assert!(((on_line - bend.line_point()).dot(&bend.free_direction())).abs() < 1e-4);
            close(bend.motion(bend.beta_deg.to_radians()) * on_line, on_line);
            for p in [
                Point3::new(l + 10.0, 3.0, 0.0),
                Point3::new(l - 5.0, -2.0, 0.0),
            ] {
                close(b(10.0, 0.0).apply(&p), p);
            }
        }
    }

    #[test]
    fn fixed_side_does_not_move() {
        let b = Bend {
            l_mm: 60.0,
            alpha_deg: 20.0,
            beta_deg: -70.0,
        };
        let p = Point3::new(30.0, 4.0, 0.0);
        close(b.apply(&p), p);
    }

    #[test]
    fn closed_forms_hold() {
        let b = Bend {
            l_mm: 50.0,
            alpha_deg: 25.0,
            beta_deg: -35.0,
        };
        let beta = b.beta_deg.to_radians();
        let rm = b.rotation(beta) * b.free_direction();
        let expected = b.free_direction() * beta.cos() + Vector3::z() * beta.sin();
        assert!((rm - expected).norm() < 1e-12);
        assert!((b.rotation(beta) * Vector3::z() - b.free_normal()).norm() < 1e-12);
    }

    #[test]
    fn trajectory_turns_about_the_line_from_flat_to_beta() {
        let b = Bend {
            l_mm: 60.0,
            alpha_deg: 10.0,
            beta_deg: -45.0,
        };
        let t = HingeTrajectory::standard(&b, 120.0, 10.0);
        assert_eq!(t.poses.len(), 10);
        let first = Point3::from(t.poses[0].translation.vector);
        close(first, Point3::new(110.0, 0.0, 0.0));
        let last = Point3::from(t.poses.last().unwrap().translation.vector);
        close(last, b.apply(&first));
        // Every pose keeps its distance to the bending line's point.
        let c = b.line_point();
        for p in &t.poses {
            let d = (Point3::from(p.translation.vector) - c).norm();
            assert!((d - (first - c).norm()).abs() < 1e-9);
        }
        // The gripper's orientation turns with the tape: its z is the free normal at the end.
        let z_end = t.poses.last().unwrap().rotation * Vector3::z();
        assert!((z_end - b.free_normal()).norm() < 1e-12);
    }
}
