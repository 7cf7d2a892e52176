//! The end of a run: the summary table per design point, the fits and the
//! choice, an adaptive search's notes, and the `--json` object.

use super::num;
use engine::fit::{ChoiceReport, Chosen};
use engine::interpreter::RunSummary;
use engine::plan::Plan;
use engine::record::CycleRecord;
use results::{Manifest, RunDir};
use serde_json::json;
use std::fmt::Write;

/// The end of a run: per design point n, mean and sd of measured β and the
/// mean error; the fits and the choice; what was written.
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
    points_table(&mut o, cycles);
    let _ = writeln!(
        o,
        "{} specimens: {} measured, {} failed",
        summary.cycles, summary.measured, summary.failed
    );
    match report {
        Some(r) => fits_and_choices(&mut o, r),
        None if plan.choose.is_some() => {
            let _ = writeln!(o, "no choice: nothing was measured");
        }
        None => {}
    }
    written(&mut o, plan, manifest);
    let _ = writeln!(
        o,
        "results: {} (report: {})",
        dir.path.display(),
        dir.file(results::report::REPORT).display()
    );
    o
}

/// Per design point: n, mean and sd of measured β, mean error.
fn points_table(o: &mut String, cycles: &[CycleRecord]) {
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
        point_row(o, *p, &of);
    }
}

fn point_row(o: &mut String, p: u32, of: &[&CycleRecord]) {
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

/// Every group's (or surface's) fits, then the choices.
fn fits_and_choices(o: &mut String, r: &ChoiceReport) {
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
}

/// The parameter-file or offset table the run wrote, or that it left alone.
fn written(o: &mut String, plan: &Plan, manifest: &Manifest) {
    match &manifest.params_written {
        Some(p) => {
            let what = if matches!(plan.design, engine::plan::Design::OffsetTable(_)) {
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

pub fn search_notes(notes: &[engine::design::adaptive::SearchNote]) -> String {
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
