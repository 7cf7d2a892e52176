//! The uncertainty a choice states beside its value: the scatter's
//! estimate (a group's, or pooled over the groups) and the draws of a noise
//! variance from it, and the models the data do not reject, among which the
//! interval and the confidence are shared.

use super::Data;
use super::choose::residual_variance;
use super::curves::ModelFit;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The scatter of the measured β about the curve, as a variance and the
/// degrees of freedom it is estimated from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Noise {
    pub sigma2: f64,
    pub dof: usize,
}

impl Noise {
    /// A group's own: the residuals of its leading model (the largest
    /// Akaike weight).
    fn of(ensemble: &[(ModelFit, f64)], data: &Data) -> Option<Noise> {
        let (m, _) = ensemble.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
        let dof = data.total().checked_sub(m.k).filter(|d| *d > 0)?;
        Some(Noise {
            sigma2: data.sse(|x| m.curve.eval(x)) / dof as f64,
            dof,
        })
    }

    /// A variance drawn from what the residuals say of it (σ²·ν/χ²_ν, its
    /// posterior under the usual flat prior), so that a bootstrap knows its
    /// noise is estimated from few degrees of freedom.
    pub(crate) fn draw(&self, sigma2: f64, rng: &mut ChaCha8Rng) -> f64 {
        let nu = self.dof as f64;
        let chi2: f64 = rng.sample(rand_distr::ChiSquared::new(nu).expect("nu > 0"));
        sigma2 * nu / chi2.max(1e-9)
    }
}

/// The noise pooled over the groups (each group's leading model, its
/// residuals over their degrees of freedom): the scatter is the cell's and
/// the measurement's, the same in every group, and a factorial's groups of a
/// few points each would alone state it from one or two degrees of freedom.
/// `None` when no group has any.
pub(crate) fn pooled_noise<'a>(
    groups: impl Iterator<Item = (&'a [(ModelFit, f64)], &'a Data)>,
) -> Option<Noise> {
    let (mut sse, mut dof) = (0.0, 0usize);
    for n in groups.filter_map(|(ensemble, data)| Noise::of(ensemble, data)) {
        sse += n.sigma2 * n.dof as f64;
        dof += n.dof;
    }
    (dof > 0).then(|| Noise {
        sigma2: sse / dof as f64,
        dof,
    })
}

/// Each model's share of the decisions an interval or a confidence is taken
/// from: equal among the models the data do not reject, none for the
/// others. Models that fit about as well but disagree where the data say
/// little (a slow tail past the knee) then all widen the interval; Akaike's
/// weights, right for the point choice, would give nearly all of it to the
/// model with the fewest parameters and state its bias as certainty.
/// A model is rejected when its residuals are beyond the 95th percentile of
/// χ² at the noise of the best-fitting model.
/// `noise` is the scatter's estimate where there is one (pooled over the
/// groups), else the best fit's.
pub(crate) fn adequate_weights(
    ensemble: &[(ModelFit, f64)],
    data: &Data,
    noise: Option<Noise>,
) -> Vec<f64> {
    let n = data.total();
    let sigma2 = noise
        .map(|n| n.sigma2)
        .unwrap_or_else(|| {
            ensemble
                .iter()
                .map(|(g, _)| residual_variance(g, data))
                .fold(f64::INFINITY, f64::min)
        })
        .max(1e-12);
    let adequate: Vec<bool> = ensemble
        .iter()
        .map(|(f, _)| {
            let nu = n.saturating_sub(f.k).max(1) as f64;
            data.sse(|x| f.curve.eval(x)) / sigma2 <= chi2_95(nu)
        })
        .collect();
    let count = adequate.iter().filter(|a| **a).count();
    if count == 0 {
        return ensemble.iter().map(|(_, w)| *w).collect();
    }
    adequate
        .iter()
        .map(|a| if *a { 1.0 / count as f64 } else { 0.0 })
        .collect()
}

/// The 95th percentile of χ² with `nu` degrees of freedom (Wilson and
/// Hilferty's cube-root approximation, within 1 % from nu = 2).
fn chi2_95(nu: f64) -> f64 {
    let z = 1.644_853_626_951_472;
    let a = 2.0 / (9.0 * nu);
    nu * (1.0 - a + z * a.sqrt()).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::curves::Curve;
    use rand::SeedableRng;

    /// Against the χ² table: 5.991 (2), 11.070 (5), 18.307 (10), 43.773 (30).
    #[test]
    fn chi2_quantiles() {
        for (nu, q) in [(2.0, 5.991), (5.0, 11.070), (10.0, 18.307), (30.0, 43.773)] {
            assert!((chi2_95(nu) - q).abs() / q < 0.012, "{nu}: {}", chi2_95(nu));
        }
    }

    fn fitted(curve: Curve, data: &Data, k: usize) -> ModelFit {
        ModelFit::new(curve, data, k)
    }

    /// Models that fit within the noise share the interval equally,
    /// whatever their Akaike weights; one that misses by far gets none.
    #[test]
    fn adequate_models_share_alike() {
        let truth = Curve::Logistic {
            a: 42.0,
            x0: 1.0,
            w: 0.3,
        };
        let noise = [0.4, -0.3, 0.1, -0.2, 0.3, -0.4, 0.2];
        let obs: Vec<(f64, f64)> = (0..14)
            .map(|i| {
                let x = 0.25 * i as f64;
                (x, truth.eval(x) + noise[i % noise.len()])
            })
            .collect();
        let data = Data::new(&obs);
        let close = Curve::Logistic {
            a: 42.1,
            x0: 1.01,
            w: 0.3,
        };
        let off = Curve::Logistic {
            a: 38.0,
            x0: 1.3,
            w: 0.5,
        };
        let ens = vec![
            (fitted(truth.clone(), &data, 3), 0.9),
            (fitted(close, &data, 3), 0.1),
            (fitted(off, &data, 3), 0.0),
        ];
        let w = adequate_weights(&ens, &data, None);
        assert_eq!(w, vec![0.5, 0.5, 0.0]);
        // A pooled noise far above the residuals admits the third as well.
        let loud = Noise {
            sigma2: 1e4,
            dof: 30,
        };
        let w = adequate_weights(&ens, &data, Some(loud));
        assert!(w.iter().all(|x| (x - 1.0 / 3.0).abs() < 1e-12), "{w:?}");
    }

    /// The drawn variances centre on the estimate, with the spread of an
    /// estimate from ν degrees of freedom (σ²·ν/χ²_ν has mean σ²·ν/(ν − 2)).
    #[test]
    fn noise_draws_know_their_degrees_of_freedom() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (dof, expected_mean) in [(6usize, 1.5), (40, 40.0 / 38.0)] {
            let n = Noise { sigma2: 1.0, dof };
            let draws: Vec<f64> = (0..40_000).map(|_| n.draw(1.0, &mut rng)).collect();
            let mean = draws.iter().sum::<f64>() / draws.len() as f64;
            assert!(
                (mean - expected_mean).abs() < 0.05 * expected_mean,
                "ν {dof}: mean {mean}"
            );
        }
    }
}
