//! Two-parameter response surfaces: β against preheat and heating time
//! together (the source paper's Table 5), and the choice of both.
//!
//! The physics fixes the surface's form up to a few numbers: the line melts
//! with the heat dose E = p + w·h (heat during the motion counts a fraction w
//! of preheat), so u is one saturating curve of E. That makes every model
//! monotone in both doses by construction (w > 0); a model-free check, the
//! least-squares surface that is only required to be monotone in both doses
//! and bounded by the commanded angle (a QP solved with clarabel), tells
//! whether the parametric form fits as well as the physics allows. The choice
//! minimises the objective's expected cost over a bootstrap of the fits,
//! Akaike-weighted, on the measured box of (preheat, heating), never beyond
//! the longest lamp-on time measured (the cell's lamp limit bounds that) nor
//! at doses that overheated a specimen.

use super::choose::{Chosen, Uncalibrated, confident_fastest, decide, ladder, objective_cost};
use super::curves::least_squares;
use super::shape::weighted_least_squares;
use super::{ModelWeight, aicc};
use crate::plan::{Calibration, Choose, Factor, ModelSelect, Objective};
use crate::record::{CycleRecord, CycleStatus};
use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Grid points per axis the objective is minimised on.
const GRID: usize = 61;

/// Measured magnitudes aggregated per distinct (preheat, heating).
#[derive(Debug, Clone, PartialEq)]
pub struct Data2 {
    pub points: Vec<[f64; 2]>,
    pub mean: Vec<f64>,
    pub n: Vec<usize>,
    pub sse_within: f64,
}

impl Data2 {
    /// Aggregates (preheat, heating, u) observations.
    pub fn new(obs: &[(f64, f64, f64)]) -> Data2 {
        let mut d = Data2 {
            points: Vec::new(),
            mean: Vec::new(),
            n: Vec::new(),
            sse_within: 0.0,
        };
        let mut groups: Vec<([f64; 2], Vec<f64>)> = Vec::new();
        for (p, h, u) in obs {
            match groups
                .iter_mut()
                .find(|g| (g.0[0] - p).abs() < 1e-9 && (g.0[1] - h).abs() < 1e-9)
            {
                Some(g) => g.1.push(*u),
                None => groups.push(([*p, *h], vec![*u])),
            }
        }
        groups.sort_by(|a, b| a.0[0].total_cmp(&b.0[0]).then(a.0[1].total_cmp(&b.0[1])));
        for (pt, us) in groups {
            let m = us.iter().sum::<f64>() / us.len() as f64;
            d.sse_within += us.iter().map(|u| (u - m).powi(2)).sum::<f64>();
            d.points.push(pt);
            d.mean.push(m);
            d.n.push(us.len());
        }
        d
    }

    pub fn total(&self) -> usize {
        self.n.iter().sum()
    }

    pub fn sse(&self, f: impl Fn(f64, f64) -> f64) -> f64 {
        self.sse_within
            + self
                .points
                .iter()
                .zip(&self.mean)
                .zip(&self.n)
                .map(|((pt, m), n)| *n as f64 * (m - f(pt[0], pt[1])).powi(2))
                .sum::<f64>()
    }
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceKind {
    /// u = A / (1 + exp(−(E − E50)/s)), E = p + w·h.
    LogisticDose,
    /// u = A·(1 − exp(−max(E − E0, 0)/τ)), E = p + w·h.
    ThresholdExpDose,
    /// Monotone in both doses and bounded, no formula (the check).
    Monotone,
}

/// A fitted parametric surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    pub kind: SurfaceKind,
    pub a: f64,
    pub e0: f64,
    pub width: f64,
    /// Weight of heating time in the dose.
    pub w: f64,
}

impl Surface {
    pub fn dose(&self, p: f64, h: f64) -> f64 {
        p + self.w * h
    }

    pub fn eval(&self, p: f64, h: f64) -> f64 {
        let e = self.dose(p, h);
        match self.kind {
            SurfaceKind::LogisticDose => self.a / (1.0 + (-(e - self.e0) / self.width).exp()),
            _ => self.a * (1.0 - (-(e - self.e0).max(0.0) / self.width).exp()),
        }
    }

    fn params(&self) -> Vec<f64> {
        vec![self.a, self.e0, self.width.ln(), self.w.ln()]
    }

    fn from_params(kind: SurfaceKind, p: &[f64]) -> Surface {
        Surface {
            kind,
            a: p[0],
            e0: p[1],
            width: p[2].exp(),
            w: p[3].exp(),
        }
    }
}

/// A fitted surface with its quality.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceFit {
    pub model: SurfaceKind,
    pub params: Vec<(String, f64)>,
    pub rmse_deg: f64,
    pub aicc: f64,
    pub k: usize,
    pub n: usize,
    #[serde(skip)]
    pub surface: Option<Surface>,
}

impl SurfaceFit {
    fn new(s: Surface, data: &Data2) -> SurfaceFit {
        let sse = data.sse(|p, h| s.eval(p, h));
        let n = data.total();
        SurfaceFit {
            model: s.kind,
            params: vec![
                ("a".into(), s.a),
                ("e0".into(), s.e0),
                ("width".into(), s.width),
                ("w".into(), s.w),
            ],
            rmse_deg: (sse / n as f64).sqrt(),
            aicc: aicc(sse, n, 4),
            k: 4,
            n,
            surface: Some(s),
        }
    }
}

fn residuals(kind: SurfaceKind, d: &Data2, p: &[f64]) -> DVector<f64> {
    let s = Surface::from_params(kind, p);
    DVector::from_iterator(
        d.points.len(),
        d.points
            .iter()
            .zip(&d.mean)
            .zip(&d.n)
            .map(|((pt, m), n)| (*n as f64).sqrt() * (s.eval(pt[0], pt[1]) - m)),
    )
}

fn solve(kind: SurfaceKind, d: &Data2, p0: Vec<f64>) -> Option<(Surface, f64)> {
    let (p, cost) = least_squares(|p| residuals(kind, d, p), p0)?;
    // A width or weight that ran off to infinity is no fit.
    (p[2] < 10.0 && p[3].abs() < 5.0).then(|| (Surface::from_params(kind, &p), cost))
}

/// Fits a parametric surface; `None` with fewer than 5 distinct points or
/// when no start converges.
pub fn fit(kind: SurfaceKind, d: &Data2) -> Option<SurfaceFit> {
    if d.points.len() < 5 || kind == SurfaceKind::Monotone {
        return None;
    }
    let top = d
        .mean
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max)
        .max(1.0);
    let mut starts = Vec::new();
    for w in [0.5f64, 0.8, 1.2] {
        let doses: Vec<f64> = d.points.iter().map(|pt| pt[0] + w * pt[1]).collect();
        let lo = doses.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = doses.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let span = (hi - lo).max(1e-3);
        let mut order: Vec<usize> = (0..doses.len()).collect();
        order.sort_by(|a, b| doses[*a].total_cmp(&doses[*b]));
        let half = order
            .iter()
            .find(|i| d.mean[**i] >= 0.5 * top)
            .map(|i| doses[*i])
            .unwrap_or(lo);
        for frac in [0.05, 0.15, 0.4] {
            for shift in [-0.15, 0.0, 0.15] {
                let e0 = half + shift * span
                    - match kind {
                        SurfaceKind::ThresholdExpDose => 0.5 * frac * span,
                        _ => 0.0,
                    };
                starts.push(vec![top, e0, (frac * span).ln(), w.ln()]);
            }
        }
    }
    let (s, _) = starts
        .into_iter()
        .filter_map(|p0| solve(kind, d, p0))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(SurfaceFit::new(s, d))
}

fn refit(s: &Surface, d: &Data2) -> Option<Surface> {
    solve(s.kind, d, s.params()).map(|r| r.0)
}

/// The model-free check: per distinct point a level, least squares, monotone
/// in both doses (a point that has at least the preheat and the heating of
/// another bends at least as far) and within [0, u_max].
pub fn monotone(d: &Data2, u_max: f64) -> Option<SurfaceFit> {
    let m = d.points.len();
    if m < 2 {
        return None;
    }
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    for j in 0..m {
        rows.push((vec![(j, -1.0)], 0.0));
        rows.push((vec![(j, 1.0)], u_max));
    }
    for i in 0..m {
        for j in 0..m {
            let (a, b) = (d.points[i], d.points[j]);
            if i != j && a[0] <= b[0] + 1e-12 && a[1] <= b[1] + 1e-12 {
                rows.push((vec![(i, 1.0), (j, -1.0)], 0.0)); // u_i ≤ u_j
            }
        }
    }
    let u = &weighted_least_squares(&d.n, &d.mean, &rows)?;
    let sse = d.sse_within
        + (0..m)
            .map(|j| d.n[j] as f64 * (d.mean[j] - u[j]).powi(2))
            .sum::<f64>();
    let n = d.total();
    // Effective parameters: the distinct levels the fit kept apart.
    let mut levels: Vec<f64> = u.clone();
    levels.sort_by(f64::total_cmp);
    let k = 1 + levels.windows(2).filter(|w| w[1] - w[0] > 1e-6).count();
    Some(SurfaceFit {
        model: SurfaceKind::Monotone,
        params: d
            .points
            .iter()
            .zip(u)
            .map(|(pt, u)| (format!("u({}, {})", pt[0], pt[1]), *u))
            .collect(),
        rmse_deg: (sse / n as f64).sqrt(),
        aicc: aicc(sse, n, k),
        k,
        n,
        surface: None,
    })
}

/// The parametric surfaces that converge, with their Akaike weights (or the
/// one the plan selects, when it is a dose model).
pub fn ensemble(d: &Data2, model: ModelSelect) -> Vec<(SurfaceFit, f64)> {
    let kinds: &[SurfaceKind] = match model {
        ModelSelect::Logistic => &[SurfaceKind::LogisticDose],
        ModelSelect::ThresholdExp => &[SurfaceKind::ThresholdExpDose],
        _ => &[SurfaceKind::LogisticDose, SurfaceKind::ThresholdExpDose],
    };
    let fits: Vec<SurfaceFit> = kinds.iter().filter_map(|k| fit(*k, d)).collect();
    let best = fits.iter().map(|f| f.aicc).fold(f64::INFINITY, f64::min);
    let w: Vec<f64> = fits
        .iter()
        .map(|f| (-(f.aicc - best) / 2.0).exp())
        .collect();
    let total: f64 = w.iter().sum();
    fits.into_iter()
        .zip(w)
        .map(|(f, w)| (f, w / total))
        .collect()
}

/// Bootstrap replicate surfaces of an ensemble: `per_model` resamples of
/// each model (at least one for every model that carries weight).
/// `sigma2`: the noise variance per observation to resample with (`None`:
/// each model's residual variance).
pub fn bootstrap(
    ens: &[(SurfaceFit, f64)],
    d: &Data2,
    replicates: usize,
    sigma2: Option<f64>,
    rng: &mut ChaCha8Rng,
) -> Vec<(Surface, f64)> {
    let mut out = Vec::new();
    for (f, w) in ens {
        let Some(s) = f.surface else { continue };
        let count = ((replicates as f64 * w).round() as usize).max(usize::from(*w > 0.02));
        let sigma2 = sigma2.unwrap_or_else(|| {
            d.sse(|p, h| s.eval(p, h)) / (d.total().saturating_sub(4).max(1)) as f64
        });
        let each = w / count.max(1) as f64;
        for _ in 0..count {
            let mut r = d.clone();
            for j in 0..r.points.len() {
                let sd = (sigma2 / r.n[j] as f64).sqrt().max(1e-12);
                r.mean[j] = s.eval(r.points[j][0], r.points[j][1])
                    + sd * rng.sample::<f64, _>(rand_distr::StandardNormal);
            }
            if let Some(rs) = refit(&s, &r) {
                out.push((rs, each));
            }
        }
    }
    out
}

/// Where the choice may go: the measured (or searched) box, no longer
/// lamp-on than measured (or searched), and below any dose that overheated a specimen.
#[derive(Debug, Clone)]
pub struct Region {
    pub preheat: [f64; 2],
    pub heating: [f64; 2],
    pub max_lamp_on_s: f64,
    /// (preheat, heating) of overheated specimens.
    pub overheated: Vec<[f64; 2]>,
}

impl Region {
    pub fn grid(&self) -> Vec<[f64; 2]> {
        let axis = |r: [f64; 2]| -> Vec<f64> {
            if r[1] - r[0] < 1e-9 {
                vec![r[0]]
            } else {
                (0..GRID)
                    .map(|i| r[0] + (r[1] - r[0]) * i as f64 / (GRID - 1) as f64)
                    .collect()
            }
        };
        let mut out = Vec::new();
        for p in axis(self.preheat) {
            for h in axis(self.heating) {
                let hot = self
                    .overheated
                    .iter()
                    .any(|o| p >= o[0] - 1e-9 && h >= o[1] - 1e-9);
                if p + h <= self.max_lamp_on_s + 1e-9 && !hot {
                    out.push([p, h]);
                }
            }
        }
        out
    }
}

/// The decision on a set of candidate points: the grid index the objective
/// picks from the expected |deviation| over `surfaces` (weighted), and
/// whether it met the tolerance.
pub fn decide_on(
    objective: &Objective,
    surfaces: &[(Surface, f64)],
    grid: &[[f64; 2]],
    target_abs: f64,
) -> (usize, bool, Vec<f64>) {
    let total: f64 = surfaces.iter().map(|s| s.1).sum::<f64>().max(1e-300);
    let dev: Vec<f64> = grid
        .iter()
        .map(|pt| {
            surfaces
                .iter()
                .map(|(s, w)| w * (s.eval(pt[0], pt[1]) - target_abs).abs())
                .sum::<f64>()
                / total
        })
        .collect();
    let times: Vec<f64> = grid.iter().map(|pt| pt[0] + pt[1]).collect();
    let (i, ok) = decide(objective, &dev, &times);
    (i, ok, dev)
}

/// The fits of one target angle over both parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceGroup {
    pub beta_target_deg: f64,
    pub observations: usize,
    pub models: Vec<SurfaceFit>,
    /// The models the choice uses, with their weights.
    pub selected: Vec<(SurfaceKind, f64)>,
    pub choice: Option<Chosen>,
    pub note: Option<String>,
    /// The weight of heating in the dose of the heaviest model, and that
    /// model's β against the dose p + w·h over the measured doses (plots).
    pub dose_weight: Option<f64>,
    pub dose_samples: Vec<[f64; 2]>,
}

/// Fits and chooses over both parameters for every target angle in `cycles`,
/// within `bounds` ([preheat, heating] ranges of an adaptive search, which
/// the plan's check kept within the lamp limit) or else the measured box.
pub fn choose_surface(
    c: &Choose,
    cycles: &[CycleRecord],
    seed: u64,
    bounds: Option<[[f64; 2]; 2]>,
) -> Vec<SurfaceGroup> {
    let mut targets: Vec<f64> = Vec::new();
    for c in cycles {
        if !targets.iter().any(|t| (t - c.beta_target_deg).abs() < 1e-9) {
            targets.push(c.beta_target_deg);
        }
    }
    targets.sort_by(f64::total_cmp);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    targets
        .into_iter()
        .map(|t| {
            let members: Vec<&CycleRecord> = cycles
                .iter()
                .filter(|c| (c.beta_target_deg - t).abs() < 1e-9)
                .collect();
            group(c, t, &members, bounds, &mut rng)
        })
        .collect()
}

fn group(
    c: &Choose,
    target: f64,
    members: &[&CycleRecord],
    bounds: Option<[[f64; 2]; 2]>,
    rng: &mut ChaCha8Rng,
) -> SurfaceGroup {
    let (objective, model, calibration) = (&c.objective, c.model, &c.calibration);
    let sign = if target < 0.0 { -1.0 } else { 1.0 };
    let obs = measured(members, sign);
    let d = Data2::new(&obs);
    let mut g = SurfaceGroup {
        beta_target_deg: target,
        observations: obs.len(),
        models: Vec::new(),
        selected: Vec::new(),
        choice: None,
        note: None,
        dose_weight: None,
        dose_samples: Vec::new(),
    };
    if d.points.len() < 5 {
        g.note = Some(format!(
            "{} distinct measured (preheat_s, heating_s) points; at least 5 are needed to fit a surface",
            d.points.len()
        ));
        return g;
    }
    let u_max = members
        .iter()
        .map(|r| r.beta_cmd_deg.abs())
        .fold(0.0, f64::max);
    let ens = ensemble(&d, model);
    g.models = ens.iter().map(|e| e.0.clone()).collect();
    if let Some(m) = monotone(&d, u_max) {
        g.models.push(m);
    }
    if ens.is_empty() {
        g.note = Some("no dose model converged on these data".into());
        return g;
    }
    g.selected = ens.iter().map(|(f, w)| (f.model, *w)).collect();
    dose_curve(&mut g, &ens, &d, sign);
    let region = region_of(members, bounds);
    let grid = region.grid();
    if grid.is_empty() {
        g.note = Some("every measured point overheated a specimen".into());
        return g;
    }
    let (all, boots) = with_bootstrap(&ens, &d, c.bootstrap, rng);
    let (i, feasible, dev) = decide_on(objective, &all, &grid, target.abs());
    let (i, feasible, within_probability, mut uncalibrated) = confident_choice(
        objective,
        calibration,
        &all,
        &grid,
        target.abs(),
        (i, feasible),
    );
    let pt = grid[i];
    let [preheat_interval, heating_interval] =
        intervals(objective, &boots, &grid, target.abs(), pt);
    uncalibrated.interval = heating_interval;
    uncalibrated.preheat_interval = Some(preheat_interval);
    let [p_range, h_range] = [0, 1].map(|k| range(grid.iter().map(|q| q[k])));
    let u = expected_magnitude(&ens, pt);
    g.choice = Some(Chosen {
        parameter: Factor::HeatingS,
        value: pt[1],
        preheat_s: pt[0],
        heating_s: pt[1],
        beta_target_deg: target,
        expected_beta_deg: sign * u,
        expected_deviation_deg: sign * u - target,
        process_time_s: pt[0] + pt[1],
        cost: objective_cost(objective, dev[i], pt[0] + pt[1]),
        interval: calibration.interval(heating_interval, pt[1], h_range),
        preheat_interval: Some(calibration.interval(preheat_interval, pt[0], p_range)),
        models: Vec::<ModelWeight>::new(),
        feasible,
        within_probability,
        uncalibrated,
    });
    g
}

/// (preheat, heating, sign-normalised β) of the measured members.
fn measured(members: &[&CycleRecord], sign: f64) -> Vec<(f64, f64, f64)> {
    members
        .iter()
        .filter(|r| r.status.measured())
        .filter_map(|r| {
            r.measured_beta_deg
                .map(|b| (r.preheat_s, r.heating_s, sign * b))
        })
        .collect()
}

/// The ensemble's expected |β| at `pt`, weighted over its surfaces.
fn expected_magnitude(ens: &[(SurfaceFit, f64)], pt: [f64; 2]) -> f64 {
    let w_total: f64 = ens.iter().map(|e| e.1).sum();
    ens.iter()
        .filter_map(|(f, w)| f.surface.map(|s| w * s.eval(pt[0], pt[1])))
        .sum::<f64>()
        / w_total
}

/// The dose curve of the heaviest surface: its weight w and (dose, β)
/// samples over the measured doses.
fn dose_curve(g: &mut SurfaceGroup, ens: &[(SurfaceFit, f64)], d: &Data2, sign: f64) {
    if let Some(s) = ens
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .and_then(|e| e.0.surface)
    {
        let doses: Vec<f64> = d.points.iter().map(|pt| s.dose(pt[0], pt[1])).collect();
        let lo = doses.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = doses.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        g.dose_weight = Some(s.w);
        g.dose_samples = (0..=100)
            .map(|i| {
                let e = lo + (hi - lo) * i as f64 / 100.0;
                // u depends on the dose only: evaluate at p = e, h = 0.
                [e, sign * s.eval(e, 0.0)]
            })
            .collect();
    }
}

/// Where the choice may lie: the plan's search box (or the measured one), the
/// lamp limit it implies, and the overheated points.
fn region_of(members: &[&CycleRecord], bounds: Option<[[f64; 2]; 2]>) -> Region {
    let measured_box = [
        range(members.iter().map(|r| r.preheat_s)),
        range(members.iter().map(|r| r.heating_s)),
    ];
    let [preheat, heating] = bounds.unwrap_or(measured_box);
    Region {
        preheat,
        heating,
        max_lamp_on_s: match bounds {
            Some(b) => b[0][1] + b[1][1],
            None => members
                .iter()
                .map(|r| r.preheat_s + r.heating_s)
                .fold(0.0, f64::max),
        },
        overheated: members
            .iter()
            .filter(|r| r.status == CycleStatus::Overheated)
            .map(|r| [r.preheat_s, r.heating_s])
            .collect(),
    }
}

/// Surfaces with their weights.
type Weighted = Vec<(Surface, f64)>;

/// The fitted surfaces and their bootstrap replicates (all, weighted), and
/// the replicates alone.
fn with_bootstrap(
    ens: &[(SurfaceFit, f64)],
    d: &Data2,
    bootstrap_n: u32,
    rng: &mut ChaCha8Rng,
) -> (Weighted, Weighted) {
    let mut all: Vec<(Surface, f64)> = ens
        .iter()
        .filter_map(|(f, w)| f.surface.map(|s| (s, *w)))
        .collect();
    let boots = bootstrap(ens, d, bootstrap_n as usize, None, rng);
    // The fits count as much as their bootstrap replicates together.
    let boot_total: f64 = boots.iter().map(|b| b.1).sum();
    if boot_total > 0.0 {
        all.extend(boots.iter().cloned());
    }
    (all, boots)
}

/// As over one parameter: for `fastest_within`, the fastest point that meets
/// the tolerance with the asked confidence over the fits and their
/// bootstrap, its calibrated chance, and the uncalibrated share and ladder;
/// otherwise the decision as made.
fn confident_choice(
    objective: &Objective,
    calibration: &Calibration,
    all: &[(Surface, f64)],
    grid: &[[f64; 2]],
    target_abs: f64,
    (i, feasible): (usize, bool),
) -> (usize, bool, Option<f64>, Uncalibrated) {
    match objective {
        Objective::FastestWithin {
            tolerance_deg,
            confidence,
        } => {
            let total: f64 = all.iter().map(|s| s.1).sum::<f64>().max(1e-300);
            let within: Vec<f64> = grid
                .iter()
                .map(|pt| {
                    all.iter()
                        .filter(|(s, _)| {
                            (s.eval(pt[0], pt[1]) - target_abs).abs() <= *tolerance_deg
                        })
                        .map(|(_, w)| w)
                        .sum::<f64>()
                        / total
                })
                .collect();
            let times: Vec<f64> = grid.iter().map(|pt| pt[0] + pt[1]).collect();
            let stated: Vec<f64> = within.iter().map(|s| calibration.chance(*s)).collect();
            let (j, feasible, chance) = match confident_fastest(&stated, &times, *confidence) {
                Some(j) => (j, true, stated[j]),
                None => (i, feasible, calibration.fallback_chance(within[i])),
            };
            let uncalibrated = Uncalibrated {
                within_share: Some(within[j]),
                ladder: ladder(&within, &times)
                    .into_iter()
                    .map(|(s, k)| (s, grid[k]))
                    .collect(),
                fallback: Some((within[i], grid[i])),
                ..Uncalibrated::default()
            };
            (j, feasible, Some(chance), uncalibrated)
        }
        _ => (i, feasible, None, Uncalibrated::default()),
    }
}

/// The 95 % intervals of preheat_s and heating_s over the bootstrap's
/// decisions, around the chosen point.
fn intervals(
    objective: &Objective,
    boots: &[(Surface, f64)],
    grid: &[[f64; 2]],
    target_abs: f64,
    pt: [f64; 2],
) -> [[f64; 2]; 2] {
    let mut decisions: Vec<([f64; 2], f64)> = boots
        .iter()
        .map(|(s, w)| {
            let (j, _, _) = decide_on(objective, &[(*s, 1.0)], grid, target_abs);
            (grid[j], *w)
        })
        .collect();
    let interval = |k: usize, decisions: &mut Vec<([f64; 2], f64)>| -> [f64; 2] {
        if decisions.len() < 10 {
            return [pt[k], pt[k]];
        }
        decisions.sort_by(|a, b| a.0[k].total_cmp(&b.0[k]));
        let total: f64 = decisions.iter().map(|a| a.1).sum();
        let q = |p: f64| {
            let mut acc = 0.0;
            for (v, w) in decisions.iter() {
                acc += w;
                if acc >= p * total {
                    return v[k];
                }
            }
            pt[k]
        };
        [q(0.025).min(pt[k]), q(0.975).max(pt[k])]
    };
    let heating_interval = interval(1, &mut decisions);
    let preheat_interval = interval(0, &mut decisions);
    [preheat_interval, heating_interval]
}

fn range(it: impl Iterator<Item = f64>) -> [f64; 2] {
    it.fold([f64::INFINITY, f64::NEG_INFINITY], |r, x| {
        [r[0].min(x), r[1].max(x)]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> Surface {
        Surface {
            kind: SurfaceKind::LogisticDose,
            a: 43.0,
            e0: 2.75,
            width: 0.18,
            w: 0.8,
        }
    }

    #[test]
    fn recovers_a_known_dose_surface() {
        let t = truth();
        let mut obs = Vec::new();
        for p in [1.0, 2.0, 3.0] {
            for h in [0.0, 0.5, 1.0, 1.5, 2.0] {
                obs.push((p, h, t.eval(p, h)));
            }
        }
        let d = Data2::new(&obs);
        let f = fit(SurfaceKind::LogisticDose, &d).unwrap();
        let s = f.surface.unwrap();
        assert!((s.w - 0.8).abs() < 1e-3, "{s:?}");
        assert!((s.e0 - 2.75).abs() < 1e-3, "{s:?}");
        assert!(f.rmse_deg < 1e-3);
    }

    #[test]
    fn monotone_check_flattens_a_dip() {
        let obs = vec![
            (1.0, 0.0, 0.0),
            (1.0, 1.0, 10.0),
            (2.0, 0.0, 8.0),
            (2.0, 1.0, 5.0), // less than a point it dominates: impossible
            (3.0, 1.0, 40.0),
        ];
        let d = Data2::new(&obs);
        let f = monotone(&d, 45.0).unwrap();
        let u: Vec<f64> = f.params.iter().map(|p| p.1).collect();
        // (1,1) ≤ (2,1) and (2,0) ≤ (2,1).
        let at = |p: f64, h: f64| {
            d.points
                .iter()
                .position(|q| q[0] == p && q[1] == h)
                .map(|i| u[i])
                .unwrap()
        };
        assert!(at(1.0, 1.0) <= at(2.0, 1.0) + 1e-6);
        assert!(at(2.0, 0.0) <= at(2.0, 1.0) + 1e-6);
        assert!(at(2.0, 1.0) <= at(3.0, 1.0) + 1e-6);
    }

    #[test]
    fn region_respects_lamp_and_overheat() {
        let r = Region {
            preheat: [1.0, 3.0],
            heating: [0.0, 3.0],
            max_lamp_on_s: 5.0,
            overheated: vec![[3.0, 2.5]],
        };
        let g = r.grid();
        assert!(g.iter().all(|p| p[0] + p[1] <= 5.0 + 1e-9));
        assert!(!g.iter().any(|p| p[0] >= 3.0 && p[1] >= 2.5));
        assert!(g.iter().any(|p| p[0] == 1.0 && p[1] == 3.0));
    }
}
