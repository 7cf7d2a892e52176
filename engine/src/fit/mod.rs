//! Models of β against one process parameter, fitted from measured cycles, and
//! the choice of that parameter under the plan's objective.
//!
//! Fits work in the sign-normalised magnitude u = β·sign(target), so that every
//! model is increasing in dose and bounded by the commanded angle. The
//! parametric saturating models ([`curves`]) are fitted by Levenberg-Marquardt;
//! a shape-constrained fit ([`shape`]: monotone, S-shaped, bounded; a
//! constrained least-squares problem solved with clarabel) checks them without
//! assuming a formula. The choice ([`choose`]) decides on the expected
//! |deviation| over a parametric bootstrap of each model, averaged over the
//! models with Akaike weights: a decision under the fit's uncertainty, which
//! keeps it off the steep side of the curve when the data cannot pin the knee
//! down, rather than a decision on one best-fit curve. Its interval and
//! confidence ([`uncertainty`]) are shared among every model the data do not
//! reject, with the scatter's estimate and its degrees of freedom.

pub mod choose;
pub mod curves;
pub mod shape;
pub mod surface;
pub mod uncertainty;

pub use choose::{ChoiceReport, Chosen, GroupFit, ModelWeight, choose};
pub use curves::{Curve, ModelFit, ModelKind};

/// Measured magnitudes aggregated per distinct parameter value.
#[derive(Debug, Clone, PartialEq)]
pub struct Data {
    /// Distinct parameter values, ascending.
    pub x: Vec<f64>,
    /// Mean of u at each value.
    pub mean: Vec<f64>,
    /// Observations at each value.
    pub n: Vec<usize>,
    /// Σ (u − mean)² within the values: the pure-error part of any fit's SSE.
    pub sse_within: f64,
}

impl Data {
    /// Aggregates (x, u) observations.
    pub fn new(obs: &[(f64, f64)]) -> Data {
        let mut sorted = obs.to_vec();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut d = Data {
            x: Vec::new(),
            mean: Vec::new(),
            n: Vec::new(),
            sse_within: 0.0,
        };
        let mut i = 0;
        while i < sorted.len() {
            let x = sorted[i].0;
            let mut j = i;
            while j < sorted.len() && (sorted[j].0 - x).abs() <= 1e-9 * x.abs().max(1.0) {
                j += 1;
            }
            let ys: Vec<f64> = sorted[i..j].iter().map(|o| o.1).collect();
            let m = ys.iter().sum::<f64>() / ys.len() as f64;
            d.sse_within += ys.iter().map(|y| (y - m).powi(2)).sum::<f64>();
            d.x.push(x);
            d.mean.push(m);
            d.n.push(ys.len());
            i = j;
        }
        d
    }

    pub fn total(&self) -> usize {
        self.n.iter().sum()
    }

    /// SSE of predictions `f` at the distinct values, over all observations.
    pub fn sse(&self, f: impl Fn(f64) -> f64) -> f64 {
        self.sse_within
            + self
                .x
                .iter()
                .zip(&self.mean)
                .zip(&self.n)
                .map(|((x, m), n)| *n as f64 * (m - f(*x)).powi(2))
                .sum::<f64>()
    }
}

/// Corrected Akaike information criterion for a least-squares fit with `k`
/// parameters to `n` observations; the plain AIC where the correction is
/// undefined (n ≤ k + 1), so that tiny designs still compare their models.
pub fn aicc(sse: f64, n: usize, k: usize) -> f64 {
    let n_f = n as f64;
    let k_f = k as f64;
    let base = n_f * (sse.max(1e-12) / n_f).ln() + 2.0 * k_f;
    if n > k + 1 {
        base + 2.0 * k_f * (k_f + 1.0) / (n_f - k_f - 1.0)
    } else {
        base
    }
}
