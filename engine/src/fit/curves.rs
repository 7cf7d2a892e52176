//! Parametric saturating models of u (the bend's magnitude) against dose, and
//! their least-squares fit (Levenberg-Marquardt with a numerical Jacobian; the
//! problems have three parameters and a handful of distinct points).

use super::{Data, aicc};
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// u = A / (1 + exp(−(x − x0)/w)): the molten fraction's sigmoid.
    Logistic,
    /// u = A·(1 − exp(−max(x − x0, 0)/τ)): no bend below a threshold, then an
    /// exponential approach to saturation.
    ThresholdExp,
    /// u = A·z/(z + K), z = max(x − x0, 0): a threshold, then a hyperbolic
    /// (heavier-tailed) approach to saturation.
    ThresholdHyp,
    /// u = A·σ((x − x0)/w)·(1 − c·exp(−max(x − x0, 0)/τ)): the line melts
    /// along a sigmoid, then springback decays on a second, slower scale
    /// (the two scales of docs/process-model.md and of the paper).
    TwoScale,
    /// Monotone, S-shaped, bounded piecewise-linear fit (no formula).
    Shape,
}

impl ModelKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            ModelKind::Logistic => "logistic",
            ModelKind::ThresholdExp => "threshold_exp",
            ModelKind::ThresholdHyp => "threshold_hyp",
            ModelKind::TwoScale => "two_scale",
            ModelKind::Shape => "shape",
        }
    }
}

/// A fitted curve u(x).
#[derive(Debug, Clone, PartialEq)]
pub enum Curve {
    Logistic {
        a: f64,
        x0: f64,
        w: f64,
    },
    ThresholdExp {
        a: f64,
        x0: f64,
        tau: f64,
    },
    ThresholdHyp {
        a: f64,
        x0: f64,
        k: f64,
    },
    TwoScale {
        a: f64,
        x0: f64,
        w: f64,
        c: f64,
        tau: f64,
    },
    /// Knots (x, u), linearly interpolated, constant beyond the ends.
    Shape {
        x: Vec<f64>,
        u: Vec<f64>,
    },
}

impl Curve {
    pub fn kind(&self) -> ModelKind {
        match self {
            Curve::Logistic { .. } => ModelKind::Logistic,
            Curve::ThresholdExp { .. } => ModelKind::ThresholdExp,
            Curve::ThresholdHyp { .. } => ModelKind::ThresholdHyp,
            Curve::TwoScale { .. } => ModelKind::TwoScale,
            Curve::Shape { .. } => ModelKind::Shape,
        }
    }

    pub fn eval(&self, x: f64) -> f64 {
        match self {
            Curve::Logistic { a, x0, w } => a / (1.0 + (-(x - x0) / w).exp()),
            Curve::ThresholdExp { a, x0, tau } => a * (1.0 - (-(x - x0).max(0.0) / tau).exp()),
            Curve::ThresholdHyp { a, x0, k } => {
                let z = (x - x0).max(0.0);
                a * z / (z + k)
            }
            Curve::TwoScale { a, x0, w, c, tau } => {
                let z = x - x0;
                a / (1.0 + (-z / w).exp()) * (1.0 - c * (-z.max(0.0) / tau).exp())
            }
            Curve::Shape { x: xs, u } => interpolate(xs, u, x),
        }
    }

    fn params(&self) -> Vec<f64> {
        match self {
            Curve::Logistic { a, x0, w } => vec![*a, *x0, w.ln()],
            Curve::ThresholdExp { a, x0, tau } => vec![*a, *x0, tau.ln()],
            Curve::ThresholdHyp { a, x0, k } => vec![*a, *x0, k.ln()],
            // c in (0, 1) through its logit.
            Curve::TwoScale { a, x0, w, c, tau } => {
                vec![*a, *x0, w.ln(), (c / (1.0 - c)).ln(), tau.ln()]
            }
            Curve::Shape { u, .. } => u.clone(),
        }
    }

    fn from_params(kind: ModelKind, p: &[f64]) -> Curve {
        match kind {
            ModelKind::Logistic => Curve::Logistic {
                a: p[0],
                x0: p[1],
                w: p[2].exp(),
            },
            ModelKind::ThresholdExp => Curve::ThresholdExp {
                a: p[0],
                x0: p[1],
                tau: p[2].exp(),
            },
            ModelKind::ThresholdHyp => Curve::ThresholdHyp {
                a: p[0],
                x0: p[1],
                k: p[2].exp(),
            },
            ModelKind::TwoScale => Curve::TwoScale {
                a: p[0],
                x0: p[1],
                w: p[2].exp(),
                c: 1.0 / (1.0 + (-p[3]).exp()),
                tau: p[4].exp(),
            },
            ModelKind::Shape => unreachable!("the shape fit has no parametric form"),
        }
    }

    /// The number of fitted parameters of a parametric model.
    pub fn parameters(kind: ModelKind) -> usize {
        match kind {
            ModelKind::TwoScale => 5,
            _ => 3,
        }
    }

    /// Named parameters, for reports.
    pub fn named_params(&self) -> Vec<(String, f64)> {
        match self {
            Curve::Logistic { a, x0, w } => {
                vec![("a".into(), *a), ("x0".into(), *x0), ("w".into(), *w)]
            }
            Curve::ThresholdExp { a, x0, tau } => {
                vec![("a".into(), *a), ("x0".into(), *x0), ("tau".into(), *tau)]
            }
            Curve::ThresholdHyp { a, x0, k } => {
                vec![("a".into(), *a), ("x0".into(), *x0), ("k".into(), *k)]
            }
            Curve::TwoScale { a, x0, w, c, tau } => vec![
                ("a".into(), *a),
                ("x0".into(), *x0),
                ("w".into(), *w),
                ("c".into(), *c),
                ("tau".into(), *tau),
            ],
            Curve::Shape { x, u } => x
                .iter()
                .zip(u)
                .map(|(x, u)| (format!("u({x})"), *u))
                .collect(),
        }
    }
}

pub(crate) fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    for i in 1..xs.len() {
        if x <= xs[i] {
            let t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
            return ys[i - 1] + t * (ys[i] - ys[i - 1]);
        }
    }
    *ys.last().expect("a curve has knots")
}

/// A fitted model with its quality.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelFit {
    pub model: ModelKind,
    pub params: Vec<(String, f64)>,
    /// Root mean square residual over all observations, degrees.
    pub rmse_deg: f64,
    pub aicc: f64,
    /// Number of parameters and of observations.
    pub k: usize,
    pub n: usize,
    /// The fitted β (not u) sampled over the data's range, for plots.
    pub samples: Vec<[f64; 2]>,
    #[serde(skip)]
    pub curve: Curve,
}

impl ModelFit {
    /// Samples the curve as β = sign·u at `points` values over [lo, hi].
    pub fn sample(&mut self, lo: f64, hi: f64, sign: f64, points: usize) {
        self.samples = (0..points)
            .map(|i| {
                let x = lo + (hi - lo) * i as f64 / (points - 1).max(1) as f64;
                [x, sign * self.curve.eval(x)]
            })
            .collect();
    }

    pub fn new(curve: Curve, data: &Data, k: usize) -> ModelFit {
        let sse = data.sse(|x| curve.eval(x));
        let n = data.total();
        ModelFit {
            model: curve.kind(),
            params: curve.named_params(),
            rmse_deg: (sse / n as f64).sqrt(),
            aicc: aicc(sse, n, k),
            k,
            n,
            samples: Vec::new(),
            curve,
        }
    }
}

/// Fits a parametric model; `None` when the data are too few or the fit does
/// not converge to finite parameters.
pub fn fit(kind: ModelKind, data: &Data) -> Option<ModelFit> {
    let k = Curve::parameters(kind);
    // A model needs more distinct values than parameters to be tested
    // against the data at all.
    if data.x.len() < 3 || (k > 3 && data.x.len() <= k) {
        return None;
    }
    let best = starts(kind, data)
        .into_iter()
        .filter_map(|p0| levenberg_marquardt(kind, data, p0))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let curve = Curve::from_params(kind, &best.0);
    Some(ModelFit::new(curve, data, k))
}

/// Refits from a known good start (bootstrap replicates).
pub fn refit(curve: &Curve, data: &Data) -> Option<Curve> {
    let kind = curve.kind();
    levenberg_marquardt(kind, data, curve.params()).map(|(p, _)| Curve::from_params(kind, &p))
}

fn starts(kind: ModelKind, d: &Data) -> Vec<Vec<f64>> {
    let top = d
        .mean
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max)
        .max(1.0);
    let (lo, hi) = (d.x[0], *d.x.last().expect("non-empty"));
    let span = (hi - lo).max(1e-3);
    // Where the data first pass half their top: the knee's neighbourhood.
    let half =
        d.x.iter()
            .zip(&d.mean)
            .find(|(_, m)| **m >= 0.5 * top)
            .map(|(x, _)| *x)
            .unwrap_or(lo);
    let mut out = Vec::new();
    for frac in [0.05, 0.15, 0.4] {
        for shift in [-0.5, -0.15, 0.0, 0.15] {
            let x0 = half + shift * span;
            let width = (frac * span).ln();
            match kind {
                ModelKind::Logistic => out.push(vec![top, x0, width]),
                ModelKind::ThresholdExp => out.push(vec![top, x0 - 0.5 * frac * span, width]),
                ModelKind::ThresholdHyp => {
                    out.push(vec![1.05 * top, x0 - 0.5 * frac * span, width])
                }
                ModelKind::TwoScale => {
                    for (c, tau) in [(0.08, 0.3), (0.15, 0.8)] {
                        out.push(vec![
                            top / (1.0 - 0.5 * c),
                            x0,
                            width,
                            (c / (1.0 - c)).ln(),
                            (tau * span).ln(),
                        ]);
                    }
                }
                ModelKind::Shape => {}
            }
        }
    }
    out
}

fn residuals(kind: ModelKind, d: &Data, p: &[f64]) -> DVector<f64> {
    let c = Curve::from_params(kind, p);
    DVector::from_iterator(
        d.x.len(),
        d.x.iter()
            .zip(&d.mean)
            .zip(&d.n)
            .map(|((x, m), n)| (*n as f64).sqrt() * (c.eval(*x) - m)),
    )
}

fn levenberg_marquardt(kind: ModelKind, d: &Data, p0: Vec<f64>) -> Option<(Vec<f64>, f64)> {
    let (p, cost) = least_squares(|p| residuals(kind, d, p), p0)?;
    finite(p, cost)
}

/// Levenberg-Marquardt with a central-difference Jacobian: minimises the
/// squared norm of `residuals` from `p0`; `None` when it leaves the finite.
pub(crate) fn least_squares(
    residuals: impl Fn(&[f64]) -> DVector<f64>,
    p0: Vec<f64>,
) -> Option<(Vec<f64>, f64)> {
    let mut p = p0;
    let mut r = residuals(&p);
    let mut cost = r.norm_squared();
    if !cost.is_finite() {
        return None;
    }
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let np = p.len();
        let mut j = DMatrix::zeros(r.len(), np);
        for k in 0..np {
            let h = 1e-6 * p[k].abs().max(1e-3);
            let mut pp = p.clone();
            pp[k] += h;
            let mut pm = p.clone();
            pm[k] -= h;
            let col = (residuals(&pp) - residuals(&pm)) / (2.0 * h);
            j.set_column(k, &col);
        }
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for k in 0..np {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-9);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let cand: Vec<f64> = p.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            let rc = residuals(&cand);
            let c = rc.norm_squared();
            if c.is_finite() && c < cost {
                let done = (cost - c) <= 1e-12 * cost.max(1e-12) || step.norm() < 1e-10;
                p = cand;
                r = rc;
                cost = c;
                lambda = (lambda * 0.3).max(1e-12);
                improved = true;
                if done {
                    return Some((p, cost));
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (p.iter().all(|x| x.is_finite())).then_some((p, cost))
}

fn finite(p: Vec<f64>, cost: f64) -> Option<(Vec<f64>, f64)> {
    (p.iter().all(|x| x.is_finite())
        && cost.is_finite()
        && p[2] < 10.0
        && p.get(4).is_none_or(|t| *t < 10.0))
    .then_some((p, cost))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(c: &Curve, xs: &[f64], noise: &[f64]) -> Data {
        let obs: Vec<(f64, f64)> = xs
            .iter()
            .enumerate()
            .map(|(i, x)| (*x, c.eval(*x) + noise[i % noise.len()]))
            .collect();
        Data::new(&obs)
    }

    #[test]
    fn recovers_known_logistic() {
        let truth = Curve::Logistic {
            a: 43.0,
            x0: 2.8,
            w: 0.2,
        };
        let xs: Vec<f64> = (0..15).map(|i| 1.5 + 0.25 * i as f64).collect();
        let d = data(&truth, &xs, &[0.0]);
        let f = fit(ModelKind::Logistic, &d).unwrap();
        let Curve::Logistic { a, x0, w } = f.curve else {
            panic!()
        };
        assert!(
            (a - 43.0).abs() < 1e-4 && (x0 - 2.8).abs() < 1e-5 && (w - 0.2).abs() < 1e-5,
            "{a} {x0} {w}"
        );
        assert!(f.rmse_deg < 1e-5);
    }

    #[test]
    fn recovers_known_threshold_exp_with_noise() {
        let truth = Curve::ThresholdExp {
            a: 42.0,
            x0: -0.4,
            tau: 0.45,
        };
        let xs: Vec<f64> = (0..11).flat_map(|i| [0.25 * i as f64; 3]).collect();
        let d = data(&truth, &xs, &[0.3, -0.3, 0.0, 0.1, -0.1]);
        let f = fit(ModelKind::ThresholdExp, &d).unwrap();
        let Curve::ThresholdExp { a, x0, tau } = f.curve else {
            panic!()
        };
        assert!(
            (a - 42.0).abs() < 0.3 && (x0 + 0.4).abs() < 0.1 && (tau - 0.45).abs() < 0.1,
            "{a} {x0} {tau}"
        );
    }

    /// The two-scale model takes the process's own curve: a sigmoid's rise,
    /// then a slow tail that the one-scale models flatten.
    #[test]
    fn recovers_known_two_scale() {
        let truth = Curve::TwoScale {
            a: 43.0,
            x0: 0.3,
            w: 0.2,
            c: 0.12,
            tau: 0.7,
        };
        let xs: Vec<f64> = (0..13).flat_map(|i| [0.25 * i as f64; 2]).collect();
        let d = data(&truth, &xs, &[0.2, -0.2, 0.1, 0.0, -0.1]);
        let f = fit(ModelKind::TwoScale, &d).unwrap();
        assert_eq!(f.k, 5);
        for x in [0.5, 1.0, 2.0, 3.0] {
            assert!(
                (f.curve.eval(x) - truth.eval(x)).abs() < 0.3,
                "at {x}: {} against {}",
                f.curve.eval(x),
                truth.eval(x)
            );
        }
        // Five parameters are not fitted to five distinct values.
        let few = Data::new(&[
            (0.0, 1.0),
            (1.0, 30.0),
            (2.0, 40.0),
            (3.0, 42.0),
            (4.0, 43.0),
        ]);
        assert!(fit(ModelKind::TwoScale, &few).is_none());
        assert!(fit(ModelKind::Logistic, &few).is_some());
    }

    #[test]
    fn aggregates_replicates() {
        let d = Data::new(&[(1.0, 2.0), (0.0, 1.0), (1.0, 4.0)]);
        assert_eq!(d.x, vec![0.0, 1.0]);
        assert_eq!(d.mean, vec![1.0, 3.0]);
        assert_eq!(d.n, vec![1, 2]);
        assert!((d.sse_within - 2.0).abs() < 1e-12);
    }
}
