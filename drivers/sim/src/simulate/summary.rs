//! The summaries of a simulation's outcomes: the distributions over the
//! replicates and the calibration of what the runs state (the intervals'
//! and the claimed confidences' shares, each with its binomial interval,
//! and the reliability table).

use super::calibrate::{Learned, learn};
use super::measurement::{MeasurementScore, score};
use super::{Outcome, TargetOutcome};
use serde::Serialize;

/// Distribution summaries of a simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub replicates: usize,
    /// Replicates (× targets) that made a choice.
    pub chosen: usize,
    pub specimens: Stat,
    pub cell_time_s: Stat,
    pub regret: Stat,
    /// regret / cost at the optimum.
    pub relative_regret: Stat,
    pub abs_error_s: Stat,
    /// Share of choices that truly meet the tolerance (`fastest_within`).
    pub meets_tolerance: Option<f64>,
    /// Share of judged targets where some value in range truly meets it.
    pub attainable: Option<f64>,
    /// Share of choices meeting it where it is attainable.
    pub meets_when_attainable: Option<f64>,
    /// Share of choices that claimed the tolerance at the asked confidence,
    /// and how often those claims truly held (the confidence's calibration).
    pub confident: Option<f64>,
    pub meets_when_confident: Option<f64>,
    /// How often the stated 95 % interval of the chosen value contains the
    /// true optimum, over the choices made.
    pub interval_holds: Option<Share>,
    /// How often a claimed confidence held: the choices that claimed the
    /// asked confidence, and how many truly met the tolerance.
    pub claims_held: Option<Share>,
    /// The reliability table: the tolerance choices binned by their stated
    /// chance of meeting it, each bin's mean claim against how often it held.
    pub reliability: Vec<Bin>,
    /// The calibration these cells call for (what a plan's
    /// `choose.calibration` states).
    pub calibration: Option<Learned>,
    /// How the measurements' stated standard errors held (where they state
    /// them: the stereo measurement).
    pub measurement: Option<MeasurementScore>,
}

/// A share with its binomial 95 % interval (Wilson's score interval).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Share {
    pub held: usize,
    pub of: usize,
    pub share: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Share {
    /// `None` when there is nothing to count.
    pub fn of(v: &[bool]) -> Option<Share> {
        let n = v.len();
        if n == 0 {
            return None;
        }
        let k = v.iter().filter(|b| **b).count();
        let [lo, hi] = wilson(k, n);
        Some(Share {
            held: k,
            of: n,
            share: k as f64 / n as f64,
            lo,
            hi,
        })
    }

    /// Whether `p` is within the share's 95 % interval.
    pub fn admits(&self, p: f64) -> bool {
        self.lo - 1e-12 <= p && p <= self.hi + 1e-12
    }
}

/// Wilson's 95 % score interval of k successes in n trials: unlike the
/// normal approximation it stays inside [0, 1] and holds near 0 and 1,
/// where a well-kept confidence's shares are.
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// One bin of the reliability table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bin {
    /// The bin's range of stated probabilities, [from, to).
    pub from: f64,
    pub to: f64,
    /// The mean stated probability of the bin's choices.
    pub claimed: f64,
    /// How many of them truly met the tolerance.
    pub held: Share,
    /// Whether `claimed` lies in `held`'s 95 % interval.
    pub calibrated: bool,
}

/// The reliability table's bin edges: fine where the confidences that
/// plans ask for are (0.8 to 0.99), coarse below.
pub const BIN_EDGES: [f64; 8] = [0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0];

/// Bins (stated probability, whether it held) pairs; empty bins are left out.
pub fn reliability(claims: &[(f64, bool)]) -> Vec<Bin> {
    let last = BIN_EDGES.len() - 2;
    (0..=last)
        .filter_map(|b| {
            let (from, to) = (BIN_EDGES[b], BIN_EDGES[b + 1]);
            let inside: Vec<&(f64, bool)> = claims
                .iter()
                .filter(|(p, _)| *p >= from && (*p < to || (b == last && *p <= to)))
                .collect();
            let held = Share::of(&inside.iter().map(|c| c.1).collect::<Vec<_>>())?;
            let claimed = inside.iter().map(|c| c.0).sum::<f64>() / inside.len() as f64;
            Some(Bin {
                from,
                to,
                claimed,
                held,
                calibrated: held.admits(claimed),
            })
        })
        .collect()
}

/// Median, 90th percentile, mean, max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    pub median: f64,
    pub p90: f64,
    pub mean: f64,
    pub max: f64,
}

impl Stat {
    pub fn of(mut v: Vec<f64>) -> Stat {
        if v.is_empty() {
            return Stat {
                median: f64::NAN,
                p90: f64::NAN,
                mean: f64::NAN,
                max: f64::NAN,
            };
        }
        v.sort_by(f64::total_cmp);
        Stat {
            median: quantile(&v, 0.5),
            p90: quantile(&v, 0.9),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            max: v[v.len() - 1],
        }
    }
}

/// Linear-interpolation quantile of sorted values.
pub(super) fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos.fract());
    if i + 1 < v.len() {
        v[i] * (1.0 - f) + v[i + 1] * f
    } else {
        v[i]
    }
}

pub fn summarise(outcomes: &[Outcome]) -> Summary {
    let judged: Vec<&TargetOutcome> = outcomes.iter().flat_map(|o| &o.targets).collect();
    let tol: Vec<bool> = judged.iter().filter_map(|t| t.meets_tolerance).collect();
    Summary {
        replicates: outcomes.len(),
        chosen: judged.iter().filter(|t| t.regret.is_some()).count(),
        specimens: Stat::of(outcomes.iter().map(|o| o.specimens as f64).collect()),
        cell_time_s: Stat::of(outcomes.iter().map(|o| o.cell_time_s).collect()),
        regret: Stat::of(judged.iter().filter_map(|t| t.regret).collect()),
        relative_regret: Stat::of(
            judged
                .iter()
                .filter_map(|t| t.regret.map(|r| r / t.cost_optimum.abs().max(1e-12)))
                .collect(),
        ),
        abs_error_s: Stat::of(judged.iter().filter_map(|t| t.abs_error_s).collect()),
        meets_tolerance: share(&tol),
        attainable: share_of(&judged, |_| true, |t| t.attainable),
        meets_when_attainable: share_of(
            &judged,
            |t| t.attainable == Some(true),
            |t| t.meets_tolerance,
        ),
        confident: share_of(&judged, |t| t.regret.is_some(), |t| t.confident),
        meets_when_confident: share_of(
            &judged,
            |t| t.confident == Some(true),
            |t| t.meets_tolerance,
        ),
        interval_holds: Share::of(
            &judged
                .iter()
                .filter_map(|t| t.interval_holds)
                .collect::<Vec<_>>(),
        ),
        claims_held: Share::of(
            &judged
                .iter()
                .filter(|t| t.confident == Some(true))
                .filter_map(|t| t.meets_tolerance)
                .collect::<Vec<_>>(),
        ),
        reliability: reliability(
            &judged
                .iter()
                .filter_map(|t| Some((t.within_probability?, t.meets_tolerance?)))
                .collect::<Vec<_>>(),
        ),
        calibration: learn(&judged),
        measurement: score(outcomes),
    }
}

/// The share of `flag` among the outcomes `keep` selects.
fn share_of(
    judged: &[&TargetOutcome],
    keep: fn(&TargetOutcome) -> bool,
    flag: fn(&TargetOutcome) -> Option<bool>,
) -> Option<f64> {
    share(
        &judged
            .iter()
            .filter(|t| keep(t))
            .filter_map(|t| flag(t))
            .collect::<Vec<_>>(),
    )
}

/// The share of `true`, or `None` when there is nothing to count.
fn share(v: &[bool]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().filter(|m| **m).count() as f64 / v.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wilson's interval against values computed by hand (Agresti & Coull's
    /// formula): 0 of 10 gives [0, 0.278], 45 of 50 gives [0.786, 0.957].
    #[test]
    fn wilson_intervals() {
        let close =
            |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3;
        assert!(close(wilson(0, 10), [0.0, 0.2775]));
        assert!(close(wilson(45, 50), [0.7864, 0.9565]));
        assert!(close(wilson(10, 10), [0.7225, 1.0]));
        let s = Share::of(
            &[true; 93]
                .iter()
                .chain(&[false; 7])
                .copied()
                .collect::<Vec<_>>(),
        )
        .unwrap();
        assert!(s.admits(0.95) && !s.admits(0.80));
    }

    /// A claim of 1.0 falls in the last bin, which is closed.
    #[test]
    fn reliability_bins() {
        let bins = reliability(&[(1.0, true), (0.99, false), (0.2, false), (0.85, true)]);
        let edges: Vec<(f64, usize)> = bins.iter().map(|b| (b.from, b.held.of)).collect();
        assert_eq!(edges, vec![(0.0, 1), (0.8, 1), (0.99, 2)]);
        assert!((bins[2].claimed - 0.995).abs() < 1e-12);
    }

    #[test]
    fn quantiles() {
        let s = Stat::of(vec![4.0, 1.0, 3.0, 2.0, 5.0]);
        assert_eq!(s.median, 3.0);
        assert!((s.p90 - 4.6).abs() < 1e-12);
        assert_eq!(s.max, 5.0);
    }

    /// The tolerance figures count each share over its own population:
    /// attainable over all targets, meets over the attainable ones and over
    /// the ones that claimed the confidence.
    #[test]
    fn tolerance_shares() {
        // (attainable, meets, confident)
        let cases = [
            (true, true, true),
            (true, false, true),
            (false, false, false),
            (true, true, false),
        ];
        let outcome = |(attainable, meets, confident): (bool, bool, bool)| Outcome {
            replicate: 0,
            seed: 0,
            drawn: Vec::new(),
            status: "completed".into(),
            specimens: 9,
            failed: 0,
            cell_time_s: 100.0,
            targets: vec![TargetOutcome {
                beta_target_deg: -45.0,
                chosen_preheat_s: Some(3.0),
                chosen_heating_s: Some(1.0),
                optimum_preheat_s: 3.0,
                optimum_heating_s: 1.0,
                true_beta_deg: Some(-42.5),
                cost_chosen: Some(4.0),
                cost_optimum: 4.0,
                regret: Some(0.0),
                abs_error_s: Some(0.0),
                meets_tolerance: Some(meets),
                attainable: Some(attainable),
                within_probability: Some(if confident { 0.95 } else { 0.5 }),
                confident: Some(confident),
                interval: Some([2.5, 3.5]),
                preheat_interval: None,
                interval_holds: Some(meets),
                interval_score: Some(if meets { 0.5 } else { 2.0 }),
                ladder: vec![(0.5, false), (0.95, meets)],
                confidence: Some(0.9),
                fallback: Some((0.5, meets)),
            }],
            notes: Vec::new(),
            measurements: Vec::new(),
        };
        let s = summarise(&cases.map(outcome));
        assert_eq!(s.meets_tolerance, Some(0.5));
        assert_eq!(s.attainable, Some(0.75));
        assert_eq!(s.meets_when_attainable, Some(2.0 / 3.0));
        assert_eq!(s.confident, Some(0.5));
        assert_eq!(s.meets_when_confident, Some(0.5));
        let claims = s.claims_held.unwrap();
        assert_eq!((claims.held, claims.of), (1, 2));
        assert_eq!(s.interval_holds.unwrap().held, 2);
        // Claims of 0.5 (two, one held) and 0.95 (two, one held).
        let bins: Vec<(f64, usize, usize)> = s
            .reliability
            .iter()
            .map(|b| (b.from, b.held.held, b.held.of))
            .collect();
        assert_eq!(bins, vec![(0.5, 1, 2), (0.95, 1, 2)]);
        // A compromise objective has none of them.
        let mut o = outcome(cases[0]);
        let t = &mut o.targets[0];
        (t.meets_tolerance, t.attainable, t.confident) = (None, None, None);
        let s = summarise(&[o]);
        assert_eq!(
            (s.meets_tolerance, s.attainable, s.confident),
            (None, None, None)
        );
    }
}
