//! The gains (achieved / commanded) pooled over the fulcrums of a side, the
//! monotone table, and the fulcrums the engine adds where the error curve
//! bends most.

use super::{FulcrumState, OffsetSearch};
use crate::params::heating_for;

impl OffsetSearch {
    /// Adds fulcrums where the first round's errors bend most, while the
    /// interpolation error removed is worth the specimens and the budget
    /// allows. Per side, the errors are fitted by e = c1·t + c2·t|t| (the
    /// springback fraction growing with the angle), whose curvature 2|c2|
    /// bounds linear interpolation's error over an interval h by 2|c2|h²/8.
    pub(super) fn refine_fulcrums(&mut self) {
        let Some(choice) = self.spec.choose.clone() else {
            return;
        };
        let per_fulcrum =
            (self.spec.replicates + 2 * self.spec.rounds * self.spec.validation_replicates) as f64;
        loop {
            let mut best: Option<(f64, f64)> = None; // (gain, new angle)
            for sign in [-1.0, 1.0] {
                let side: Vec<(f64, f64)> = self
                    .fulcrums
                    .iter()
                    .filter(|(t, s)| t.signum() == sign && s.before.is_some())
                    .map(|(t, s)| (*t, s.before.unwrap_or(0.0)))
                    .collect();
                if side.len() < 2 {
                    continue;
                }
                // Least squares for (c1, c2) on x1 = t, x2 = t|t|.
                let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
                for (t, e) in &side {
                    let (x1, x2) = (*t, t * t.abs());
                    a11 += x1 * x1;
                    a12 += x1 * x2;
                    a22 += x2 * x2;
                    b1 += x1 * e;
                    b2 += x2 * e;
                }
                let det = a11 * a22 - a12 * a12;
                if det.abs() < 1e-12 {
                    continue;
                }
                let c2 = (a11 * b2 - a12 * b1) / det;
                let mut all: Vec<f64> = self
                    .fulcrums
                    .iter()
                    .map(|f| f.0)
                    .filter(|t| t.signum() == sign)
                    .collect();
                all.sort_by(f64::total_cmp);
                for w in all.windows(2) {
                    let h = w[1] - w[0];
                    let removed = 2.0 * c2.abs() * h * h / 8.0 * 0.75;
                    let gain = removed - choice.cost_per_specimen_deg * per_fulcrum;
                    if h >= 5.0 && gain > 0.0 && best.is_none_or(|b| gain > b.0) {
                        best = Some((gain, (w[0] + w[1]).round() / 2.0));
                    }
                }
            }
            let Some((_, t)) = best else { break };
            if let Some(p) = &self.params
                && heating_for(p, t).is_none()
            {
                break;
            }
            if self.spec.cycles_for(self.fulcrums.len() + 1) > choice.budget {
                break;
            }
            self.fulcrums.push((t, FulcrumState::default()));
            self.fulcrums.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
    }
}

/// Each fulcrum's gain (achieved / commanded): its own least-squares estimate
/// from every specimen bent at it, shrunk towards the linear trend of the
/// gains over |angle| on its side by how uncertain it is against how much the
/// fulcrums really differ from the trend (an empirical-Bayes estimate). Where
/// the trend explains the fulcrums, noise is averaged over the side; where it
/// does not, each fulcrum keeps its own value.
///
/// Each comes with its standard error: the shrunk estimate's (the share
/// of its own variance it keeps, plus the trend's variance at its angle for
/// the share it borrows).
pub(super) fn pooled_gains(f: &[(f64, FulcrumState)], sigma: f64) -> Vec<Option<(f64, f64)>> {
    let own: Vec<Option<(f64, f64)>> = f
        .iter()
        .map(|(_, s)| {
            let sxx: f64 = s.obs.iter().map(|o| o.0 * o.0).sum();
            let sxy: f64 = s.obs.iter().map(|o| o.0 * o.1).sum();
            (sxx > 0.0).then(|| (sxy / sxx, sigma * sigma / sxx))
        })
        .collect();
    let mut out: Vec<Option<(f64, f64)>> =
        own.iter().map(|o| o.map(|(g, v)| (g, v.sqrt()))).collect();
    for sign in [-1.0, 1.0] {
        let idx: Vec<usize> = (0..f.len())
            .filter(|i| f[*i].0.signum() == sign && own[*i].is_some())
            .collect();
        if idx.len() < 3 {
            continue;
        }
        // Weighted linear trend g = a + b·|t|.
        let w: Vec<f64> = idx.iter().map(|i| 1.0 / own[*i].unwrap().1).collect();
        let x: Vec<f64> = idx.iter().map(|i| f[*i].0.abs()).collect();
        let y: Vec<f64> = idx.iter().map(|i| own[*i].unwrap().0).collect();
        let sw: f64 = w.iter().sum();
        let mx = w.iter().zip(&x).map(|(w, x)| w * x).sum::<f64>() / sw;
        let my = w.iter().zip(&y).map(|(w, y)| w * y).sum::<f64>() / sw;
        let sxx: f64 = w.iter().zip(&x).map(|(w, x)| w * (x - mx).powi(2)).sum();
        let sxy: f64 = w
            .iter()
            .zip(&x)
            .zip(&y)
            .map(|((w, x), y)| w * (x - mx) * (y - my))
            .sum();
        let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let trend = |x: f64| my + b * (x - mx);
        // Between-fulcrum variance beyond the noise (method of moments).
        let q: f64 = idx
            .iter()
            .zip(&w)
            .map(|(i, w)| w * (own[*i].unwrap().0 - trend(f[*i].0.abs())).powi(2))
            .sum();
        let tau2 = ((q - (idx.len() - 2) as f64)
            / (sw - w.iter().map(|w| w * w).sum::<f64>() / sw))
            .max(0.0);
        for i in idx {
            let (g, v) = own[i].unwrap();
            let x = f[i].0.abs();
            let t = trend(x);
            let keep = tau2 / (tau2 + v);
            let var_trend = 1.0 / sw
                + if sxx > 0.0 {
                    (x - mx).powi(2) / sxx
                } else {
                    0.0
                };
            let var = keep * v + (1.0 - keep).powi(2) * var_trend;
            out[i] = Some((t + keep * (g - t), var.sqrt()));
        }
    }
    out
}

/// Keeps target + correction increasing in |target| on each side.
pub(super) fn enforce_monotone(f: &mut [(f64, FulcrumState)]) {
    for sign in [-1.0, 1.0] {
        let mut idx: Vec<usize> = (0..f.len()).filter(|i| f[*i].0.signum() == sign).collect();
        idx.sort_by(|a, b| f[*a].0.abs().total_cmp(&f[*b].0.abs()));
        let mut floor = 0.0;
        for i in idx {
            let mag = (f[i].0 + f[i].1.correction).abs();
            if mag <= floor {
                f[i].1.correction = sign * (floor + 1e-3) - f[i].0;
            }
            floor = (f[i].0 + f[i].1.correction).abs();
        }
    }
}
