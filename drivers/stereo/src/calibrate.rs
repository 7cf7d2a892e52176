//! Stereo calibration from checkerboard pairs with OpenCV (what the paper did
//! in Matlab): corners in both images, each camera's intrinsics, then
//! cv::stereoCalibrate for R and T, and T_supply_cam1 from one pair whose
//! board lies in the supply frame (its first inner corner at the origin, its
//! first row of corners along x, its first column along y, as
//! cv::findChessboardCorners orders them). The result is a docs/geometry.md
//! calibration file's content with its RMS reprojection error, the pairs
//! left out (and why) and each stage's time.

use super::calib::Calibration;
use super::par;
use super::pipeline::read_image;
use crate::Error;
use crate::cvmat::{cv, values};
use nalgebra::{Matrix3, Matrix4, Vector3};
use opencv::calib3d;
use opencv::core::{self, Mat, MatTraitConst, Point2f, Point3f, Size, TermCriteria, Vector};
use opencv::imgproc;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub struct CalibrationResult {
    pub calibration: Calibration,
    /// Pairs in which both images showed the whole board.
    pub used: usize,
    /// The pairs left out, each as a sentence naming the pair and why.
    pub left_out: Vec<String>,
    pub timings: Timings,
}

/// Wall time of each stage, seconds.
#[derive(Debug, Clone, Copy, Default)]
pub struct Timings {
    /// Reading the images and finding the board's corners in them.
    pub corners_s: f64,
    /// cv::calibrateCamera of each camera.
    pub cameras_s: f64,
    /// cv::stereoCalibrate and the supply pair's pose.
    pub stereo_s: f64,
}

/// The width the board is first looked for at, px, by the sector-based
/// search (about 20 ms on a 1280x720 image shrunk to it); where it does not
/// find the whole board there, it looks at twice the width, up to the full
/// image (`board_in_view`).
const SEARCH_WIDTH_PX: i32 = 320;

/// `grey` shrunk by `scale` (area averaging).
fn shrink(grey: &Mat, scale: f64) -> Result<Mat, Error> {
    let mut small = Mat::default();
    imgproc::resize(
        grey,
        &mut small,
        Size::new(0, 0),
        scale,
        scale,
        imgproc::INTER_AREA,
    )
    .map_err(cv)?;
    Ok(small)
}

/// cv::findChessboardCorners, in its order (the supply pair's pose depends on
/// which corner is first). FAST_CHECK gives up at once on an image without a
/// board.
fn classic(grey: &Mat, pattern: Size) -> Result<Option<Vector<Point2f>>, Error> {
    let flags = calib3d::CALIB_CB_ADAPTIVE_THRESH
        | calib3d::CALIB_CB_NORMALIZE_IMAGE
        | calib3d::CALIB_CB_FAST_CHECK;
    let mut pts = Vector::<Point2f>::new();
    let found = calib3d::find_chessboard_corners(grey, pattern, &mut pts, flags).map_err(cv)?;
    Ok(found.then_some(pts))
}

/// Whether the whole board is in view, by cv::findChessboardCornersSB at
/// `scale`, then at twice that, up to the full image. The sector-based
/// search gives up in a fifth of a second on a full 1280x720 image that
/// shows part of the board, where cv::findChessboardCorners (OpenCV 4.6) can
/// take half a minute.
fn board_in_view(grey: &Mat, pattern: Size, mut scale: f64) -> Result<bool, Error> {
    loop {
        let mut pts = Vector::<Point2f>::new();
        let img = if scale < 1.0 {
            shrink(grey, scale)?
        } else {
            grey.try_clone().map_err(cv)?
        };
        if calib3d::find_chessboard_corners_sb(&img, pattern, &mut pts, 0).map_err(cv)? {
            return Ok(true);
        }
        if scale >= 1.0 {
            return Ok(false);
        }
        scale = (2.0 * scale).min(1.0);
    }
}

/// The board's inner corners, refined to a tenth of a pixel, or None if the
/// whole board is not in view. The sector-based search decides that first:
/// the classic search, whose corner order the supply frame's pose follows,
/// can take seconds on an image showing part of the board, and a fifth of a
/// second to give up on a board too small for it; on a whole board in view
/// it takes a few milliseconds on the image halved. cv::cornerSubPix then
/// refines the corners on the full image.
fn corners(img: &Mat, pattern: Size) -> Result<Option<Vector<Point2f>>, Error> {
    let grey = match img.channels() {
        3 | 4 => {
            let code = if img.channels() == 3 {
                imgproc::COLOR_BGR2GRAY
            } else {
                imgproc::COLOR_BGRA2GRAY
            };
            let mut g = Mat::default();
            imgproc::cvt_color(img, &mut g, code, 0).map_err(cv)?;
            g
        }
        _ => img.try_clone().map_err(cv)?,
    };
    let scale = (SEARCH_WIDTH_PX as f64 / grey.cols() as f64).min(1.0);
    if !board_in_view(&grey, pattern, scale)? {
        return Ok(None);
    }
    // The whole board is in view: the classic search is quick, and quicker
    // on the image halved (its squares still a dozen pixels and more).
    let mut pts = None;
    if grey.cols() >= 2 * SEARCH_WIDTH_PX {
        pts = classic(&shrink(&grey, 0.5)?, pattern)?.map(|p| {
            p.iter()
                .map(|q| Point2f::new((q.x + 0.5) * 2.0 - 0.5, (q.y + 0.5) * 2.0 - 0.5))
                .collect::<Vector<Point2f>>()
        });
    }
    if pts.is_none() {
        pts = classic(&grey, pattern)?;
    }
    let Some(mut pts) = pts else {
        return Ok(None);
    };
    let crit = TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 50, 1e-4)
        .map_err(cv)?;
    imgproc::corner_sub_pix(&grey, &mut pts, Size::new(5, 5), Size::new(-1, -1), crit)
        .map_err(cv)?;
    Ok(Some(pts))
}

fn mat3(m: &Mat) -> Result<Matrix3<f64>, Error> {
    Ok(Matrix3::from_row_slice(&values(m)?.2))
}

/// Calibrates from pairs of images of a board with `pattern` = (columns,
/// rows) inner corners of `square_mm`.
pub fn calibrate_pairs(
    pairs: &[(PathBuf, PathBuf)],
    pattern: (i32, i32),
    square_mm: f64,
    supply_pair: usize,
) -> Result<CalibrationResult, Error> {
    let board = board_points(pattern, square_mm);
    let t0 = Instant::now();
    let v = find_boards(pairs, pattern, &board, supply_pair)?;
    let t1 = Instant::now();
    let crit = TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 100, 1e-7)
        .map_err(cv)?;
    let (s, cameras_s) = calibrate_stereo(&v, crit)?;
    let t_supply_cam1 = supply_from_cam1(&board, &v.supply_corners, &s.k1, &s.d1)?;
    let total = t1.elapsed().as_secs_f64();
    Ok(CalibrationResult {
        calibration: Calibration {
            image_width: v.size.width as u32,
            image_height: v.size.height as u32,
            k1: mat3(&s.k1)?,
            d1: values(&s.d1)?.2,
            k2: mat3(&s.k2)?,
            d2: values(&s.d2)?.2,
            r: mat3(&s.r)?,
            t: Vector3::from_row_slice(&values(&s.t)?.2),
            t_supply_cam1,
            reprojection_error_px: Some(s.rms),
        },
        used: v.obj.len(),
        left_out: v.left_out,
        timings: Timings {
            corners_s: (t1 - t0).as_secs_f64(),
            cameras_s,
            stereo_s: total - cameras_s,
        },
    })
}

/// The board's inner corners in its own frame, row by row, mm.
fn board_points(pattern: (i32, i32), square_mm: f64) -> Vector<Point3f> {
    let mut board = Vector::<Point3f>::new();
    for r in 0..pattern.1 {
        for c in 0..pattern.0 {
            board.push(Point3f::new(
                (c as f64 * square_mm) as f32,
                (r as f64 * square_mm) as f32,
                0.0,
            ));
        }
    }
    board
}

/// The pairs that show the whole board in both images: the board's points
/// and each camera's corners per pair, the images' size, the supply pair's
/// corners in camera 1, and the pairs left out with their reasons.
struct Views {
    obj: Vector<Vector<Point3f>>,
    img1: Vector<Vector<Point2f>>,
    img2: Vector<Vector<Point2f>>,
    size: Size,
    supply_corners: Vector<Point2f>,
    left_out: Vec<String>,
}

/// One pair's images' sizes and each image's corners (None: no whole board).
type Found = (Size, Size, Option<Vector<Point2f>>, Option<Vector<Point2f>>);

fn find_in_pair(l: &Path, r: &Path, pattern: Size) -> Result<Found, Error> {
    let (li, ri) = (read_image(l)?, read_image(r)?);
    Ok((
        li.size().map_err(cv)?,
        ri.size().map_err(cv)?,
        corners(&li, pattern)?,
        corners(&ri, pattern)?,
    ))
}

/// Which images of a pair lack the board, as a phrase.
fn missing(c1: bool, c2: bool) -> &'static str {
    match (c1, c2) {
        (false, false) => "in neither image",
        (false, true) => "in the left image",
        _ => "in the right image",
    }
}

fn find_boards(
    pairs: &[(PathBuf, PathBuf)],
    pattern: (i32, i32),
    board: &Vector<Point3f>,
    supply_pair: usize,
) -> Result<Views, Error> {
    let bad = |m: String| Error::Images { message: m };
    let size_pat = Size::new(pattern.0, pattern.1);
    // The pairs are independent: one per core (OpenCV's corner search runs
    // on one).
    let found = par::map(pairs, |(l, r)| find_in_pair(l, r, size_pat));
    let (mut obj, mut img1, mut img2) = (
        Vector::<Vector<Point3f>>::new(),
        Vector::<Vector<Point2f>>::new(),
        Vector::<Vector<Point2f>>::new(),
    );
    let mut size: Option<Size> = None;
    let mut supply_corners = None;
    let mut left_out = Vec::new();
    for (i, ((lp, rp), f)) in pairs.iter().zip(found).enumerate() {
        let (ls, rs, c1, c2) = f?;
        check_size(lp, ls, rp, rs, size)?;
        size = Some(ls);
        let (Some(c1), Some(c2)) = (&c1, &c2) else {
            let why = format!(
                "the whole {}x{} board was not found {}",
                pattern.0,
                pattern.1,
                missing(c1.is_some(), c2.is_some())
            );
            if i == supply_pair {
                return Err(bad(format!(
                    "the supply pair (number {i}: {} and {}) cannot be used: {why}; \
                     choose another with --supply-pair",
                    lp.display(),
                    rp.display()
                )));
            }
            left_out.push(format!(
                "pair {i} ({} and {}): {why}",
                lp.display(),
                rp.display()
            ));
            continue;
        };
        if i == supply_pair {
            supply_corners = Some(c1.clone());
        }
        obj.push(board.clone());
        img1.push(c1.clone());
        img2.push(c2.clone());
    }
    let size = size.ok_or_else(|| bad("no pairs".into()))?;
    enough_views(obj.len(), pattern, &left_out)?;
    let supply_corners = supply_corners.ok_or_else(|| {
        bad(format!(
            "there is no pair number {supply_pair} (--supply-pair counts from 0; {} pairs)",
            pairs.len()
        ))
    })?;
    Ok(Views {
        obj,
        img1,
        img2,
        size,
        supply_corners,
        left_out,
    })
}

/// Every image of the set has one size: the first pair's.
fn check_size(lp: &Path, ls: Size, rp: &Path, rs: Size, first: Option<Size>) -> Result<(), Error> {
    if ls == rs && first.is_none_or(|s| s == ls) {
        return Ok(());
    }
    Err(Error::Images {
        message: format!(
            "{} ({}x{}) and {} ({}x{}): all images must have one size{}",
            lp.display(),
            ls.width,
            ls.height,
            rp.display(),
            rs.width,
            rs.height,
            first.map_or(String::new(), |s| format!(
                " (the first pair's: {}x{})",
                s.width, s.height
            ))
        ),
    })
}

/// A stereo calibration needs the board in both images of 3 pairs or more.
fn enough_views(views: usize, pattern: (i32, i32), left_out: &[String]) -> Result<(), Error> {
    if views >= 3 {
        return Ok(());
    }
    Err(Error::Images {
        message: format!(
            "the {}x{} board was found in both images of only {} pairs (at least 3 needed){}",
            pattern.0,
            pattern.1,
            views,
            if left_out.is_empty() {
                String::new()
            } else {
                format!("; left out: {}", left_out.join("; "))
            }
        ),
    })
}

/// Both cameras' intrinsics and distortion, camera 2's pose in camera 1's
/// frame, and the RMS reprojection error, px.
struct Stereo {
    k1: Mat,
    d1: Mat,
    k2: Mat,
    d2: Mat,
    r: Mat,
    t: Mat,
    rms: f64,
}

/// Each camera's intrinsics on its own, then cv::stereoCalibrate from them;
/// with the seconds the cameras took.
fn calibrate_stereo(v: &Views, crit: TermCriteria) -> Result<(Stereo, f64), Error> {
    let t0 = Instant::now();
    let mono = |pts: &Vector<Vector<Point2f>>| -> Result<(Mat, Mat), Error> {
        let (mut k, mut d) = (Mat::default(), Mat::default());
        let (mut rv, mut tv) = (Vector::<Mat>::new(), Vector::<Mat>::new());
        calib3d::calibrate_camera(
            &v.obj, pts, v.size, &mut k, &mut d, &mut rv, &mut tv, 0, crit,
        )
        .map_err(cv)?;
        Ok((k, d))
    };
    // The cameras are independent, and cv::calibrateCamera runs on one core.
    let (c1, c2) = par::join(|| mono(&v.img1), || mono(&v.img2));
    let ((mut k1, mut d1), (mut k2, mut d2)) = (c1?, c2?);
    let cameras_s = t0.elapsed().as_secs_f64();
    let (mut r, mut t, mut e, mut f) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    let rms = calib3d::stereo_calibrate(
        &v.obj,
        &v.img1,
        &v.img2,
        &mut k1,
        &mut d1,
        &mut k2,
        &mut d2,
        v.size,
        &mut r,
        &mut t,
        &mut e,
        &mut f,
        calib3d::CALIB_USE_INTRINSIC_GUESS,
        crit,
    )
    .map_err(cv)?;
    Ok((
        Stereo {
            k1,
            d1,
            k2,
            d2,
            r,
            t,
            rms,
        },
        cameras_s,
    ))
}

/// T_supply_cam1 from the supply pair's board pose in camera 1 (the board
/// is the supply frame).
fn supply_from_cam1(
    board: &Vector<Point3f>,
    supply_corners: &Vector<Point2f>,
    k1: &Mat,
    d1: &Mat,
) -> Result<Matrix4<f64>, Error> {
    let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
    calib3d::solve_pnp(
        board,
        supply_corners,
        k1,
        d1,
        &mut rvec,
        &mut tvec,
        false,
        calib3d::SOLVEPNP_ITERATIVE,
    )
    .map_err(cv)?;
    let mut rb = Mat::default();
    calib3d::rodrigues(&rvec, &mut rb, &mut core::no_array()).map_err(cv)?;
    // The board → camera 1 transform; the board is the supply frame.
    let (rb, tb) = (mat3(&rb)?, Vector3::from_row_slice(&values(&tvec)?.2));
    let mut cam1_from_supply = Matrix4::identity();
    cam1_from_supply.fixed_view_mut::<3, 3>(0, 0).copy_from(&rb);
    cam1_from_supply.fixed_view_mut::<3, 1>(0, 3).copy_from(&tb);
    cam1_from_supply
        .try_inverse()
        .ok_or_else(|| Error::OpenCv("singular board pose".into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Rig, calibration_boards, render_board};
    use crate::testset::write_png;

    #[test]
    fn calibrating_rendered_boards_finds_the_renderers_cameras() {
        let rig = Rig::standard();
        let dir = std::env::temp_dir().join(format!("planrun-calib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut pairs = Vec::new();
        for (i, b) in calibration_boards().iter().enumerate() {
            let (lp, rp) = (
                dir.join(format!("{i:04}_left.png")),
                dir.join(format!("{i:04}_right.png")),
            );
            write_png(&lp, &render_board(&rig.left, b, 1.0, i as u64)).unwrap();
            write_png(&rp, &render_board(&rig.right, b, 1.0, 100 + i as u64)).unwrap();
            pairs.push((lp, rp));
        }
        // A pair whose right image misses the board (it is out of view).
        let mut away = calibration_boards()[1].clone();
        away.pose.translation.vector.y += 1000.0;
        let (lp, rp) = (dir.join("0007_left.png"), dir.join("0007_right.png"));
        write_png(
            &lp,
            &render_board(&rig.left, &calibration_boards()[1], 1.0, 7),
        )
        .unwrap();
        write_png(&rp, &render_board(&rig.right, &away, 1.0, 107)).unwrap();
        pairs.insert(3, (lp, rp));
        let res = calibrate_pairs(&pairs, (9, 6), 20.0, 0).unwrap();
        let c = res.calibration;
        let truth = rig.calibration();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(res.used, 7);
        assert_eq!(res.left_out.len(), 1, "{:?}", res.left_out);
        let why = &res.left_out[0];
        assert!(
            why.starts_with("pair 3 ")
                && why.contains("0007_right.png")
                && why.contains("right image"),
            "{why}"
        );
        let rms = c.reprojection_error_px.unwrap();
        println!(
            "reprojection error {rms:.3} px; fx1 {:.2} (true {:.2}); |T - T_true| {:.3} mm",
            c.k1[(0, 0)],
            truth.k1[(0, 0)],
            (c.t - truth.t).norm()
        );
        assert!(rms < 0.3, "reprojection error {rms} px");
        for (k, kt) in [(&c.k1, &truth.k1), (&c.k2, &truth.k2)] {
            for (i, j) in [(0, 0), (1, 1), (0, 2), (1, 2)] {
                assert!(
                    (k[(i, j)] - kt[(i, j)]).abs() < 5.0,
                    "K {i}{j}: {} vs {}",
                    k[(i, j)],
                    kt[(i, j)]
                );
            }
        }
        assert!((c.t - truth.t).norm() < 0.5, "T {:?} vs {:?}", c.t, truth.t);
        let dr = (c.r.transpose() * truth.r).trace();
        let angle = ((dr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 0.1, "R differs by {angle}°");
        let dt = c.t_supply_cam1 - truth.t_supply_cam1;
        assert!(
            dt.fixed_view::<3, 1>(0, 3).norm() < 1.5,
            "T_supply_cam1 {dt}"
        );
        assert!(
            dt.fixed_view::<3, 3>(0, 0).norm() < 0.005,
            "T_supply_cam1 {dt}"
        );
    }
}
