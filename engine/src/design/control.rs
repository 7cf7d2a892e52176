//! Nightly control: bend a few control specimens at the current parameters
//! and watch their mean error with an EWMA chart; only a signal (drift)
//! calls for recalibration. The chart restarts after each recalibration,
//! since the parameters it watched have changed.

use crate::offsets::OffsetTable;
use crate::params::{ParamFile, heating_for};
use crate::plan::ControlSpec;
use crate::record::{CyclePoint, CycleRecord};
use serde::{Deserialize, Serialize};

/// A control night: its specimens, run as a schedule, and the chart's
/// parameters they are judged by.
#[derive(Debug, Clone)]
pub struct ControlNight {
    pub schedule: super::Schedule,
    pub spec: ControlSpec,
}

/// The control specimens: each angle `replicates` times, with the
/// parameter-file's heating times and the offset table's command.
pub fn points(
    spec: &ControlSpec,
    params: &ParamFile,
    offsets: Option<&OffsetTable>,
) -> Result<Vec<CyclePoint>, String> {
    let mut out = Vec::new();
    for r in 0..spec.replicates {
        for (i, b) in spec.beta_deg.iter().enumerate() {
            let (preheat_s, heating_s) = heating_for(params, *b)
                .ok_or_else(|| format!("no entry covers the control angle {b}°"))?;
            out.push(CyclePoint {
                point: i as u32,
                replicate: r,
                preheat_s,
                heating_s,
                beta_target_deg: *b,
                beta_cmd_deg: offsets.map(|t| t.command(*b)).unwrap_or(*b),
            });
        }
    }
    Ok(out)
}

/// One night on the chart, as `control.json` keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ChartPoint {
    pub run_id: String,
    /// Mean error of the night's control specimens, degrees.
    pub mean_error_deg: f64,
    /// Their standard deviation (NaN, written as null, for one specimen)
    /// and number.
    #[serde(deserialize_with = "crate::serde_nan::number")]
    #[schemars(with = "crate::serde_nan::NumberOrNull")]
    pub sd_deg: f64,
    pub n: usize,
    pub ewma_deg: f64,
    /// The control limit the EWMA was held to (±).
    pub limit_deg: f64,
    pub signal: bool,
    /// Recalibration ran after this night (the chart restarts).
    pub recalibrated: bool,
    #[serde(default)]
    pub recalibration_runs: Vec<String>,
}

/// Puts tonight's control cycles on the chart whose earlier nights are
/// `history` (oldest first). Target: no error. The standard error of a
/// night's mean is pooled from the scatter of every night since the chart
/// last restarted (tonight included), so the limits come from the history.
pub fn chart(
    history: &[ChartPoint],
    run_id: &str,
    cycles: &[CycleRecord],
    spec: &ControlSpec,
) -> Option<ChartPoint> {
    let (lambda, limit_sigma) = (spec.lambda, spec.limit_sigma);
    let errors: Vec<f64> = cycles
        .iter()
        .filter(|c| c.status.measured())
        .filter_map(|c| c.beta_error_deg)
        .collect();
    if errors.is_empty() {
        return None;
    }
    let n = errors.len();
    let mean = errors.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let since = history
        .iter()
        .rposition(|p| p.recalibrated)
        .map(|i| i + 1)
        .unwrap_or(0);
    let live = &history[since..];
    // Pooled within-night variance.
    let (mut ss, mut dof) = (0.0, 0usize);
    for p in live.iter().filter(|p| p.n > 1 && p.sd_deg.is_finite()) {
        ss += p.sd_deg.powi(2) * (p.n - 1) as f64;
        dof += p.n - 1;
    }
    if n > 1 {
        ss += sd.powi(2) * (n - 1) as f64;
        dof += n - 1;
    }
    let sigma = if dof > 0 {
        (ss / dof as f64).sqrt()
    } else {
        1.0
    };
    let previous = live.last().map(|p| p.ewma_deg).unwrap_or(0.0);
    let ewma = lambda * mean + (1.0 - lambda) * previous;
    let t = live.len() as i32 + 1;
    // The exact EWMA variance after t points from a zero start.
    let var =
        (sigma * sigma / n as f64) * lambda / (2.0 - lambda) * (1.0 - (1.0 - lambda).powi(2 * t));
    let limit = (limit_sigma * var.sqrt()).max(spec.tolerance_deg);
    Some(ChartPoint {
        run_id: run_id.into(),
        mean_error_deg: mean,
        sd_deg: sd,
        n,
        ewma_deg: ewma,
        limit_deg: limit,
        signal: ewma.abs() > limit,
        recalibrated: false,
        recalibration_runs: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{CycleStatus, Phase};

    fn night(errors: &[f64]) -> Vec<CycleRecord> {
        errors
            .iter()
            .enumerate()
            .map(|(i, e)| CycleRecord {
                seq: i as u32,
                point: 0,
                replicate: i as u32,
                started_s: 0.0,
                ended_s: 0.0,
                preheat_s: 3.0,
                heating_s: 1.7,
                length_mm: 120.0,
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_target_deg: -45.0,
                beta_cmd_deg: -47.0,
                measured_l_mm: Some(60.0),
                measured_alpha_deg: Some(0.0),
                measured_beta_deg: Some(-45.0 + e),
                beta_error_deg: Some(*e),
                ambient_c: None,
                status: CycleStatus::Ok,
                phase: Phase::Cut,
                reason: None,
                retried: false,
            })
            .collect()
    }

    #[test]
    fn in_control_noise_does_not_signal_and_a_shift_does() {
        let spec = ControlSpec {
            beta_deg: vec![-45.0],
            replicates: 4,
            params: "p".into(),
            offsets: None,
            lambda: 0.3,
            limit_sigma: 3.0,
            tolerance_deg: 0.0,
            recalibrate: vec![],
        };
        let mut h: Vec<ChartPoint> = Vec::new();
        for (k, e) in [
            [0.5, -0.4, 0.2, -0.3],
            [-0.6, 0.3, 0.1, 0.4],
            [0.2, -0.1, -0.5, 0.6],
        ]
        .iter()
        .enumerate()
        {
            let p = chart(&h, &format!("r{k}"), &night(e), &spec).unwrap();
            assert!(!p.signal, "{p:?}");
            h.push(p);
        }
        // A drift of 2° is far beyond the limits.
        let p = chart(&h, "r9", &night(&[2.2, 1.8, 2.4, 1.9]), &spec).unwrap();
        assert!(p.signal, "{p:?}");
        // After a recalibration the chart restarts from zero.
        let mut done = p.clone();
        done.recalibrated = true;
        h.push(done);
        let p = chart(&h, "r10", &night(&[0.1, -0.2, 0.3, 0.0]), &spec).unwrap();
        assert!(!p.signal && (p.ewma_deg - 0.3 * 0.05).abs() < 1e-9, "{p:?}");
        // A significant but small error stays within a practical tolerance.
        let tolerant = ControlSpec {
            tolerance_deg: 0.5,
            ..spec
        };
        let p = chart(&[], "r11", &night(&[0.35, 0.3, 0.4, 0.33]), &tolerant).unwrap();
        assert!(!p.signal && p.limit_deg == 0.5, "{p:?}");
    }
}
