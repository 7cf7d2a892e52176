//! The shape-constrained fit: at each distinct parameter value a level u_j,
//! chosen by least squares subject to what the physics says of the curve:
//! non-decreasing in dose, between 0 (no bend) and the commanded angle (the
//! cell cannot overbend), and S-shaped (slopes rise up to one knee, then fall:
//! no bend below a threshold, saturation above). For each candidate knee the
//! problem is a small convex QP, solved with clarabel; the best knee wins.

use super::Data;
use super::curves::{Curve, ModelFit};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};

/// Fits the S-shaped monotone curve bounded by `u_max`.
pub fn fit(data: &Data, u_max: f64) -> Option<ModelFit> {
    let m = data.x.len();
    if m < 2 {
        return None;
    }
    let knees: Vec<usize> = if m < 3 { vec![0] } else { (0..m - 1).collect() };
    let best = knees
        .into_iter()
        .filter_map(|k| solve(data, u_max, k))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let curve = Curve::Shape {
        x: data.x.clone(),
        u: best.0,
    };
    // Effective parameters: the distinct levels the fit kept apart.
    let k = distinct(curve_levels(&curve));
    Some(ModelFit::new(curve, data, k))
}

fn curve_levels(c: &Curve) -> &[f64] {
    match c {
        Curve::Shape { u, .. } => u,
        _ => &[],
    }
}

fn distinct(u: &[f64]) -> usize {
    1 + u.windows(2).filter(|w| (w[1] - w[0]).abs() > 1e-6).count()
}

/// The QP with the slope rising up to segment `knee` and falling after it.
fn solve(d: &Data, u_max: f64, knee: usize) -> Option<(Vec<f64>, f64)> {
    let m = d.x.len();
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    for j in 0..m {
        rows.push((vec![(j, -1.0)], 0.0)); // u_j ≥ 0
        rows.push((vec![(j, 1.0)], u_max)); // u_j ≤ u_max
    }
    for j in 0..m - 1 {
        rows.push((vec![(j, 1.0), (j + 1, -1.0)], 0.0)); // u_j ≤ u_{j+1}
    }
    // Slope s_j = (u_{j+1} − u_j)/(x_{j+1} − x_j); s_j ≤ s_{j+1} before the
    // knee, s_j ≥ s_{j+1} after it.
    for j in 0..m.saturating_sub(2) {
        let h0 = d.x[j + 1] - d.x[j];
        let h1 = d.x[j + 2] - d.x[j + 1];
        // s_{j+1} − s_j as coefficients of u_j, u_{j+1}, u_{j+2}.
        let diff = [
            (j, 1.0 / h0),
            (j + 1, -1.0 / h0 - 1.0 / h1),
            (j + 2, 1.0 / h1),
        ];
        let sign = if j < knee { -1.0 } else { 1.0 };
        rows.push((diff.iter().map(|(i, c)| (*i, sign * c)).collect(), 0.0));
    }

    let u = weighted_least_squares(&d.n, &d.mean, &rows)?;
    let sse = d.sse(|x| super::curves::interpolate(&d.x, &u, x));
    Some((u, sse))
}

/// The levels u minimising Σ n_j (u_j − mean_j)² subject to `rows` (each
/// Σ c·u ≤ b): a QP with P = 2·diag(n), q = −2·n·mean, solved with clarabel;
/// `None` when it is not solved.
pub(crate) fn weighted_least_squares(
    n: &[usize],
    mean: &[f64],
    rows: &[(Vec<(usize, f64)>, f64)],
) -> Option<Vec<f64>> {
    let m = n.len();
    let p = CscMatrix::new(
        m,
        m,
        (0..=m).collect(),
        (0..m).collect(),
        n.iter().map(|n| 2.0 * *n as f64).collect(),
    );
    let q: Vec<f64> = n
        .iter()
        .zip(mean)
        .map(|(n, y)| -2.0 * *n as f64 * y)
        .collect();
    let a = csc(rows, m);
    let b: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let cones = [NonnegativeConeT(rows.len())];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    )
    .then(|| solver.solution.x.clone())
}

/// Column-compressed matrix from sparse rows.
fn csc(rows: &[(Vec<(usize, f64)>, f64)], ncols: usize) -> CscMatrix<f64> {
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); ncols];
    for (i, (row, _)) in rows.iter().enumerate() {
        for (j, v) in row {
            cols[*j].push((i, *v));
        }
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for col in cols {
        for (i, v) in col {
            rowval.push(i);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), ncols, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotone_data_fit_exactly() {
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0];
        let us = [0.0, 5.0, 30.0, 40.0, 42.0];
        let d = Data::new(&xs.iter().cloned().zip(us).collect::<Vec<_>>());
        let f = fit(&d, 45.0).unwrap();
        // An interior-point solution sits a little inside active constraints.
        assert!(f.rmse_deg < 1e-2, "{}", f.rmse_deg);
    }

    #[test]
    fn enforces_monotone_bounded_s_shape() {
        // A dip and an overshoot that the physics rules out.
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let us = [0.0, 10.0, 8.0, 40.0, 47.0, 44.0];
        let d = Data::new(&xs.iter().cloned().zip(us).collect::<Vec<_>>());
        let f = fit(&d, 45.0).unwrap();
        let Curve::Shape { u, .. } = &f.curve else {
            panic!()
        };
        for w in u.windows(2) {
            assert!(w[1] >= w[0] - 1e-6, "not monotone: {u:?}");
        }
        assert!(u.iter().all(|v| *v <= 45.0 + 1e-6 && *v >= -1e-6), "{u:?}");
        let slopes: Vec<f64> = u.windows(2).map(|w| w[1] - w[0]).collect();
        let peak = slopes
            .iter()
            .cloned()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
            .0;
        for j in 0..slopes.len() - 1 {
            if j < peak {
                assert!(slopes[j + 1] >= slopes[j] - 1e-5, "{slopes:?}");
            } else {
                assert!(slopes[j + 1] <= slopes[j] + 1e-5, "{slopes:?}");
            }
        }
    }
}
