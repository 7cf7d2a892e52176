//! `planrun simulate` of a control plan: nightly campaigns on drawn
//! simulated cells, calibrated by the plan's recalibration plans; how the
//! offset table's standard errors and the chart's false-alarm rate and run
//! lengths hold. The outcomes go to `campaign.json` in the simulation's
//! folder.

use crate::cli::SimulateArgs;
use crate::cmd::simulate::{folder, progress, quantile, seed_and_threads, share, usage};
use sim::campaign::{self, CampaignSummary, CellOutcome, Options};
use sim::simulate::Vary;
use std::fmt::Write;

/// The campaign's file in the simulation's folder.
pub const FILE: &str = "campaign.json";

pub fn simulate(
    args: &SimulateArgs,
    l: crate::open::Loaded,
    vary: Vec<Vary>,
) -> anyhow::Result<()> {
    let engine::plan::Design::Control(spec) = &l.plan.design else {
        unreachable!("the caller passes control plans")
    };
    let mut recalibrate = Vec::new();
    for p in &spec.recalibrate {
        recalibrate.push(crate::open::plan_and_cell(std::path::Path::new(p), None)?.plan);
    }
    campaign::check(&l.plan, &recalibrate).map_err(usage)?;
    let (seed, threads) = seed_and_threads(args, &l.plan);
    let opts = Options {
        cells: args.replicates,
        seed,
        vary,
        threads,
        models: crate::measurement::models(),
        stable_nights: args.nights,
        drifts_deg: vec![1.0, 2.0],
        onsets: vec![3, 10, 30],
        max_nights: 30,
        tolerance_deg: spec.tolerance_deg,
    };
    let bar = progress(args, "campaigns");
    let started = time::OffsetDateTime::now_utc();
    let clock = std::time::Instant::now();
    let cells = campaign::campaigns(&l.plan, &recalibrate, &l.cell, &opts, &|n| {
        bar.set_position(n as u64)
    })
    .map_err(usage)?;
    bar.finish_and_clear();
    let wall_s = clock.elapsed().as_secs_f64();
    let summary = campaign::summarise(&cells, &opts);

    let dir = folder(args, &l.plan, started, seed)?;
    #[derive(serde::Serialize)]
    struct Record<'a> {
        plan: &'a str,
        cell: &'a str,
        seed: u64,
        vary: &'a [Vary],
        stable_nights: u32,
        max_nights: u32,
        wall_time_s: f64,
        started_at: String,
        summary: &'a CampaignSummary,
        cells: &'a [CellOutcome],
    }
    let record = Record {
        plan: &l.plan.name,
        cell: &l.cell.name,
        seed,
        vary: &opts.vary,
        stable_nights: opts.stable_nights,
        max_nights: opts.max_nights,
        wall_time_s: wall_s,
        started_at: results::rfc3339(started),
        summary: &summary,
        cells: &cells,
    };
    let path = dir.file(FILE);
    results::rundir::write_atomic(&path, serde_json::to_string(&record)?.as_bytes())?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", text(&l.plan.name, &summary, &opts, wall_s));
        println!("campaigns: {}", path.display());
    }
    Ok(())
}

fn text(plan: &str, s: &CampaignSummary, opts: &Options, wall_s: f64) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "plan {plan}: {} campaigns of {} stable nights on the simulated cell ({wall_s:.1} s on {} threads)",
        s.cells, opts.stable_nights, opts.threads
    );
    if s.failed > 0 {
        let _ = writeln!(
            o,
            "calibration failed on {} cells (the first: {})",
            s.failed,
            s.first_failure.as_deref().unwrap_or("")
        );
    }
    if s.fulcrums > 0 {
        let _ = writeln!(
            o,
            "offset fulcrums: |error| / se_deg median {}, 95th percentile {} over {} fulcrums (a normal error: 0.67, 1.96; in brackets the 95 % sampling intervals)",
            quantile(s.fulcrum_z_median, s.fulcrum_z_median_interval),
            quantile(s.fulcrum_z_p95, s.fulcrum_z_p95_interval),
            s.fulcrums
        );
    }
    let _ = writeln!(
        o,
        "calibrated cells' |mean error| at the control specimens: median {:.3}°, 90th percentile {:.3}°, max {:.3}°",
        s.bias.median, s.bias.p90, s.bias.max
    );
    if let Some(f) = &s.false_alarms {
        let [s_, d_, t_] = s.false_alarm_rules;
        let _ = writeln!(
            o,
            "false alarms on unchanged cells within the tolerance, per night: {} (shift {s_}, drift {d_}, tolerance {t_})",
            share(f)
        );
    }
    if let Some(b) = &s.beyond_tolerance {
        let _ = writeln!(
            o,
            "signals on cells the calibration left beyond the tolerance ({:.2}°), per night: {}",
            opts.tolerance_deg,
            share(b)
        );
    }
    for d in &s.drifts {
        let first = d.first_night.as_ref().map(share).unwrap_or_default();
        match d.onset {
            None => {
                let _ = writeln!(
                    o,
                    "drift {:.1}°: mean nights to the signal {:.2} ± {:.2}; on the first night {first}; missed within {} nights: {} of {}",
                    d.shift_deg, d.arl, d.arl_se, opts.max_nights, d.missed, d.episodes
                );
            }
            Some(n) => {
                let _ = writeln!(
                    o,
                    "  starting after {n:>2} stable nights: {:.2} ± {:.2} nights; on the first night {first}",
                    d.arl, d.arl_se
                );
            }
        }
    }
    o
}
