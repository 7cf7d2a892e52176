//! The choice: group the measured cycles by the factors other than the chosen
//! parameter, fit each group, and pick the value minimising the objective's
//! expected cost; then, per target angle, the best group.

use super::curves::{self, Curve, ModelFit, ModelKind};
use super::uncertainty::{Noise, adequate_weights, pooled_noise};
use super::{Data, shape};
use crate::error::Error;
use crate::plan::{Factor, ModelSelect, Objective, Plan};
use crate::record::{CycleRecord, CycleStatus};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Points of the grid the objective is minimised on, per group.
const GRID: usize = 501;

/// The chosen parameters for one target angle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Chosen {
    pub parameter: Factor,
    pub value: f64,
    pub preheat_s: f64,
    pub heating_s: f64,
    pub beta_target_deg: f64,
    /// β the fitted model expects at the chosen value.
    pub expected_beta_deg: f64,
    /// expected β − target.
    pub expected_deviation_deg: f64,
    /// preheat + heating: the process time the objective counts.
    pub process_time_s: f64,
    /// The objective at the chosen value, on the fitted model.
    pub cost: f64,
    /// 95 % bootstrap interval of the chosen value (equal to the value when the
    /// bootstrap is off).
    pub interval: [f64; 2],
    /// For a choice over both parameters: the 95 % interval of preheat_s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preheat_interval: Option<[f64; 2]>,
    /// The models the choice averaged over, with their weights.
    pub models: Vec<ModelWeight>,
    /// False when no value met the objective's tolerance.
    pub feasible: bool,
    /// For `fastest_within`: the share of the fits and their bootstrap
    /// whose deviation at the choice is within the tolerance, the estimated
    /// chance that the choice meets it (`planrun simulate` checks it
    /// against the truth).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub within_probability: Option<f64>,
    /// What the choice would state without the plan's calibration.
    #[serde(skip)]
    pub uncalibrated: Uncalibrated,
}

/// A choice's uncertainties as the bootstrap states them, before the plan's
/// calibration: what `planrun simulate` learns a calibration from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Uncalibrated {
    pub interval: [f64; 2],
    pub preheat_interval: Option<[f64; 2]>,
    /// For `fastest_within`: the bootstrap's share within the tolerance at
    /// the choice.
    pub within_share: Option<f64>,
    /// For `fastest_within`: the choice at every share threshold, as
    /// `(share, [preheat_s, heating_s])` in increasing share: the fastest
    /// point whose share reaches a threshold is the first entry at or above
    /// it.
    pub ladder: Vec<(f64, [f64; 2])>,
    /// For `fastest_within`: where a choice that claims nothing goes (the
    /// best estimate's decision), as `(share, [preheat_s, heating_s])`.
    pub fallback: Option<(f64, [f64; 2])>,
}

/// A model's weight in the choice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModelWeight {
    pub model: ModelKind,
    pub weight: f64,
}

/// The fits of one group of cycles (equal values of the other factors).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupFit {
    pub beta_target_deg: f64,
    /// The other process parameter's value in this group.
    pub other: (Factor, f64),
    pub observations: usize,
    pub models: Vec<ModelFit>,
    /// The models the choice uses, with their weights (empty: no choice).
    pub selected: Vec<ModelWeight>,
    pub choice: Option<Chosen>,
    /// Why the group has no choice, or what limited it.
    pub note: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChoiceReport {
    pub parameter: Factor,
    pub objective: Objective,
    pub groups: Vec<GroupFit>,
    /// A choice over both parameters: the surface fitted per target angle.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub surfaces: Vec<super::surface::SurfaceGroup>,
    /// One per target angle: the best group's choice.
    pub choices: Vec<Chosen>,
}

/// Fits and chooses from `cycles` as the plan's `choose:` section says.
pub fn choose(plan: &Plan, cycles: &[CycleRecord], seed: u64) -> Result<ChoiceReport, Error> {
    let c = plan
        .choose
        .as_ref()
        .ok_or_else(|| Error::Fit("the plan has no `choose:` section".into()))?;
    if c.surface {
        let bounds = match &plan.design {
            crate::plan::Design::Adaptive(a) if a.ranges.len() == 2 => {
                Some([a.ranges[0], a.ranges[1]])
            }
            _ => None,
        };
        let surfaces = super::surface::choose_surface(c, cycles, seed, bounds);
        let choices = surfaces.iter().filter_map(|g| g.choice.clone()).collect();
        return Ok(ChoiceReport {
            parameter: c.parameter,
            objective: c.objective,
            groups: Vec::new(),
            surfaces,
            choices,
        });
    }
    let other = match c.parameter {
        Factor::PreheatS => Factor::HeatingS,
        _ => Factor::PreheatS,
    };
    // Groups in order of first appearance in the design.
    let mut keys: Vec<(f64, f64)> = Vec::new();
    for r in cycles {
        let k = (r.beta_target_deg, r.factor(other));
        if !keys.iter().any(|q| same(q.0, k.0) && same(q.1, k.1)) {
            keys.push(k);
        }
    }
    keys.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let fitted: Vec<GroupModels> = keys
        .into_iter()
        .map(|(target, ov)| {
            let members: Vec<&CycleRecord> = cycles
                .iter()
                .filter(|r| same(r.beta_target_deg, target) && same(r.factor(other), ov))
                .collect();
            let f = group_models(c.parameter, (other, ov), target, &members, c.model);
            (members, f)
        })
        .collect();
    let noise = pooled_noise(
        fitted
            .iter()
            .filter_map(|(_, f)| f.as_ref().ok())
            .map(|f| (f.ensemble.as_slice(), &f.data)),
    );
    let mut groups = Vec::new();
    for (members, f) in fitted {
        groups.push(fit_group(c.parameter, &members, f, noise, c, &mut rng));
    }
    let mut choices: Vec<Chosen> = Vec::new();
    for g in &groups {
        let Some(ch) = &g.choice else { continue };
        match choices
            .iter_mut()
            .find(|x| same(x.beta_target_deg, ch.beta_target_deg))
        {
            Some(best) if (ch.feasible, -ch.cost) > (best.feasible, -best.cost) => {
                *best = ch.clone()
            }
            Some(_) => {}
            None => choices.push(ch.clone()),
        }
    }
    Ok(ChoiceReport {
        parameter: c.parameter,
        objective: c.objective,
        groups,
        surfaces: Vec::new(),
        choices,
    })
}

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// A group's measurements and the models fitted to them, or the group with
/// the note that says why nothing can be chosen from it.
struct Fitted {
    g: GroupFit,
    data: Data,
    u_max: f64,
    sign: f64,
    ensemble: Vec<(ModelFit, f64)>,
}

fn group_models(
    parameter: Factor,
    other: (Factor, f64),
    target: f64,
    members: &[&CycleRecord],
    model: ModelSelect,
) -> Result<Fitted, Box<GroupFit>> {
    let sign = if target < 0.0 { -1.0 } else { 1.0 };
    let measured: Vec<(f64, f64)> = members
        .iter()
        .filter(|r| r.status.measured())
        .filter_map(|r| r.measured_beta_deg.map(|b| (r.factor(parameter), sign * b)))
        .collect();
    let mut g = GroupFit {
        beta_target_deg: target,
        other,
        observations: measured.len(),
        models: Vec::new(),
        selected: Vec::new(),
        choice: None,
        note: None,
    };
    let data = Data::new(&measured);
    if data.x.len() < 3 {
        g.note = Some(format!(
            "{} distinct measured values of {parameter}; at least 3 are needed to fit",
            data.x.len()
        ));
        return Err(Box::new(g));
    }
    let u_max = members
        .iter()
        .map(|r| r.beta_cmd_deg.abs())
        .fold(0.0, f64::max);
    let top = data.mean.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if top < 0.1 * target.abs() {
        g.note = Some(format!(
            "no specimen bent (largest |β| {top:.1}° for a {target}° target): nothing to choose from; the doses are below the threshold"
        ));
        return Err(Box::new(g));
    }
    let mut fits = fit_models(&data, u_max);
    let (lo, hi) = (data.x[0], data.x[data.x.len() - 1]);
    for f in fits.iter_mut() {
        f.sample(lo, hi, sign, 101);
    }
    let ensemble = ensemble(&fits, model);
    g.models = fits;
    if ensemble.is_empty() {
        g.note = Some("the selected model did not converge".into());
        return Err(Box::new(g));
    }
    g.selected = ensemble
        .iter()
        .map(|(f, w)| ModelWeight {
            model: f.model,
            weight: *w,
        })
        .collect();
    Ok(Fitted {
        g,
        data,
        u_max,
        sign,
        ensemble,
    })
}

/// A group's cycles and its models, or why it has none.
type GroupModels<'a> = (Vec<&'a CycleRecord>, Result<Fitted, Box<GroupFit>>);

fn fit_group(
    parameter: Factor,
    members: &[&CycleRecord],
    fitted: Result<Fitted, Box<GroupFit>>,
    noise: Option<Noise>,
    c: &crate::plan::Choose,
    rng: &mut ChaCha8Rng,
) -> GroupFit {
    let Fitted {
        mut g,
        data,
        u_max,
        sign,
        ensemble,
    } = match fitted {
        Ok(f) => f,
        Err(g) => return *g,
    };
    let (target, other) = (g.beta_target_deg, g.other);
    let (lo, hi) = match allowed_range(parameter, members, &data.x) {
        Ok((lo, hi, note)) => {
            if note.is_some() {
                g.note = note;
            }
            (lo, hi)
        }
        Err(note) => {
            g.note = Some(note);
            return g;
        }
    };
    let grid = grid(lo, hi);
    let time = |x: f64| match parameter {
        Factor::PreheatS => x + other.1,
        _ => other.1 + x,
    };
    let abs_t = target.abs();
    let times: Vec<f64> = grid.iter().map(|x| time(*x)).collect();
    let dev_curve = |curve: &Curve| -> Vec<f64> {
        grid.iter()
            .map(|x| (curve.eval(*x) - abs_t).abs())
            .collect()
    };

    let Expected {
        expected,
        within,
        decisions,
    } = expected_deviation(&ensemble, &data, (u_max, noise), c, &times, &dev_curve, rng);
    let decisions: Vec<(f64, f64)> = decisions.into_iter().map(|(i, w)| (grid[i], w)).collect();
    let cal = &c.calibration;
    let stated: Vec<f64> = within.iter().map(|s| cal.chance(*s)).collect();
    let (fallback, met) = decide(&c.objective, &expected, &times);
    let claim = match c.objective {
        Objective::FastestWithin { confidence, .. } => {
            confident_fastest(&stated, &times, confidence)
        }
        _ => None,
    };
    let (i, feasible) = claim.map_or((fallback, met), |j| (j, true));
    let tolerance = matches!(c.objective, Objective::FastestWithin { .. });
    let within_probability = tolerance.then(|| match claim {
        Some(_) => stated[i],
        None => cal.fallback_chance(within[i]),
    });
    let x = grid[i];
    let u: f64 = ensemble.iter().map(|(f, w)| w * f.curve.eval(x)).sum();
    let raw_interval = interval(decisions, x);
    let point = |x: f64| match parameter {
        Factor::PreheatS => [x, other.1],
        _ => [other.1, x],
    };
    let [preheat_s, heating_s] = point(x);
    let uncalibrated = Uncalibrated {
        interval: raw_interval,
        preheat_interval: None,
        within_share: tolerance.then(|| within[i]),
        ladder: if tolerance {
            ladder(&within, &times)
                .into_iter()
                .map(|(s, j)| (s, point(grid[j])))
                .collect()
        } else {
            Vec::new()
        },
        fallback: tolerance.then(|| (within[fallback], point(grid[fallback]))),
    };
    g.choice = Some(Chosen {
        parameter,
        value: x,
        preheat_s,
        heating_s,
        beta_target_deg: target,
        expected_beta_deg: sign * u,
        expected_deviation_deg: sign * u - target,
        process_time_s: time(x),
        cost: objective_cost(&c.objective, expected[i], times[i]),
        interval: cal.interval(raw_interval, x, [lo, hi]),
        preheat_interval: None,
        models: g.selected.clone(),
        feasible,
        within_probability,
        uncalibrated,
    });
    g
}

/// The grid the objective is minimised on, over [lo, hi].
fn grid(lo: f64, hi: f64) -> Vec<f64> {
    (0..GRID)
        .map(|i| {
            if GRID == 1 {
                lo
            } else {
                lo + (hi - lo) * i as f64 / (GRID - 1) as f64
            }
        })
        .collect()
}

/// The values the choice may take: the measured range, below the least value
/// that overheated a specimen (with a note saying so); why none, if none.
fn allowed_range(
    parameter: Factor,
    members: &[&CycleRecord],
    xs: &[f64],
) -> Result<(f64, f64, Option<String>), String> {
    let overheated = members
        .iter()
        .filter(|r| r.status == CycleStatus::Overheated)
        .map(|r| r.factor(parameter))
        .fold(f64::INFINITY, f64::min);
    let lo = xs[0];
    let hi = xs
        .iter()
        .cloned()
        .filter(|x| *x < overheated)
        .fold(f64::NEG_INFINITY, f64::max);
    if !hi.is_finite() {
        return Err(format!(
            "every measured value of {parameter} overheated a specimen"
        ));
    }
    let note = overheated
        .is_finite()
        .then(|| format!("limited to {parameter} ≤ {hi}: specimens overheated at {overheated}"));
    Ok((lo, hi, note))
}

/// Per grid point: the expected |deviation| over each model's bootstrap, then
/// over the models (every objective is a function of it; the compromise is
/// linear in it), the share within the tolerance, and each bootstrap
/// replicate's decision (grid index, weight).
struct Expected {
    expected: Vec<f64>,
    within: Vec<f64>,
    decisions: Vec<(usize, f64)>,
}

fn expected_deviation(
    ensemble: &[(ModelFit, f64)],
    data: &Data,
    (u_max, noise): (f64, Option<Noise>),
    c: &crate::plan::Choose,
    times: &[f64],
    dev_curve: &dyn Fn(&Curve) -> Vec<f64>,
    rng: &mut ChaCha8Rng,
) -> Expected {
    let mut expected = vec![0.0; times.len()];
    let mut decisions: Vec<(usize, f64)> = Vec::new();
    // For `fastest_within`: the weighted share of the bootstrap whose
    // deviation is within the tolerance, per grid point.
    let mut within = vec![0.0; times.len()];
    let adequate = adequate_weights(ensemble, data, noise);
    for ((fit, weight), share) in ensemble.iter().zip(adequate) {
        let (devs, replicates) =
            bootstrap_deviation(fit, data, u_max, noise, c.bootstrap, dev_curve, rng);
        for (e, v) in expected.iter_mut().zip(devs) {
            *e += weight * v;
        }
        if let Objective::FastestWithin { tolerance_deg, .. } = c.objective {
            let own = dev_curve(&fit.curve);
            let all: Vec<&Vec<f64>> = replicates.iter().chain(std::iter::once(&own)).collect();
            let each = share / all.len() as f64;
            for d in all {
                for (w, v) in within.iter_mut().zip(d) {
                    if *v <= tolerance_deg {
                        *w += each;
                    }
                }
            }
        }
        let each = share / replicates.len().max(1) as f64;
        decisions.extend(
            replicates
                .iter()
                .map(|d| (decide(&c.objective, d, times).0, each)),
        );
    }
    Expected {
        expected,
        within,
        decisions,
    }
}

/// The 95 % interval of the bootstrap's decisions (weighted), around `x`;
/// just `x` with too few of them.
fn interval(mut decisions: Vec<(f64, f64)>, x: f64) -> [f64; 2] {
    if decisions.len() >= 10 {
        decisions.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = decisions.iter().map(|a| a.1).sum();
        let q = |p: f64| {
            let mut acc = 0.0;
            for (v, w) in &decisions {
                acc += w;
                if acc >= p * total {
                    return *v;
                }
            }
            decisions.last().map(|a| a.0).unwrap_or(x)
        };
        [q(0.025).min(x), q(0.975).max(x)]
    } else {
        [x, x]
    }
}

/// Every model fitted to `data`: the parametric curves that converge, and
/// the shape-constrained fit bounded by `u_max`.
pub(crate) fn fit_models(data: &Data, u_max: f64) -> Vec<ModelFit> {
    let mut fits: Vec<ModelFit> = [
        ModelKind::Logistic,
        ModelKind::ThresholdExp,
        ModelKind::ThresholdHyp,
        ModelKind::TwoScale,
    ]
    .into_iter()
    .filter_map(|k| curves::fit(k, data))
    .collect();
    if let Some(s) = shape::fit(data, u_max) {
        fits.push(s);
    }
    fits
}

/// The models a choice averages over, with their weights: the parametric
/// ones by Akaike weight (the shape fit alone when none converged), or the
/// one the plan selects.
pub(crate) fn ensemble(fits: &[ModelFit], model: ModelSelect) -> Vec<(ModelFit, f64)> {
    match model {
        ModelSelect::Auto => {
            let parametric: Vec<&ModelFit> = fits
                .iter()
                .filter(|f| f.model != ModelKind::Shape)
                .collect();
            if parametric.is_empty() {
                return fits
                    .iter()
                    .filter(|f| f.model == ModelKind::Shape)
                    .map(|f| (f.clone(), 1.0))
                    .collect();
            }
            let best = parametric
                .iter()
                .map(|f| f.aicc)
                .fold(f64::INFINITY, f64::min);
            let w: Vec<f64> = parametric
                .iter()
                .map(|f| (-(f.aicc - best) / 2.0).exp())
                .collect();
            let total: f64 = w.iter().sum();
            parametric
                .into_iter()
                .zip(w)
                .map(|(f, w)| (f.clone(), w / total))
                .collect()
        }
        one => {
            let kind = match one {
                ModelSelect::Logistic => ModelKind::Logistic,
                ModelSelect::ThresholdExp => ModelKind::ThresholdExp,
                ModelSelect::ThresholdHyp => ModelKind::ThresholdHyp,
                _ => ModelKind::Shape,
            };
            fits.iter()
                .filter(|f| f.model == kind)
                .map(|f| (f.clone(), 1.0))
                .collect()
        }
    }
}

/// Refits `fit`'s model to resampled data (a bootstrap replicate).
pub(crate) fn refit(fit: &ModelFit, data: &Data, u_max: f64) -> Option<Curve> {
    match fit.model {
        ModelKind::Shape => shape::fit(data, u_max).map(|f| f.curve),
        _ => curves::refit(&fit.curve, data),
    }
}

/// Data resampled from `curve` with the residual variance `sigma2` per
/// observation: one parametric bootstrap replicate.
pub(crate) fn resample(curve: &Curve, data: &Data, sigma2: f64, rng: &mut ChaCha8Rng) -> Data {
    let mut d = data.clone();
    for j in 0..d.x.len() {
        let sd = (sigma2 / d.n[j] as f64).sqrt().max(1e-12);
        d.mean[j] = curve.eval(d.x[j]) + sd * rng.sample::<f64, _>(rand_distr::StandardNormal);
    }
    d
}

/// The residual variance of a fit, per observation.
pub(crate) fn residual_variance(fit: &ModelFit, data: &Data) -> f64 {
    data.sse(|x| fit.curve.eval(x)) / (data.total().saturating_sub(fit.k).max(1)) as f64
}

/// The objective's value at expected |deviation| `dev` and process time `t`.
pub fn objective_cost(o: &Objective, dev: f64, t: f64) -> f64 {
    match o {
        Objective::LeastDeviation => dev,
        Objective::Compromise { per_deg, per_s } => per_deg * dev + per_s * t,
        Objective::FastestWithin { .. } => t,
    }
}

/// The shortest-time grid index whose chance of meeting the tolerance
/// (`within`, per grid point) reaches `confidence`. A choice on the
/// expected deviation alone would sit on the tolerance's edge and miss it
/// about half the time.
pub(crate) fn confident_fastest(within: &[f64], times: &[f64], confidence: f64) -> Option<usize> {
    (0..within.len())
        .filter(|i| within[*i] >= confidence - 1e-12)
        .min_by(|a, b| times[*a].total_cmp(&times[*b]))
}

/// Each share at which the fastest point reaching it changes, with that
/// point's index, in increasing share: the fastest point whose share reaches
/// q is the first entry at or above q (as [`confident_fastest`] finds it).
pub(crate) fn ladder(within: &[f64], times: &[f64]) -> Vec<(f64, usize)> {
    let mut order: Vec<usize> = (0..within.len()).collect();
    order.sort_by(|a, b| times[*a].total_cmp(&times[*b]).then(a.cmp(b)));
    let mut best = f64::NEG_INFINITY;
    let mut out = Vec::new();
    for i in order {
        if within[i] > best {
            best = within[i];
            out.push((best, i));
        }
    }
    out
}

/// The grid index the objective picks from an |deviation| curve, and whether
/// it met the objective's tolerance. "Fastest within" takes the shortest time
/// within tolerance, or, when none is, the least deviation.
pub fn decide(o: &Objective, dev: &[f64], times: &[f64]) -> (usize, bool) {
    match o {
        Objective::FastestWithin { tolerance_deg, .. } => {
            let within = (0..dev.len())
                .filter(|i| dev[*i] <= *tolerance_deg)
                .min_by(|a, b| times[*a].total_cmp(&times[*b]));
            match within {
                Some(i) => (i, true),
                None => (argmin(dev), false),
            }
        }
        _ => {
            let costs: Vec<f64> = dev
                .iter()
                .zip(times)
                .map(|(d, t)| objective_cost(o, *d, *t))
                .collect();
            (argmin(&costs), true)
        }
    }
}

/// The mean |deviation| curve over a parametric bootstrap of `fit` (the fit
/// itself included), and each replicate's curve.
fn bootstrap_deviation(
    fit: &ModelFit,
    data: &Data,
    u_max: f64,
    noise: Option<Noise>,
    replicates: u32,
    dev_curve: &dyn Fn(&Curve) -> Vec<f64>,
    rng: &mut ChaCha8Rng,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut sum = dev_curve(&fit.curve);
    let mut curves = Vec::new();
    // At least the scatter's estimate: a model's own residuals, from a few
    // degrees of freedom, can be far below it by chance; a worse model's
    // are above it by its lack of fit.
    let sigma2 = residual_variance(fit, data).max(noise.map_or(0.0, |n| n.sigma2));
    for _ in 0..replicates {
        let s2 = noise.map_or(sigma2, |n| n.draw(sigma2, rng));
        let d = resample(&fit.curve, data, s2, rng);
        let replicate = refit(fit, &d, u_max);
        let Some(rc) = replicate else { continue };
        let devs = dev_curve(&rc);
        for (s, v) in sum.iter_mut().zip(&devs) {
            *s += v;
        }
        curves.push(devs);
    }
    let used = (curves.len() + 1) as f64;
    for s in sum.iter_mut() {
        *s /= used;
    }
    (sum, curves)
}

fn argmin(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .unwrap_or(0)
}
