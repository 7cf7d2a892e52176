//! The information bound of the stereo measurement on the simulated camera:
//! the Cramér–Rao lower bound on the standard deviation of (l, α, β) that
//! any unbiased estimator reaches from a rendered pair with a given sensor
//! noise. It tells a pipeline's error that a better method could remove from
//! the error the images cannot resolve.
//!
//! The model is the one stereo matching can use: the tape's radiance is not
//! known (a real speckle projector is not calibrated), so each tape point
//! tells only through the disparity between the two images of it. One pixel
//! of the left image then carries g² · J Jᵀ / (2 σ²) of Fisher information
//! on the parameters, where g is the image's gradient along the baseline, J
//! the derivative of the point's position in the right image with respect
//! to the parameters, and σ² the noise variance of one image (sensor noise
//! plus 8-bit rounding). The parameters are the fixed side's pose (offset
//! and two tilts, which the pipeline fits too) and the bend's l, α, β. Only
//! pixels 2 px or more inside one side count: the tape's silhouette and the
//! seam are left out, as the pipeline leaves them out.

use super::fit::P3;
use super::render::{
    Camera, Conditions, Noiseless, Rig, Scene, Specimen, Surface, scene_for, shade, surface_at,
};
use engine::kinematics::Bend;
use nalgebra::{Isometry3, Point3, SMatrix, SVector, Translation3, UnitQuaternion};

type M6 = SMatrix<f64, 6, 6>;
type V6 = SVector<f64, 6>;

/// The bound for one specimen, per unit of noise variance: multiply by the
/// noise's standard deviation (`Bound::sd`) for a given sensor noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// sd of α, β (degrees) and l (mm) at a noise variance of 1 grey level².
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub l_mm: f64,
    /// Tape pixels of the left image that carry the information.
    pub pixels: usize,
}

/// The standard deviations of α, β (degrees) and l (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sd {
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub l_mm: f64,
}

impl Bound {
    /// The bound for the mean of `grabs` grabs of sensor noise `noise_sd`:
    /// each grab is rounded to 8 bits (variance 1/12) and so is their mean.
    pub fn sd(&self, noise_sd: f64, grabs: u32) -> Sd {
        let q = 1.0 / 12.0;
        let var = if grabs > 1 {
            (noise_sd * noise_sd + q) / grabs as f64 + q
        } else {
            noise_sd * noise_sd + q
        };
        let s = var.sqrt();
        Sd {
            alpha_deg: self.alpha_deg * s,
            beta_deg: self.beta_deg * s,
            l_mm: self.l_mm * s,
        }
    }
}

/// Where the left camera's ray through (u, v) meets one side of a specimen
/// posed by `pose`, seen in the right image: its x coordinate.
fn right_u(rig: &Rig, u: f64, v: f64, free: bool, theta: &V6) -> Option<f64> {
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, theta[0]),
        UnitQuaternion::from_euler_angles(theta[1].to_radians(), theta[2].to_radians(), 0.0),
    );
    let bend = Bend {
        l_mm: theta[3],
        alpha_deg: theta[4],
        beta_deg: theta[5],
    };
    let (point, normal) = if free {
        (bend.line_point(), bend.free_normal())
    } else {
        (Point3::origin(), P3::z())
    };
    let (point, normal) = (pose * point, pose.rotation * normal);
    let (o, d) = (rig.left.center(), rig.left.ray(u, v));
    let den = d.dot(&normal);
    if den.abs() < 1e-9 {
        return None;
    }
    let t = (point.coords - o).dot(&normal) / den;
    rig.right.project(&(o + d * t)).map(|(x, _)| x)
}

/// Each pixel's surface, and the box (columns, rows, inclusive) it was
/// looked up in.
type Labels = (Vec<Option<Surface>>, (i64, i64, i64, i64));

/// What camera 1 sees at each pixel of the tape's bounding box (padded by
/// 8 px; `None` elsewhere) and that box (columns, rows, inclusive); `None`
/// where no tape is in view.
fn tape_labels(scene: &Scene, c: &Conditions, cam: &Camera) -> Option<Labels> {
    let (w, h) = (cam.width as i64, cam.height as i64);
    let label = |u: i64, v: i64| {
        (u >= 0 && v >= 0 && u < w && v < h)
            .then(|| surface_at(scene, c, cam, u as f64, v as f64))
            .flatten()
    };
    // Tape pixels lie where the tape's silhouette is: find its rows and
    // columns from a coarse scan first, so that the full scan is small.
    let mut labels = vec![None; (w * h) as usize];
    let (mut u0, mut u1, mut v0, mut v1) = (w, 0, h, 0);
    for v in (0..h).step_by(4) {
        for u in (0..w).step_by(4) {
            if matches!(
                label(u, v),
                Some(Surface::FixedSide) | Some(Surface::FreeSide)
            ) {
                (u0, u1, v0, v1) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v));
            }
        }
    }
    if u0 > u1 {
        return None;
    }
    let (u0, u1, v0, v1) = (
        (u0 - 8).max(0),
        (u1 + 8).min(w - 1),
        (v0 - 8).max(0),
        (v1 + 8).min(h - 1),
    );
    for v in v0..=v1 {
        for u in u0..=u1 {
            labels[(v * w + u) as usize] = label(u, v);
        }
    }
    Some((labels, (u0, u1, v0, v1)))
}

/// The bound for one specimen seen by the rig under `c` (its noise_sd is
/// not used: see `Bound::sd`), from the scene's radiance before the lens
/// and the camera's response (blur, gamma and clipping are not in it).
/// `None` if the tape leaves too little of itself in view to bound all six
/// parameters.
pub fn bound(rig: &Rig, s: &Specimen, c: &Conditions) -> Option<Bound> {
    let scene = scene_for(rig, s);
    let hpx = 0.05;
    let cam = &rig.left;
    let gradient = |u: f64, v: f64| {
        (shade(rig, &scene, c, cam, u + hpx, v) - shade(rig, &scene, c, cam, u - hpx, v))
            / (2.0 * hpx)
    };
    bound_with(rig, s, c, &scene, gradient)
}

/// The bound from the left camera's noiseless image as the camera gives it
/// (`render::render_noiseless_pair`): with its optical blur, gamma,
/// vignetting and clipping at full scale, which take information away.
/// A pixel's gradient is the central difference of its neighbours.
pub fn bound_from_image(
    rig: &Rig,
    s: &Specimen,
    c: &Conditions,
    left: &Noiseless,
) -> Option<Bound> {
    let scene = scene_for(rig, s);
    let (w, h) = (left.width as i64, left.height as i64);
    let at = |u: i64, v: i64| {
        left.grey[(v.clamp(0, h - 1) * w + u.clamp(0, w - 1)) as usize].clamp(0.0, 255.0) as f64
    };
    let gradient = |u: f64, v: f64| {
        let (u, v) = (u as i64, v as i64);
        (at(u + 1, v) - at(u - 1, v)) / 2.0
    };
    bound_with(rig, s, c, &scene, gradient)
}

/// The bound with the left image's gradient along the baseline at each
/// pixel given by `gradient`.
fn bound_with(
    rig: &Rig,
    s: &Specimen,
    c: &Conditions,
    scene: &Scene,
    gradient: impl Fn(f64, f64) -> f64,
) -> Option<Bound> {
    let cam = &rig.left;
    let (w, h) = (cam.width as i64, cam.height as i64);
    let (labels, (u0, u1, v0, v1)) = tape_labels(scene, c, cam)?;
    let at = |u: i64, v: i64| {
        (u >= 0 && v >= 0 && u < w && v < h)
            .then(|| labels[(v * w + u) as usize])
            .flatten()
    };
    let b = s.bend;
    let theta = V6::new(0.0, 0.0, 0.0, b.l_mm, b.alpha_deg, b.beta_deg);
    // Steps of the central differences: mm, degrees, and pixels.
    let steps = [0.01, 0.01, 0.01, 0.01, 0.01, 0.01];
    let mut info = M6::zeros();
    let mut pixels = 0;
    for v in v0..=v1 {
        for u in u0..=u1 {
            let Some(side @ (Surface::FixedSide | Surface::FreeSide)) = at(u, v) else {
                continue;
            };
            if !(-2..=2).all(|dv| (-2..=2).all(|du| at(u + du, v + dv) == Some(side))) {
                continue;
            }
            let (uf, vf) = (u as f64, v as f64);
            let g = gradient(uf, vf);
            let free = side == Surface::FreeSide;
            let mut j = V6::zeros();
            for (k, step) in steps.iter().enumerate() {
                let mut plus = theta;
                let mut minus = theta;
                plus[k] += step;
                minus[k] -= step;
                let (Some(a), Some(b)) = (
                    right_u(rig, uf, vf, free, &plus),
                    right_u(rig, uf, vf, free, &minus),
                ) else {
                    return None;
                };
                j[k] = (a - b) / (2.0 * step);
            }
            info += j * j.transpose() * (g * g / 2.0);
            pixels += 1;
        }
    }
    let cov = info.try_inverse()?;
    let sd = |k: usize| cov[(k, k)].max(0.0).sqrt();
    Some(Bound {
        alpha_deg: sd(4),
        beta_deg: sd(5),
        l_mm: sd(3),
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testset::specimen;

    #[test]
    fn blur_takes_information_away() {
        use crate::render::render_noiseless_pair;
        let rig = Rig::standard();
        let s = specimen(60.0, 10.0, 30.0);
        let at = |blur_px: f64| {
            let c = Conditions {
                blur_px,
                ..Conditions::default()
            };
            let (left, _) = render_noiseless_pair(&rig, &s, &c);
            bound_from_image(&rig, &s, &c, &left).expect("bound")
        };
        let (sharp, blurred) = (at(0.3), at(1.5));
        assert!(
            blurred.beta_deg > 1.5 * sharp.beta_deg,
            "sharp {sharp:?}, blurred {blurred:?}"
        );
        // The image's bound of a sharp image is near the scene's.
        let scene = bound(
            &rig,
            &s,
            &Conditions {
                blur_px: 0.3,
                ..Conditions::default()
            },
        )
        .unwrap();
        let ratio = sharp.beta_deg / scene.beta_deg;
        assert!(
            (0.7..1.6).contains(&ratio),
            "image {sharp:?} scene {scene:?}"
        );
    }

    #[test]
    fn alpha_is_known_the_worse_the_smaller_beta_is() {
        let rig = Rig::standard();
        let c = Conditions::default();
        let small = bound(&rig, &specimen(60.0, 10.0, 10.0), &c).expect("bound at 10°");
        let large = bound(&rig, &specimen(60.0, 10.0, 40.0), &c).expect("bound at 40°");
        // α's information comes from the sides' tilt difference, which
        // scales with sin β: four times the angle, about four times the sd.
        let ratio = small.alpha_deg / large.alpha_deg;
        assert!((2.5..6.0).contains(&ratio), "ratio {ratio}");
        assert!(small.pixels > 5000, "{} pixels", small.pixels);
        // The sd scales with the noise's, and averaging grabs lowers it.
        let one = small.sd(2.0, 1);
        let four = small.sd(2.0, 4);
        assert!(four.alpha_deg < 0.6 * one.alpha_deg);
        assert!(four.alpha_deg > 0.45 * one.alpha_deg);
    }
}
