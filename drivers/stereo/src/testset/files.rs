//! Measuring rendered cases with the pipeline, and writing test sets and
//! checkerboard pairs as image files.

use super::Case;
use crate::Error;
use crate::pipeline::{Options, Pipeline, StereoMeasurement, image_to_mat};
use crate::render::{Conditions, Image, Rig, render_mean, render_pair};
use std::path::Path;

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

/// Writes `n` pairs of the randomised set `seed` (varying only the factors
/// `only`, if given): `NNNN_left.png`, `NNNN_right.png`, `NNNN_calib.yaml`
/// (the calibration the pipeline is given, with its drawn error) and
/// `truth.csv` (index, l_mm, alpha_deg, beta_deg, seed, then every factor).
/// `progress` is called after each pair.
pub fn write_random_set(
    dir: &Path,
    n: usize,
    seed: u64,
    only: Option<&[&str]>,
    progress: &dyn Fn(),
) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Images {
        message: format!("cannot create {}: {e}", dir.display()),
    })?;
    let mut truth = String::from("index,l_mm,alpha_deg,beta_deg,seed");
    for f in super::FACTORS {
        truth.push(',');
        truth.push_str(f.name);
    }
    truth.push('\n');
    for i in 0..n {
        let rc = super::random_case(i, seed, only);
        let c = &rc.case;
        let (l, r) = render_pair(&rc.rig, &c.specimen, &rc.cond, c.seed);
        write_png(&dir.join(format!("{i:04}_left.png")), &l)?;
        write_png(&dir.join(format!("{i:04}_right.png")), &r)?;
        rc.calibration
            .write(&dir.join(format!("{i:04}_calib.yaml")))?;
        let b = &c.specimen.bend;
        truth.push_str(&format!(
            "{i},{},{},{},{}",
            b.l_mm, b.alpha_deg, b.beta_deg, c.seed
        ));
        for x in rc.factors {
            truth.push_str(&format!(",{x}"));
        }
        truth.push('\n');
        progress();
    }
    std::fs::write(dir.join("truth.csv"), truth).map_err(|e| Error::Images {
        message: format!("cannot write {}: {e}", dir.join("truth.csv").display()),
    })
}

/// Writes `pairs` of the standard rig's checkerboard pairs (10x7 squares of
/// 20 mm, so 9x6 inner corners; pair 0 lies in the supply frame) and the rig's true
/// calibration as `true_calib.yaml`, for `planrun camera calibrate`.
pub fn write_boards(dir: &Path, rig: &Rig, noise_sd: f64, pairs: usize) -> Result<usize, Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Images {
        message: format!("cannot create {}: {e}", dir.display()),
    })?;
    rig.calibration().write(&dir.join("true_calib.yaml"))?;
    let boards = crate::render::calibration_boards_n(rig, pairs);
    for (i, b) in boards.iter().enumerate() {
        let seed = 7000 + 2 * i as u64;
        write_png(
            &dir.join(format!("{i:04}_left.png")),
            &crate::render::render_board(&rig.left, b, noise_sd, seed),
        )?;
        write_png(
            &dir.join(format!("{i:04}_right.png")),
            &crate::render::render_board(&rig.right, b, noise_sd, seed + 1),
        )?;
    }
    Ok(boards.len())
}

/// Writes a rendered image (PNG, or JPEG by the path's extension).
pub fn write_png(path: &Path, img: &Image) -> Result<(), Error> {
    crate::pipeline::encode(
        path,
        &img.data,
        img.width,
        img.height,
        ::image::ExtendedColorType::L8,
    )
}
