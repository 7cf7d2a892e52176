//! `planrun runs` and `planrun params history`: the runs of a folder with
//! their choices, and a parameter-file's versions.

use results::{Manifest, RunDir};
use serde_json::json;
use std::fmt::Write;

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
        } else if let Ok(t) = engine::offsets::OffsetTable::parse(&v.text) {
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
