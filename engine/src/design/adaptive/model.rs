//! The model strategy over one parameter: fit the saturating models, draw
//! their bootstrap, and measure where a specimen most reduces the variance of
//! the decision; stop when the decision is known to the resolution.

use super::{AdaptiveSearch, BOOT_1D, LACK_OF_FIT, Step};
use crate::fit::choose::{decide, ensemble, fit_models, refit, resample, residual_variance};
use crate::fit::uncertainty::adequate_weights;
use crate::fit::{Curve, Data, ModelFit};

impl AdaptiveSearch {
    pub(super) fn model_step_1d(&mut self) -> Step {
        let measured = self.measured_1d();
        let data = Data::new(&measured);
        let target = self.target_deg().abs();
        let [lo, hi] = self.spec.ranges[0];
        if data.x.len() < 3 {
            return Step::Probe(vec![self.largest_gap(&data.x, lo, hi)]);
        }
        let top = data.mean.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if top < 0.1 * target && data.x.last().is_some_and(|x| *x >= hi - 1e-9) {
            return Step::Done(format!(
                "no bend up to {} = {hi} (largest |β| {top:.1}°): no threshold in range; widen the range",
                self.spec.factors[0]
            ));
        }
        let ens = match self.trusted_ensemble(&data, target) {
            Ok(ens) => ens,
            Err(step) => return step,
        };
        let cap = self.overheat_cap().map(|c| c[0]).unwrap_or(f64::INFINITY);
        let cands: Vec<f64> = self.axis(0, 200).into_iter().filter(|x| *x < cap).collect();
        if cands.is_empty() {
            return Step::Done("every candidate overheats a specimen".into());
        }
        let times: Vec<f64> = cands.iter().map(|x| self.time_1d(*x)).collect();
        let (curves, sigma2) = self.bootstrap_1d(&ens, &data, target);
        if curves.len() < 4 {
            return Step::Fallback("the bootstrap of the models did not converge".into());
        }
        let sigma2 = sigma2.max(0.09);
        let devs: Vec<Vec<f64>> = curves
            .iter()
            .map(|(c, ..)| cands.iter().map(|x| (c.eval(*x) - target).abs()).collect())
            .collect();
        let weights: Vec<f64> = curves.iter().map(|c| c.1).collect();
        let wsum: f64 = weights.iter().sum();
        let mean_dev: Vec<f64> = (0..cands.len())
            .map(|i| {
                devs.iter()
                    .zip(&weights)
                    .map(|(d, w)| w * d[i])
                    .sum::<f64>()
                    / wsum
            })
            .collect();
        let (best, _) = decide(&self.objective, &mean_dev, &times);
        let decisions: Vec<f64> = devs
            .iter()
            .map(|d| cands[decide(&self.objective, d, &times).0])
            .collect();
        // A decision is known only once the data can test the models it
        // comes from: with fewer distinct values than parameters + 2, every
        // model nearly interpolates them, they agree by construction and
        // their bootstrap states that agreement as certainty.
        let most_parameters = ens.iter().map(|(f, _)| f.k).max().unwrap_or(0);
        let testable = data.x.len() >= most_parameters + 2;
        if let Some(r) = self.spec.resolution_s.filter(|_| testable) {
            // The confidence to stop on counts every model the data do not
            // reject alike (as the choice's interval does).
            let shares: Vec<f64> = curves.iter().map(|c| c.2).collect();
            let within: f64 = decisions
                .iter()
                .zip(&shares)
                .filter(|(x, _)| (*x - cands[best]).abs() <= r + 1e-9)
                .map(|(_, w)| w)
                .sum::<f64>()
                / shares.iter().sum::<f64>();
            if within >= self.spec.confidence {
                return Step::Done(format!(
                    "decision {} = {} known to ±{r} s with confidence {:.2} (asked {})",
                    self.spec.factors[0], cands[best], within, self.spec.confidence
                ));
            }
        }
        // Until the models can be tested, a specimen at a value already
        // measured cannot tell them apart: measure a new one.
        let measured: &[f64] = if testable { &[] } else { &data.x };
        match self.pick_1d(&curves, &cands, &decisions, best, sigma2, measured) {
            Some(pick) => Step::Probe(vec![cands[pick]]),
            None => Step::Probe(vec![self.largest_gap(&data.x, lo, hi)]),
        }
    }

    /// The models fitted to the measurements, or why the model strategy
    /// cannot go on.
    fn trusted_ensemble(&self, data: &Data, target: f64) -> Result<Vec<(ModelFit, f64)>, Step> {
        let fits = fit_models(data, target);
        let ens = ensemble(&fits, self.model);
        if ens.is_empty() {
            return Err(Step::Fallback("no model could be fitted".into()));
        }
        // The shape assumption fails when even the best model misses the
        // measurements by far more than their noise (a response that falls
        // again, a step, a fault in the cell): then no model can be trusted
        // to say where to measure.
        let best_rmse = ens
            .iter()
            .map(|(f, _)| f.rmse_deg)
            .fold(f64::INFINITY, f64::min);
        if best_rmse > LACK_OF_FIT * self.spec.noise_deg {
            return Err(Step::Fallback(format!(
                "the models miss the measurements by {best_rmse:.1}° RMS (noise ~{:.1}°): the response does not have the assumed shape",
                self.spec.noise_deg
            )));
        }
        Ok(ens)
    }

    /// The ensemble: each fit's bootstrap replicates with two weights, the
    /// model's Akaike weight (for the decision) and its share among the
    /// models the data do not reject (for the confidence); and the least
    /// (shrunk) noise variance of the fits.
    fn bootstrap_1d(
        &self,
        ens: &[(ModelFit, f64)],
        data: &Data,
        target: f64,
    ) -> (Vec<(Curve, f64, f64)>, f64) {
        let mut rng = self.rng();
        let mut curves = Vec::new();
        let mut sigma2 = f64::INFINITY;
        let shares = adequate_weights(ens, data, None);
        for ((fit, w), share) in ens.iter().zip(shares) {
            let s2 = self.shrunk_variance(residual_variance(fit, data), data.total(), fit.k);
            sigma2 = sigma2.min(s2);
            let most = w.max(share);
            let count = ((BOOT_1D as f64 * most).round() as usize).max(usize::from(most > 0.02));
            for _ in 0..count {
                let d = resample(&fit.curve, data, s2, &mut rng);
                if let Some(c) = refit(fit, &d, target) {
                    curves.push((c, w / count as f64, share / count as f64));
                }
            }
        }
        (curves, sigma2)
    }

    /// The candidate whose measurement most reduces the decision's variance,
    /// leaving out the values in `measured`; `None` when every candidate
    /// is left out.
    fn pick_1d(
        &self,
        curves: &[(Curve, f64, f64)],
        cands: &[f64],
        decisions: &[f64],
        best: usize,
        sigma2: f64,
        measured: &[f64],
    ) -> Option<usize> {
        let weights: Vec<f64> = curves.iter().map(|c| c.1).collect();
        let preds: Vec<Vec<f64>> = curves
            .iter()
            .map(|(c, ..)| cands.iter().map(|x| c.eval(*x)).collect())
            .collect();
        let score = |i: usize| -> f64 {
            let y: Vec<f64> = preds.iter().map(|p| p[i]).collect();
            reduction(&[decisions], &y, &weights, sigma2)
        };
        // Measure where the decision may plausibly lie (its bootstrap 5–95 %
        // range, widened by two candidate steps): there a specimen informs
        // the decision whatever the true curve's form, while far points
        // inform it only through the models' shape, which may be wrong.
        let (q_lo, q_hi) = weighted_range(decisions, &weights, 0.05, 0.95);
        let margin = 2.0 * self.spec.step_s + 1e-9;
        let fresh = |i: &usize| !measured.iter().any(|x| (x - cands[*i]).abs() < 1e-9);
        let best = if fresh(&best) {
            best
        } else {
            (0..cands.len()).filter(fresh).min_by(|a, b| {
                (cands[*a] - cands[best])
                    .abs()
                    .total_cmp(&(cands[*b] - cands[best]).abs())
            })?
        };
        let pick = (0..cands.len())
            .filter(|i| cands[*i] >= q_lo - margin && cands[*i] <= q_hi + margin)
            .filter(fresh)
            .map(|i| (i, score(i)))
            .max_by(|a, b| {
                a.1.total_cmp(&b.1).then(
                    // Ties: nearer the current decision.
                    (cands[b.0] - cands[best])
                        .abs()
                        .total_cmp(&(cands[a.0] - cands[best]).abs()),
                )
            })
            .map(|(i, s)| if s > 1e-12 { i } else { best })
            .unwrap_or(best);
        Some(pick)
    }

    /// The residual variance pooled with the assumed noise as 3 prior degrees
    /// of freedom: a fit through a handful of points nearly interpolates them,
    /// and its own residuals would make the bootstrap far too confident.
    pub(super) fn shrunk_variance(&self, s2: f64, n: usize, k: usize) -> f64 {
        const PRIOR_DOF: f64 = 3.0;
        let dof = n.saturating_sub(k) as f64;
        (s2 * dof + PRIOR_DOF * self.spec.noise_deg.powi(2)) / (dof + PRIOR_DOF)
    }
}

/// The weighted `lo` and `hi` quantiles of `v`.
pub(super) fn weighted_range(v: &[f64], w: &[f64], lo: f64, hi: f64) -> (f64, f64) {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|a, b| v[*a].total_cmp(&v[*b]));
    let total: f64 = w.iter().sum();
    let q = |p: f64| {
        let mut acc = 0.0;
        for i in &idx {
            acc += w[*i];
            if acc >= p * total {
                return v[*i];
            }
        }
        v[*idx.last().expect("non-empty")]
    };
    (q(lo), q(hi))
}

/// How much measuring y (predicted per ensemble member, plus noise σ²)
/// reduces the variance of the decisions (one slice per decided
/// coordinate), in the linear-Gaussian update: Σ Cov(d, y)² / (Var y + σ²).
pub(super) fn reduction(decisions: &[&[f64]], y: &[f64], w: &[f64], sigma2: f64) -> f64 {
    let wsum: f64 = w.iter().sum();
    let mean = |v: &[f64]| v.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() / wsum;
    let my = mean(y);
    let var_y = y
        .iter()
        .zip(w)
        .map(|(a, b)| b * (a - my).powi(2))
        .sum::<f64>()
        / wsum;
    decisions
        .iter()
        .map(|d| {
            let md = mean(d);
            let cov = d
                .iter()
                .zip(y)
                .zip(w)
                .map(|((a, b), c)| c * (a - md) * (b - my))
                .sum::<f64>()
                / wsum;
            cov * cov / (var_y + sigma2)
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduction_prefers_informative_points() {
        // Decisions track y at the first candidate, not at the second.
        let d = [1.0, 2.0, 3.0, 4.0];
        let y1 = [10.0, 20.0, 30.0, 40.0];
        let y2 = [5.0, 5.0, 5.0, 5.0];
        let w = [1.0; 4];
        assert!(reduction(&[&d], &y1, &w, 1.0) > 1.0);
        assert_eq!(reduction(&[&d], &y2, &w, 1.0), 0.0);
    }
}
