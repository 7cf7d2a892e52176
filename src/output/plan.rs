//! The dry run: what `planrun show` prints of a plan's run, for every kind
//! of design (the engine's `DryRun`).

use super::duration;
use engine::design::{AdaptiveDryRun, ControlDryRun, CyclePoint, DryRun, Estimate, OffsetDryRun};
use engine::plan::Plan;
use sim::CellFile;
use std::fmt::Write;

/// `planrun show`: what the run will do, for every kind of design.
pub fn dry_run(plan: &Plan, cell: &CellFile, dry: &DryRun, plan_file: &str) -> String {
    match dry {
        DryRun::Schedule { cycles, estimate } => {
            schedule(plan, cell, cycles, estimate) + &choice(plan)
        }
        DryRun::Adaptive(a) => adaptive_dry_run(plan, cell, a, plan_file) + &choice(plan),
        DryRun::OffsetTable(o) => offset_dry_run(plan, cell, o),
        DryRun::Control(c) => control_dry_run(plan, cell, c),
    }
}

/// What the run chooses at its end, what it writes, and how it states the
/// choice's uncertainty.
fn choice(plan: &Plan) -> String {
    use engine::plan::{Calibration, Objective};
    let Some(c) = &plan.choose else {
        return String::new();
    };
    let what = if c.surface {
        "preheat_s and heating_s".to_string()
    } else {
        c.parameter.key().to_string()
    };
    let objective = match c.objective {
        Objective::LeastDeviation => "the least deviation".to_string(),
        Objective::Compromise { per_deg, per_s } => {
            format!("the compromise of {per_deg} per degree of deviation and {per_s} per second")
        }
        Objective::FastestWithin {
            tolerance_deg,
            confidence,
        } => format!("the fastest within {tolerance_deg}° at {confidence} confidence"),
    };
    let writes = c
        .write
        .as_ref()
        .map_or(String::new(), |w| format!(", writing {w} if it completes"));
    let k = &c.calibration;
    let stated = if *k == Calibration::NONE {
        "its uncertainty as the bootstrap states it".to_string()
    } else {
        let mut what = Vec::new();
        if k.interval_scale != 1.0 {
            what.push(format!("its 95 % interval ×{}", k.interval_scale));
        }
        if let (false, Objective::FastestWithin { confidence, .. }) =
            (k.within.is_empty(), c.objective)
        {
            what.push(match k.share_for(confidence) {
                Some(s) => format!(
                    "its chance of meeting the tolerance mapped, so that a claim needs {s} of the bootstrap within it"
                ),
                None => "its chance of meeting the tolerance mapped, so that no claim can reach the confidence".to_string(),
            });
        }
        format!(
            "{}, as calibrated over simulated cells ({})",
            what.join(" and "),
            k.source.as_deref().unwrap_or("source not given")
        )
    };
    format!("then it chooses {what} for {objective}{writes}; {stated}\n")
}

fn adaptive_dry_run(plan: &Plan, cell: &CellFile, a: &AdaptiveDryRun, plan_file: &str) -> String {
    format!(
        "plan {} on cell `{}`: an adaptive {} search over {} for β {:?}°; it picks each specimen from the ones measured before, so there is no fixed schedule.\nat most {} specimens ({} per target), {:.2} m of tape, cell time at most {:.0} s; it stops {}; `planrun simulate {}` tells what to expect\n",
        plan.name,
        cell.name,
        a.strategy.key(),
        a.ranges
            .iter()
            .map(|r| format!("{} {}..{}", r.factor, r.from, r.to))
            .collect::<Vec<_>>()
            .join(" × "),
        a.targets,
        a.max_cycles,
        a.budget,
        a.tape_mm / 1000.0,
        a.cell_time_max_s,
        a.stop,
        plan_file
    )
}

fn times(p: Option<f64>, h: Option<f64>) -> String {
    match (p, h) {
        (Some(p), Some(h)) => format!("{p:>10.3} {h:>10.3}"),
        _ => format!("{:>10} {:>10}", "-", "-"),
    }
}

fn offset_dry_run(plan: &Plan, cell: &CellFile, o: &OffsetDryRun) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "plan {} on cell `{}` ({}): an offset-table search; first round, each fulcrum bent as commanded:",
        plan.name, cell.name, plan.source.file
    );
    let _ = writeln!(
        out,
        "{:>9} {:>9} {:>9} {:>10} {:>10}",
        "target_β", "cmd_β", "specimens", "preheat_s", "heating_s"
    );
    for f in &o.first_round {
        let _ = writeln!(
            out,
            "{:>9.2} {:>9.2} {:>9} {}",
            f.beta_target_deg,
            f.beta_cmd_deg,
            f.specimens,
            times(f.preheat_s, f.heating_s)
        );
    }
    let rule = match o.rule {
        engine::plan::Rule::Fit => "pooled gain fit".to_string(),
        engine::plan::Rule::Threshold { threshold_deg } => {
            format!("the paper's rule (correct errors over {threshold_deg}°)")
        }
    };
    let _ = writeln!(
        out,
        "then up to {} validation round(s) of {} specimen(s) per angle{} with the corrected command ({rule}, damping {}), stopping when every fulcrum is within {}°",
        o.validation_rounds,
        o.validation_replicates,
        if o.midpoints { " (and midpoints)" } else { "" },
        o.damping,
        o.tolerance_deg
    );
    if let Some(c) = &o.fulcrum_choice {
        let _ = writeln!(
            out,
            "the engine adds fulcrums in [{}°, {}°] where the error curve bends most",
            c.range_deg[0], c.range_deg[1]
        );
    }
    let _ = writeln!(
        out,
        "at most {} specimens, {:.2} m of tape{}{}",
        o.max_specimens,
        o.tape_mm / 1000.0,
        o.params
            .as_ref()
            .map(|p| format!("; heating times from {p}"))
            .unwrap_or_default(),
        o.writes
            .as_ref()
            .map(|w| format!("; a finished search writes {w}"))
            .unwrap_or_default()
    );
    if let Some(r) = &o.refused {
        let _ = writeln!(out, "the run would not start: {r}");
    }
    out
}

fn control_dry_run(plan: &Plan, cell: &CellFile, c: &ControlDryRun) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "plan {} on cell `{}` ({}): the nightly control, at the times of {}{}:",
        plan.name,
        cell.name,
        plan.source.file,
        c.params,
        match (&c.offsets, c.offsets_given) {
            (Some(o), true) => format!(" through the offset table {o}"),
            (Some(o), false) => format!(" (the offset table {o} does not exist yet: uncorrected)"),
            (None, _) => String::new(),
        }
    );
    let _ = writeln!(
        out,
        "{:>6} {:>4} {:>10} {:>10} {:>9} {:>9}",
        "cycle", "rep", "preheat_s", "heating_s", "target_β", "cmd_β"
    );
    for (i, s) in c.specimens.iter().enumerate() {
        let _ = writeln!(
            out,
            "{:>6} {:>4} {} {:>9.2} {:>9.2}",
            i,
            s.replicate,
            times(s.preheat_s, s.heating_s),
            s.beta_target_deg,
            s.beta_cmd_deg
        );
    }
    if let Some(e) = &c.estimate {
        let _ = writeln!(
            out,
            "{} specimens, {:.2} m of tape, estimated cell time {}",
            e.cycles,
            e.tape_mm / 1000.0,
            duration(e.cell_time_s)
        );
    }
    let _ = writeln!(
        out,
        "EWMA chart: λ {}; signals a change from the baseline (the first {} nights' mean) or an error beyond {}°, limits set for 1 false alarm in {:.0} nights on an unchanged cell; on a signal it runs {}",
        c.lambda,
        engine::design::control::BASELINE_NIGHTS,
        c.tolerance_deg,
        1.0 / c.false_alarm_rate,
        if c.recalibrate.is_empty() {
            "nothing".to_string()
        } else {
            c.recalibrate.join(", then ")
        }
    );
    if let Some(r) = &c.refused {
        let _ = writeln!(out, "the run would not start: {r}");
    }
    out
}

fn schedule(plan: &Plan, cell: &CellFile, cycles: &[CyclePoint], e: &Estimate) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "plan {} on cell `{}` ({})",
        plan.name, cell.name, plan.source.file
    );
    let _ = writeln!(
        o,
        "{:>6} {:>6} {:>4} {:>10} {:>10} {:>9} {:>9}",
        "cycle", "point", "rep", "preheat_s", "heating_s", "target_β", "cmd_β"
    );
    for (i, c) in cycles.iter().enumerate() {
        let _ = writeln!(
            o,
            "{:>6} {:>6} {:>4} {:>10.3} {:>10.3} {:>9.2} {:>9.2}",
            i, c.point, c.replicate, c.preheat_s, c.heating_s, c.beta_target_deg, c.beta_target_deg
        );
    }
    let _ = writeln!(
        o,
        "{} specimens ({} design points × {} replicates), {:.2} m of tape, estimated cell time {}",
        e.cycles,
        e.points,
        plan.design.replicates(),
        e.tape_mm / 1000.0,
        duration(e.cell_time_s)
    );
    o
}
