//! Plan simulation: run a plan many times on the simulated cell, each time
//! with another seed and, optionally, process parameters drawn from ranges,
//! and judge each run's choice against the truth the simulated cell knows
//! (its expected β): how many specimens it used, how far the choice is from
//! the objective's true optimum, what that costs, how long the cell ran.
//! Nothing is written here; the caller records the outcomes.

use crate::SimCell;
use crate::cellfile::CellFile;
use engine::design::{Inputs, build};
use engine::fit::choose::{Chosen, objective_cost};
use engine::interpreter::{NoHooks, run};
use engine::plan::{Design, Factor, Objective, Plan};
use engine::record::CycleRecord;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A cell-file parameter drawn uniformly from [lo, hi] for each replicate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vary {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
}

/// Keys `--vary` accepts: the process model's and the measurement's.
pub const VARY_KEYS: [&str; 18] = [
    "process.heating_weight",
    "process.e50_s",
    "process.e_width_s",
    "process.e50_per_c",
    "process.springback_sat",
    "process.springback_cold",
    "process.springback_decay_s",
    "process.springback_angle",
    "process.springback_neg_bias",
    "process.scatter_deg",
    "process.alpha_scatter_deg",
    "process.feed_scatter_mm",
    "process.overheat_s",
    "measurement.beta_noise_deg",
    "measurement.alpha_noise_deg",
    "measurement.l_noise_mm",
    "environment.ambient_c",
    "environment.ambient_daily_c",
];

impl Vary {
    /// Parses `KEY=LO..HI`; a key without its section means `process.KEY`.
    pub fn parse(s: &str) -> Result<Vary, String> {
        let (key, range) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: expected KEY=LO..HI, e.g. e50_s=2.3..3.3"))?;
        let key = key.trim();
        let full = if key.contains('.') {
            key.to_string()
        } else {
            format!("process.{key}")
        };
        if !VARY_KEYS.contains(&full.as_str()) {
            let near = engine::locate::nearest(&full, VARY_KEYS)
                .map(|n| format!(" (did you mean `{n}`?)"))
                .unwrap_or_default();
            return Err(format!(
                "`{key}` is not a parameter of the simulated cell{near}"
            ));
        }
        let (lo, hi) = range
            .split_once("..")
            .ok_or_else(|| format!("`{s}`: expected a range LO..HI"))?;
        let num = |t: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{s}`: `{}` is not a number", t.trim()))
        };
        let (lo, hi) = (num(lo)?, num(hi)?);
        if lo > hi {
            return Err(format!("`{s}`: the range is empty ({lo} > {hi})"));
        }
        Ok(Vary { key: full, lo, hi })
    }
}

/// Sets one of [`VARY_KEYS`] on a cell file.
pub fn set(cell: &mut CellFile, key: &str, v: f64) -> Result<(), String> {
    let p = &mut cell.process;
    let m = &mut cell.measurement;
    let e = &mut cell.environment;
    let slot = match key {
        "process.heating_weight" => &mut p.heating_weight,
        "process.e50_s" => &mut p.e50_s,
        "process.e_width_s" => &mut p.e_width_s,
        "process.e50_per_c" => &mut p.e50_per_c,
        "process.springback_sat" => &mut p.springback_sat,
        "process.springback_cold" => &mut p.springback_cold,
        "process.springback_decay_s" => &mut p.springback_decay_s,
        "process.springback_angle" => &mut p.springback_angle,
        "process.springback_neg_bias" => &mut p.springback_neg_bias,
        "process.scatter_deg" => &mut p.scatter_deg,
        "process.alpha_scatter_deg" => &mut p.alpha_scatter_deg,
        "process.feed_scatter_mm" => &mut p.feed_scatter_mm,
        "process.overheat_s" => &mut p.overheat_s,
        "measurement.beta_noise_deg" => &mut m.beta_noise_deg,
        "measurement.alpha_noise_deg" => &mut m.alpha_noise_deg,
        "measurement.l_noise_mm" => &mut m.l_noise_mm,
        "environment.ambient_c" => &mut e.ambient_c,
        "environment.ambient_daily_c" => &mut e.ambient_daily_c,
        other => {
            return Err(format!(
                "`{other}` is not a parameter of the simulated cell"
            ));
        }
    };
    *slot = v;
    Ok(())
}

/// One target angle's choice in one replicate, judged against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetOutcome {
    pub beta_target_deg: f64,
    /// The choice, if the run made one.
    pub chosen_preheat_s: Option<f64>,
    pub chosen_heating_s: Option<f64>,
    /// The objective's true optimum over the plan's range.
    pub optimum_preheat_s: f64,
    pub optimum_heating_s: f64,
    /// True expected β at the chosen parameters.
    pub true_beta_deg: Option<f64>,
    /// True cost at the choice and at the optimum (for `fastest_within`: the
    /// process time).
    pub cost_chosen: Option<f64>,
    pub cost_optimum: f64,
    /// cost_chosen − cost_optimum.
    pub regret: Option<f64>,
    /// |chosen − optimum| in seconds (the larger over both parameters).
    pub abs_error_s: Option<f64>,
    /// For `fastest_within`: whether the chosen value's true |deviation| is
    /// within the tolerance.
    pub meets_tolerance: Option<bool>,
    /// For `fastest_within`: whether any value in the plan's range truly
    /// meets the tolerance (else the optimum is the least deviation).
    pub attainable: Option<bool>,
    /// For `fastest_within`: the run's own estimate of the chance that its
    /// choice meets the tolerance.
    pub within_probability: Option<f64>,
    /// For `fastest_within`: whether that estimate reached the asked
    /// confidence (the run claims the tolerance).
    pub confident: Option<bool>,
    /// The run's 95 % interval of the chosen parameter.
    pub interval: Option<[f64; 2]>,
    /// For a choice over both parameters: the 95 % interval of preheat_s.
    pub preheat_interval: Option<[f64; 2]>,
    /// Whether the true optimum lies in the stated interval(s).
    pub interval_holds: Option<bool>,
}

/// One replicate of a simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    pub replicate: u32,
    pub seed: u64,
    /// The drawn cell parameters.
    pub drawn: Vec<(String, f64)>,
    pub status: String,
    pub specimens: usize,
    pub failed: usize,
    /// Simulated cell time of the run, s.
    pub cell_time_s: f64,
    pub targets: Vec<TargetOutcome>,
    /// The adaptive search's notes, if any.
    pub notes: Vec<String>,
}

/// What a simulation runs.
#[derive(Debug, Clone)]
pub struct Options {
    pub replicates: u32,
    /// Replicate r runs with seed `seed + r`.
    pub seed: u64,
    pub vary: Vec<Vary>,
    pub threads: usize,
    /// The measurement models the replicates' cells measure with.
    pub models: crate::Models,
}

/// Runs the replicates on `threads` threads; `progress` is called with the
/// number done after each. The outcomes come back in replicate order, the
/// same for any number of threads.
pub fn simulate(
    plan: &Plan,
    cell: &CellFile,
    opts: &Options,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<Outcome>, String> {
    check(plan)?;
    let n = opts.replicates as usize;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; n]);
    std::thread::scope(|s| {
        for _ in 0..opts.threads.clamp(1, n.max(1)) {
            s.spawn(|| {
                loop {
                    let r = next.fetch_add(1, Ordering::Relaxed);
                    if r >= n {
                        break;
                    }
                    let o = replicate(plan, cell, opts, r as u32);
                    out.lock().expect("no worker panics while holding it")[r] = Some(o);
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        }
    });
    Ok(out
        .into_inner()
        .expect("workers have ended")
        .into_iter()
        .map(|o| o.expect("every replicate ran"))
        .collect())
}

/// Plans a simulation can judge.
pub fn check(plan: &Plan) -> Result<(), String> {
    if plan.choose.is_none() {
        return Err(format!(
            "plan `{}` has no `choose:` section: a simulation judges a plan's choice",
            plan.name
        ));
    }
    if matches!(plan.design, Design::Control(_) | Design::OffsetTable(_)) {
        return Err(format!(
            "plan `{}`: simulate judges sweeps, factorials and adaptive searches (not control or offset-table designs)",
            plan.name
        ));
    }
    Ok(())
}

/// Runs replicate `r` and judges it.
pub fn replicate(plan: &Plan, base: &CellFile, opts: &Options, r: u32) -> Outcome {
    let seed = opts.seed.wrapping_add(r as u64);
    let mut draw = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0F5E_ED0F_5EED);
    let mut cell_file = base.clone();
    let mut drawn = Vec::new();
    for v in &opts.vary {
        let x = if v.hi > v.lo {
            draw.random_range(v.lo..=v.hi)
        } else {
            v.lo
        };
        set(&mut cell_file, &v.key, x).expect("keys are checked when parsed");
        drawn.push((v.key.clone(), x));
    }
    cell_file.real_time = 0.0;
    let mut cell = SimCell::with_models(cell_file, seed, &opts.models);
    // `check` admits only designs that read no file and have a choice.
    let mut design = build(plan, &Inputs::seed(seed)).expect("checked");
    let mut cycles: Vec<CycleRecord> = Vec::new();
    let summary = run(plan, &mut design, &mut cell, &mut cycles, &mut NoHooks);
    let report = if summary.measured > 0 {
        engine::fit::choose(plan, &cycles, seed).ok()
    } else {
        None
    };
    let c = plan.choose.as_ref().expect("checked");
    let targets = targets(plan)
        .into_iter()
        .map(|t| {
            let chosen = report.as_ref().and_then(|rep| {
                rep.choices
                    .iter()
                    .find(|ch| (ch.beta_target_deg - t).abs() < 1e-9)
            });
            judge(plan, &c.objective, &cell, t, chosen)
        })
        .collect();
    Outcome {
        replicate: r,
        seed,
        drawn,
        status: summary.status.as_str().to_string(),
        specimens: summary.cycles,
        failed: summary.failed,
        cell_time_s: engine::cell::Cell::clock_s(&cell),
        targets,
        notes: design
            .search_notes()
            .iter()
            .map(|n| {
                format!(
                    "β {}°, {} specimens: {}",
                    n.beta_target_deg, n.specimens, n.message
                )
            })
            .collect(),
    }
}

fn targets(plan: &Plan) -> Vec<f64> {
    plan.design
        .levels(Factor::BetaDeg)
        .unwrap_or_else(|| vec![plan.specimen.beta_deg])
}

/// The values a parameter takes in the plan: its range, or its fixed value.
fn span(plan: &Plan, f: Factor) -> [f64; 2] {
    plan.design
        .levels(f)
        .map(|l| {
            l.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |r, x| {
                [r[0].min(*x), r[1].max(*x)]
            })
        })
        .or_else(|| plan.fixed(f).map(|x| [x, x]))
        .unwrap_or([0.0, 0.0])
}

/// The levels of the parameter that is not chosen, when the design varies it
/// in steps (a factorial); otherwise its span's ends.
fn other_levels(plan: &Plan, f: Factor) -> Vec<f64> {
    if let Design::Schedule(_) = plan.design
        && let Some(l) = plan.design.levels(f)
    {
        return l;
    }
    let s = span(plan, f);
    if s[0] == s[1] { vec![s[0]] } else { s.to_vec() }
}

/// The preheat and heating times the optimum is searched over: a 200x200
/// grid of the plan's ranges for a surface, else a fine line along the
/// chosen parameter at the other's levels.
fn candidate_axes(plan: &Plan, surface: bool, parameter: Factor) -> (Vec<f64>, Vec<f64>) {
    const N: usize = 400;
    let line = |r: [f64; 2]| -> Vec<f64> {
        if r[1] - r[0] < 1e-12 {
            vec![r[0]]
        } else {
            (0..=N)
                .map(|i| r[0] + (r[1] - r[0]) * i as f64 / N as f64)
                .collect()
        }
    };
    if surface {
        let coarse = |r: [f64; 2]| -> Vec<f64> {
            (0..=200)
                .map(|i| r[0] + (r[1] - r[0]) * i as f64 / 200.0)
                .collect()
        };
        (
            coarse(span(plan, Factor::PreheatS)),
            coarse(span(plan, Factor::HeatingS)),
        )
    } else if parameter == Factor::PreheatS {
        (
            line(span(plan, Factor::PreheatS)),
            other_levels(plan, Factor::HeatingS),
        )
    } else {
        (
            other_levels(plan, Factor::PreheatS),
            line(span(plan, Factor::HeatingS)),
        )
    }
}

/// Judges a choice against the objective's true optimum over the plan's
/// range, on the cell's expected β.
pub fn judge(
    plan: &Plan,
    objective: &Objective,
    cell: &SimCell,
    target: f64,
    choice: Option<&Chosen>,
) -> TargetOutcome {
    let chosen = choice.map(|ch| [ch.preheat_s, ch.heating_s]);
    let c = plan.choose.as_ref().expect("a judged plan chooses");
    let lamp = cell.config().limits.max_lamp_on_s;
    let overheat = cell.config().process.overheat_s;
    let w = cell.config().process.heating_weight;
    let dev = |p: f64, h: f64| (cell.expected_beta(p, h, target) - target).abs();
    let admissible = |p: f64, h: f64| p + h <= lamp + 1e-9 && p + w * h <= overheat;
    let mut candidates: Vec<[f64; 2]> = Vec::new();
    let (ps, hs) = candidate_axes(plan, c.surface, c.parameter);
    for p in &ps {
        for h in &hs {
            if admissible(*p, *h) {
                candidates.push([*p, *h]);
            }
        }
    }
    let devs: Vec<f64> = candidates.iter().map(|x| dev(x[0], x[1])).collect();
    let times: Vec<f64> = candidates.iter().map(|x| x[0] + x[1]).collect();
    let (i, met) = engine::fit::choose::decide(objective, &devs, &times);
    let opt = candidates[i];
    let cost = |p: f64, h: f64| objective_cost(objective, dev(p, h), p + h);
    let (tol, confidence) = match objective {
        Objective::FastestWithin {
            tolerance_deg,
            confidence,
        } => (Some(*tolerance_deg), Some(*confidence)),
        _ => (None, None),
    };
    let within_probability = choice.and_then(|ch| ch.within_probability);
    // The interval is the chosen parameter's at the other's value the
    // choice uses (a factorial's level): it is judged against the optimum
    // at that value. The choice between levels is judged by the regret.
    let fixed_other = |x: &[f64; 2], ch: &Chosen| match c.parameter {
        Factor::PreheatS => (x[1] - ch.heating_s).abs() < 1e-9,
        _ => (x[0] - ch.preheat_s).abs() < 1e-9,
    };
    let optimum_value = choice
        .filter(|_| !c.surface)
        .and_then(|ch| {
            let at: Vec<usize> = (0..candidates.len())
                .filter(|i| fixed_other(&candidates[*i], ch))
                .collect();
            let d: Vec<f64> = at.iter().map(|i| devs[*i]).collect();
            let t: Vec<f64> = at.iter().map(|i| times[*i]).collect();
            (!at.is_empty())
                .then(|| candidates[at[engine::fit::choose::decide(objective, &d, &t).0]])
        })
        .unwrap_or(opt);
    let optimum_value = match c.parameter {
        Factor::PreheatS => optimum_value[0],
        _ => optimum_value[1],
    };
    let inside = |iv: [f64; 2], x: f64| iv[0] - 1e-9 <= x && x <= iv[1] + 1e-9;
    let interval_holds = choice.map(|ch| {
        inside(ch.interval, optimum_value)
            && ch.preheat_interval.is_none_or(|iv| inside(iv, opt[0]))
    });
    TargetOutcome {
        beta_target_deg: target,
        chosen_preheat_s: chosen.map(|x| x[0]),
        chosen_heating_s: chosen.map(|x| x[1]),
        optimum_preheat_s: opt[0],
        optimum_heating_s: opt[1],
        true_beta_deg: chosen.map(|x| cell.expected_beta(x[0], x[1], target)),
        cost_chosen: chosen.map(|x| cost(x[0], x[1])),
        cost_optimum: cost(opt[0], opt[1]),
        regret: chosen.map(|x| cost(x[0], x[1]) - cost(opt[0], opt[1])),
        abs_error_s: chosen.map(|x| (x[0] - opt[0]).abs().max((x[1] - opt[1]).abs())),
        meets_tolerance: tol.and_then(|t| chosen.map(|x| dev(x[0], x[1]) <= t + 1e-9)),
        attainable: tol.map(|_| met),
        within_probability,
        confident: confidence.and_then(|c| within_probability.map(|p| p >= c - 1e-12)),
        interval: choice.map(|ch| ch.interval),
        preheat_interval: choice.and_then(|ch| ch.preheat_interval),
        interval_holds,
    }
}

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
fn quantile(v: &[f64], q: f64) -> f64 {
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

    #[test]
    fn parses_vary() {
        let v = Vary::parse("e50_s=2.3..3.3").unwrap();
        assert_eq!(v.key, "process.e50_s");
        assert_eq!((v.lo, v.hi), (2.3, 3.3));
        assert!(
            Vary::parse("e50=2..3")
                .unwrap_err()
                .contains("process.e50_s")
        );
        assert!(Vary::parse("e50_s=3..2").is_err());
        assert!(Vary::parse("e50_s").is_err());
        assert!(Vary::parse("e50_s=a..2").is_err());
    }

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
            }],
            notes: Vec::new(),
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
