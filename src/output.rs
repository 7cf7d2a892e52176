//! What the command prints: the dry run's schedule, the end-of-run summary
//! table, and the `--json` object.

use drivers::CellFile;
use engine::design::{Estimate, Schedule};
use engine::fit::{ChoiceReport, Chosen};
use engine::interpreter::RunSummary;
use engine::plan::Plan;
use engine::record::CycleRecord;
use results::{Manifest, RunDir};
use serde_json::json;
use std::fmt::Write;

pub fn schedule(plan: &Plan, cell: &CellFile, s: &Schedule, e: &Estimate) -> String {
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
    for (i, c) in s.cycles().iter().enumerate() {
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
        plan.design.replicates,
        e.tape_mm / 1000.0,
        duration(e.cell_time_s)
    );
    o
}

fn duration(s: f64) -> String {
    let s = s.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, (s % 3600) / 60),
    }
}

/// Per design point: n, mean and sd of measured β, mean error.
pub fn summary(
    plan: &Plan,
    dir: &RunDir,
    summary: &RunSummary,
    cycles: &[CycleRecord],
    report: Option<&ChoiceReport>,
    manifest: &Manifest,
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "run {} ({})", dir.id, summary.status.as_str());
    let _ = writeln!(
        o,
        "{:>6} {:>10} {:>10} {:>9} {:>4} {:>10} {:>7} {:>9} {:>7}",
        "point", "preheat_s", "heating_s", "target_β", "n", "mean_β", "sd_β", "error", "failed"
    );
    let mut points: Vec<u32> = cycles.iter().map(|c| c.point).collect();
    points.sort_unstable();
    points.dedup();
    // Long runs print their first and last points only.
    let shown: Vec<u32> = if points.len() > 40 {
        points[..20]
            .iter()
            .chain(&points[points.len() - 20..])
            .cloned()
            .collect()
    } else {
        points.clone()
    };
    for (k, p) in shown.iter().enumerate() {
        if points.len() > 40 && k == 20 {
            let _ = writeln!(o, "{:>6}", "...");
        }
        let of: Vec<&CycleRecord> = cycles.iter().filter(|c| c.point == *p).collect();
        let betas: Vec<f64> = of.iter().filter_map(|c| c.measured_beta_deg).collect();
        let n = betas.len();
        let mean = betas.iter().sum::<f64>() / n.max(1) as f64;
        let sd = if n > 1 {
            (betas.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        let first = of[0];
        let _ = writeln!(
            o,
            "{:>6} {:>10.3} {:>10.3} {:>9.2} {:>4} {:>10} {:>7} {:>9} {:>7}",
            p,
            first.preheat_s,
            first.heating_s,
            first.beta_target_deg,
            n,
            num(mean, n > 0),
            num(sd, n > 1),
            num(mean - first.beta_target_deg, n > 0),
            of.len() - n
        );
    }
    let _ = writeln!(
        o,
        "{} specimens: {} measured, {} failed",
        summary.cycles, summary.measured, summary.failed
    );
    if let Some(r) = report {
        for g in &r.groups {
            let fits = g
                .models
                .iter()
                .map(|m| (m.model.as_str().to_string(), m.rmse_deg, m.aicc));
            let _ = writeln!(
                o,
                "fit β={}° {}={}: {}",
                g.beta_target_deg,
                g.other.0,
                g.other.1,
                fits_text(fits, g.note.as_deref())
            );
        }
        for g in &r.surfaces {
            let fits = g.models.iter().map(|m| {
                let name = serde_json::to_value(m.model)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default();
                (name, m.rmse_deg, m.aicc)
            });
            let _ = writeln!(
                o,
                "surface β={}° over preheat_s × heating_s: {}",
                g.beta_target_deg,
                fits_text(fits, g.note.as_deref())
            );
        }
        for c in &r.choices {
            let _ = writeln!(o, "{}", choice_line(c));
        }
        if r.choices.is_empty() {
            let _ = writeln!(o, "no choice: the data could not be fitted");
        }
    } else if plan.choose.is_some() {
        let _ = writeln!(o, "no choice: nothing was measured");
    }
    match &manifest.params_written {
        Some(p) => {
            let what = if plan.design.offset.is_some() {
                "offset table written"
            } else {
                "parameter-file updated"
            };
            let _ = writeln!(o, "{what}: {p}");
        }
        None => {
            if let Some(w) = plan.choose.as_ref().and_then(|c| c.write.as_ref()) {
                let _ = writeln!(
                    o,
                    "parameter-file {w} left unchanged (the run did not complete with a feasible choice)"
                );
            }
        }
    }
    let _ = writeln!(
        o,
        "results: {} (report: {})",
        dir.path.display(),
        dir.file(results::report::REPORT).display()
    );
    o
}

/// `name rmse 0.45° aicc -10.4; ...` (or `no fit`), then the note.
fn fits_text(fits: impl Iterator<Item = (String, f64, f64)>, note: Option<&str>) -> String {
    let fits: Vec<String> = fits
        .map(|(name, rmse, aicc)| format!("{name} rmse {rmse:.2}° aicc {aicc:.1}"))
        .collect();
    format!(
        "{}{}",
        if fits.is_empty() {
            "no fit".to_string()
        } else {
            fits.join("; ")
        },
        note.map(|n| format!(" ({n})")).unwrap_or_default()
    )
}

fn num(x: f64, ok: bool) -> String {
    if ok && x.is_finite() {
        format!("{x:.2}")
    } else {
        "-".into()
    }
}

pub fn search_notes(notes: &[engine::adaptive::SearchNote]) -> String {
    let mut o = String::new();
    for n in notes {
        let _ = writeln!(
            o,
            "search β={}° after {} specimens: {}",
            n.beta_target_deg, n.specimens, n.message
        );
    }
    o
}

pub fn choice_line(c: &Chosen) -> String {
    let both = c
        .preheat_interval
        .map(|p| format!(", preheat_s 95% interval {:.3}..{:.3}", p[0], p[1]))
        .unwrap_or_default();
    format!(
        "chosen for β={}°: {} = {:.3} s (95% interval {:.3}..{:.3}{both}), preheat {:.3} s + heating {:.3} s; expected β {:.2}° (deviation {:+.2}°), cost {:.3}{}",
        c.beta_target_deg,
        c.parameter,
        c.value,
        c.interval[0],
        c.interval[1],
        c.preheat_s,
        c.heating_s,
        c.expected_beta_deg,
        c.expected_deviation_deg,
        c.cost,
        if c.feasible {
            ""
        } else {
            " — NOT within the tolerance"
        }
    )
}

pub fn choice_json(c: &Chosen) -> serde_json::Value {
    json!({
        "parameter": c.parameter.key(),
        "value": c.value,
        "preheat_s": c.preheat_s,
        "heating_s": c.heating_s,
        "beta_target_deg": c.beta_target_deg,
        "expected_beta_deg": c.expected_beta_deg,
        "expected_deviation_deg": c.expected_deviation_deg,
        "interval": c.interval,
        "preheat_interval": c.preheat_interval,
        "cost": c.cost,
        "feasible": c.feasible,
    })
}

pub fn json_summary(
    dir: &RunDir,
    s: &RunSummary,
    report: Option<&ChoiceReport>,
    m: &Manifest,
) -> String {
    let choices: Vec<serde_json::Value> = report
        .map(|r| r.choices.iter().map(choice_json).collect())
        .unwrap_or_default();
    json!({
        "run_id": dir.id,
        "run_dir": dir.path.display().to_string(),
        "specimens": s.cycles,
        "measured": s.measured,
        "failed": s.failed,
        "status": s.status.as_str(),
        "reason": m.reason,
        "seed": m.seed,
        "choice": choices.first(),
        "choices": choices,
        "params_written": m.params_written,
    })
    .to_string()
}

/// The choices of a run's choice.json, as `heating_s=1.540 (β -45°)`.
fn choices_text(file: &results::ChoiceFile) -> Vec<String> {
    file.choices
        .iter()
        .map(|c| {
            format!(
                "{}={:.3} (β {}°)",
                c.parameter.key(),
                c.value,
                c.beta_target_deg
            )
        })
        .collect()
}

pub fn runs(
    runs: &[(RunDir, Manifest)],
    choices: &[Option<results::ChoiceFile>],
    as_json: bool,
) -> String {
    let mut o = String::new();
    if as_json {
        for ((dir, m), c) in runs.iter().zip(choices) {
            let line = json!({
                "run_id": m.run_id,
                "run_dir": dir.path.display().to_string(),
                "plan": m.plan_name,
                "started_at": m.started_at,
                "specimens": m.cycles,
                "status": m.status,
                "choices": c.as_ref().map(|c| &c.choices),
            });
            let _ = writeln!(o, "{line}");
        }
        return o;
    }
    if runs.is_empty() {
        let _ = writeln!(o, "no runs");
        return o;
    }
    let width = runs
        .iter()
        .map(|(d, _)| d.id.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let _ = writeln!(
        o,
        "{:<width$}  {:<16} {:<20} {:>9}  {:<11} choice",
        "run", "plan", "started", "specimens", "status"
    );
    for ((dir, m), c) in runs.iter().zip(choices) {
        let choice = c.as_ref().map(choices_text).unwrap_or_default().join(", ");
        let started: String = m
            .started_at
            .chars()
            .take(19)
            .collect::<String>()
            .replace('T', " ");
        let _ = writeln!(
            o,
            "{:<width$}  {:<16} {:<20} {:>9}  {:<11} {}",
            dir.id,
            m.plan_name,
            started,
            m.cycles,
            m.status,
            if choice.is_empty() {
                "-".to_string()
            } else {
                choice
            }
        );
    }
    o
}

/// The commanded program of `planrun bend --dry-run`.
pub fn program(
    g: &engine::geometry::Geometry,
    p: &engine::geometry::Program,
    params: &std::path::Path,
    offsets: Option<&std::path::Path>,
) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "preform {} ({}), material {}",
        g.name, g.file, g.material
    );
    let _ = writeln!(
        o,
        "heating times from {}; offsets from {}",
        params.display(),
        offsets
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "none (β commanded as targeted)".into())
    );
    let _ = writeln!(
        o,
        "{:>5} {:>8} {:>8} {:>9} {:>9} {:>10} {:>10}",
        "bend", "l_mm", "α", "target_β", "cmd_β", "preheat_s", "heating_s"
    );
    for s in &p.steps {
        let _ = writeln!(
            o,
            "{:>5} {:>8.1} {:>8.2} {:>9.2} {:>9.2} {:>10.3} {:>10.3}",
            s.index,
            s.l_mm,
            s.alpha_deg,
            s.beta_target_deg,
            s.beta_cmd_deg,
            s.preheat_s,
            s.heating_s
        );
    }
    let _ = writeln!(
        o,
        "then feed {:.1} mm and cut: {:.1} mm of tape",
        p.tail_mm, p.length_mm
    );
    o
}

/// The end of `planrun bend`: every bend's result.
pub fn bends(dir: &RunDir, s: &RunSummary, cycles: &[CycleRecord]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "preform {} ({})", dir.id, s.status.as_str());
    let _ = writeln!(
        o,
        "{:>5} {:>9} {:>9} {:>10} {:>8} {:>10}",
        "bend", "target_β", "cmd_β", "measured_β", "error", "status"
    );
    for c in cycles {
        let _ = writeln!(
            o,
            "{:>5} {:>9.2} {:>9.2} {:>10} {:>8} {:>10}",
            c.seq,
            c.beta_target_deg,
            c.beta_cmd_deg,
            num(
                c.measured_beta_deg.unwrap_or(f64::NAN),
                c.measured_beta_deg.is_some()
            ),
            num(
                c.beta_error_deg.unwrap_or(f64::NAN),
                c.beta_error_deg.is_some()
            ),
            c.status.as_str()
        );
    }
    let errs: Vec<f64> = cycles.iter().filter_map(|c| c.beta_error_deg).collect();
    if !errs.is_empty() {
        let _ = writeln!(
            o,
            "mean |error| {:.2}°, max {:.2}°",
            errs.iter().map(|e| e.abs()).sum::<f64>() / errs.len() as f64,
            errs.iter().map(|e| e.abs()).fold(0.0, f64::max)
        );
    }
    let _ = writeln!(o, "results: {}", dir.path.display());
    o
}

/// `planrun params history`: each version's entries with their runs and reasons.
pub fn param_versions(all: &[results::params::Version]) -> String {
    let mut o = String::new();
    for v in all {
        let _ = writeln!(o, "{} ({})", v.name, v.path.display());
        if let Ok(p) = engine::params::ParamFile::parse(&v.text) {
            for e in &p.entries {
                let _ = writeln!(
                    o,
                    "  β {:>6.1}°: preheat {:.3} s, heating {:.3} s  (run {}, {}{})",
                    e.beta_deg,
                    e.preheat_s,
                    e.heating_s,
                    e.run_id,
                    e.updated_at,
                    e.reason
                        .as_ref()
                        .map(|r| format!("; {r}"))
                        .unwrap_or_default()
                );
            }
        } else if let Ok(t) = engine::offset::OffsetTable::parse(&v.text) {
            let _ = writeln!(
                o,
                "  offset table of {} by run {} ({}), {} fulcrums",
                t.material,
                t.run_id,
                t.created_at,
                t.fulcrums.len()
            );
            for f in &t.fulcrums {
                let _ = writeln!(
                    o,
                    "  β {:>6.1}°: correction {:+.3}°",
                    f.target_deg, f.correction_deg
                );
            }
        } else {
            let _ = writeln!(o, "  (not a parameter-file or offset table)");
        }
    }
    o
}
