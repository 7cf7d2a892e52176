//! The measurements' stated standard errors judged against the truth the
//! simulated cell knows: each measured specimen's α and β errors over the
//! standard errors its measurement stated (the stereo pipeline's
//! `alpha_sd_deg` and `beta_sd_deg`), summarised as the distribution of
//! |error| / sd beside a normal error's (median 0.674, 95th percentile
//! 1.960), each quantile with its sampling interval, and the share within
//! 1.96 sds with its binomial interval.

use super::Outcome;
use super::summary::{Share, Stat, quantile};
use crate::measure::Checked;
use engine::cell::Measurement;
use serde::Serialize;

/// One specimen the cell's measurement model measured, beside its truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasurementOutcome {
    pub true_l_mm: f64,
    pub true_alpha_deg: f64,
    pub true_beta_deg: f64,
    /// l, α, β as measured; `None` where the measurement declined.
    pub measured: Option<[f64; 3]>,
    pub alpha_sd_deg: Option<f64>,
    pub beta_sd_deg: Option<f64>,
    /// Why it declined.
    pub reason: Option<String>,
}

impl MeasurementOutcome {
    pub fn of(c: &Checked) -> MeasurementOutcome {
        let (measured, alpha_sd_deg, beta_sd_deg, reason) = match &c.measurement {
            Measurement::Measured {
                l_mm,
                alpha_deg,
                beta_deg,
                alpha_sd_deg,
                beta_sd_deg,
            } => (
                Some([*l_mm, *alpha_deg, *beta_deg]),
                *alpha_sd_deg,
                *beta_sd_deg,
                None,
            ),
            Measurement::Failed { reason } => (None, None, None, Some(reason.clone())),
        };
        MeasurementOutcome {
            true_l_mm: c.truth.l_mm,
            true_alpha_deg: c.truth.alpha_deg,
            true_beta_deg: c.truth.beta_deg,
            measured,
            alpha_sd_deg,
            beta_sd_deg,
            reason,
        }
    }

    pub fn alpha_error_deg(&self) -> Option<f64> {
        self.measured.map(|m| m[1] - self.true_alpha_deg)
    }

    pub fn beta_error_deg(&self) -> Option<f64> {
        self.measured.map(|m| m[2] - self.true_beta_deg)
    }

    /// |α error| / stated sd, where an sd was stated.
    pub fn alpha_z(&self) -> Option<f64> {
        z(self.alpha_error_deg()?, self.alpha_sd_deg?)
    }

    /// |β error| / stated sd, where an sd was stated.
    pub fn beta_z(&self) -> Option<f64> {
        z(self.beta_error_deg()?, self.beta_sd_deg?)
    }
}

fn z(error: f64, sd: f64) -> Option<f64> {
    (sd > 0.0).then(|| error.abs() / sd)
}

/// How the stated standard errors of the simulation's measurements held.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasurementScore {
    /// Specimens the cell's measurement model measured.
    pub specimens: usize,
    /// How many of them it gave numbers for (the rest it declined).
    pub measured: Share,
    pub beta: ErrorScale,
    pub alpha: ErrorScale,
}

/// One quantity's errors against their stated standard errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorScale {
    /// |error|, degrees, over the measurements that stated an sd.
    pub abs_error_deg: Stat,
    /// |error| / stated sd: its median (0.674 for a normal error) and 95th
    /// percentile (1.960), each with its 95 % sampling interval (the
    /// distribution-free one of `engine::stats::quantile_interval`).
    pub z_median: f64,
    pub z_median_interval: [f64; 2],
    pub z_p95: f64,
    pub z_p95_interval: [f64; 2],
    /// The measurements within 1.96 stated sds (95 % for a normal error).
    pub within: Share,
}

impl ErrorScale {
    fn of(pairs: &[(f64, f64)]) -> Option<ErrorScale> {
        if pairs.is_empty() {
            return None;
        }
        let mut z: Vec<f64> = pairs.iter().map(|p| p.1).collect();
        z.sort_by(f64::total_cmp);
        let within: Vec<bool> = z.iter().map(|z| *z <= 1.96).collect();
        Some(ErrorScale {
            abs_error_deg: Stat::of(pairs.iter().map(|p| p.0.abs()).collect()),
            z_median: quantile(&z, 0.5),
            z_median_interval: engine::stats::quantile_interval(&z, 0.5),
            z_p95: quantile(&z, 0.95),
            z_p95_interval: engine::stats::quantile_interval(&z, 0.95),
            within: Share::of(&within)?,
        })
    }
}

/// The score of the outcomes' measurements; `None` where none stated a
/// standard error for both α and β (the ideal measurement states none).
pub fn score(outcomes: &[Outcome]) -> Option<MeasurementScore> {
    let all: Vec<&MeasurementOutcome> = outcomes.iter().flat_map(|o| &o.measurements).collect();
    let pairs = |err: fn(&MeasurementOutcome) -> Option<f64>,
                 z: fn(&MeasurementOutcome) -> Option<f64>| {
        all.iter()
            .filter_map(|m| Some((err(m)?, z(m)?)))
            .collect::<Vec<_>>()
    };
    let beta = ErrorScale::of(&pairs(
        MeasurementOutcome::beta_error_deg,
        MeasurementOutcome::beta_z,
    ))?;
    let alpha = ErrorScale::of(&pairs(
        MeasurementOutcome::alpha_error_deg,
        MeasurementOutcome::alpha_z,
    ))?;
    Some(MeasurementScore {
        specimens: all.len(),
        measured: Share::of(&all.iter().map(|m| m.measured.is_some()).collect::<Vec<_>>())?,
        beta,
        alpha,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::kinematics::Bend;

    fn checked(beta_error: f64, sd: Option<f64>) -> Checked {
        let truth = Bend {
            l_mm: 60.0,
            alpha_deg: 0.0,
            beta_deg: -45.0,
        };
        Checked {
            truth,
            measurement: Measurement::Measured {
                l_mm: 60.0,
                alpha_deg: 0.5 * beta_error,
                beta_deg: -45.0 + beta_error,
                alpha_sd_deg: sd,
                beta_sd_deg: sd,
            },
        }
    }

    fn outcome(measurements: Vec<MeasurementOutcome>) -> Outcome {
        Outcome {
            replicate: 0,
            seed: 0,
            drawn: vec![],
            status: "completed".into(),
            specimens: measurements.len(),
            failed: 0,
            cell_time_s: 0.0,
            targets: vec![],
            notes: vec![],
            measurements,
        }
    }

    /// Errors of 0.1..1.0° against a stated sd of 0.5°: |z| = 0.2..2.0,
    /// so the median is 1.1 and 9 of the 10 lie within 1.96 sds; a
    /// declined specimen counts against the measured share only.
    #[test]
    fn the_score_divides_each_error_by_its_stated_sd() {
        let mut ms: Vec<MeasurementOutcome> = (1..=10)
            .map(|i| MeasurementOutcome::of(&checked(0.1 * i as f64, Some(0.5))))
            .collect();
        ms.push(MeasurementOutcome::of(&Checked {
            truth: Bend {
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_deg: -2.0,
            },
            measurement: Measurement::Failed {
                reason: "beta_too_small".into(),
            },
        }));
        let s = score(&[outcome(ms)]).expect("sds were stated");
        assert_eq!(s.specimens, 11);
        assert_eq!((s.measured.held, s.measured.of), (10, 11));
        assert!((s.beta.z_median - 1.1).abs() < 1e-9, "{s:?}");
        // Of 10 values, the 2nd and 9th bracket the median with at least
        // 95 % (binomial (10, 1/2): P(B ≤ 1) = 1.1 %, P(B ≤ 8) = 98.9 %).
        let [lo, hi] = s.beta.z_median_interval;
        assert!((lo - 0.4).abs() < 1e-9 && (hi - 1.8).abs() < 1e-9, "{s:?}");
        assert_eq!((s.beta.within.held, s.beta.within.of), (9, 10));
        assert!((s.alpha.z_median - 0.55).abs() < 1e-9, "{s:?}");
        assert_eq!(s.alpha.within.held, 10);
        assert!((s.beta.abs_error_deg.max - 1.0).abs() < 1e-9);
    }

    #[test]
    fn measurements_that_state_no_sd_are_not_scored() {
        let ms = vec![MeasurementOutcome::of(&checked(0.3, None))];
        assert_eq!(score(&[outcome(ms)]), None);
        assert_eq!(score(&[outcome(vec![])]), None);
    }
}
