//! Run reports: one self-contained HTML page per run (inline SVG plots and
//! CSS, no script, nothing fetched), built from the run's manifest, journal
//! and fits, so that it can be rendered while the run is still going (the page
//! then reloads itself); and a history page over all runs.

use crate::rundir::{self, RunDir};
use crate::svg::{Item, PALETTE, Plot, esc, heat_map};
use crate::{Error, Manifest, io};
use engine::record::CycleRecord;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

pub const REPORT: &str = "report.html";
pub const HISTORY: &str = "history.html";
/// Rows of the cycle table shown; the parquet file has them all.
const TABLE_ROWS: usize = 2000;

/// What a report is made from.
pub struct RunData {
    /// The run's folder.
    pub run_dir: PathBuf,
    pub manifest: Manifest,
    pub cycles: Vec<CycleRecord>,
    pub choice: Option<Value>,
    /// offsets.json of an offset-table run.
    pub offsets: Option<Value>,
}

pub fn load(run: &Path) -> Result<RunData, Error> {
    let manifest = Manifest::read(&run.join(rundir::MANIFEST))?;
    let cycles = crate::journal::read(&run.join(rundir::JOURNAL))?;
    let choice = match std::fs::read_to_string(run.join(rundir::CHOICE)) {
        Ok(t) => Some(serde_json::from_str(&t).map_err(|e| Error::Format {
            path: run.join(rundir::CHOICE).display().to_string(),
            message: e.to_string(),
        })?),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io(&run.join(rundir::CHOICE))(e)),
    };
    let offsets = std::fs::read_to_string(run.join(rundir::OFFSETS))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    Ok(RunData {
        run_dir: run.to_path_buf(),
        manifest,
        cycles,
        choice,
        offsets,
    })
}

/// Writes `<run>/report.html` and returns its path.
pub fn write(run: &Path) -> Result<PathBuf, Error> {
    let data = load(run)?;
    let path = run.join(REPORT);
    rundir::write_atomic(&path, render(&data).as_bytes())?;
    Ok(path)
}

const STYLE: &str = "body{font-family:sans-serif;margin:24px;color:#222;max-width:1100px}h1{font-size:22px}h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ddd}table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ddd;padding:3px 8px;text-align:right}th{background:#f4f4f4}td.l,th.l{text-align:left}.bad{color:#b00}pre{background:#f7f7f7;padding:10px;font-size:12px;overflow:auto}.plots svg{margin:6px 12px 6px 0;border:1px solid #eee}.note{color:#666;font-size:13px}";

fn head(title: &str, refresh: bool) -> String {
    format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>{}<style>{STYLE}</style></head><body>",
        esc(title),
        if refresh {
            "<meta http-equiv=\"refresh\" content=\"10\">"
        } else {
            ""
        }
    )
}

fn f(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

fn factor(c: &CycleRecord, key: &str) -> f64 {
    match key {
        "preheat_s" => c.preheat_s,
        "heating_s" => c.heating_s,
        _ => c.beta_target_deg,
    }
}

fn distinct(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    v
}

pub fn render(d: &RunData) -> String {
    let m = &d.manifest;
    let running = m.status == "running";
    let mut o = head(&format!("planrun: {}", m.run_id), running);
    let _ = write!(
        o,
        "<h1>Run {} <span class=\"note\">plan {}</span></h1>",
        esc(&m.run_id),
        esc(&m.plan_name)
    );
    if running {
        o.push_str("<p class=\"note\">The run is still going: this page reloads every 10 s; refresh the report with <code>planrun report</code>.</p>");
    }
    let _ = write!(
        o,
        "<table class=\"summary\"><tr><th class=\"l\">status</th><td class=\"l\">{}</td></tr><tr><th class=\"l\">specimens</th><td class=\"l\">{} of {} planned: {} measured, {} failed</td></tr><tr><th class=\"l\">started / ended</th><td class=\"l\">{} / {}</td></tr><tr><th class=\"l\">cell</th><td class=\"l\">{} ({})</td></tr><tr><th class=\"l\">material / batch</th><td class=\"l\">{} / {}</td></tr><tr><th class=\"l\">seed / version</th><td class=\"l\">{} / planrun {}</td></tr><tr><th class=\"l\">parameter-file</th><td class=\"l\">{}</td></tr></table>",
        esc(&format!(
            "{}{}",
            m.status,
            m.reason
                .as_ref()
                .map(|r| format!(": {r}"))
                .unwrap_or_default()
        )),
        d.cycles.len(),
        m.planned_cycles
            .map(|n| n.to_string())
            .unwrap_or_else(|| "?".into()),
        d.cycles
            .iter()
            .filter(|c| c.measured_beta_deg.is_some())
            .count(),
        d.cycles
            .iter()
            .filter(|c| c.measured_beta_deg.is_none())
            .count(),
        esc(&m.started_at),
        esc(m.ended_at.as_deref().unwrap_or("–")),
        esc(&m.cell_name),
        esc(&m.cell_kind),
        esc(&m.material),
        esc(m.tape_batch.as_deref().unwrap_or("–")),
        m.seed,
        esc(&m.program_version),
        esc(m.params_written.as_deref().unwrap_or("not written"))
    );

    if let Some(c) = &d.choice {
        choice_section(&mut o, c);
        search_section(&mut o, c);
    }
    o.push_str("<h2>Plots</h2><div class=\"plots\">");
    let parameter = d
        .choice
        .as_ref()
        .and_then(|c| c["parameter"].as_str().map(str::to_string))
        .or_else(|| {
            ["heating_s", "preheat_s"]
                .into_iter()
                .find(|k| distinct(d.cycles.iter().map(|c| factor(c, k))).len() > 1)
                .map(str::to_string)
        });
    let control: Option<Value> =
        std::fs::read_to_string(Path::new(&d.run_dir).join(rundir::CONTROL))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
    if let Some(c) = &control {
        o.push_str(&control_plot(&d.cycles, c));
    } else if let Some(off) = &d.offsets {
        o.push_str(&offset_plots(off));
    } else if let Some(surfaces) = d
        .choice
        .as_ref()
        .and_then(|c| c["surfaces"].as_array())
        .filter(|s| !s.is_empty())
    {
        for plot in surface_plots(d, surfaces) {
            o.push_str(&plot);
        }
    } else if let Some(p) = &parameter {
        for plot in response_plots(d, p) {
            o.push_str(&plot);
        }
    }
    for map in heat_maps(&d.cycles) {
        o.push_str(&map);
    }
    if !d.cycles.is_empty() {
        o.push_str(&error_plot(&d.cycles));
    }
    o.push_str("</div>");
    if let Some(c) = &d.choice {
        fits_section(&mut o, c);
    }
    cycles_section(&mut o, &d.cycles);
    let _ = write!(
        o,
        "<h2>Plan and cell</h2><details open><summary>{}</summary><pre>{}</pre></details><details><summary>cell file {}</summary><pre>{}</pre></details>",
        esc(&m.plan_file),
        esc(&m.plan_text),
        esc(&m.cell_file),
        esc(&m.cell_text)
    );
    o.push_str("</body></html>\n");
    o
}

/// What an adaptive search decided or ran into, in order.
fn search_section(o: &mut String, c: &Value) {
    let Some(notes) = c["search"].as_array().filter(|n| !n.is_empty()) else {
        return;
    };
    o.push_str("<h2>Search</h2><table class=\"search\"><tr><th>target β</th><th>specimens</th><th class=\"l\">what the search decided</th></tr>");
    for n in notes {
        let _ = write!(
            o,
            "<tr><td>{}°</td><td>{}</td><td class=\"l\">{}</td></tr>",
            f(n["beta_target_deg"].as_f64(), 1),
            n["specimens"].as_u64().unwrap_or(0),
            esc(n["message"].as_str().unwrap_or(""))
        );
    }
    o.push_str("</table>");
}

fn choice_section(o: &mut String, c: &Value) {
    o.push_str("<h2>Choice</h2><table class=\"choice\"><tr><th>target β</th><th>parameter</th><th>value</th><th>95% interval</th><th>preheat_s</th><th>heating_s</th><th>expected β</th><th>deviation</th><th>cost</th><th class=\"l\">models</th></tr>");
    for ch in c["choices"].as_array().into_iter().flatten() {
        let models: Vec<String> = ch["models"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|m| {
                format!(
                    "{} {:.2}",
                    m["model"].as_str().unwrap_or("?"),
                    m["weight"].as_f64().unwrap_or(0.0)
                )
            })
            .collect();
        let iv = &ch["interval"];
        let _ = write!(
            o,
            "<tr{}><td>{}°</td><td>{}</td><td>{}</td><td>{} – {}</td><td>{}</td><td>{}</td><td>{}°</td><td>{}°</td><td>{}</td><td class=\"l\">{}</td></tr>",
            if ch["feasible"].as_bool() == Some(false) {
                " class=\"bad\""
            } else {
                ""
            },
            f(ch["beta_target_deg"].as_f64(), 1),
            esc(ch["parameter"].as_str().unwrap_or("?")),
            f(ch["value"].as_f64(), 3),
            f(iv[0].as_f64(), 3),
            f(iv[1].as_f64(), 3),
            f(ch["preheat_s"].as_f64(), 3),
            f(ch["heating_s"].as_f64(), 3),
            f(ch["expected_beta_deg"].as_f64(), 2),
            f(ch["expected_deviation_deg"].as_f64(), 2),
            f(ch["cost"].as_f64(), 3),
            esc(&models.join(", "))
        );
    }
    o.push_str("</table>");
    if c["choices"].as_array().is_none_or(|a| a.is_empty()) {
        o.push_str("<p class=\"bad\">No choice: the data could not be fitted.</p>");
    }
}

/// β against the parameter per group: the specimens, each model's curve, the
/// target, and the choice with its interval.
fn response_plots(d: &RunData, parameter: &str) -> Vec<String> {
    let other = if parameter == "preheat_s" {
        "heating_s"
    } else {
        "preheat_s"
    };
    let groups: Vec<Value> = d
        .choice
        .as_ref()
        .and_then(|c| c["groups"].as_array().cloned())
        .unwrap_or_default();
    let keys: Vec<(f64, f64)> = if groups.is_empty() {
        let mut k: Vec<(f64, f64)> = d
            .cycles
            .iter()
            .map(|c| (c.beta_target_deg, factor(c, other)))
            .collect();
        k.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        k.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
        k
    } else {
        groups
            .iter()
            .map(|g| {
                (
                    g["beta_target_deg"].as_f64().unwrap_or(0.0),
                    g["other"][1].as_f64().unwrap_or(0.0),
                )
            })
            .collect()
    };
    let mut out = Vec::new();
    for (i, (target, ov)) in keys.iter().enumerate() {
        let pts: Vec<[f64; 2]> = d
            .cycles
            .iter()
            .filter(|c| {
                (c.beta_target_deg - target).abs() < 1e-9 && (factor(c, other) - ov).abs() < 1e-9
            })
            .filter_map(|c| c.measured_beta_deg.map(|b| [factor(c, parameter), b]))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let mut items = Vec::new();
        if let Some(g) = groups.get(i) {
            if let Some(ch) = g["choice"].as_object() {
                let iv = &ch["interval"];
                if let (Some(a), Some(b)) = (iv[0].as_f64(), iv[1].as_f64()) {
                    items.push(Item::Band {
                        x0: a,
                        x1: b,
                        color: "#ff7f0e".into(),
                        label: "95% interval".into(),
                    });
                }
            }
            for (k, m) in g["models"].as_array().into_iter().flatten().enumerate() {
                let samples: Vec<[f64; 2]> = m["samples"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|p| Some([p[0].as_f64()?, p[1].as_f64()?]))
                    .collect();
                items.push(Item::Line {
                    pts: samples,
                    color: PALETTE[(k + 1) % PALETTE.len()].into(),
                    dashed: m["model"] == "shape",
                    label: format!(
                        "{} ({:.2}°)",
                        m["model"].as_str().unwrap_or("?"),
                        m["rmse_deg"].as_f64().unwrap_or(f64::NAN)
                    ),
                });
            }
            if let Some(ch) = g["choice"].as_object()
                && let (Some(x), Some(y)) = (ch["value"].as_f64(), ch["expected_beta_deg"].as_f64())
            {
                items.push(Item::Marker {
                    x,
                    y,
                    color: "#ff7f0e".into(),
                    label: format!("chosen {x:.3}"),
                });
            }
        }
        out.push(measured_plot(
            format!("β against {parameter}: target {target}°, {other} = {ov}"),
            format!("{parameter} (s)"),
            *target,
            pts,
            items,
        ));
    }
    out
}

/// Measured β (`pts`) against x with the target line under `items` (fits,
/// the choice) and the measurements drawn on top.
fn measured_plot(
    title: String,
    x_label: String,
    target: f64,
    pts: Vec<[f64; 2]>,
    items: Vec<Item>,
) -> String {
    let mut all = vec![Item::HLine {
        y: target,
        color: "#777".into(),
        dashed: true,
        label: format!("target {target}°"),
    }];
    all.extend(items);
    all.push(Item::Points {
        pts,
        color: PALETTE[0].into(),
        label: "measured".into(),
    });
    Plot {
        title,
        x_label,
        y_label: "measured β (°)".into(),
        items: all,
    }
    .render()
}

/// A choice over both times: per target, the measured β against the heat
/// dose p + w·h of the fitted surface (which collapses the two times onto
/// one curve), the fitted curve, and the chosen point.
fn surface_plots(d: &RunData, surfaces: &[Value]) -> Vec<String> {
    let mut out = Vec::new();
    for g in surfaces {
        let (Some(target), Some(w)) = (g["beta_target_deg"].as_f64(), g["dose_weight"].as_f64())
        else {
            continue;
        };
        let pts: Vec<[f64; 2]> = d
            .cycles
            .iter()
            .filter(|c| (c.beta_target_deg - target).abs() < 1e-9)
            .filter_map(|c| {
                c.measured_beta_deg
                    .map(|b| [c.preheat_s + w * c.heating_s, b])
            })
            .collect();
        let mut items = Vec::new();
        let curve: Vec<[f64; 2]> = g["dose_samples"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|p| Some([p[0].as_f64()?, p[1].as_f64()?]))
            .collect();
        items.push(Item::Line {
            pts: curve,
            color: PALETTE[1].into(),
            dashed: false,
            label: "fitted surface".into(),
        });
        if let Some(ch) = g["choice"].as_object()
            && let (Some(p), Some(h), Some(b)) = (
                ch["preheat_s"].as_f64(),
                ch["heating_s"].as_f64(),
                ch["expected_beta_deg"].as_f64(),
            )
        {
            items.push(Item::Marker {
                x: p + w * h,
                y: b,
                color: "#ff7f0e".into(),
                label: format!("chosen {p:.2} + {h:.2} s"),
            });
        }
        out.push(measured_plot(
            format!("β against the heat dose: target {target}°"),
            format!("dose preheat_s + {w:.2}·heating_s (s)"),
            target,
            pts,
            items,
        ));
    }
    out
}

/// A control night: each specimen's error by angle, the night's mean, the
/// chart's EWMA and limits.
fn control_plot(cycles: &[CycleRecord], c: &Value) -> String {
    let pts: Vec<[f64; 2]> = cycles
        .iter()
        .filter_map(|x| x.beta_error_deg.map(|e| [x.beta_target_deg, e]))
        .collect();
    let limit = c["limit_deg"].as_f64().unwrap_or(f64::NAN);
    let mut items = vec![
        Item::HLine {
            y: 0.0,
            color: "#777".into(),
            dashed: true,
            label: "target".into(),
        },
        Item::HLine {
            y: limit,
            color: "#d62728".into(),
            dashed: true,
            label: format!("limits ±{limit:.2}°"),
        },
        Item::HLine {
            y: -limit,
            color: "#d62728".into(),
            dashed: true,
            label: String::new(),
        },
        Item::Points {
            pts,
            color: PALETTE[0].into(),
            label: "control specimens".into(),
        },
    ];
    if let Some(e) = c["ewma_deg"].as_f64() {
        items.push(Item::HLine {
            y: e,
            color: PALETTE[2].into(),
            dashed: false,
            label: format!("EWMA {e:+.2}°"),
        });
    }
    Plot {
        title: format!(
            "control: {}",
            if c["recalibrated"] == true {
                "drift, recalibrated"
            } else if c["signal"] == true {
                "drift"
            } else {
                "in control"
            }
        ),
        x_label: "target β (°)".into(),
        y_label: "error (°)".into(),
        items,
    }
    .render()
}

/// The offset table's plots: the error at each angle before correction and
/// in the last validation round (the paper's Fig. 10), and the correction
/// curve through its fulcrums.
fn offset_plots(off: &Value) -> String {
    let rounds = off["rounds"].as_array().cloned().unwrap_or_default();
    let errors = |r: &Value| -> Vec<[f64; 2]> {
        r["angles"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|a| Some([a[0].as_f64()?, a[2].as_f64()?]))
            .collect()
    };
    let mut items = vec![Item::HLine {
        y: 0.0,
        color: "#777".into(),
        dashed: true,
        label: "no error".into(),
    }];
    if let Some(first) = rounds.first() {
        items.push(Item::Line {
            pts: errors(first),
            color: PALETTE[1].into(),
            dashed: true,
            label: "before correction".into(),
        });
        items.push(Item::Points {
            pts: errors(first),
            color: PALETTE[1].into(),
            label: "before (mean)".into(),
        });
    }
    if rounds.len() > 1
        && let Some(last) = rounds.last()
    {
        items.push(Item::Points {
            pts: errors(last),
            color: PALETTE[2].into(),
            label: format!("after, round {}", rounds.len() - 1),
        });
    }
    let mut out = Plot {
        title: "error against target β, before and after correction".into(),
        x_label: "target β (°)".into(),
        y_label: "mean error (°)".into(),
        items,
    }
    .render();
    let fulcrums: Vec<(f64, f64)> = off["table"]["fulcrums"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| Some((f["target_deg"].as_f64()?, f["correction_deg"].as_f64()?)))
        .collect();
    if let (Some(lo), Some(hi)) = (fulcrums.first(), fulcrums.last()) {
        let curve: Vec<[f64; 2]> = (0..=200)
            .map(|i| lo.0 + (hi.0 - lo.0) * i as f64 / 200.0)
            .map(|t| [t, engine::offsets::correction(&fulcrums, t)])
            .collect();
        out.push_str(
            &Plot {
                title: "correction curve".into(),
                x_label: "target β (°)".into(),
                y_label: "correction added to the command (°)".into(),
                items: vec![
                    Item::Line {
                        pts: curve,
                        color: PALETTE[0].into(),
                        dashed: false,
                        label: "interpolated".into(),
                    },
                    Item::Points {
                        pts: fulcrums.iter().map(|f| [f.0, f.1]).collect(),
                        color: PALETTE[1].into(),
                        label: "fulcrums".into(),
                    },
                ],
            }
            .render(),
        );
    }
    out
}

/// Mean measured β over preheat × heating, per target: the paper's Table 5.
fn heat_maps(cycles: &[CycleRecord]) -> Vec<String> {
    let pre = distinct(cycles.iter().map(|c| c.preheat_s));
    let heat = distinct(cycles.iter().map(|c| c.heating_s));
    if pre.len() < 2 || heat.len() < 2 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for target in distinct(cycles.iter().map(|c| c.beta_target_deg)) {
        let mut sums: BTreeMap<(usize, usize), (f64, usize)> = BTreeMap::new();
        for c in cycles
            .iter()
            .filter(|c| (c.beta_target_deg - target).abs() < 1e-9)
        {
            let (Some(i), Some(j), Some(b)) = (
                pre.iter().position(|p| (p - c.preheat_s).abs() < 1e-9),
                heat.iter().position(|h| (h - c.heating_s).abs() < 1e-9),
                c.measured_beta_deg,
            ) else {
                continue;
            };
            let e = sums.entry((i, j)).or_insert((0.0, 0));
            e.0 += b;
            e.1 += 1;
        }
        let values: Vec<Vec<Option<f64>>> = (0..pre.len())
            .map(|i| {
                (0..heat.len())
                    .map(|j| sums.get(&(i, j)).map(|(s, n)| s / *n as f64))
                    .collect()
            })
            .collect();
        out.push(heat_map(
            &format!("mean measured β, target {target}°"),
            "preheat_s",
            &pre,
            "heating_s",
            &heat,
            &values,
        ));
    }
    out
}

/// The error of every specimen in run order: drift within the run shows here.
fn error_plot(cycles: &[CycleRecord]) -> String {
    let pts: Vec<[f64; 2]> = cycles
        .iter()
        .filter_map(|c| c.beta_error_deg.map(|e| [c.seq as f64, e]))
        .collect();
    Plot {
        title: "error (measured − target β) in run order".into(),
        x_label: "specimen".into(),
        y_label: "error (°)".into(),
        items: vec![
            Item::HLine {
                y: 0.0,
                color: "#777".into(),
                dashed: true,
                label: "no error".into(),
            },
            Item::Points {
                pts,
                color: PALETTE[0].into(),
                label: "specimens".into(),
            },
        ],
    }
    .render()
}

fn fits_section(o: &mut String, c: &Value) {
    o.push_str("<h2>Fits</h2><table class=\"fits\"><tr><th>target β</th><th class=\"l\">group</th><th class=\"l\">model</th><th class=\"l\">parameters</th><th>RMSE</th><th>AICc</th><th>weight</th><th class=\"l\">note</th></tr>");
    for g in c["groups"].as_array().into_iter().flatten() {
        let weights: BTreeMap<String, f64> = g["selected"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|w| Some((w["model"].as_str()?.to_string(), w["weight"].as_f64()?)))
            .collect();
        for m in g["models"].as_array().into_iter().flatten() {
            let name = m["model"].as_str().unwrap_or("?");
            let params: Vec<String> = m["params"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|p| Some(format!("{}={:.3}", p[0].as_str()?, p[1].as_f64()?)))
                .collect();
            let _ = write!(
                o,
                "<tr><td>{}°</td><td class=\"l\">{}={}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}°</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
                f(g["beta_target_deg"].as_f64(), 1),
                esc(g["other"][0].as_str().unwrap_or("?")),
                f(g["other"][1].as_f64(), 3),
                esc(name),
                esc(&params.join(" ")),
                f(m["rmse_deg"].as_f64(), 2),
                f(m["aicc"].as_f64(), 1),
                f(weights.get(name).copied(), 2),
                esc(g["note"].as_str().unwrap_or(""))
            );
        }
    }
    o.push_str("</table>");
}

fn cycles_section(o: &mut String, cycles: &[CycleRecord]) {
    let _ = write!(
        o,
        "<h2>Cycles</h2><p class=\"note\">{} specimens{}; every column is in cycles.parquet.</p>",
        cycles.len(),
        if cycles.len() > TABLE_ROWS {
            format!(", the first {TABLE_ROWS} shown")
        } else {
            String::new()
        }
    );
    o.push_str("<table class=\"cycles\"><tr><th>seq</th><th>point</th><th>rep</th><th>preheat_s</th><th>heating_s</th><th>target β</th><th>cmd β</th><th>measured β</th><th>error</th><th>α</th><th>l</th><th class=\"l\">status</th><th class=\"l\">reason</th></tr>");
    for c in cycles.iter().take(TABLE_ROWS) {
        let _ = write!(
            o,
            "<tr{}><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            if c.status.measured() {
                ""
            } else {
                " class=\"bad\""
            },
            c.seq,
            c.point,
            c.replicate,
            c.preheat_s,
            c.heating_s,
            c.beta_target_deg,
            c.beta_cmd_deg,
            f(c.measured_beta_deg, 2),
            f(c.beta_error_deg, 2),
            f(c.measured_alpha_deg, 2),
            f(c.measured_l_mm, 2),
            c.status.as_str(),
            esc(c.reason.as_deref().unwrap_or(""))
        );
    }
    o.push_str("</table>");
}

/// The nightly control charts: each night's mean control error, the EWMA
/// and its limits, per control plan; recalibrated nights marked.
fn control_charts(o: &mut String, runs: &[(RunDir, Manifest)]) {
    let mut plans: BTreeMap<String, Vec<(usize, Value)>> = BTreeMap::new();
    for (i, (dir, m)) in runs.iter().enumerate() {
        if let Some(v) = std::fs::read_to_string(dir.file(rundir::CONTROL))
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        {
            plans.entry(m.plan_name.clone()).or_default().push((i, v));
        }
    }
    if plans.is_empty() {
        return;
    }
    o.push_str("<h2>Control charts</h2><div class=\"plots\">");
    for (plan, nights) in &plans {
        let xy = |key: &str, sign: f64| -> Vec<[f64; 2]> {
            nights
                .iter()
                .enumerate()
                .filter_map(|(k, (_, v))| Some([k as f64 + 1.0, sign * v[key].as_f64()?]))
                .collect()
        };
        let recal: Vec<[f64; 2]> = nights
            .iter()
            .enumerate()
            .filter(|(_, (_, v))| v["recalibrated"] == true)
            .filter_map(|(k, (_, v))| Some([k as f64 + 1.0, v["ewma_deg"].as_f64()?]))
            .collect();
        let mut items = vec![
            Item::HLine {
                y: 0.0,
                color: "#777".into(),
                dashed: true,
                label: "target".into(),
            },
            Item::Line {
                pts: xy("limit_deg", 1.0),
                color: "#d62728".into(),
                dashed: true,
                label: "limits".into(),
            },
            Item::Line {
                pts: xy("limit_deg", -1.0),
                color: "#d62728".into(),
                dashed: true,
                label: "".into(),
            },
            Item::Points {
                pts: xy("mean_error_deg", 1.0),
                color: PALETTE[0].into(),
                label: "night's mean error".into(),
            },
            Item::Line {
                pts: xy("ewma_deg", 1.0),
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
        o.push_str(
            &Plot {
                title: format!("{plan}: control chart"),
                x_label: "night".into(),
                y_label: "error (°)".into(),
                items,
            }
            .render(),
        );
    }
    o.push_str("</div>");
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
    // (plan, parameter, target) → [(run index, value)]
    let mut series: BTreeMap<(String, String, String), Vec<(usize, f64)>> = BTreeMap::new();
    let mut changes = Vec::new();
    o.push_str("<h2>Runs</h2><table class=\"runs\"><tr><th class=\"l\">run</th><th class=\"l\">plan</th><th class=\"l\">started</th><th>specimens</th><th class=\"l\">status</th><th class=\"l\">choice</th></tr>");
    for (i, (dir, m)) in runs.iter().enumerate() {
        let choice: Option<Value> = std::fs::read_to_string(dir.file(rundir::CHOICE))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let mut text = Vec::new();
        for ch in choice
            .as_ref()
            .and_then(|c| c["choices"].as_array().cloned())
            .unwrap_or_default()
        {
            let (Some(p), Some(v), Some(t)) = (
                ch["parameter"].as_str(),
                ch["value"].as_f64(),
                ch["beta_target_deg"].as_f64(),
            ) else {
                continue;
            };
            text.push(format!("{p}={v:.3} (β {t}°)"));
            series
                .entry((m.plan_name.clone(), p.to_string(), format!("{t}")))
                .or_default()
                .push((i, v));
        }
        if let Some(p) = &m.params_written {
            changes.push((
                m.started_at.clone(),
                dir.id.clone(),
                p.clone(),
                text.join(", "),
            ));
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
    o.push_str("</table><h2>Chosen values over time</h2><div class=\"plots\">");
    for ((plan, parameter, target), pts) in &series {
        let values: Vec<f64> = pts.iter().map(|p| p.1).collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let mut items = Vec::new();
        if values.len() >= 3 {
            // Individuals chart: limits from the average moving range.
            let mr: f64 = values.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / (n - 1.0);
            let sigma = mr / 1.128;
            items.push(Item::HLine {
                y: mean + 3.0 * sigma,
                color: "#d62728".into(),
                dashed: true,
                label: "upper limit".into(),
            });
            items.push(Item::HLine {
                y: mean - 3.0 * sigma,
                color: "#d62728".into(),
                dashed: true,
                label: "lower limit".into(),
            });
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
            label: parameter.clone(),
        });
        items.push(Item::Points {
            pts: xy,
            color: PALETTE[0].into(),
            label: "runs".into(),
        });
        o.push_str(
            &Plot {
                title: format!("{plan}: chosen {parameter}, target {target}°"),
                x_label: "run (in order of start)".into(),
                y_label: format!("{parameter} (s)"),
                items,
            }
            .render(),
        );
    }
    o.push_str("</div>");
    control_charts(&mut o, runs);
    o.push_str("<h2>Parameter changes</h2>");
    if changes.is_empty() {
        o.push_str("<p class=\"note\">No run has written a parameter-file.</p>");
    } else {
        o.push_str("<table class=\"changes\"><tr><th class=\"l\">when</th><th class=\"l\">run</th><th class=\"l\">parameter-file</th><th class=\"l\">values</th></tr>");
        for (when, id, file, text) in &changes {
            let _ = write!(
                o,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
                esc(when),
                esc(id),
                esc(file),
                esc(text)
            );
        }
        o.push_str("</table>");
    }
    o.push_str("</body></html>\n");
    o
}
