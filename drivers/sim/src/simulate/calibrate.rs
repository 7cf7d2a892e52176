//! The calibration a simulation learns from its cells: the factor on the
//! intervals' sides that makes 95 % of them contain the true optimum, and the
//! map from the bootstrap's share within the tolerance to how often the
//! choices made at that share truly met it. The cells are drawn from the
//! engineer's ranges, so the calibration holds over those cells, not cell by
//! cell; a plan states it in `choose.calibration`.

use super::TargetOutcome;
use serde::Serialize;

/// What a simulation's cells say the plan's stated uncertainties need.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Learned {
    /// The factor on the uncalibrated intervals' sides about the choice that
    /// makes 95 % of them contain the true optimum (split-conformal: the
    /// ⌈0.95 (n + 1)⌉-th smallest needed factor); `None` when no factor
    /// does, because too many intervals have no width on the optimum's side.
    pub interval_scale: Option<f64>,
    /// The choices the factor was learned from.
    pub intervals: usize,
    /// For `fastest_within`: `[share, chance]` knots from share 0 to 1, the
    /// chance that a choice made at that share truly meets the tolerance
    /// (made non-decreasing); empty for other objectives.
    pub within: Vec<[f64; 2]>,
    /// The choices the map was learned from.
    pub choices: usize,
}

/// The shares the map is learned at: coarse where no plan asks for a
/// confidence, fine from 0.8 up.
fn thresholds() -> Vec<f64> {
    let mut q: Vec<f64> = (0..10).map(|i| i as f64 * 0.05).collect();
    q.extend((0..15).map(|i| 0.5 + i as f64 * 0.02));
    q.extend((0..20).map(|i| 0.8 + i as f64 * 0.01));
    q.extend([0.995, 0.999, 1.0]);
    q
}

/// Learns the calibration from judged choices; `None` without any.
pub fn learn(judged: &[&TargetOutcome]) -> Option<Learned> {
    let mut scores: Vec<f64> = judged.iter().filter_map(|t| t.interval_score).collect();
    if scores.is_empty() {
        return None;
    }
    scores.sort_by(f64::total_cmp);
    let n = scores.len();
    let k = ((0.95 * (n + 1) as f64).ceil() as usize).clamp(1, n) - 1;
    // A factor near zero would state the choice alone as its interval.
    let interval_scale = scores[k].is_finite().then(|| scores[k].max(0.05));
    let ladders: Vec<&[(f64, bool)]> = judged
        .iter()
        .map(|t| t.ladder.as_slice())
        .filter(|l| !l.is_empty())
        .collect();
    Some(Learned {
        interval_scale,
        intervals: n,
        within: within_map(&ladders),
        choices: ladders.len(),
    })
}

/// For each threshold: how many choices reach it and how many of those, made
/// at it, meet the tolerance; as knots, monotone and thinned.
fn within_map(ladders: &[&[(f64, bool)]]) -> Vec<[f64; 2]> {
    if ladders.is_empty() {
        return Vec::new();
    }
    let rows: Vec<(f64, f64, f64)> = thresholds()
        .into_iter()
        .map(|q| {
            let made: Vec<bool> = ladders
                .iter()
                .filter_map(|l| l.iter().find(|(s, _)| *s >= q - 1e-9).map(|e| e.1))
                .collect();
            let held = made.iter().filter(|h| **h).count() as f64;
            (q, held, made.len() as f64)
        })
        .collect();
    let chances = monotone(&rows.iter().map(|r| (r.1, r.2)).collect::<Vec<_>>());
    let knots: Vec<[f64; 2]> = rows
        .iter()
        .zip(chances)
        .map(|(r, c)| [r.0, (c * 1000.0).round() / 1000.0])
        .collect();
    thin(knots, 0.005)
}

/// The non-decreasing rates nearest to held/made, weighted by made (pool
/// adjacent violators); a threshold no choice reached takes its neighbour's.
fn monotone(counts: &[(f64, f64)]) -> Vec<f64> {
    // Blocks of (held, made, members).
    let mut blocks: Vec<(f64, f64, usize)> = Vec::new();
    for &(held, made) in counts {
        blocks.push((held, made, 1));
        while blocks.len() > 1 {
            let (b, a) = (blocks[blocks.len() - 1], blocks[blocks.len() - 2]);
            let rate = |x: (f64, f64, usize)| if x.1 > 0.0 { x.0 / x.1 } else { f64::NAN };
            // An empty block joins its neighbour, whatever its rate.
            if b.1 > 0.0 && a.1 > 0.0 && rate(a) <= rate(b) {
                break;
            }
            blocks.pop();
            let last = blocks.last_mut().expect("two blocks");
            *last = (a.0 + b.0, a.1 + b.1, a.2 + b.2);
        }
    }
    blocks
        .into_iter()
        .flat_map(|(held, made, m)| {
            let r = if made > 0.0 { held / made } else { 0.0 };
            std::iter::repeat_n(r, m)
        })
        .collect()
}

/// Leaves out every interior knot that its neighbours' line passes within
/// `tol` of, and every knot of a flat run but its ends.
fn thin(knots: Vec<[f64; 2]>, tol: f64) -> Vec<[f64; 2]> {
    let mut kept: Vec<[f64; 2]> = Vec::new();
    for (i, k) in knots.iter().enumerate() {
        if i == 0 || i + 1 == knots.len() {
            kept.push(*k);
            continue;
        }
        let a = *kept.last().expect("the first knot is kept");
        let b = knots[i + 1];
        // Would every knot from `a` to here still lie on the line a–b?
        let from = knots.iter().position(|x| x[0] == a[0]).expect("kept knots");
        let fits = knots[from + 1..=i].iter().all(|x| {
            let line = a[1] + (b[1] - a[1]) * (x[0] - a[0]) / (b[0] - a[0]);
            (line - x[1]).abs() <= tol
        });
        if !fits {
            kept.push(*k);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Violations are pooled: 1/2 then 0/2 become 1/4 each; an unreached
    /// threshold joins its neighbour.
    #[test]
    fn rates_are_made_monotone() {
        let r = monotone(&[(1.0, 2.0), (0.0, 2.0), (3.0, 4.0), (0.0, 0.0)]);
        assert_eq!(r, vec![0.25, 0.25, 0.75, 0.75]);
        let r = monotone(&[(0.0, 0.0), (1.0, 2.0)]);
        assert_eq!(r, vec![0.5, 0.5]);
    }

    /// A straight run keeps its ends; a bend is kept.
    #[test]
    fn knots_are_thinned() {
        let k = thin(
            vec![[0.0, 0.0], [0.5, 0.25], [0.8, 0.4], [0.9, 0.8], [1.0, 0.9]],
            0.005,
        );
        assert_eq!(k, vec![[0.0, 0.0], [0.8, 0.4], [0.9, 0.8], [1.0, 0.9]]);
    }
}
