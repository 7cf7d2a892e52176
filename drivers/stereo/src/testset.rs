//! Rendered test sets: specimens over a grid of (α, β) at the standard rig,
//! their stereo pairs and truth, measured by the real pipeline. The accuracy
//! benchmark, the fast accuracy test and `planrun render` share this; the
//! sets are generated on demand, never stored in the repository.

use super::pipeline::{Options, Pipeline, StereoMeasurement, image_to_mat};
use super::render::{Conditions, Image, Rig, Specimen, render_mean, render_pair};
use crate::Error;
use engine::kinematics::Bend;
use std::path::Path;

/// The β of the paper's Table 3, degrees.
pub const TABLE3_BETA: [f64; 13] = [
    -70.0, -60.0, -50.0, -40.0, -30.0, -20.0, -10.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0,
];

/// One rendered case: what was bent and the seed of its images.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub specimen: Specimen,
    pub seed: u64,
}

/// The heat-sweep specimen shape (120 mm tape, 30 mm wide) bent at (l, α, β).
pub fn specimen(l_mm: f64, alpha_deg: f64, beta_deg: f64) -> Specimen {
    Specimen {
        bend: Bend {
            l_mm,
            alpha_deg,
            beta_deg,
        },
        length_mm: l_mm + 60.0,
        width_mm: 30.0,
    }
}

/// β from -80° to 80° and the paper's Table 3 angles, each at α from -30° to
/// 30° (the paper's α = 10° among them), l near 60 mm; `step` thins the grid.
pub fn grid(step: usize) -> Vec<Case> {
    let mut betas: Vec<f64> = vec![
        -80.0, -75.0, -65.0, -45.0, -15.0, -7.0, -5.0, -3.0, 3.0, 5.0, 7.0, 15.0, 45.0, 65.0, 70.0,
        75.0, 80.0,
    ];
    betas.extend(TABLE3_BETA);
    betas.sort_by(f64::total_cmp);
    let alphas = [-30.0, -15.0, 0.0, 10.0, 20.0, 30.0];
    let mut out = Vec::new();
    let mut k = 0u64;
    for &b in &betas {
        for &a in &alphas {
            k += 1;
            if !(k as usize).is_multiple_of(step.max(1)) {
                continue;
            }
            let l = 55.0 + (k % 11) as f64;
            out.push(Case {
                specimen: specimen(l, a, b),
                seed: 1000 + k,
            });
        }
    }
    out
}

/// Renders and measures one case.
pub fn measure_case(
    rig: &Rig,
    pipeline: &mut Pipeline,
    case: &Case,
    cond: &Conditions,
    grabs: u32,
) -> Result<StereoMeasurement, Error> {
    let (l, r) = render_mean(rig, &case.specimen, cond, case.seed, grabs);
    let (m, _) = pipeline.measure(&image_to_mat(&l)?, &image_to_mat(&r)?, false)?;
    Ok(m)
}

/// The standard rig's pipeline.
pub fn standard_pipeline(rig: &Rig) -> Result<Pipeline, Error> {
    Pipeline::new(rig.calibration(), Options::default())
}

/// Writes a test set: `calib.yaml`, `NNNN_left.png`, `NNNN_right.png` and
/// `truth.csv` (index, l_mm, alpha_deg, beta_deg, seed).
pub fn write_set(dir: &Path, rig: &Rig, cases: &[Case], cond: &Conditions) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Images {
        message: format!("cannot create {}: {e}", dir.display()),
    })?;
    rig.calibration().write(&dir.join("calib.yaml"))?;
    let mut truth = String::from("index,l_mm,alpha_deg,beta_deg,seed\n");
    for (i, c) in cases.iter().enumerate() {
        let (l, r) = render_pair(rig, &c.specimen, cond, c.seed);
        write_png(&dir.join(format!("{i:04}_left.png")), &l)?;
        write_png(&dir.join(format!("{i:04}_right.png")), &r)?;
        let b = &c.specimen.bend;
        truth.push_str(&format!(
            "{i},{},{},{},{}\n",
            b.l_mm, b.alpha_deg, b.beta_deg, c.seed
        ));
    }
    std::fs::write(dir.join("truth.csv"), truth).map_err(|e| Error::Images {
        message: format!("cannot write {}: {e}", dir.join("truth.csv").display()),
    })
}

/// Writes the standard rig's checkerboard pairs (10x7 squares of 20 mm, so
/// 9x6 inner corners; pair 0 lies in the supply frame) and the rig's true
/// calibration as `true_calib.yaml`, for `planrun camera calibrate`.
pub fn write_boards(dir: &Path, rig: &Rig, noise_sd: f64) -> Result<usize, Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Images {
        message: format!("cannot create {}: {e}", dir.display()),
    })?;
    rig.calibration().write(&dir.join("true_calib.yaml"))?;
    let boards = super::render::calibration_boards();
    for (i, b) in boards.iter().enumerate() {
        let seed = 7000 + 2 * i as u64;
        write_png(
            &dir.join(format!("{i:04}_left.png")),
            &super::render::render_board(&rig.left, b, noise_sd, seed),
        )?;
        write_png(
            &dir.join(format!("{i:04}_right.png")),
            &super::render::render_board(&rig.right, b, noise_sd, seed + 1),
        )?;
    }
    Ok(boards.len())
}

pub fn write_png(path: &Path, img: &Image) -> Result<(), Error> {
    super::pipeline::write_image(path, &image_to_mat(img)?)
}
