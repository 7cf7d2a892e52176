//! Randomised test sets (domain randomisation): every pair draws what a real
//! cell varies, from the tape's look and the projector's texture to the
//! camera mount, the lenses, the calibration's error, the tape's thickness,
//! the bend's radius and what else is in view. Each case keeps its truth and
//! its drawn factors, so that the accuracy bench can report by factor and a
//! weakness shows where it is. Case `i` of a seed does not depend on how many
//! cases are drawn.

use super::Case;
use crate::calib::Calibration;
use crate::render::{Conditions, Rig, RigGeometry, Specimen};
use engine::kinematics::Bend;
use nalgebra::{Matrix4, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// A factor the set varies, with the range it is drawn from (uniformly).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Factor {
    pub name: &'static str,
    pub lo: f64,
    pub hi: f64,
    /// Its value in the standard rig and rendered sets, where a set varies
    /// only some factors.
    pub nominal: f64,
    pub what: &'static str,
}

const fn factor(name: &'static str, lo: f64, hi: f64, nominal: f64, what: &'static str) -> Factor {
    Factor {
        name,
        lo,
        hi,
        nominal,
        what,
    }
}

/// Every factor, in the order of `RandomCase::factors`.
#[rustfmt::skip]
pub const FACTORS: [Factor; 25] = [
    factor("tape_albedo", 0.06, 0.4, 0.22, "the tape's reflectance"),
    factor("contrast", 0.15, 1.0, 1.0, "the projected texture's contrast"),
    factor("dot_mm", 0.6, 2.0, 1.1, "the projected dots' size on the tape"),
    factor("dot_fill", -0.2, 0.2, 0.0, "the dots' density (threshold shift)"),
    factor("specular", 0.0, 0.3, 0.0, "the tape's specular highlight"),
    factor("shininess", 80.0, 400.0, 200.0, "the highlight's Phong exponent"),
    factor("fibre", 0.0, 0.3, 0.0, "the fibres' streaks (relative albedo)"),
    factor("blur_px", 0.3, 1.5, 0.3, "optical blur (Gaussian sd)"),
    factor("noise_sd", 1.0, 4.0, 2.0, "sensor noise (grey levels, one grab)"),
    factor("exposure", 1.5, 4.0, 2.5, "exposure"),
    factor("gamma", 0.8, 2.2, 1.0, "the camera's output gamma"),
    factor("vignetting", 0.0, 0.4, 0.0, "light fall-off at the corners"),
    factor("ambient", 0.05, 0.3, 0.12, "ambient light (share of the projector's)"),
    factor("distance_mm", 400.0, 650.0, 500.0, "the cameras' distance"),
    factor("baseline_mm", 40.0, 70.0, 50.0, "the stereo baseline"),
    factor("toe_in_deg", 0.0, 4.0, 2.9, "each camera's toe-in"),
    factor("focal_px", 950.0, 1300.0, 1100.0, "the lenses' focal length"),
    factor("k1", -0.25, 0.05, -0.12, "radial distortion"),
    factor("calib_error", 0.0, 1.0, 0.0, "the calibration file's error (1: a mediocre calibration)"),
    factor("thickness_mm", 0.1, 1.0, 0.1, "the tape's thickness"),
    factor("radius_mm", 0.0, 5.0, 0.0, "the bend's radius"),
    factor("supply_albedo", 0.03, 0.8, 0.65, "the supply unit's reflectance"),
    factor("background_albedo", 0.03, 0.9, 0.9, "the background's reflectance"),
    factor("background_z_mm", 120.0, 400.0, 200.0, "the background's distance behind the tape"),
    factor("clutter", 0.0, 0.6, 0.0, "texture on the supply unit and background"),
];

/// The index of a factor in `FACTORS`.
fn at(name: &str) -> usize {
    FACTORS
        .iter()
        .position(|f| f.name == name)
        .expect("a factor of FACTORS")
}

/// One randomised pair: the true rig that images it, the calibration the
/// pipeline is given (off from the rig by the drawn error), the conditions,
/// the specimen with its truth and noise seed, and the drawn factors.
#[derive(Debug, Clone)]
pub struct RandomCase {
    pub index: usize,
    pub rig: Rig,
    pub calibration: Calibration,
    pub cond: Conditions,
    pub case: Case,
    /// The factors' values, in the order of `FACTORS`.
    pub factors: [f64; FACTORS.len()],
}

impl RandomCase {
    pub fn factor(&self, name: &str) -> f64 {
        self.factors[at(name)]
    }
}

/// `n` cases of the randomised set `seed`.
pub fn random_set(n: usize, seed: u64) -> Vec<RandomCase> {
    (0..n).map(|i| random_case(i, seed, None)).collect()
}

/// Case `index` of the randomised set `seed`. With `only`, just the named
/// factors vary and the others keep their nominal values (to see one
/// factor's effect alone); the specimen, the rig's small differences and
/// the noise are drawn as in the full set.
pub fn random_case(index: usize, seed: u64, only: Option<&[&str]>) -> RandomCase {
    random_case_with(index, seed, only, &[])
}

/// `random_case` with some factors set to given values (to see what one
/// factor does to a pair: the pair with that factor changed).
pub fn random_case_with(
    index: usize,
    seed: u64,
    only: Option<&[&str]>,
    set: &[(String, f64)],
) -> RandomCase {
    let mut rng = ChaCha8Rng::seed_from_u64(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03),
    );
    let factors = FACTORS.map(|f| {
        let x = rng.random_range(f.lo..=f.hi);
        if let Some((_, value)) = set.iter().find(|(name, _)| name == f.name) {
            return *value;
        }
        match only {
            Some(names) if !names.contains(&f.name) => f.nominal,
            _ => x,
        }
    });
    let v = |name: &str| factors[at(name)];
    let r = &mut rng;
    let geometry = RigGeometry {
        distance_mm: v("distance_mm"),
        baseline_mm: v("baseline_mm"),
        look_x_mm: 70.0 + gauss(r, 6.0),
        toe_in_deg: v("toe_in_deg"),
        focal_px: v("focal_px"),
        focal_ratio: 1.0 + gauss(r, 0.005),
        principal_offset_px: [0, 1].map(|_| (gauss(r, 15.0), gauss(r, 15.0))),
        dist: [0, 1].map(|_| {
            [
                v("k1") + gauss(r, 0.01),
                gauss(r, 0.04).abs(),
                gauss(r, 0.0005),
                gauss(r, 0.0005),
                0.0,
            ]
        }),
        misalign_deg: [0, 1].map(|_| [0, 1, 2].map(|_| gauss(r, 0.3))),
        dot_mm: v("dot_mm"),
    };
    let rig = Rig::from_geometry(&geometry);
    let calibration = miscalibrated(&rig, v("calib_error"), &mut rng);
    let cond = Conditions {
        noise_sd: v("noise_sd"),
        tape_albedo: v("tape_albedo"),
        supply_albedo: v("supply_albedo"),
        background_albedo: v("background_albedo"),
        ambient: v("ambient"),
        exposure: v("exposure"),
        speckle_contrast: v("contrast"),
        speckle_fill: v("dot_fill"),
        specular: v("specular"),
        shininess: v("shininess"),
        fibre: v("fibre"),
        edge_albedo: rng.random_range(0.7..2.5),
        clutter: v("clutter"),
        background_z_mm: v("background_z_mm"),
        blur_px: v("blur_px"),
        vignetting: v("vignetting"),
        gamma: v("gamma"),
    };
    // One pair in five below |β| = 10°, where the measurement may decline.
    let beta_mag = if rng.random_bool(0.2) {
        rng.random_range(0.0..10.0)
    } else {
        rng.random_range(10.0..80.0)
    };
    let beta_deg = if rng.random_bool(0.5) {
        beta_mag
    } else {
        -beta_mag
    };
    let l_mm = rng.random_range(45.0..75.0);
    let specimen = Specimen {
        bend: Bend {
            l_mm,
            alpha_deg: rng.random_range(-30.0..30.0),
            beta_deg,
        },
        length_mm: l_mm + rng.random_range(40.0..70.0),
        width_mm: 30.0,
        thickness_mm: v("thickness_mm"),
        radius_mm: v("radius_mm"),
    };
    RandomCase {
        index,
        rig,
        calibration,
        cond,
        case: Case {
            specimen,
            seed: seed.wrapping_mul(1_000_003).wrapping_add(index as u64),
        },
        factors,
    }
}

/// A normal draw of standard deviation `sd`.
fn gauss(rng: &mut ChaCha8Rng, sd: f64) -> f64 {
    let z: f64 = StandardNormal.sample(rng);
    sd * z
}

/// The rig's calibration with a calibration's errors, scaled by `scale`
/// (1: a mediocre calibration). A stereo calibration pins down the epipolar
/// geometry well (its epipolar error is 0.1-0.2 px) and the scale and the
/// supply frame less: the focal lengths are off together by 0.3 % (and
/// from each other by 0.05 %), the principal points together by 1 px (and
/// the disparity's zero by 0.3 px), the rotation between the cameras by
/// 0.01° an axis, the baseline by 0.1 mm a component, k1 by 0.005, and the
/// supply frame's pose by 0.1° and 0.3 mm.
fn miscalibrated(rig: &Rig, scale: f64, rng: &mut ChaCha8Rng) -> Calibration {
    let mut normal = |sd: f64| scale * gauss(rng, sd);
    let mut c = rig.calibration();
    let (f, cx, cy) = (1.0 + normal(0.003), normal(1.0), normal(1.0));
    for (k, zero) in [(&mut c.k1, 0.0), (&mut c.k2, normal(0.3))] {
        let fk = f * (1.0 + normal(0.0005));
        k[(0, 0)] *= fk;
        k[(1, 1)] *= fk;
        k[(0, 2)] += cx + zero;
        k[(1, 2)] += cy + normal(0.1);
    }
    for d in [&mut c.d1, &mut c.d2] {
        d[0] += normal(0.005);
    }
    let mut rotation = |sd_deg: f64| {
        Rotation3::from_scaled_axis(Vector3::new(
            normal(sd_deg).to_radians(),
            normal(sd_deg).to_radians(),
            normal(sd_deg).to_radians(),
        ))
        .into_inner()
    };
    c.r = rotation(0.01) * c.r;
    let supply_turn = rotation(0.1);
    c.t += Vector3::new(normal(0.1), normal(0.1), normal(0.1));
    let mut pose = Matrix4::identity();
    pose.fixed_view_mut::<3, 3>(0, 0).copy_from(&supply_turn);
    pose[(0, 3)] = normal(0.3);
    pose[(1, 3)] = normal(0.3);
    pose[(2, 3)] = normal(0.3);
    c.t_supply_cam1 = pose * c.t_supply_cam1;
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_does_not_depend_on_the_sets_size_and_its_factors_are_in_range() {
        let set = random_set(40, 3);
        let again = random_case(17, 3, None);
        assert_eq!(set[17].factors, again.factors);
        assert_eq!(set[17].case, again.case);
        for c in &set {
            for (f, &x) in FACTORS.iter().zip(&c.factors) {
                assert!(x >= f.lo && x <= f.hi, "{} = {x}", f.name);
            }
            assert_eq!(c.cond.noise_sd, c.factor("noise_sd"));
        }
        // Other seeds draw other sets.
        assert_ne!(random_case(17, 4, None).factors, again.factors);
        // Varying one factor keeps the others nominal, and the bend.
        let one = random_case(17, 3, Some(&["noise_sd"]));
        assert_eq!(one.case.specimen.bend, again.case.specimen.bend);
        assert_eq!(one.case.specimen.radius_mm, 0.0);
        assert_eq!(one.factor("noise_sd"), again.factor("noise_sd"));
        assert_eq!(one.factor("contrast"), 1.0);
    }

    #[test]
    fn the_calibration_error_grows_with_its_scale() {
        let rig = Rig::standard();
        let truth = rig.calibration();
        let off = |scale: f64| {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let c = miscalibrated(&rig, scale, &mut rng);
            (c.t - truth.t).norm() + (c.k1 - truth.k1).norm()
        };
        assert_eq!(off(0.0), 0.0);
        assert!(off(1.0) > off(0.2) && off(0.2) > 0.0);
    }
}
