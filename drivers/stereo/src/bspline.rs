//! Cubic B-spline interpolation of images (Unser's recursive filter): the
//! stereo refinement reads the right image, and rectifies the flat sides'
//! images, through it. Pure Rust, without OpenCV.

/// The cubic B-spline coefficients that interpolate one row of samples
/// (Unser's recursive filter, mirror boundaries). The right image is read
/// through them: linear interpolation smooths it more at half-pixel shifts
/// than at whole ones, so that a match drifts towards whole pixels by up to
/// a few hundredths of a pixel, in a pattern that follows the disparity's
/// fraction across the tape and tilts the fitted planes. The B-spline's
/// drift is several times smaller.
pub fn bspline_coefficients(row: &[f32]) -> Vec<f32> {
    let z = 3f64.sqrt() - 2.0;
    let n = row.len();
    let mut c: Vec<f64> = row.iter().map(|&v| v as f64 * 6.0).collect();
    if n < 2 {
        return row.to_vec();
    }
    // The causal filter's start: the mirrored row's sum, to the precision
    // of f32 after 24 terms (|z|^24 < 1e-13).
    let mut zk = z;
    let mut start = c[0];
    for v in c.iter().take(n.min(24)).skip(1) {
        start += zk * v;
        zk *= z;
    }
    c[0] = start;
    for k in 1..n {
        c[k] += z * c[k - 1];
    }
    c[n - 1] = (z / (z * z - 1.0)) * (z * c[n - 2] + c[n - 1]);
    for k in (0..n - 1).rev() {
        c[k] = z * (c[k + 1] - c[k]);
    }
    c.into_iter().map(|v| v as f32).collect()
}

/// `bspline_coefficients` down every column of a row-major image, all
/// columns at once (row by row, so that the recursion runs over contiguous
/// rows).
pub fn bspline_columns(c: &mut [f32], w: usize) {
    let n = c.len() / w;
    if n < 2 {
        return;
    }
    let z = (3f64.sqrt() - 2.0) as f32;
    for v in c.iter_mut() {
        *v *= 6.0;
    }
    // The causal start: the first 24 rows' geometric sum.
    let mut start = c[..w].to_vec();
    let mut zk = z;
    for k in 1..n.min(24) {
        for (s, v) in start.iter_mut().zip(&c[k * w..(k + 1) * w]) {
            *s += zk * v;
        }
        zk *= z;
    }
    c[..w].copy_from_slice(&start);
    for k in 1..n {
        let (prev, cur) = c[(k - 1) * w..(k + 1) * w].split_at_mut(w);
        for (v, p) in cur.iter_mut().zip(prev.iter()) {
            *v += z * p;
        }
    }
    let g = z / (z * z - 1.0);
    let (prev, last) = c[(n - 2) * w..n * w].split_at_mut(w);
    for (v, p) in last.iter_mut().zip(prev.iter()) {
        *v = g * (z * p + *v);
    }
    for k in (0..n - 1).rev() {
        let (cur, next) = c[k * w..(k + 2) * w].split_at_mut(w);
        for (v, nx) in cur.iter_mut().zip(next.iter()) {
            *v = z * (nx - *v);
        }
    }
}

/// The cubic B-spline's weights of the coefficients at offsets -1, 0, 1, 2
/// for a point at `t` in [0, 1) past offset 0, and their derivatives.
pub fn bspline_weights(t: f64) -> ([f64; 4], [f64; 4]) {
    let u = 1.0 - t;
    let (t2, t3) = (t * t, t * t * t);
    (
        [
            u * u * u / 6.0,
            (4.0 - 6.0 * t2 + 3.0 * t3) / 6.0,
            (1.0 + 3.0 * t + 3.0 * t2 - 3.0 * t3) / 6.0,
            t3 / 6.0,
        ],
        [
            -0.5 * u * u,
            -2.0 * t + 1.5 * t2,
            0.5 + t - 1.5 * t2,
            0.5 * t2,
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolant of `c` (B-spline coefficients) at `x`.
    fn at(c: &[f32], x: f64) -> (f64, f64) {
        let x0 = x.floor();
        let (wv, wd) = bspline_weights(x - x0);
        let k = x0 as usize;
        (0..4).fold((0.0, 0.0), |(v, g), q| {
            (
                v + wv[q] * c[k - 1 + q] as f64,
                g + wd[q] * c[k - 1 + q] as f64,
            )
        })
    }

    #[test]
    fn the_bspline_interpolates_the_samples_and_follows_a_fine_texture() {
        // A texture of 4 px period, as fine as the speckle's.
        let f = |x: f64| 100.0 + 60.0 * (std::f64::consts::TAU * x / 4.0 + 0.3).sin();
        let row: Vec<f32> = (0..64).map(|i| f(i as f64) as f32).collect();
        let c = bspline_coefficients(&row);
        for (i, &v) in row.iter().enumerate().take(56).skip(8) {
            assert!((at(&c, i as f64).0 - v as f64).abs() < 1e-3, "sample {i}");
        }
        // Between the samples: B-spline and linear interpolation against
        // the texture itself, in grey levels and as a shift (error / slope).
        let (mut worst_b, mut worst_lin) = (0.0f64, 0.0f64);
        for k in 0..400 {
            let x = 20.0 + k as f64 * 0.0625;
            let truth = f(x);
            let (v, g) = at(&c, x);
            let i = x.floor() as usize;
            let t = x - x.floor();
            let lin = row[i] as f64 * (1.0 - t) + row[i + 1] as f64 * t;
            worst_b = worst_b.max((v - truth).abs());
            worst_lin = worst_lin.max((lin - truth).abs());
            let slope = (f(x + 1e-4) - f(x - 1e-4)) / 2e-4;
            assert!(
                (g - slope).abs() < 0.2 * 60.0,
                "slope at {x}: {g} vs {slope}"
            );
        }
        // Down columns, all at once, the same coefficients.
        let (w, h) = (3, row.len());
        let mut img: Vec<f32> = row.iter().flat_map(|&v| [v, 2.0 * v, 0.0]).collect();
        bspline_columns(&mut img, w);
        for y in 0..h {
            assert!((img[y * w] - c[y]).abs() < 1e-2, "column 0, row {y}");
            assert!(
                (img[y * w + 1] - 2.0 * c[y]).abs() < 2e-2,
                "column 1, row {y}"
            );
        }
        // Measured: 1.5 against 15.6 grey levels of a 60 amplitude.
        assert!(
            worst_b < 0.15 * worst_lin,
            "B-spline {worst_b}, linear {worst_lin}"
        );
    }
}
