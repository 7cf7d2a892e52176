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

mod calibrate;
mod measurement;
mod summary;
pub use calibrate::{Learned, share_for};
pub use measurement::{ErrorScale, MeasurementOutcome, MeasurementScore};
pub use summary::{BIN_EDGES, Bin, Share, Stat, Summary, reliability, summarise, wilson};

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
    /// The least factor on the uncalibrated interval's sides about the
    /// choice that would contain the true optimum (infinite where the
    /// interval has no width on the optimum's side): what the calibration's
    /// `interval_scale` is learned from.
    pub interval_score: Option<f64>,
    /// For `fastest_within`: the uncalibrated choice at each share threshold
    /// and whether it truly meets the tolerance, in increasing share: what
    /// the calibration's `within` map is learned from.
    #[serde(skip)]
    pub ladder: Vec<(f64, bool)>,
    /// For `fastest_within`: the asked confidence, and the uncalibrated
    /// share at the value a choice that claims nothing takes, and whether
    /// that value truly meets the tolerance.
    #[serde(skip)]
    pub confidence: Option<f64>,
    #[serde(skip)]
    pub fallback: Option<(f64, bool)>,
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
    /// Every specimen the cell's measurement model measured, beside its
    /// truth.
    pub measurements: Vec<MeasurementOutcome>,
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
    Ok(in_parallel(opts.replicates, opts.threads, progress, |r| {
        replicate(plan, cell, opts, r)
    }))
}

/// `job(0..n)` on `threads` threads, each taking the next index when it is
/// free; `progress` is called with the number done after each. The results
/// come back in index order, the same for any number of threads.
pub fn in_parallel<T: Send>(
    n: u32,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
    job: impl Fn(u32) -> T + Sync,
) -> Vec<T> {
    let n = n as usize;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.clamp(1, n.max(1)) {
            s.spawn(|| {
                loop {
                    let r = next.fetch_add(1, Ordering::Relaxed);
                    if r >= n {
                        break;
                    }
                    let o = job(r as u32);
                    out.lock().expect("no worker panics while holding it")[r] = Some(o);
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        }
    });
    out.into_inner()
        .expect("workers have ended")
        .into_iter()
        .map(|o| o.expect("every index ran"))
        .collect()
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
            "plan `{}`: simulate judges sweeps, factorials and adaptive searches, and runs control plans' campaigns (an offset table is judged in its control plan's campaign)",
            plan.name
        ));
    }
    Ok(())
}

/// The cell of the replicate with seed `seed`: `base` with each `vary`
/// parameter drawn, running as fast as it can; and the drawn values.
pub fn draw_cell(base: &CellFile, vary: &[Vary], seed: u64) -> (CellFile, Vec<(String, f64)>) {
    let mut draw = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0F5E_ED0F_5EED);
    let mut cell_file = base.clone();
    let mut drawn = Vec::new();
    for v in vary {
        let x = if v.hi > v.lo {
            draw.random_range(v.lo..=v.hi)
        } else {
            v.lo
        };
        set(&mut cell_file, &v.key, x).expect("keys are checked when parsed");
        drawn.push((v.key.clone(), x));
    }
    cell_file.real_time = 0.0;
    (cell_file, drawn)
}

/// Runs replicate `r` and judges it.
pub fn replicate(plan: &Plan, base: &CellFile, opts: &Options, r: u32) -> Outcome {
    let seed = opts.seed.wrapping_add(r as u64);
    let (cell_file, drawn) = draw_cell(base, &opts.vary, seed);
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
        measurements: cell.checked().iter().map(MeasurementOutcome::of).collect(),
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
    // The optimum over the range is no worse than the choice, which lies in
    // it, however fine the line: a choice between two of the line's points
    // could otherwise beat the "optimum" by a hair.
    if let Some(x) = chosen.filter(|x| admissible(x[0], x[1])) {
        candidates.push(x);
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
    let interval_score = choice.map(|ch| {
        let raw = &ch.uncalibrated;
        let own = scale_needed(raw.interval, ch.value, optimum_value);
        raw.preheat_interval
            .map_or(own, |iv| own.max(scale_needed(iv, ch.preheat_s, opt[0])))
    });
    let ladder = match (tol, choice) {
        (Some(t), Some(ch)) => ch
            .uncalibrated
            .ladder
            .iter()
            .map(|(share, x)| (*share, dev(x[0], x[1]) <= t + 1e-9))
            .collect(),
        _ => Vec::new(),
    };
    let fallback = tol.and_then(|t| {
        let (share, x) = choice?.uncalibrated.fallback?;
        Some((share, dev(x[0], x[1]) <= t + 1e-9))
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
        interval_score,
        ladder,
        confidence,
        fallback,
    }
}

/// The least factor on `iv`'s sides about `x` that puts `truth` inside.
fn scale_needed(iv: [f64; 2], x: f64, truth: f64) -> f64 {
    let (gap, side) = if truth < x {
        (x - truth, x - iv[0])
    } else {
        (truth - x, iv[1] - x)
    };
    if gap <= 1e-9 {
        0.0
    } else if side <= 0.0 {
        f64::INFINITY
    } else {
        gap / side
    }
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
}
