//! The history page over all runs under a folder: every run, the chosen
//! values over time per plan and target with control limits, the nightly
//! control charts, and the runs that changed a parameter-file.

use super::HISTORY;
use super::html::head;
use crate::formats::{ChoiceFile, ControlFile};
use crate::rundir::{self, RunDir};
use crate::svg::{Item, PALETTE, Plot, esc};
use crate::{Error, Manifest};
use engine::design::control::ChartPoint;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// (plan, parameter, target) → [(run index, chosen value)].
type Series = BTreeMap<(String, String, String), Vec<(usize, f64)>>;

/// A run that wrote a parameter-file: when, which run, which file, what.
struct Change {
    when: String,
    run: String,
    file: String,
    values: String,
}

/// Writes `<out>/history.html`: every run, the chosen values over time per
/// plan and target with control limits, and the runs that changed a
/// parameter-file.
pub fn write_history(out: &Path) -> Result<PathBuf, Error> {
    let runs = rundir::list(out)?;
    let path = out.join(HISTORY);
    rundir::write_atomic(&path, history(&runs).as_bytes())?;
    Ok(path)
}

fn history(runs: &[(RunDir, Manifest)]) -> String {
    let mut o = head("planrun: history", false);
    let _ = write!(
        o,
        "<h1>History <span class=\"note\">{} runs</span></h1>",
        runs.len()
    );
    let (series, changes) = runs_table(&mut o, runs);
    o.push_str("<h2>Chosen values over time</h2><div class=\"plots\">");
    for ((plan, parameter, target), pts) in &series {
        o.push_str(&chosen_chart(plan, parameter, target, pts));
    }
    o.push_str("</div>");
    control_charts(&mut o, runs);
    changes_section(&mut o, &changes);
    o.push_str("</body></html>\n");
    o
}

/// The table of runs; returns the chosen values per plan, parameter and
/// target, and the parameter-file changes. A run whose choice.json does not
/// read shows no choice.
fn runs_table(o: &mut String, runs: &[(RunDir, Manifest)]) -> (Series, Vec<Change>) {
    let mut series = Series::new();
    let mut changes = Vec::new();
    o.push_str("<h2>Runs</h2><table class=\"runs\"><tr><th class=\"l\">run</th><th class=\"l\">plan</th><th class=\"l\">started</th><th>specimens</th><th class=\"l\">status</th><th class=\"l\">choice</th></tr>");
    for (i, (dir, m)) in runs.iter().enumerate() {
        let choice = ChoiceFile::read(&dir.path).ok().flatten();
        let mut text = Vec::new();
        for ch in choice.iter().flat_map(|c| &c.choices) {
            let (p, v, t) = (ch.parameter.key(), ch.value, ch.beta_target_deg);
            text.push(format!("{p}={v:.3} (β {t}°)"));
            series
                .entry((m.plan_name.clone(), p.to_string(), format!("{t}")))
                .or_default()
                .push((i, v));
        }
        if let Some(p) = &m.params_written {
            changes.push(Change {
                when: m.started_at.clone(),
                run: dir.id.clone(),
                file: p.clone(),
                values: text.join(", "),
            });
        }
        let _ = write!(
            o,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            esc(&dir.id),
            esc(&m.plan_name),
            esc(&m.started_at),
            m.cycles,
            esc(&m.status),
            esc(&text.join(", "))
        );
    }
    o.push_str("</table>");
    (series, changes)
}

/// A chosen value over the runs: an individuals chart, its limits from the
/// average moving range once there are three runs.
fn chosen_chart(plan: &str, parameter: &str, target: &str, pts: &[(usize, f64)]) -> String {
    let values: Vec<f64> = pts.iter().map(|p| p.1).collect();
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let mut items = Vec::new();
    if values.len() >= 3 {
        let mr: f64 = values.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / (n - 1.0);
        let sigma = mr / 1.128;
        for (y, label) in [
            (mean + 3.0 * sigma, "upper limit"),
            (mean - 3.0 * sigma, "lower limit"),
        ] {
            items.push(Item::HLine {
                y,
                color: "#d62728".into(),
                dashed: true,
                label: label.into(),
            });
        }
    }
    items.push(Item::HLine {
        y: mean,
        color: "#777".into(),
        dashed: false,
        label: format!("mean {mean:.3}"),
    });
    let xy: Vec<[f64; 2]> = pts.iter().map(|(i, v)| [*i as f64, *v]).collect();
    items.push(Item::Line {
        pts: xy.clone(),
        color: PALETTE[0].into(),
        dashed: false,
        label: parameter.into(),
    });
    items.push(Item::Points {
        pts: xy,
        color: PALETTE[0].into(),
        label: "runs".into(),
    });
    Plot {
        title: format!("{plan}: chosen {parameter}, target {target}°"),
        x_label: "run (in order of start)".into(),
        y_label: format!("{parameter} (s)"),
        items,
    }
    .render()
}

/// The nightly control charts: each night's mean control error, the EWMA
/// and its limits, per control plan; recalibrated nights marked.
fn control_charts(o: &mut String, runs: &[(RunDir, Manifest)]) {
    let mut plans: BTreeMap<&str, Vec<ChartPoint>> = BTreeMap::new();
    for (dir, m) in runs {
        if let Some(f) = ControlFile::read(&dir.path).ok().flatten() {
            plans.entry(&m.plan_name).or_default().push(f.point);
        }
    }
    if plans.is_empty() {
        return;
    }
    o.push_str("<h2>Control charts</h2><div class=\"plots\">");
    for (plan, nights) in &plans {
        o.push_str(&control_chart(plan, nights));
    }
    o.push_str("</div>");
}

/// One control plan's chart over its nights, in order.
fn control_chart(plan: &str, nights: &[ChartPoint]) -> String {
    let xy = |value: fn(&ChartPoint) -> f64, sign: f64| -> Vec<[f64; 2]> {
        nights
            .iter()
            .enumerate()
            .filter(|(_, p)| value(p).is_finite())
            .map(|(k, p)| [k as f64 + 1.0, sign * value(p)])
            .collect()
    };
    let recal: Vec<[f64; 2]> = nights
        .iter()
        .enumerate()
        .filter(|(_, p)| p.recalibrated && p.ewma_deg.is_finite())
        .map(|(k, p)| [k as f64 + 1.0, p.ewma_deg])
        .collect();
    let mut items = vec![
        Item::HLine {
            y: 0.0,
            color: "#777".into(),
            dashed: true,
            label: "target".into(),
        },
        Item::Line {
            pts: xy(|p| p.limit_deg, 1.0),
            color: "#d62728".into(),
            dashed: true,
            label: "limits".into(),
        },
        Item::Line {
            pts: xy(|p| p.limit_deg, -1.0),
            color: "#d62728".into(),
            dashed: true,
            label: "".into(),
        },
        Item::Points {
            pts: xy(|p| p.mean_error_deg, 1.0),
            color: PALETTE[0].into(),
            label: "night's mean error".into(),
        },
        Item::Line {
            pts: xy(|p| p.ewma_deg, 1.0),
            color: PALETTE[2].into(),
            dashed: false,
            label: "EWMA".into(),
        },
    ];
    if !recal.is_empty() {
        items.push(Item::Points {
            pts: recal,
            color: "#ff7f0e".into(),
            label: "recalibrated".into(),
        });
    }
    Plot {
        title: format!("{plan}: control chart"),
        x_label: "night".into(),
        y_label: "error (°)".into(),
        items,
    }
    .render()
}

fn changes_section(o: &mut String, changes: &[Change]) {
    o.push_str("<h2>Parameter changes</h2>");
    if changes.is_empty() {
        o.push_str("<p class=\"note\">No run has written a parameter-file.</p>");
        return;
    }
    o.push_str("<table class=\"changes\"><tr><th class=\"l\">when</th><th class=\"l\">run</th><th class=\"l\">parameter-file</th><th class=\"l\">values</th></tr>");
    for c in changes {
        let _ = write!(
            o,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            esc(&c.when),
            esc(&c.run),
            esc(&c.file),
            esc(&c.values)
        );
    }
    o.push_str("</table>");
}
