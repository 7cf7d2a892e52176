//! Nightly campaigns on simulated cells: how the control chart and the
//! offset table it relies on hold. For each drawn cell, the control plan's
//! recalibration plans calibrate it (the parameter-file from the heating
//! search, the offset table from its plan); each fulcrum's correction is
//! judged against the cell's true correction. Then the control night runs
//! night after night on the unchanged cell (every signal is a false alarm),
//! and from several nights of that history on, a drift of a given size in β
//! (a tape batch that needs more heat) runs until the chart signals: the
//! run length. Nothing is written here; the caller reports the outcomes.

use crate::SimCell;
use crate::cellfile::{Batch, CellFile};
use crate::simulate::{Vary, draw_cell, in_parallel};
use engine::design::control::{ChartPoint, Rule, chart};
use engine::design::{Inputs, PlanDesign, build, rules};
use engine::interpreter::{NoHooks, run};
use engine::offsets::OffsetTable;
use engine::params::{ParamFile, heating_for};
use engine::plan::{ControlSpec, Design, Plan};
use engine::record::CycleRecord;
use serde::Serialize;

/// What a campaign simulation runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// Cells drawn; cell r runs with seed `seed + r`.
    pub cells: u32,
    pub seed: u64,
    pub vary: Vec<Vary>,
    pub threads: usize,
    pub models: crate::Models,
    /// Nights on the unchanged cell.
    pub stable_nights: u32,
    /// Drift sizes in β, degrees (the mean error they add to the control
    /// specimens).
    pub drifts_deg: Vec<f64>,
    /// The stable nights after which a drift starts (each drift from each).
    pub onsets: Vec<u32>,
    /// A drift that has not signalled after this many nights counts as
    /// missed.
    pub max_nights: u32,
    /// The control plan's tolerance: a cell calibrated within it is one on
    /// which a signal is a false alarm.
    pub tolerance_deg: f64,
}

/// One fulcrum of the cell's offset table, against the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FulcrumOutcome {
    pub target_deg: f64,
    pub correction_deg: f64,
    /// The correction that makes the expected β the target.
    pub true_correction_deg: f64,
    pub se_deg: f64,
}

impl FulcrumOutcome {
    /// |error| / stated standard error.
    pub fn z(&self) -> f64 {
        (self.correction_deg - self.true_correction_deg).abs() / self.se_deg
    }
}

/// One drift episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriftOutcome {
    pub shift_deg: f64,
    /// The batch's E50 offset that gives the shift, s.
    pub e50_offset_s: f64,
    /// Stable nights before the drift.
    pub onset: u32,
    /// Drifted nights up to and including the first signal (None: none
    /// within `max_nights`).
    pub run_length: Option<u32>,
}

/// One cell's campaign.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellOutcome {
    pub replicate: u32,
    pub seed: u64,
    pub drawn: Vec<(String, f64)>,
    /// Why the calibration failed (then nothing else ran).
    pub failure: Option<String>,
    pub fulcrums: Vec<FulcrumOutcome>,
    /// The calibrated cell's true mean error at the control specimens.
    pub bias_deg: f64,
    /// The stable nights' chart.
    pub nights: Vec<ChartPoint>,
    /// Its signals: false alarms, unless `bias_deg` is beyond the
    /// tolerance.
    pub signals: u32,
    pub drifts: Vec<DriftOutcome>,
}

/// Runs the campaigns of `control` (a control plan) on `threads` threads,
/// calibrating each cell with `recalibrate` (its plans, in its order);
/// `progress` is called with the number of cells done. The outcomes come
/// back in cell order, the same for any number of threads.
pub fn campaigns(
    control: &Plan,
    recalibrate: &[Plan],
    base: &CellFile,
    opts: &Options,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<CellOutcome>, String> {
    check(control, recalibrate)?;
    Ok(in_parallel(opts.cells, opts.threads, progress, |r| {
        campaign(control, recalibrate, base, opts, r)
    }))
}

/// Plans a campaign can run: a control plan, and recalibration plans that
/// choose heating times or build an offset table.
pub fn check(control: &Plan, recalibrate: &[Plan]) -> Result<(), String> {
    if !matches!(control.design, Design::Control(_)) {
        return Err(format!(
            "plan `{}` is not a control plan: a campaign runs a control night after night",
            control.name
        ));
    }
    if !recalibrate.iter().any(|p| p.choose.is_some()) {
        return Err(format!(
            "plan `{}`: a campaign calibrates each drawn cell with the plan's `recalibrate:` plans, and none of them chooses heating times",
            control.name
        ));
    }
    for p in recalibrate {
        let ok = match &p.design {
            Design::OffsetTable(_) => true,
            Design::Control(_) => false,
            _ => p.choose.is_some(),
        };
        if !ok {
            return Err(format!(
                "recalibration plan `{}` neither chooses heating times nor builds an offset table",
                p.name
            ));
        }
    }
    Ok(())
}

fn spec(control: &Plan) -> &ControlSpec {
    match &control.design {
        Design::Control(c) => c,
        _ => unreachable!("checked"),
    }
}

/// Cell `r`'s campaign.
pub fn campaign(
    control: &Plan,
    recalibrate: &[Plan],
    base: &CellFile,
    opts: &Options,
    r: u32,
) -> CellOutcome {
    let seed = opts.seed.wrapping_add(r as u64);
    let (cell_file, drawn) = draw_cell(base, &opts.vary, seed);
    let mut out = CellOutcome {
        replicate: r,
        seed,
        drawn,
        failure: None,
        fulcrums: Vec::new(),
        bias_deg: f64::NAN,
        nights: Vec::new(),
        signals: 0,
        drifts: Vec::new(),
    };
    let mut cell = SimCell::with_models(cell_file.clone(), seed, &opts.models);
    let (params, offsets) = match calibrate(control, recalibrate, &mut cell, seed) {
        Ok(c) => c,
        Err(e) => {
            out.failure = Some(e);
            return out;
        }
    };
    if let Some(t) = &offsets {
        out.fulcrums = judge_fulcrums(&cell, &params, t);
    }
    let spec = spec(control);
    let points = match engine::design::control::points(spec, &params, offsets.as_ref()) {
        Ok(p) => p,
        Err(e) => {
            out.failure = Some(e);
            return out;
        }
    };
    out.bias_deg = points
        .iter()
        .map(|p| cell.expected_beta(p.preheat_s, p.heating_s, p.beta_cmd_deg) - p.beta_target_deg)
        .sum::<f64>()
        / points.len() as f64;

    let inputs = Inputs {
        run_seed: seed,
        params: Some(&params),
        offsets: offsets.as_ref(),
    };
    for k in 0..opts.stable_nights {
        let Some(mut p) = night(control, &inputs, &mut cell, &out.nights, k) else {
            out.failure = Some(format!("stable night {k} measured nothing"));
            return out;
        };
        if p.signal {
            out.signals += 1;
            // A real signal would recalibrate; here the chart only
            // restarts, so that the cell, and what a false alarm is, stay
            // the same through the campaign.
            p.recalibrated = true;
        }
        out.nights.push(p);
    }

    for &shift in &opts.drifts_deg {
        let offset = batch_for_shift(&cell, &points, shift);
        for onset in onsets(opts) {
            let mut drifted = cell_file.clone();
            drifted.batches = vec![Batch {
                after_specimens: 0,
                e50_offset_s: offset,
            }];
            let s = seed ^ (0xD81F_u64 << 32) ^ ((onset as u64) << 16) ^ shift.to_bits();
            let mut dcell = SimCell::with_models(drifted, s, &opts.models);
            let mut history = out.nights[..onset as usize].to_vec();
            let mut run_length = None;
            for k in 0..opts.max_nights {
                let Some(p) = night(control, &inputs, &mut dcell, &history, onset + k) else {
                    break;
                };
                if p.signal {
                    run_length = Some(k + 1);
                    break;
                }
                history.push(p);
            }
            out.drifts.push(DriftOutcome {
                shift_deg: shift,
                e50_offset_s: offset,
                onset,
                run_length,
            });
        }
    }
    out
}

/// The onsets a campaign runs: those asked, none after the stable nights.
fn onsets(opts: &Options) -> Vec<u32> {
    let mut o: Vec<u32> = opts
        .onsets
        .iter()
        .map(|n| (*n).min(opts.stable_nights))
        .collect();
    o.sort_unstable();
    o.dedup();
    o
}

/// Runs the recalibration plans on `cell` as a signal would: the heating
/// choices into a fresh parameter-file, then the offset table at its times.
fn calibrate(
    control: &Plan,
    recalibrate: &[Plan],
    cell: &mut SimCell,
    seed: u64,
) -> Result<(ParamFile, Option<OffsetTable>), String> {
    let mut params = ParamFile::new(&control.material);
    let mut offsets = None;
    for (i, plan) in recalibrate.iter().enumerate() {
        let run_seed = seed.wrapping_add(i as u64 + 1);
        let inputs = Inputs {
            run_seed,
            params: Some(&params),
            offsets: None,
        };
        let mut design = build(plan, &inputs).map_err(|e| format!("{}: {e}", plan.name))?;
        let mut cycles: Vec<CycleRecord> = Vec::new();
        let summary = run(plan, &mut design, cell, &mut cycles, &mut NoHooks);
        if summary.status != engine::interpreter::RunStatus::Completed {
            return Err(format!("{}: {}", plan.name, summary.status.as_str()));
        }
        match &design {
            PlanDesign::Offset(search) => {
                offsets = Some(rules::offset_table(plan, search, "campaign", ""));
            }
            _ => {
                let report = engine::fit::choose(plan, &cycles, run_seed)
                    .map_err(|e| format!("{}: {e}", plan.name))?;
                for e in rules::param_entries(plan, &report, "campaign", "") {
                    params.upsert(e);
                }
            }
        }
    }
    if params.entries.is_empty() {
        return Err("the recalibration chose no heating times".into());
    }
    Ok((params, offsets))
}

/// One control night on `cell`, put on the chart after `history`.
fn night(
    control: &Plan,
    inputs: &Inputs,
    cell: &mut SimCell,
    history: &[ChartPoint],
    k: u32,
) -> Option<ChartPoint> {
    let mut design = build(control, inputs).ok()?;
    let mut cycles: Vec<CycleRecord> = Vec::new();
    run(control, &mut design, cell, &mut cycles, &mut NoHooks);
    chart(history, &format!("night-{k}"), &cycles, spec(control))
}

/// Each fulcrum against the correction that makes the cell's expected β at
/// the fulcrum's heating times equal to its target.
fn judge_fulcrums(cell: &SimCell, params: &ParamFile, table: &OffsetTable) -> Vec<FulcrumOutcome> {
    table
        .fulcrums
        .iter()
        .filter(|f| f.se_deg.is_finite() && f.se_deg > 0.0)
        .filter_map(|f| {
            let (p, h) =
                heating_for(params, f.target_deg).unwrap_or((table.preheat_s, table.heating_s));
            let t = f.target_deg;
            // β(t + c) is monotone in c over any sensible correction.
            let miss = |c: f64| (cell.expected_beta(p, h, t + c) - t) * t.signum();
            let c = bisect(miss, 0.0, 40.0 * t.signum())?;
            Some(FulcrumOutcome {
                target_deg: t,
                correction_deg: f.correction_deg,
                true_correction_deg: c,
                se_deg: f.se_deg,
            })
        })
        .collect()
}

/// The root of `f` between `a` and `b` (signs differ), else None.
fn bisect(f: impl Fn(f64) -> f64, a: f64, b: f64) -> Option<f64> {
    let (mut a, mut b) = (a, b);
    let (fa, fb) = (f(a), f(b));
    if fa.signum() == fb.signum() {
        return None;
    }
    let neg_at_a = fa < 0.0;
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        if (f(m) < 0.0) == neg_at_a {
            a = m;
        } else {
            b = m;
        }
    }
    Some(0.5 * (a + b))
}

/// The batch E50 offset (s) that makes the control specimens bend short by
/// `shift` degrees on average (the largest offset tried if none does).
fn batch_for_shift(cell: &SimCell, points: &[engine::record::CyclePoint], shift: f64) -> f64 {
    let process = &cell.config().process;
    let (ambient, now) = (cell.ambient_c(), cell.batch_offset_s());
    let short = |x: f64| {
        points
            .iter()
            .map(|p| {
                let b = |o| {
                    crate::process::expected_beta(
                        process,
                        p.preheat_s,
                        p.heating_s,
                        p.beta_cmd_deg,
                        ambient,
                        now + o,
                    )
                };
                (b(0.0) - b(x)) * p.beta_target_deg.signum()
            })
            .sum::<f64>()
            / points.len() as f64
            - shift
    };
    bisect(short, 0.0, 3.0).unwrap_or(3.0)
}

/// What the campaigns show, over every cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignSummary {
    pub cells: usize,
    /// Cells whose calibration failed, and the first one's reason.
    pub failed: usize,
    pub first_failure: Option<String>,
    /// Fulcrums judged, and their |error| / se_deg.
    pub fulcrums: usize,
    pub fulcrum_z_median: f64,
    pub fulcrum_z_p95: f64,
    /// Their 95 % sampling intervals (`engine::stats::quantile_interval`).
    pub fulcrum_z_median_interval: [f64; 2],
    pub fulcrum_z_p95_interval: [f64; 2],
    /// |true mean error| of the calibrated cells at the control specimens.
    pub bias: Stat,
    /// Signals on the unchanged cells whose error is within the tolerance,
    /// per night.
    pub false_alarms: Option<Share>,
    /// The false alarms by the rule that gave them: shift, drift,
    /// tolerance.
    pub false_alarm_rules: [usize; 3],
    /// Signals on the cells the calibration left beyond the tolerance, per
    /// night (the chart is right to signal there).
    pub beyond_tolerance: Option<Share>,
    pub drifts: Vec<DriftSummary>,
}

/// The run lengths of one drift size, over every onset or at one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriftSummary {
    pub shift_deg: f64,
    pub onset: Option<u32>,
    pub episodes: usize,
    /// Mean nights to the signal (missed drifts count as `max_nights`),
    /// and its standard error.
    pub arl: f64,
    pub arl_se: f64,
    /// Signalled on the first drifted night.
    pub first_night: Option<Share>,
    /// Not signalled within `max_nights`.
    pub missed: usize,
    pub run_length: Stat,
}

pub use crate::simulate::{Share, Stat};

pub fn summarise(cells: &[CellOutcome], opts: &Options) -> CampaignSummary {
    let ok: Vec<&CellOutcome> = cells.iter().filter(|c| c.failure.is_none()).collect();
    let mut z: Vec<f64> = ok
        .iter()
        .flat_map(|c| c.fulcrums.iter().map(FulcrumOutcome::z))
        .collect();
    z.sort_by(f64::total_cmp);
    let q = |p: f64| {
        if z.is_empty() {
            f64::NAN
        } else {
            z[((z.len() - 1) as f64 * p).round() as usize]
        }
    };
    let within = |c: &&&CellOutcome| c.bias_deg.abs() <= opts.tolerance_deg;
    let nights: Vec<bool> = ok
        .iter()
        .filter(within)
        .flat_map(|c| c.nights.iter().map(|n| n.signal))
        .collect();
    let beyond: Vec<bool> = ok
        .iter()
        .filter(|c| !within(c))
        .flat_map(|c| c.nights.iter().map(|n| n.signal))
        .collect();
    let mut rules = [0; 3];
    for n in ok.iter().filter(within).flat_map(|c| c.nights.iter()) {
        match n.rule {
            Some(Rule::Shift) => rules[0] += 1,
            Some(Rule::Drift) => rules[1] += 1,
            Some(Rule::Tolerance) => rules[2] += 1,
            None => {}
        }
    }
    let mut drifts = Vec::new();
    for &d in &opts.drifts_deg {
        let eps: Vec<&DriftOutcome> = ok
            .iter()
            .flat_map(|c| c.drifts.iter())
            .filter(|e| e.shift_deg == d)
            .collect();
        drifts.push(drift_summary(d, None, &eps, opts.max_nights));
        for onset in onsets(opts) {
            let at: Vec<&DriftOutcome> = eps.iter().copied().filter(|e| e.onset == onset).collect();
            drifts.push(drift_summary(d, Some(onset), &at, opts.max_nights));
        }
    }
    CampaignSummary {
        cells: cells.len(),
        failed: cells.len() - ok.len(),
        first_failure: cells.iter().find_map(|c| c.failure.clone()),
        fulcrums: z.len(),
        fulcrum_z_median: q(0.5),
        fulcrum_z_p95: q(0.95),
        fulcrum_z_median_interval: engine::stats::quantile_interval(&z, 0.5),
        fulcrum_z_p95_interval: engine::stats::quantile_interval(&z, 0.95),
        bias: Stat::of(ok.iter().map(|c| c.bias_deg.abs()).collect()),
        false_alarms: Share::of(&nights),
        false_alarm_rules: rules,
        beyond_tolerance: Share::of(&beyond),
        drifts,
    }
}

fn drift_summary(
    shift_deg: f64,
    onset: Option<u32>,
    eps: &[&DriftOutcome],
    max_nights: u32,
) -> DriftSummary {
    let rl: Vec<f64> = eps
        .iter()
        .map(|e| e.run_length.unwrap_or(max_nights) as f64)
        .collect();
    let n = rl.len().max(1) as f64;
    let mean = rl.iter().sum::<f64>() / n;
    let var = rl.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    DriftSummary {
        shift_deg,
        onset,
        episodes: eps.len(),
        arl: mean,
        arl_se: (var / n).sqrt(),
        first_night: Share::of(
            &eps.iter()
                .map(|e| e.run_length == Some(1))
                .collect::<Vec<_>>(),
        ),
        missed: eps.iter().filter(|e| e.run_length.is_none()).count(),
        run_length: Stat::of(rl),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::offsets::Fulcrum;
    use engine::params::ParamEntry;
    use engine::record::CyclePoint;

    fn cell() -> SimCell {
        SimCell::new(crate::load_cell("sim").unwrap(), 1)
    }

    fn point(target: f64, cmd: f64) -> CyclePoint {
        CyclePoint {
            point: 0,
            replicate: 0,
            preheat_s: 3.0,
            heating_s: 1.0,
            beta_target_deg: target,
            beta_cmd_deg: cmd,
        }
    }

    /// The batch found bends the control specimens short by the asked
    /// degrees on average.
    #[test]
    fn a_drift_is_the_asked_shift_in_beta() {
        let c = cell();
        let points = [point(-45.0, -47.0), point(-30.0, -31.0)];
        for shift in [1.0, 2.0] {
            let x = batch_for_shift(&c, &points, shift);
            assert!(x > 0.0 && x < 3.0, "{x}");
            let p = &c.config().process;
            let short: f64 = points
                .iter()
                .map(|q| {
                    let b = |o| crate::process::expected_beta(p, 3.0, 1.0, q.beta_cmd_deg, 20.0, o);
                    (b(0.0) - b(x)) * q.beta_target_deg.signum()
                })
                .sum::<f64>()
                / 2.0;
            assert!((short - shift).abs() < 1e-6, "{shift}: {short}");
        }
    }

    /// A fulcrum's true correction makes the expected β its target.
    #[test]
    fn a_fulcrum_is_judged_against_the_correction_that_lands_on_target() {
        let c = cell();
        let mut params = ParamFile::new("TC960");
        params.upsert(ParamEntry {
            beta_deg: -45.0,
            preheat_s: 3.0,
            heating_s: 1.0,
            run_id: "r".into(),
            updated_at: "t".into(),
            expected_beta_deg: None,
            reason: None,
        });
        let table = OffsetTable {
            version: 1,
            material: "TC960".into(),
            run_id: "r".into(),
            created_at: "t".into(),
            preheat_s: 3.0,
            heating_s: 1.0,
            reason: None,
            fulcrums: vec![Fulcrum {
                target_deg: -45.0,
                correction_deg: -2.0,
                specimens: 3,
                se_deg: 0.2,
                error_before_deg: None,
                error_after_deg: None,
            }],
        };
        let judged = judge_fulcrums(&c, &params, &table);
        assert_eq!(judged.len(), 1);
        let f = &judged[0];
        assert!(f.true_correction_deg < 0.0);
        let landed = c.expected_beta(3.0, 1.0, -45.0 + f.true_correction_deg);
        assert!((landed + 45.0).abs() < 1e-6, "{landed}");
        assert!((f.z() - (f.true_correction_deg + 2.0).abs() / 0.2).abs() < 1e-12);
    }
}
