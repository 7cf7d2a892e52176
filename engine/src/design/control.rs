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
    /// The EWMA of the nights' mean errors since the chart (re)started.
    pub ewma_deg: f64,
    /// The tolerance rule's limit (±) on the EWMA: beyond it, the error is
    /// larger than the tolerance with the chart's confidence.
    pub limit_deg: f64,
    /// The mean error of the first nights since the restart (up to
    /// [`BASELINE_NIGHTS`]), which the drift rules compare with; none on
    /// the first night.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline_deg: Option<f64>,
    /// The drift rule's limit (±) on EWMA − baseline.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift_limit_deg: Option<f64>,
    /// The shift rule's limit (±) on tonight's mean − baseline.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift_limit_deg: Option<f64>,
    pub signal: bool,
    /// The rule that signalled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rule: Option<Rule>,
    /// Recalibration ran after this night (the chart restarts).
    pub recalibrated: bool,
    #[serde(default)]
    pub recalibration_runs: Vec<String>,
}

impl ChartPoint {
    /// The night's figures against the chart's limits, in one line.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "mean error {:+.2}° (n {}), EWMA {:+.2}° (tolerance limit ±{:.2}°)",
            self.mean_error_deg, self.n, self.ewma_deg, self.limit_deg
        );
        if let (Some(b), Some(d), Some(sh)) = (
            self.baseline_deg,
            self.drift_limit_deg,
            self.shift_limit_deg,
        ) {
            s += &format!(
                ", baseline {b:+.2}° (EWMA within ±{d:.2}°, tonight within ±{sh:.2}° of it)"
            );
        }
        if let Some(r) = self.rule {
            s += &format!(": {}", r.describe());
        }
        s
    }
}

/// The chart's rules. The two drift rules watch the change since the
/// restart whatever error the calibration left; the tolerance rule watches
/// the error itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Tonight's mean moved from the baseline (a sudden change).
    Shift,
    /// The EWMA moved from the baseline (a small change over nights).
    Drift,
    /// The EWMA, or the baseline, is beyond the tolerance.
    Tolerance,
}

impl Rule {
    pub fn describe(&self) -> &'static str {
        match self {
            Rule::Shift => "tonight's mean moved from the baseline",
            Rule::Drift => "the EWMA moved from the baseline",
            Rule::Tolerance => "the error is beyond the tolerance",
        }
    }
}

/// The nights after a restart that make the baseline (those of them near
/// the others); later nights are judged against it and never move it, so a
/// slow drift cannot become the norm.
pub const BASELINE_NIGHTS: usize = 10;

/// Shares of the false-alarm rate: the shift rule, the drift rule, the
/// tolerance rule (which, for an error within the tolerance, is rarely near
/// its limit). The drift rule gets the most: a 2° change lies far beyond
/// the shift rule's limit even at a small share, while a 1° change needs
/// the EWMA's nights (docs/benchmarks.md has the campaigns' figures).
const SHARE_SHIFT: f64 = 0.3;
const SHARE_DRIFT: f64 = 0.6;
const SHARE_TOLERANCE: f64 = 0.1;

/// A night as the chart uses it.
struct Night {
    mean: f64,
    sd: f64,
    n: usize,
}

/// Puts tonight's control cycles on the chart whose earlier nights are
/// `history` (oldest first). Target: no error.
///
/// Each statistic is a linear combination of the nights' means since the
/// restart, so its variance follows from theirs: the scatter within nights
/// (pooled over them, tonight included) over each night's number, plus
/// the variance between nights beyond it once there are enough nights to
/// see it. The limits are Student's t quantiles at the scatter's degrees of
/// freedom, at the share of `false_alarm_rate` each rule gets: a night on
/// an unchanged cell whose error is within the tolerance signals with at
/// most that probability.
pub fn chart(
    history: &[ChartPoint],
    run_id: &str,
    cycles: &[CycleRecord],
    spec: &ControlSpec,
) -> Option<ChartPoint> {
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
    let nights: Vec<Night> = history[since..]
        .iter()
        .map(|p| Night {
            mean: p.mean_error_deg,
            sd: p.sd_deg,
            n: p.n.max(1),
        })
        .chain([Night { mean, sd, n }])
        .collect();
    let t = nights.len();
    let lambda = spec.lambda;
    let weights = ewma_weights(lambda, t);
    let ewma: f64 = weights.iter().zip(&nights).map(|(w, x)| w * x.mean).sum();

    let mut point = ChartPoint {
        run_id: run_id.into(),
        mean_error_deg: mean,
        sd_deg: sd,
        n,
        ewma_deg: ewma,
        limit_deg: f64::NAN,
        baseline_deg: None,
        drift_limit_deg: None,
        shift_limit_deg: None,
        signal: false,
        rule: None,
        recalibrated: false,
        recalibration_runs: Vec::new(),
    };
    let Some((var, dof)) = night_variances(&nights) else {
        // Without any estimate of the scatter only the tolerance itself
        // can be held to.
        point.limit_deg = spec.tolerance_deg;
        point.signal = ewma.abs() > spec.tolerance_deg;
        point.rule = point.signal.then_some(Rule::Tolerance);
        return Some(point);
    };
    let k = |share: f64| crate::stats::t_quantile(1.0 - share * spec.false_alarm_rate / 2.0, dof);
    // The tolerance rule: a one-sided test of |error| > tolerance.
    let sd_ewma = quadratic(&weights, &weights, &var).sqrt();
    let k_tolerance = k(2.0 * SHARE_TOLERANCE);
    point.limit_deg = spec.tolerance_deg + k_tolerance * sd_ewma;
    let mut rule = (ewma.abs() > point.limit_deg).then_some(Rule::Tolerance);

    if t >= 2 {
        let members = baseline(&nights[..t - 1], &var);
        let m = members.len() as f64;
        let baseline = members.iter().map(|&j| nights[j].mean).sum::<f64>() / m;
        let var_baseline = members.iter().map(|&j| var[j]).sum::<f64>() / (m * m);
        // Tonight against the baseline (tonight is never one of its nights).
        let shift_limit = k(SHARE_SHIFT) * (var[t - 1] + var_baseline).sqrt();
        // EWMA − baseline = Σ a_j·x_j; last night's statistic is another
        // such sum, and the two are correlated: the limit is set for the
        // chance of a first crossing, not of being beyond.
        let drift = drift_coefficients(lambda, t, &members);
        let sd_drift = quadratic(&drift, &drift, &var).sqrt();
        let rho = if t >= 3 {
            let before = baseline_prefix(&members, t - 2);
            let prev = drift_coefficients(lambda, t - 1, &before);
            quadratic(&drift, &prev, &var) / (sd_drift * quadratic(&prev, &prev, &var).sqrt())
        } else {
            0.0
        };
        let z = crate::stats::crossing_limit(SHARE_DRIFT * spec.false_alarm_rate, rho);
        let drift_limit = crate::stats::t_quantile(crate::stats::normal_cdf(z), dof) * sd_drift;
        // The baseline, averaged over more nights than the EWMA weighs,
        // shows best an error the calibration left.
        if baseline.abs() > spec.tolerance_deg + k_tolerance * var_baseline.sqrt() {
            rule = Some(Rule::Tolerance);
        }
        if (mean - baseline).abs() > shift_limit {
            rule = Some(Rule::Shift);
        } else if (ewma - baseline).abs() > drift_limit {
            rule = Some(Rule::Drift);
        }
        point.baseline_deg = Some(baseline);
        point.shift_limit_deg = Some(shift_limit);
        point.drift_limit_deg = Some(drift_limit);
    }
    point.signal = rule.is_some();
    point.rule = rule;
    Some(point)
}

/// A night joins the baseline unless it lies beyond this many standard
/// errors of the baseline so far: a change that starts among the first
/// nights does not become the norm it is judged against.
const BASELINE_ADMIT: f64 = 1.5;

/// The nights (indices into `earlier`) that make the baseline: of the
/// first [`BASELINE_NIGHTS`], the first and each that lies near the
/// baseline so far.
fn baseline(earlier: &[Night], var: &[f64]) -> Vec<usize> {
    let mut members = vec![0];
    for (j, x) in earlier.iter().enumerate().take(BASELINE_NIGHTS).skip(1) {
        let m = members.len() as f64;
        let centre = members.iter().map(|&i| earlier[i].mean).sum::<f64>() / m;
        let var_centre = members.iter().map(|&i| var[i]).sum::<f64>() / (m * m);
        if (x.mean - centre).abs() <= BASELINE_ADMIT * (var[j] + var_centre).sqrt() {
            members.push(j);
        }
    }
    members
}

/// The baseline as it stood for the night with `earlier` nights before it.
fn baseline_prefix(members: &[usize], earlier: usize) -> Vec<usize> {
    members.iter().copied().filter(|&j| j < earlier).collect()
}

/// The coefficients a_j (over the first `t` nights) of EWMA − baseline on
/// night `t`.
fn drift_coefficients(lambda: f64, t: usize, members: &[usize]) -> Vec<f64> {
    let mut a = ewma_weights(lambda, t);
    for &j in members {
        a[j] -= 1.0 / members.len() as f64;
    }
    a
}

/// The EWMA's weights of the `t` nights since the restart, on the last of
/// them, scaled to sum to one.
fn ewma_weights(lambda: f64, t: usize) -> Vec<f64> {
    let w: Vec<f64> = (0..t)
        .map(|j| lambda * (1.0 - lambda).powi((t - 1 - j) as i32))
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter().map(|x| x / sum).collect()
}

/// Σ a_j·b_j·v_j over the nights both sums cover: the covariance of two
/// linear combinations of independent nights.
fn quadratic(a: &[f64], b: &[f64], var: &[f64]) -> f64 {
    a.iter().zip(b).zip(var).map(|((x, y), v)| x * y * v).sum()
}

/// Each night's variance of its mean, and the degrees of freedom of the
/// scatter they come from; None when nothing estimates the scatter.
fn night_variances(nights: &[Night]) -> Option<(Vec<f64>, f64)> {
    let (mut ss, mut dof) = (0.0, 0usize);
    for x in nights.iter().filter(|x| x.n > 1 && x.sd.is_finite()) {
        ss += x.sd.powi(2) * (x.n - 1) as f64;
        dof += x.n - 1;
    }
    let earlier = &nights[..nights.len() - 1];
    let m = earlier.len();
    let spread = |xs: &[Night]| {
        let mean = xs.iter().map(|x| x.mean).sum::<f64>() / xs.len() as f64;
        xs.iter().map(|x| (x.mean - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64
    };
    if dof == 0 {
        // Single specimens: the nights' own spread is all there is.
        if m < 3 {
            return None;
        }
        return Some((vec![spread(earlier); nights.len()], (m - 1) as f64));
    }
    let within = ss / dof as f64;
    // Between nights: what the earlier nights' means scatter beyond their
    // within-night share (once enough nights show it).
    let between = if m >= 5 {
        let expected = earlier.iter().map(|x| within / x.n as f64).sum::<f64>() / m as f64;
        (spread(earlier) - expected).max(0.0)
    } else {
        0.0
    };
    Some((
        nights
            .iter()
            .map(|x| within / x.n as f64 + between)
            .collect(),
        dof as f64,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{CycleStatus, Phase};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
                measured_alpha_sd_deg: None,
                measured_beta_sd_deg: None,
                beta_error_deg: Some(*e),
                ambient_c: None,
                status: CycleStatus::Ok,
                phase: Phase::Cut,
                reason: None,
                retried: false,
            })
            .collect()
    }

    fn spec() -> ControlSpec {
        ControlSpec {
            beta_deg: vec![-45.0],
            replicates: 8,
            params: "p".into(),
            offsets: None,
            lambda: 0.3,
            false_alarm_rate: 0.01,
            tolerance_deg: 0.5,
            recalibrate: vec![],
        }
    }

    /// Eight specimens around `centre` with scatter `sd` (Box–Muller).
    fn draw(rng: &mut ChaCha8Rng, centre: f64, sd: f64) -> Vec<f64> {
        (0..8)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
                centre + sd * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect()
    }

    /// Nights on the chart, restarted after every signal; the signals.
    fn campaign(rng: &mut ChaCha8Rng, nights: &[(f64, f64)], spec: &ControlSpec) -> Vec<bool> {
        let mut h: Vec<ChartPoint> = Vec::new();
        let mut signals = Vec::new();
        for (k, (centre, sd)) in nights.iter().enumerate() {
            let mut p =
                chart(&h, &format!("r{k}"), &night(&draw(rng, *centre, *sd)), spec).unwrap();
            p.recalibrated = p.signal;
            signals.push(p.signal);
            h.push(p);
        }
        signals
    }

    /// An unchanged cell whose calibration left an error within the
    /// tolerance: about the stated rate of signals, not none (the limits
    /// are not merely wide) and not more.
    #[test]
    fn an_unchanged_cell_signals_at_the_stated_rate() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut alarms = 0;
        let mut nights = 0;
        for (bias, sd) in [(0.0, 0.4), (0.3, 0.8), (-0.4, 1.1)] {
            let s = campaign(&mut rng, &vec![(bias, sd); 3000], &spec());
            alarms += s.iter().filter(|x| **x).count();
            nights += s.len();
        }
        let rate = alarms as f64 / nights as f64;
        assert!(rate > 0.002 && rate < 0.01, "{alarms} of {nights}");
    }

    /// A 2° change signals on its first night; a 1° change within a few.
    #[test]
    fn a_change_from_the_baseline_signals() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (mut first, mut total, mut episodes) = (0, 0, 0);
        for _ in 0..200 {
            let mut nights = vec![(0.3, 0.8); 15];
            nights.extend(vec![(0.3 - 2.0, 0.8); 5]);
            let s = campaign(&mut rng, &nights, &spec());
            if s[..15].iter().any(|x| *x) {
                continue;
            }
            episodes += 1;
            first += s[15] as usize;
            let mut nights = vec![(0.3, 0.8); 15];
            nights.extend(vec![(0.3 + 1.0, 0.8); 30]);
            let s = campaign(&mut rng, &nights, &spec());
            total += s[15..].iter().position(|x| *x).map_or(30, |k| k + 1);
        }
        assert!(
            first as f64 >= 0.95 * episodes as f64,
            "{first} of {episodes}"
        );
        let arl = total as f64 / episodes as f64;
        assert!(arl < 3.0, "1°: {arl} nights");
    }

    /// The drift rules judge the change, the tolerance rule the error: a
    /// calibration 0.4° off with little scatter is left alone, 0.9° off is
    /// not, and the first night after a restart has no baseline.
    #[test]
    fn the_baseline_and_the_tolerance() {
        let s = spec();
        let mut h = Vec::new();
        for k in 0..12 {
            let e = [0.42, 0.38, 0.41, 0.39, 0.4, 0.43, 0.37, 0.4];
            let p = chart(&h, &format!("r{k}"), &night(&e), &s).unwrap();
            assert!(!p.signal, "{p:?}");
            assert_eq!(p.baseline_deg.is_some(), k > 0);
            h.push(p);
        }
        let p = chart(&h, "r12", &night(&[0.8; 8]), &s).unwrap();
        assert_eq!(p.rule, Some(Rule::Shift), "{p:?}");
        let mut done = p.clone();
        done.recalibrated = true;
        h.push(done);
        let e = [0.92, 0.88, 0.91, 0.89, 0.9, 0.93, 0.87, 0.9];
        let p = chart(&h, "r13", &night(&e), &s).unwrap();
        assert!(
            p.baseline_deg.is_none() && p.rule == Some(Rule::Tolerance),
            "{p:?}"
        );
    }

    /// A control.json night written before the drift rules still reads.
    #[test]
    fn an_older_chart_point_reads() {
        let old = r#"{"run_id":"r","mean_error_deg":0.1,"sd_deg":null,"n":1,"ewma_deg":0.03,"limit_deg":0.5,"signal":false,"recalibrated":false}"#;
        let p: ChartPoint = crate::yaml::from_str(old).unwrap();
        assert!(p.sd_deg.is_nan() && p.baseline_deg.is_none() && p.rule.is_none());
    }
}
