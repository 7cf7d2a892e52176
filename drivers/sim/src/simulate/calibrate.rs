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
    /// For `fastest_within`: the same for the choices that, with `within`
    /// in place, would claim nothing (no value reaches the asked
    /// confidence), from the share at the value they take instead.
    pub fallback: Vec<[f64; 2]>,
    /// The choices that map was learned from.
    pub fallbacks: usize,
}

/// The shares the map is learned at: coarse where no plan asks for a
/// confidence, fine from 0.8 up.
fn thresholds() -> Vec<f64> {
    let mut q: Vec<f64> = (0..10).map(|i| i as f64 * 0.05).collect();
    q.extend((0..15).map(|i| 0.5 + i as f64 * 0.02));
    q.extend((0..20).map(|i| 0.8 + i as f64 * 0.01));
    q.extend([0.995, 0.999, 1.0]);
    // As written in a plan: 0.15, not 0.15000000000000002.
    q.into_iter()
        .map(|x| (x * 1000.0).round() / 1000.0)
        .collect()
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
    let within = within_map(&ladders);
    // With `within` in place a choice claims where its highest share maps
    // to the confidence; the others take the best estimate's value.
    let confidence = judged.iter().find_map(|t| t.confidence);
    let needed = confidence.and_then(|c| share_for(&within, c));
    let fell: Vec<(f64, bool)> = judged
        .iter()
        .filter(|t| {
            let top = t.ladder.last().map_or(f64::NEG_INFINITY, |e| e.0);
            needed.is_none_or(|q| top < q - 1e-9)
        })
        .filter_map(|t| t.fallback)
        .collect();
    Some(Learned {
        interval_scale,
        intervals: n,
        within,
        choices: ladders.len(),
        fallbacks: fell.len(),
        fallback: fallback_map(fell),
    })
}

/// The least share (to 0.001) whose mapped chance reaches `confidence`.
pub fn share_for(knots: &[[f64; 2]], confidence: f64) -> Option<f64> {
    engine::plan::Calibration {
        within: knots.iter().map(|k| (k[0], k[1])).collect(),
        ..engine::plan::Calibration::NONE
    }
    .share_for(confidence)
}

/// The chance of meeting the tolerance against the share, from (share,
/// met) pairs: a logistic regression on the share's logit, increasing (or
/// flat), read at the thresholds as knots. Smooth on purpose: these shares
/// cluster where the models' weights put them, and a step fitted to the
/// clusters of one set of cells does not hold on another.
fn fallback_map(pairs: Vec<(f64, bool)>) -> Vec<[f64; 2]> {
    if pairs.is_empty() {
        return Vec::new();
    }
    let logit = |s: f64| {
        let s = s.clamp(0.01, 0.99);
        (s / (1.0 - s)).ln()
    };
    let sigmoid = |z: f64| 1.0 / (1.0 + (-z).exp());
    let xs: Vec<(f64, f64)> = pairs
        .iter()
        .map(|p| (logit(p.0), if p.1 { 1.0 } else { 0.0 }))
        .collect();
    let n = xs.len() as f64;
    // Started at the mean rate (kept off 0 and 1), then Newton's steps.
    let mean = (xs.iter().map(|x| x.1).sum::<f64>() + 0.5) / (n + 1.0);
    let (mut a, mut b) = (logit(mean), 0.0);
    for _ in 0..50 {
        let (mut g0, mut g1, mut h00, mut h01, mut h11) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (x, y) in &xs {
            let p = sigmoid(a + b * x);
            let w = (p * (1.0 - p)).max(1e-9);
            g0 += y - p;
            g1 += (y - p) * x;
            h00 += w;
            h01 += w * x;
            h11 += w * x * x;
        }
        let det = h00 * h11 - h01 * h01;
        if det.abs() < 1e-12 {
            break;
        }
        let (da, db) = ((h11 * g0 - h01 * g1) / det, (h00 * g1 - h01 * g0) / det);
        a += da;
        b += db;
        if da.abs() + db.abs() < 1e-10 {
            break;
        }
    }
    if !(b.is_finite() && a.is_finite()) || b < 0.0 {
        (a, b) = (logit(mean), 0.0);
    }
    let knots = thresholds()
        .into_iter()
        .map(|q| [q, (sigmoid(a + b * logit(q)) * 1000.0).round() / 1000.0])
        .collect();
    thin(knots, 0.01)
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
    thin(knots, 0.01)
}

/// The fewest choices a rate of the maps is taken from.
const MIN_BLOCK: f64 = 20.0;

/// The non-decreasing rates nearest to held/made, weighted by made (pool
/// adjacent violators), each from at least [`MIN_BLOCK`] choices when there
/// are that many; a threshold no choice reached takes its neighbour's.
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
    // A rate from a handful of choices says little: such a block joins its
    // neighbour (the merged rate lies between theirs, so the order holds).
    while blocks.len() > 1 {
        let Some(j) = blocks.iter().position(|b| b.1 < MIN_BLOCK) else {
            break;
        };
        let k = if j == 0 { 1 } else { j - 1 };
        let (a, b) = (blocks[j], blocks[k]);
        blocks[k] = (a.0 + b.0, a.1 + b.1, a.2 + b.2);
        blocks.remove(j);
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

    /// Violations are pooled: 10/20 then 0/20 become 10/40 each; an
    /// unreached threshold joins its neighbour, and so does a rate from
    /// fewer than 20 choices.
    #[test]
    fn rates_are_made_monotone() {
        let r = monotone(&[(10.0, 20.0), (0.0, 20.0), (30.0, 40.0), (0.0, 0.0)]);
        assert_eq!(r, vec![0.25, 0.25, 0.75, 0.75]);
        let r = monotone(&[(0.0, 0.0), (10.0, 20.0)]);
        assert_eq!(r, vec![0.5, 0.5]);
        let r = monotone(&[(5.0, 20.0), (15.0, 20.0), (2.0, 2.0)]);
        assert_eq!(r, vec![0.25, 17.0 / 22.0, 17.0 / 22.0]);
    }

    /// Pairs drawn from a known logistic law give it back, increasing.
    #[test]
    fn the_fallback_map_fits_a_logistic_law() {
        let law = |s: f64| 1.0 / (1.0 + (-(0.3 + 1.5 * (s / (1.0 - s)).ln())).exp());
        let pairs: Vec<(f64, bool)> = (1..2000)
            .map(|i| {
                let s = 0.05 + 0.9 * (i as f64 * 0.618_034).fract();
                // A fixed low-discrepancy draw of whether it met.
                (s, ((i as f64) * 0.754_877_7).fract() < law(s))
            })
            .collect();
        let map = fallback_map(pairs);
        assert!(map.windows(2).all(|w| w[1][1] >= w[0][1]));
        let at = |s: f64| {
            let c = engine::plan::Calibration {
                within: map.iter().map(|k| (k[0], k[1])).collect(),
                ..engine::plan::Calibration::NONE
            };
            c.chance(s)
        };
        for s in [0.2, 0.5, 0.8] {
            assert!(
                (at(s) - law(s)).abs() < 0.04,
                "{s}: {} against {}",
                at(s),
                law(s)
            );
        }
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
