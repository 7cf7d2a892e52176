//! The stereo camera's commands: `measure` (one pair: l, α, β and the
//! quality, `--debug` images), `render` (the simulated camera's pairs with
//! their truth and calibration, as a test set) and `camera` (calibrate from
//! checkerboard pairs, grab pairs from two webcams).

#[cfg(feature = "stereo")]
use crate::exit::RunEnded;
#[cfg(feature = "stereo")]
use anyhow::Context;
use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;
#[cfg(feature = "stereo")]
use stereo::calib::Calibration;
#[cfg(feature = "stereo")]
use stereo::pipeline::{Options, Pipeline, Status, read_image};
#[cfg(feature = "stereo")]
use stereo::render::{Conditions, Rig};
#[cfg(feature = "stereo")]
use stereo::{calibrate, debug, source, testset};

#[derive(Debug, Args)]
pub struct MeasureArgs {
    /// The stereo calibration file (OpenCV FileStorage YAML, docs/geometry.md).
    #[arg(long, value_name = "FILE")]
    pub calib: PathBuf,
    /// The left (camera 1) image.
    pub left: PathBuf,
    /// The right (camera 2) image.
    pub right: PathBuf,
    /// Print one JSON object (alpha_deg, beta_deg, l_mm, status, reason, quality, timings).
    #[arg(long)]
    pub json: bool,
    /// Write the rectified pair, disparity, mask, split-error curve and planes as PNGs into DIR.
    #[arg(long, value_name = "DIR")]
    pub debug: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Folder to write the set into (calib.yaml, NNNN_left.png, NNNN_right.png, truth.csv).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// One specimen bent by this β (degrees) instead of the accuracy grid.
    #[arg(long, allow_hyphen_values = true)]
    pub beta: Option<f64>,
    /// α of the one specimen, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub alpha: f64,
    /// l of the one specimen, mm.
    #[arg(long, default_value_t = 60.0)]
    pub l: f64,
    /// Every Nth case of the accuracy grid.
    #[arg(long, default_value_t = 1)]
    pub step: usize,
    /// Sensor noise, grey levels (sd).
    #[arg(long, default_value_t = 2.0)]
    pub noise: f64,
    /// The scene without a tape (the supply unit and the background only).
    #[arg(long)]
    pub empty: bool,
    /// Checkerboard pairs for `planrun camera calibrate` (9x6 inner corners,
    /// 20 mm squares; pair 0 in the supply frame) instead of tapes.
    #[arg(long, conflicts_with_all = ["beta", "empty"])]
    pub boards: bool,
    /// How many checkerboard pairs `--boards` writes.
    #[arg(long, default_value_t = 7, requires = "boards", value_parser = clap::value_parser!(u64).range(3..=200))]
    pub pairs: u64,
    /// A randomised set of N pairs instead of the accuracy grid: each pair
    /// draws its own rig, calibration error, look and scene (see
    /// docs/stereo.md), with its own NNNN_calib.yaml and its factors in
    /// truth.csv. `--seed` picks the set.
    #[arg(long, value_name = "N", conflicts_with_all = ["beta", "empty", "boards"], value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub random: Option<u64>,
    /// With `--random`: vary only these factors (comma-separated names), the
    /// others at their nominal values.
    #[arg(long, value_name = "NAMES", requires = "random", value_delimiter = ',')]
    pub vary: Vec<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(Debug, Args)]
pub struct CameraArgs {
    #[command(subcommand)]
    pub command: CameraCommand,
}

#[derive(Debug, Subcommand)]
pub enum CameraCommand {
    /// Calibrate the stereo camera from checkerboard pairs in DIR (PNG or JPEG:
    /// NNNN_left.png and NNNN_right.png, left_01.jpg and right_01.jpg, or
    /// left/ and right/ subfolders).
    Calibrate(CalibrateArgs),
    /// Grab synchronised pairs from two USB webcams into a folder.
    Grab(GrabArgs),
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Folder of checkerboard pairs.
    pub dir: PathBuf,
    /// Inner corners per row and column, as COLSxROWS (e.g. 9x6).
    #[arg(long, value_name = "COLSxROWS")]
    pub board: String,
    /// Side of one square, mm.
    #[arg(long, value_name = "MM")]
    pub square: f64,
    /// The pair whose board lies in the supply frame (origin at the clamp
    /// edge, x along the tape, z normal to it): it fixes T_supply_cam1.
    #[arg(long, default_value_t = 0)]
    pub supply_pair: usize,
    /// The calibration file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct GrabArgs {
    /// Left camera device (e.g. /dev/video0).
    #[arg(long)]
    pub left: String,
    /// Right camera device.
    #[arg(long)]
    pub right: String,
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// How many pairs.
    #[arg(long, default_value_t = 1)]
    pub count: usize,
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

#[cfg(feature = "stereo")]
pub fn measure(a: &MeasureArgs) -> Result<()> {
    let calib = Calibration::read(&a.calib)?;
    let left = read_image(&a.left)?;
    let right = read_image(&a.right)?;
    let mut pipeline = Pipeline::new(calib, Options::default())?;
    let (m, dbg) = pipeline
        .measure(&left, &right, a.debug.is_some())
        .map_err(|e| match e {
            stereo::Error::Calibration { message, .. } => stereo::Error::Calibration {
                path: a.calib.display().to_string(),
                message,
            },
            e => e,
        })?;
    if let (Some(dir), Some(d)) = (&a.debug, &dbg) {
        debug::write_debug(dir, d, &m)?;
        let (fl, fr) = pipeline.rectify_full(&left, &right)?;
        stereo::pipeline::write_image(&dir.join("rectified_full_left.png"), &fl)?;
        stereo::pipeline::write_image(&dir.join("rectified_full_right.png"), &fr)?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&m)?);
    } else {
        let q = &m.quality;
        match (m.l_mm, m.alpha_deg, m.beta_deg) {
            (Some(l), Some(al), Some(b)) => {
                println!(
                    "l {l:.2} mm   α {al:.2}°   β {b:.2}°   ({})",
                    m.status.as_str()
                )
            }
            _ => println!("not measured ({}): {}", m.status.as_str(), m.reason),
        }
        println!(
            "points {} (fixed side {}, free side {}); plane residuals {} / {} mm; β sd {}°, α sd {}°",
            q.points,
            q.fixed_points,
            q.free_points,
            opt(q.fixed_rms_mm, 3),
            opt(q.free_rms_mm, 3),
            opt(q.beta_sd_deg, 3),
            opt(q.alpha_sd_deg, 2)
        );
        let t = &m.timings;
        println!(
            "time: rectify {:.1} ms, matching {:.1} ms, segmentation {:.1} ms, split and fit {:.1} ms",
            t.rectify_ms, t.matching_ms, t.segmentation_ms, t.fit_ms
        );
    }
    if m.status != Status::Ok {
        return Err(RunEnded {
            code: crate::exit::UNMEASURED,
            message: format!(
                "the pair could not be measured reliably ({}): {}",
                m.status.as_str(),
                m.reason
            ),
        }
        .into());
    }
    Ok(())
}

#[cfg(feature = "stereo")]
fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.digits$}"))
}

#[cfg(feature = "stereo")]
pub fn render(a: &RenderArgs) -> Result<()> {
    let rig = Rig::standard();
    if a.boards {
        let n = testset::write_boards(&a.out, &rig, a.noise, a.pairs as usize)?;
        println!(
            "wrote {n} checkerboard pairs and true_calib.yaml to {}",
            a.out.display()
        );
        return Ok(());
    }
    if let Some(n) = a.random {
        for name in &a.vary {
            if !testset::FACTORS.iter().any(|f| f.name == name) {
                let names: Vec<&str> = testset::FACTORS.iter().map(|f| f.name).collect();
                return Err(crate::cmd::simulate::usage(format!(
                    "--vary: no factor `{name}` (factors: {})",
                    names.join(", ")
                )));
            }
        }
        let vary: Vec<&str> = a.vary.iter().map(String::as_str).collect();
        let only = (!vary.is_empty()).then_some(&vary[..]);
        let bar = indicatif::ProgressBar::new(n);
        testset::write_random_set(&a.out, n as usize, a.seed, only, &|| bar.inc(1))?;
        bar.finish_and_clear();
        println!(
            "wrote {n} randomised pairs, their calibrations and truth.csv to {}",
            a.out.display()
        );
        return Ok(());
    }
    let cond = Conditions {
        noise_sd: a.noise,
        ..Conditions::default()
    };
    let cases = match a.beta {
        Some(b) => vec![testset::Case {
            specimen: testset::specimen(a.l, a.alpha, b),
            seed: a.seed,
        }],
        None => testset::grid(a.step),
    };
    let cases: Vec<testset::Case> = cases
        .into_iter()
        .map(|mut c| {
            if a.empty {
                c.specimen.length_mm = 0.0;
            }
            c
        })
        .collect();
    testset::write_set(&a.out, &rig, &cases, &cond)?;
    println!(
        "wrote {} pairs, their truth and calib.yaml to {}",
        cases.len(),
        a.out.display()
    );
    Ok(())
}

#[cfg(feature = "stereo")]
pub fn camera(a: &CameraArgs) -> Result<()> {
    match &a.command {
        CameraCommand::Calibrate(c) => {
            let (cols, rows) = c
                .board
                .split_once('x')
                .and_then(|(x, y)| Some((x.parse::<i32>().ok()?, y.parse::<i32>().ok()?)))
                .filter(|(x, y)| *x >= 2 && *y >= 2)
                .with_context(|| {
                    format!(
                        "--board must be COLSxROWS inner corners, e.g. 9x6 (got {})",
                        c.board
                    )
                })?;
            let pairs = source::FolderSource::open(&c.dir)?.pairs().to_vec();
            let result = calibrate::calibrate_pairs(&pairs, (cols, rows), c.square, c.supply_pair)?;
            result.calibration.write(&c.out)?;
            for why in &result.left_out {
                println!("left out {why}");
            }
            let t = &result.timings;
            println!(
                "time: corners {:.2} s, cameras {:.2} s, stereo {:.2} s",
                t.corners_s, t.cameras_s, t.stereo_s
            );
            println!(
                "calibrated from {} of {} pairs: reprojection error {:.3} px; wrote {}",
                result.used,
                pairs.len(),
                result.calibration.reprojection_error_px.unwrap_or(f64::NAN),
                c.out.display()
            );
            Ok(())
        }
        CameraCommand::Grab(g) => {
            use source::CameraSource;
            let mut cam = source::WebcamPair::open(&g.left, &g.right, g.width, g.height)?;
            std::fs::create_dir_all(&g.out)
                .with_context(|| format!("cannot create {}", g.out.display()))?;
            for i in 0..g.count {
                let (l, r) = cam.grab()?;
                stereo::pipeline::write_image(&g.out.join(format!("{i:04}_left.png")), &l)?;
                stereo::pipeline::write_image(&g.out.join(format!("{i:04}_right.png")), &r)?;
            }
            println!("grabbed {} pairs into {}", g.count, g.out.display());
            Ok(())
        }
    }
}

#[cfg(not(feature = "stereo"))]
pub fn measure(_: &MeasureArgs) -> Result<()> {
    Err(crate::measurement::without_stereo("measure"))
}

#[cfg(not(feature = "stereo"))]
pub fn render(_: &RenderArgs) -> Result<()> {
    Err(crate::measurement::without_stereo("render"))
}

#[cfg(not(feature = "stereo"))]
pub fn camera(_: &CameraArgs) -> Result<()> {
    Err(crate::measurement::without_stereo("camera"))
}
