//! `planrun simulate`: a plan run many times on the simulated cell with
//! drawn process parameters, each choice judged against the truth the cell
//! knows; the replicates' table, summary and report.

use crate::cli::SimulateArgs;
use engine::plan;
use indicatif::{ProgressBar, ProgressStyle};
use results::simtable::{Table, Values};
use sim::simulate::{self, Options, Outcome, Summary, Vary};
use std::fmt::Write;

/// The simulation's table.
pub const TABLE: &str = "simulation.parquet";
/// The calibration the simulated cells call for, as a plan states it.
pub const CALIBRATION: &str = "calibration.yaml";
/// Every simulated measurement beside its truth, where the measurements
/// state their standard errors.
pub const MEASUREMENTS: &str = "measurements.parquet";

pub fn simulate(args: &SimulateArgs) -> anyhow::Result<()> {
    let l = crate::open::plan_and_cell(&args.plan.plan, args.plan.cell.as_deref())?;
    let vary = args
        .vary
        .iter()
        .map(|v| Vary::parse(v))
        .collect::<Result<Vec<_>, _>>()
        .map_err(usage)?;
    if matches!(l.plan.design, plan::Design::Control(_)) {
        return crate::cmd::campaign::simulate(args, l, vary);
    }
    simulate::check(&l.plan).map_err(usage)?;
    if l.cell.kind != sim::cellfile::CellKind::Sim {
        return Err(usage(format!(
            "cell `{}` is a remote cell: a plan is simulated on a simulated cell (kind: sim)",
            l.cell.name
        )));
    }
    let opts = options(args, &l.plan, vary);
    let (seed, threads) = (opts.seed, opts.threads);
    let bar = progress(args, "replicates");
    let started = time::OffsetDateTime::now_utc();
    let clock = std::time::Instant::now();
    let outcomes = simulate::simulate(&l.plan, &l.cell, &opts, &|n| bar.set_position(n as u64))
        .map_err(usage)?;
    bar.finish_and_clear();
    let wall_s = clock.elapsed().as_secs_f64();
    let summary = simulate::summarise(&outcomes);

    let dir = folder(args, &l.plan, started, seed)?;
    results::simtable::write(&dir.file(TABLE), &table(&l.plan.name, &outcomes))?;
    let record = results::SummaryFile {
        format_version: results::formats::FORMAT_VERSION,
        plan: l.plan.name.clone(),
        plan_file: l.plan.source.file.clone(),
        plan_hash: l.plan.source.hash.clone(),
        cell: l.cell.name.clone(),
        seed,
        replicates: args.replicates,
        vary: results::formats::summary::record(&opts.vary)?,
        threads,
        wall_time_s: wall_s,
        started_at: results::rfc3339(started),
        summary: results::formats::summary::record(&summary)?,
    };
    record.write(&dir.path)?;
    let report = results::report::write_simulation(&dir.path, &record)?;
    if let Some(learned) = &summary.calibration {
        let text = calibration_yaml(&l.plan, learned, &opts, args.replicates);
        results::rundir::write_atomic(&dir.file(CALIBRATION), text.as_bytes())?;
    }

    if summary.measurement.is_some() {
        results::simtable::write(&dir.file(MEASUREMENTS), &measurement_table(&outcomes))?;
    }

    if args.json {
        print_json(&record, &dir)?;
    } else {
        print!(
            "{}",
            text_summary(&l.plan, &summary, &opts, wall_s, threads)
        );
        if let Some(learned) = &summary.calibration {
            print!("{}", learned_text(&l.plan, learned));
            println!("calibration: {}", dir.file(CALIBRATION).display());
        }
        if let Some(m) = &summary.measurement {
            print!("{}", measurement_text(m));
            println!("measurements: {}", dir.file(MEASUREMENTS).display());
        }
        println!("replicates: {}", dir.file(TABLE).display());
        println!("report: {}", report.display());
    }
    Ok(())
}

/// The seed (the plan's unless given, else the clock's) and the threads
/// (one per core unless told) of a simulation of `plan`.
pub fn seed_and_threads(args: &SimulateArgs, plan: &plan::Plan) -> (u64, usize) {
    let seed = args
        .plan
        .seed
        .or(plan.seed)
        .unwrap_or_else(crate::open::clock_seed);
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    (seed, threads)
}

/// The simulation's options.
fn options(args: &SimulateArgs, plan: &plan::Plan, vary: Vec<Vary>) -> Options {
    let (seed, threads) = seed_and_threads(args, plan);
    Options {
        replicates: args.replicates,
        seed,
        vary,
        threads,
        models: crate::measurement::models(),
    }
}

/// The simulation's folder under `--out`, named after the plan.
pub fn folder(
    args: &SimulateArgs,
    plan: &plan::Plan,
    started: time::OffsetDateTime,
    seed: u64,
) -> Result<results::RunDir, results::Error> {
    results::RunDir::create(&args.out, started, &format!("{}-simulate", plan.name), seed)
}

/// The progress bar over `--replicates` `what` (none with `--json`).
pub fn progress(args: &SimulateArgs, what: &str) -> ProgressBar {
    if args.json {
        return ProgressBar::hidden();
    }
    ProgressBar::new(args.replicates as u64).with_style(
        ProgressStyle::with_template(&format!(
            "simulating {{pos}}/{{len}} {what} [{{bar:30}}] {{eta}}"
        ))
        .expect("a valid template")
        .progress_chars("=> "),
    )
}

/// `--json`: the summary file's record and where the simulation's folder is.
fn print_json(record: &results::SummaryFile, dir: &results::RunDir) -> anyhow::Result<()> {
    #[derive(serde::Serialize)]
    struct Printed<'a> {
        #[serde(flatten)]
        record: &'a results::SummaryFile,
        simulation_dir: String,
    }
    let printed = Printed {
        record,
        simulation_dir: dir.path.display().to_string(),
    };
    println!("{}", serde_json::to_string(&printed)?);
    Ok(())
}

pub fn usage(message: String) -> anyhow::Error {
    anyhow::anyhow!(crate::exit::RunEnded {
        code: crate::exit::USAGE,
        message,
    })
}

fn text_summary(
    plan: &plan::Plan,
    s: &Summary,
    opts: &Options,
    wall_s: f64,
    threads: usize,
) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "plan {}: {} replicates on the simulated cell{} ({:.1} s on {threads} threads)",
        plan.name,
        s.replicates,
        drawing(&opts.vary),
        wall_s
    );
    let _ = writeln!(
        o,
        "{:<22} {:>10} {:>10} {:>10} {:>10}",
        "", "median", "90th pct", "mean", "max"
    );
    let row = |o: &mut String, name: &str, st: &simulate::Stat| {
        let _ = writeln!(
            o,
            "{name:<22} {:>10.3} {:>10.3} {:>10.3} {:>10.3}",
            st.median, st.p90, st.mean, st.max
        );
    };
    row(&mut o, "specimens", &s.specimens);
    row(&mut o, "cell time, s", &s.cell_time_s);
    row(&mut o, "regret (cost)", &s.regret);
    row(&mut o, "regret / optimum", &s.relative_regret);
    row(&mut o, "|chosen − optimum|, s", &s.abs_error_s);
    if let Some(m) = s.meets_tolerance {
        let pct = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.1} %", 100.0 * x));
        let _ = writeln!(
            o,
            "choices truly within the tolerance: {} ({} where some value in range is, which is {} of the cells)",
            pct(Some(m)),
            pct(s.meets_when_attainable),
            pct(s.attainable)
        );
        if let Some(c) = s.confident {
            let _ = writeln!(
                o,
                "choices claiming the asked confidence: {}; of those, truly within: {}",
                pct(Some(c)),
                pct(s.meets_when_confident)
            );
        }
    }
    if let Some(h) = &s.interval_holds {
        let _ = writeln!(
            o,
            "95 % intervals containing the true optimum: {} (stated 95 %)",
            share(h)
        );
    }
    if let Some(h) = &s.claims_held {
        let _ = writeln!(o, "claims of the asked confidence that held: {}", share(h));
    }
    if !s.reliability.is_empty() {
        let _ = writeln!(
            o,
            "reliability: stated chance of meeting the tolerance against how often it did"
        );
        let _ = writeln!(
            o,
            "  {:<12} {:>8} {:>8} {:>26}",
            "stated", "choices", "mean", "held (95 % interval)"
        );
        for b in &s.reliability {
            let _ = writeln!(
                o,
                "  {:<12} {:>8} {:>8.3} {:>26}{}",
                format!("{:.2}..{:.2}", b.from, b.to),
                b.held.of,
                b.claimed,
                share(&b.held),
                if b.calibrated { "" } else { "  off" }
            );
        }
    }
    let _ = writeln!(
        o,
        "{} of {} choices made",
        s.chosen,
        s.replicates * plan_targets(plan)
    );
    o
}

/// ", drawing KEY LO..HI, ..." for the drawn parameters; empty for none.
fn drawing(vary: &[Vary]) -> String {
    if vary.is_empty() {
        return String::new();
    }
    let ranges: Vec<String> = vary
        .iter()
        .map(|v| format!("{} {}..{}", v.key, v.lo, v.hi))
        .collect();
    format!(", drawing {}", ranges.join(", "))
}

/// The learned calibration as the `calibration:` block of a plan's
/// `choose:` section, with where it came from.
fn calibration_yaml(
    plan: &plan::Plan,
    learned: &simulate::Learned,
    opts: &Options,
    replicates: u32,
) -> String {
    let source = format!(
        "planrun simulate, {replicates} cells, seed {}{}",
        opts.seed,
        drawing(&opts.vary)
    );
    let mut o = format!(
        "# The calibration of plan `{}`'s stated uncertainties over its simulated cells.\n# Put it under the plan's `choose:`; the cells' ranges are in `source`.\ncalibration:\n",
        plan.name
    );
    match learned.interval_scale {
        Some(k) => {
            let _ = writeln!(o, "  interval_scale: {:.2}", (k * 100.0).ceil() / 100.0);
        }
        None => o.push_str(
            "  # no interval_scale: too many intervals have no width on the optimum's side\n",
        ),
    }
    let knots = |v: &[[f64; 2]]| {
        v.iter()
            .map(|k| format!("[{}, {}]", k[0], k[1]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if !learned.within.is_empty() {
        let _ = writeln!(o, "  within: [{}]", knots(&learned.within));
    }
    if !learned.fallback.is_empty() {
        let _ = writeln!(o, "  fallback: [{}]", knots(&learned.fallback));
    }
    let _ = writeln!(o, "  source: {}", serde_json::Value::String(source));
    o
}

/// The learned calibration in the printed summary, beside the plan's.
fn learned_text(plan: &plan::Plan, learned: &simulate::Learned) -> String {
    let stated = plan
        .choose
        .as_ref()
        .map_or(plan::Calibration::NONE, |c| c.calibration.clone());
    let mut o = String::new();
    let scale = learned
        .interval_scale
        .map_or("none reaches 95 %".to_string(), |k| format!("{k:.2}"));
    let _ = writeln!(
        o,
        "calibration these cells call for: interval_scale {scale} over {} intervals (the plan states {:.2})",
        learned.intervals, stated.interval_scale
    );
    if let Some(plan::Objective::FastestWithin { confidence, .. }) =
        plan.choose.as_ref().map(|c| c.objective)
        && !learned.within.is_empty()
    {
        let needed = |share: Option<f64>| {
            share.map_or("no share".to_string(), |s| format!("a share of {s:.3}"))
        };
        let _ = writeln!(
            o,
            "  to claim {confidence} over these cells, {} of the bootstrap within the tolerance ({} choices; the plan asks {}); {} choices would claim nothing",
            needed(simulate::share_for(&learned.within, confidence)),
            learned.choices,
            needed(stated.share_for(confidence)),
            learned.fallbacks
        );
    }
    o
}

/// How the measurements' stated standard errors held, in the printed
/// summary.
fn measurement_text(m: &simulate::MeasurementScore) -> String {
    let mut o = format!(
        "measurement: {} of the {} specimens measured ({:.1} %); their errors against the true bends and the stated standard errors:\n",
        m.measured.held,
        m.specimens,
        100.0 * m.measured.share
    );
    let _ = writeln!(
        o,
        "  {:<6} {:>16} {:>16} {:>18} {:>18} {:>30}",
        "",
        "|error| median",
        "|error| max",
        "|e|/sd median",
        "|e|/sd p95",
        "within 1.96 sd (95 % stated)"
    );
    for (name, e) in [("β", &m.beta), ("α", &m.alpha)] {
        let _ = writeln!(
            o,
            "  {name:<6} {:>15.3}° {:>15.3}° {:>18} {:>18} {:>30}",
            e.abs_error_deg.median,
            e.abs_error_deg.max,
            quantile(e.z_median, e.z_median_interval),
            quantile(e.z_p95, e.z_p95_interval),
            share(&e.within)
        );
    }
    o.push_str(
        "  (a normal error: |e|/sd median 0.67, 95th percentile 1.96; in brackets each figure's 95 % sampling interval)\n",
    );
    o
}

/// One row per specimen the cell's measurement model measured.
fn measurement_table(outcomes: &[Outcome]) -> Table {
    let rows: Vec<(&Outcome, usize, &simulate::MeasurementOutcome)> = outcomes
        .iter()
        .flat_map(|o| {
            o.measurements
                .iter()
                .enumerate()
                .map(move |(i, m)| (o, i, m))
        })
        .collect();
    let f = |g: &dyn Fn(&simulate::MeasurementOutcome) -> Option<f64>| {
        Values::F64(rows.iter().map(|(_, _, m)| g(m)).collect())
    };
    let mut t = Table::default();
    t.push(
        "replicate",
        Values::U64(rows.iter().map(|(o, _, _)| o.replicate as u64).collect()),
    );
    t.push(
        "specimen",
        Values::U64(rows.iter().map(|(_, i, _)| *i as u64).collect()),
    );
    t.push("true_l_mm", f(&|m| Some(m.true_l_mm)));
    t.push("true_alpha_deg", f(&|m| Some(m.true_alpha_deg)));
    t.push("true_beta_deg", f(&|m| Some(m.true_beta_deg)));
    t.push("measured_l_mm", f(&|m| m.measured.map(|v| v[0])));
    t.push("measured_alpha_deg", f(&|m| m.measured.map(|v| v[1])));
    t.push("measured_beta_deg", f(&|m| m.measured.map(|v| v[2])));
    t.push("alpha_sd_deg", f(&|m| m.alpha_sd_deg));
    t.push("beta_sd_deg", f(&|m| m.beta_sd_deg));
    t.push("alpha_z", f(&|m| m.alpha_z()));
    t.push("beta_z", f(&|m| m.beta_z()));
    t.push(
        "reason",
        Values::Str(
            rows.iter()
                .map(|(_, _, m)| m.reason.clone().unwrap_or_default())
                .collect(),
        ),
    );
    t
}

/// A quantile with its sampling interval: "0.65 (0.57..0.71)".
pub fn quantile(x: f64, [lo, hi]: [f64; 2]) -> String {
    format!("{x:.2} ({lo:.2}..{hi:.2})")
}

/// "93.1 % (931 of 1000; 91.4..94.6 %)".
pub fn share(h: &simulate::Share) -> String {
    format!(
        "{:.1} % ({} of {}; {:.1}..{:.1} %)",
        100.0 * h.share,
        h.held,
        h.of,
        100.0 * h.lo,
        100.0 * h.hi
    )
}

fn plan_targets(plan: &plan::Plan) -> usize {
    plan.design
        .levels(plan::Factor::BetaDeg)
        .map(|l| l.len())
        .unwrap_or(1)
}

/// One row per replicate and target angle.
fn table(plan_name: &str, outcomes: &[Outcome]) -> Table {
    let rows: Vec<(&Outcome, &simulate::TargetOutcome)> = outcomes
        .iter()
        .flat_map(|o| o.targets.iter().map(move |t| (o, t)))
        .collect();
    let mut t = Table::default();
    let f = |g: fn(&simulate::TargetOutcome) -> Option<f64>| {
        Values::F64(rows.iter().map(|(_, t)| g(t)).collect())
    };
    t.push(
        "plan_name",
        Values::Str(vec![plan_name.to_string(); rows.len()]),
    );
    t.push(
        "replicate",
        Values::U64(rows.iter().map(|(o, _)| o.replicate as u64).collect()),
    );
    t.push(
        "seed",
        Values::U64(rows.iter().map(|(o, _)| o.seed).collect()),
    );
    t.push(
        "status",
        Values::Str(rows.iter().map(|(o, _)| o.status.clone()).collect()),
    );
    t.push(
        "specimens",
        Values::U64(rows.iter().map(|(o, _)| o.specimens as u64).collect()),
    );
    t.push(
        "failed",
        Values::U64(rows.iter().map(|(o, _)| o.failed as u64).collect()),
    );
    t.push(
        "cell_time_s",
        Values::F64(rows.iter().map(|(o, _)| Some(o.cell_time_s)).collect()),
    );
    t.push("beta_target_deg", f(|t| Some(t.beta_target_deg)));
    t.push("chosen_preheat_s", f(|t| t.chosen_preheat_s));
    t.push("chosen_heating_s", f(|t| t.chosen_heating_s));
    t.push("optimum_preheat_s", f(|t| Some(t.optimum_preheat_s)));
    t.push("optimum_heating_s", f(|t| Some(t.optimum_heating_s)));
    t.push("true_beta_deg", f(|t| t.true_beta_deg));
    t.push("cost_chosen", f(|t| t.cost_chosen));
    t.push("cost_optimum", f(|t| Some(t.cost_optimum)));
    t.push("regret", f(|t| t.regret));
    t.push("abs_error_s", f(|t| t.abs_error_s));
    t.push(
        "meets_tolerance",
        Values::Bool(rows.iter().map(|(_, t)| t.meets_tolerance).collect()),
    );
    t.push(
        "attainable",
        Values::Bool(rows.iter().map(|(_, t)| t.attainable).collect()),
    );
    t.push("within_probability", f(|t| t.within_probability));
    t.push(
        "confident",
        Values::Bool(rows.iter().map(|(_, t)| t.confident).collect()),
    );
    t.push("interval_lo", f(|t| t.interval.map(|i| i[0])));
    t.push("interval_hi", f(|t| t.interval.map(|i| i[1])));
    t.push(
        "preheat_interval_lo",
        f(|t| t.preheat_interval.map(|i| i[0])),
    );
    t.push(
        "preheat_interval_hi",
        f(|t| t.preheat_interval.map(|i| i[1])),
    );
    t.push(
        "interval_holds",
        Values::Bool(rows.iter().map(|(_, t)| t.interval_holds).collect()),
    );
    t.push("interval_score", f(|t| t.interval_score));
    // The drawn cell parameters, a column each.
    if let Some((first, _)) = rows.first() {
        for (k, (key, _)) in first.drawn.iter().enumerate() {
            t.push(
                key,
                Values::F64(
                    rows.iter()
                        .map(|(o, _)| o.drawn.get(k).map(|d| d.1))
                        .collect(),
                ),
            );
        }
    }
    t.push(
        "notes",
        Values::Str(rows.iter().map(|(o, _)| o.notes.join("; ")).collect()),
    );
    t
}
