//! `--debug` images of one measurement: the rectified pair, the disparity,
//! the segmentation mask, the split-error curve (the paper's Fig. 8) and the
//! two fitted planes with their points (Fig. 9, seen along the bending line
//! and from below), drawn with OpenCV.

use super::fit::{P3, Plane};
use super::pipeline::{DebugData, StereoMeasurement, write_image};
use crate::Error;
use crate::cvmat::cv;
use opencv::core::{self, Mat, Point, Scalar};
use opencv::imgproc;
use std::path::Path;

/// Writes the debug images into `dir` (created if needed); returns their paths.
pub fn write_debug(
    dir: &Path,
    d: &DebugData,
    m: &StereoMeasurement,
) -> Result<Vec<std::path::PathBuf>, Error> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Images {
        message: format!("cannot create {}: {e}", dir.display()),
    })?;
    let mut out = Vec::new();
    let mut put = |name: &str, img: &Mat| -> Result<(), Error> {
        let p = dir.join(name);
        write_image(&p, img)?;
        out.push(p);
        Ok(())
    };
    put("rectified_left.png", &d.left)?;
    put("rectified_right.png", &d.right)?;
    let mut disp8 = Mat::default();
    core::normalize(
        &d.disparity,
        &mut disp8,
        0.0,
        255.0,
        core::NORM_MINMAX,
        core::CV_8U,
        &core::no_array(),
    )
    .map_err(cv)?;
    let mut color = Mat::default();
    imgproc::apply_color_map(&disp8, &mut color, imgproc::COLORMAP_JET).map_err(cv)?;
    put("disparity.png", &color)?;
    put("mask.png", &d.mask)?;
    put("split_error.png", &curve_plot(d, m)?)?;
    put("planes.png", &planes_plot(d)?)?;
    Ok(out)
}

fn canvas(w: i32, h: i32) -> Result<Mat, Error> {
    Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(255.0)).map_err(cv)
}

fn text(img: &mut Mat, s: &str, at: Point) -> Result<(), Error> {
    imgproc::put_text(
        img,
        s,
        at,
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.5,
        Scalar::all(0.0),
        1,
        imgproc::LINE_AA,
        false,
    )
    .map_err(cv)
}

fn line(img: &mut Mat, a: Point, b: Point, color: Scalar, t: i32) -> Result<(), Error> {
    imgproc::line(img, a, b, color, t, imgproc::LINE_AA, 0).map_err(cv)
}

/// The normalised error of the best split at each split position.
fn curve_plot(d: &DebugData, m: &StereoMeasurement) -> Result<Mat, Error> {
    let (w, h, pad) = (800, 450, 60);
    let mut img = canvas(w, h)?;
    text(
        &mut img,
        "normalised split error (mm^2) over split position (mm)",
        Point::new(pad, 25),
    )?;
    let Some(split) = &d.split else {
        text(
            &mut img,
            &format!("no split: {}", m.reason),
            Point::new(pad, 60),
        )?;
        return Ok(img);
    };
    let c = &split.curve;
    if c.len() < 2 {
        return Ok(img);
    }
    let (x0, x1) = (c[0].0, c[c.len() - 1].0);
    let ymax = c.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-9);
    let px = |x: f64| pad + ((x - x0) / (x1 - x0).max(1e-9) * (w - 2 * pad) as f64) as i32;
    let py = |y: f64| h - pad - (y / ymax * (h - 2 * pad) as f64) as i32;
    line(
        &mut img,
        Point::new(pad, h - pad),
        Point::new(w - pad, h - pad),
        Scalar::all(0.0),
        1,
    )?;
    line(
        &mut img,
        Point::new(pad, h - pad),
        Point::new(pad, pad),
        Scalar::all(0.0),
        1,
    )?;
    for s in c.windows(2) {
        line(
            &mut img,
            Point::new(px(s[0].0), py(s[0].1)),
            Point::new(px(s[1].0), py(s[1].1)),
            Scalar::new(200.0, 0.0, 0.0, 0.0),
            2,
        )?;
    }
    let bx = px(split.offset_mm);
    line(
        &mut img,
        Point::new(bx, h - pad),
        Point::new(bx, pad),
        Scalar::new(0.0, 0.0, 220.0, 0.0),
        1,
    )?;
    text(&mut img, &format!("{x0:.0}"), Point::new(pad, h - pad + 20))?;
    text(
        &mut img,
        &format!("{x1:.0}"),
        Point::new(w - pad - 20, h - pad + 20),
    )?;
    text(&mut img, &format!("{ymax:.3}"), Point::new(5, pad))?;
    text(
        &mut img,
        &format!(
            "split at {:.1} mm, line angle {:.1} deg; one plane {:.3}, two planes {:.3}",
            split.offset_mm,
            split.angle.to_degrees(),
            split.single_error,
            split.error
        ),
        Point::new(pad, h - 15),
    )?;
    Ok(img)
}

/// The points of both sides and their planes, in two views: along the
/// supply frame's y (x–z) and from below (x–y).
fn planes_plot(d: &DebugData) -> Result<Mat, Error> {
    let (w, h) = (1000, 500);
    let mut img = canvas(w, h)?;
    let Some((fixed, free, p1, p2)) = &d.sides else {
        text(&mut img, "no planes fitted", Point::new(20, 30))?;
        return Ok(img);
    };
    let all: Vec<&P3> = fixed.iter().chain(free.iter()).collect();
    let lo = all.iter().fold(P3::repeat(f64::INFINITY), |a, p| a.inf(p));
    let hi = all
        .iter()
        .fold(P3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
    let span = (hi - lo).max().max(1.0);
    let scale = 450.0 / span;
    let views: [(i32, usize, usize, &str); 2] =
        [(0, 0, 2, "x-z (along y)"), (500, 0, 1, "x-y (from below)")];
    for (ox, a, b, name) in views {
        text(&mut img, name, Point::new(ox + 10, 20))?;
        let to = |p: &P3| {
            Point::new(
                ox + 25 + ((p[a] - lo[a]) * scale) as i32,
                h - 25 - ((p[b] - lo[b]) * scale) as i32,
            )
        };
        for (pts, color) in [
            (fixed, Scalar::new(200.0, 80.0, 0.0, 0.0)),
            (free, Scalar::new(0.0, 80.0, 220.0, 0.0)),
        ] {
            for p in pts.iter().step_by((pts.len() / 3000).max(1)) {
                imgproc::circle(&mut img, to(p), 1, color, -1, imgproc::LINE_8, 0).map_err(cv)?;
            }
        }
        if b == 2 {
            for (pl, pts) in [(p1, fixed), (p2, free)] {
                draw_plane_trace(&mut img, pl, pts, &to)?;
            }
        }
    }
    text(
        &mut img,
        &format!(
            "fixed: {} pts, rms {:.2} mm   free: {} pts, rms {:.2} mm",
            p1.n, p1.rms_mm, p2.n, p2.rms_mm
        ),
        Point::new(10, h - 5),
    )?;
    Ok(img)
}

/// The plane's trace in the x–z view over its points' x range (at y = 0).
fn draw_plane_trace(
    img: &mut Mat,
    pl: &Plane,
    pts: &[P3],
    to: &dyn Fn(&P3) -> Point,
) -> Result<(), Error> {
    if pl.normal.z.abs() < 1e-6 {
        return Ok(());
    }
    let (x0, x1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.x), b.max(p.x))
        });
    let z_at = |x: f64| {
        pl.point.z
            - (pl.normal.x * (x - pl.point.x) + pl.normal.y * (0.0 - pl.point.y)) / pl.normal.z
    };
    line(
        img,
        to(&P3::new(x0, 0.0, z_at(x0))),
        to(&P3::new(x1, 0.0, z_at(x1))),
        Scalar::new(0.0, 0.0, 0.0, 0.0),
        2,
    )
}
