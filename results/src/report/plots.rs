//! A run's plots: β against the chosen parameter with the fits and the
//! choice, β against the heat dose of a surface, a control night's errors,
//! an offset table's errors and correction curve, the mean β over preheat ×
//! heating, and every specimen's error in run order.

use super::RunData;
use crate::formats::OffsetsFile;
use crate::formats::choice::{GroupFit, SurfaceGroup};
use crate::svg::{Item, PALETTE, Plot, heat_map};
use engine::design::control::ChartPoint;
use engine::fit::ModelKind;
use engine::record::CycleRecord;
use std::collections::BTreeMap;

/// The plots of a run: those of its kind (a control night, an offset table,
/// a choice over both times, or β against the parameter it varies), then
/// the heat maps and the errors in run order.
pub(super) fn run_plots(o: &mut String, d: &RunData) {
    let parameter = d
        .choice
        .as_ref()
        .map(|c| c.parameter.key().to_string())
        .or_else(|| {
            ["heating_s", "preheat_s"]
                .into_iter()
                .find(|k| distinct(d.cycles.iter().map(|c| factor(c, k))).len() > 1)
                .map(str::to_string)
        });
    let surfaces = d
        .choice
        .as_ref()
        .map(|c| c.surfaces.as_slice())
        .filter(|s| !s.is_empty());
    if let Some(c) = &d.control {
        o.push_str(&control_plot(&d.cycles, &c.point));
    } else if let Some(off) = &d.offsets {
        o.push_str(&offset_plots(off));
    } else if let Some(surfaces) = surfaces {
        for plot in surface_plots(&d.cycles, surfaces) {
            o.push_str(&plot);
        }
    } else if let Some(p) = &parameter {
        let groups = d.choice.as_ref().map(|c| c.groups.as_slice());
        for plot in response_plots(&d.cycles, groups.unwrap_or_default(), p) {
            o.push_str(&plot);
        }
    }
    for map in heat_maps(&d.cycles) {
        o.push_str(&map);
    }
    if !d.cycles.is_empty() {
        o.push_str(&error_plot(&d.cycles));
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

/// β against the parameter per group: the specimens, each model's curve, the
/// target, and the choice with its interval. Without fits, one plot per
/// target and value of the other time.
fn response_plots(cycles: &[CycleRecord], groups: &[GroupFit], parameter: &str) -> Vec<String> {
    let other = if parameter == "preheat_s" {
        "heating_s"
    } else {
        "preheat_s"
    };
    let keys: Vec<(f64, f64)> = if groups.is_empty() {
        let mut k: Vec<(f64, f64)> = cycles
            .iter()
            .map(|c| (c.beta_target_deg, factor(c, other)))
            .collect();
        k.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        k.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9);
        k
    } else {
        groups
            .iter()
            .map(|g| (g.beta_target_deg, g.other.1))
            .collect()
    };
    let mut out = Vec::new();
    for (i, (target, ov)) in keys.iter().enumerate() {
        let pts: Vec<[f64; 2]> = cycles
            .iter()
            .filter(|c| {
                (c.beta_target_deg - target).abs() < 1e-9 && (factor(c, other) - ov).abs() < 1e-9
            })
            .filter_map(|c| c.measured_beta_deg.map(|b| [factor(c, parameter), b]))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let items = groups.get(i).map(group_items).unwrap_or_default();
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

/// A group's fits drawn over its specimens: the choice's interval, each
/// model's curve, the chosen point.
fn group_items(g: &GroupFit) -> Vec<Item> {
    let mut items = Vec::new();
    if let Some(ch) = &g.choice {
        items.push(Item::Band {
            x0: ch.interval[0],
            x1: ch.interval[1],
            color: "#ff7f0e".into(),
            label: "95% interval".into(),
        });
    }
    for (k, m) in g.models.iter().enumerate() {
        items.push(Item::Line {
            pts: m.samples.clone(),
            color: PALETTE[(k + 1) % PALETTE.len()].into(),
            dashed: m.model == ModelKind::Shape,
            label: format!("{} ({:.2}°)", m.model.as_str(), m.rmse_deg),
        });
    }
    if let Some(ch) = &g.choice
        && ch.expected_beta_deg.is_finite()
    {
        let x = ch.value;
        items.push(Item::Marker {
            x,
            y: ch.expected_beta_deg,
            color: "#ff7f0e".into(),
            label: format!("chosen {x:.3}"),
        });
    }
    items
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
fn surface_plots(cycles: &[CycleRecord], surfaces: &[SurfaceGroup]) -> Vec<String> {
    let mut out = Vec::new();
    for g in surfaces {
        let (target, Some(w)) = (g.beta_target_deg, g.dose_weight) else {
            continue;
        };
        let pts: Vec<[f64; 2]> = cycles
            .iter()
            .filter(|c| (c.beta_target_deg - target).abs() < 1e-9)
            .filter_map(|c| {
                c.measured_beta_deg
                    .map(|b| [c.preheat_s + w * c.heating_s, b])
            })
            .collect();
        let mut items = vec![Item::Line {
            pts: g.dose_samples.clone(),
            color: PALETTE[1].into(),
            dashed: false,
            label: "fitted surface".into(),
        }];
        if let Some(ch) = &g.choice
            && ch.expected_beta_deg.is_finite()
        {
            let (p, h) = (ch.preheat_s, ch.heating_s);
            items.push(Item::Marker {
                x: p + w * h,
                y: ch.expected_beta_deg,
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
fn control_plot(cycles: &[CycleRecord], c: &ChartPoint) -> String {
    let pts: Vec<[f64; 2]> = cycles
        .iter()
        .filter_map(|x| x.beta_error_deg.map(|e| [x.beta_target_deg, e]))
        .collect();
    let limit = c.limit_deg;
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
            label: format!("tolerance limits ±{limit:.2}°"),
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
    // The drift rules' band: the EWMA is judged against the baseline.
    if let (Some(b), Some(d)) = (c.baseline_deg, c.drift_limit_deg) {
        items.push(Item::HLine {
            y: b,
            color: PALETTE[3].into(),
            dashed: false,
            label: format!("baseline {b:+.2}°"),
        });
        for (y, label) in [
            (b + d, format!("EWMA's drift limits ±{d:.2}°")),
            (b - d, String::new()),
        ] {
            items.push(Item::HLine {
                y,
                color: PALETTE[3].into(),
                dashed: true,
                label,
            });
        }
    }
    if c.ewma_deg.is_finite() {
        let e = c.ewma_deg;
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
            if c.recalibrated {
                "drift, recalibrated"
            } else if c.signal {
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
fn offset_plots(off: &OffsetsFile) -> String {
    let rounds = &off.rounds;
    let errors = |r: &engine::design::offset::Round| -> Vec<[f64; 2]> {
        r.angles
            .iter()
            .filter(|a| a.2.is_finite())
            .map(|a| [a.0, a.2])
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
    let fulcrums: Vec<(f64, f64)> = off
        .table
        .fulcrums
        .iter()
        .map(|f| (f.target_deg, f.correction_deg))
        .collect();
    if let (Some(lo), Some(hi)) = (fulcrums.first(), fulcrums.last()) {
        out.push_str(&correction_plot(&fulcrums, lo.0, hi.0));
    }
    out
}

/// The correction interpolated between the fulcrums over [lo, hi].
fn correction_plot(fulcrums: &[(f64, f64)], lo: f64, hi: f64) -> String {
    let curve: Vec<[f64; 2]> = (0..=200)
        .map(|i| lo + (hi - lo) * i as f64 / 200.0)
        .map(|t| [t, engine::offsets::correction(fulcrums, t)])
        .collect();
    Plot {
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
    .render()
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A night with a baseline draws the drift rules' band around it
    /// besides the tolerance limits; a restart's first night has none.
    #[test]
    fn a_control_night_draws_its_baseline_and_limits() {
        let mut c = ChartPoint {
            run_id: "r".into(),
            mean_error_deg: 0.3,
            sd_deg: 0.5,
            n: 8,
            ewma_deg: 0.25,
            limit_deg: 0.9,
            baseline_deg: None,
            drift_limit_deg: None,
            shift_limit_deg: None,
            signal: false,
            rule: None,
            recalibrated: false,
            recalibration_runs: Vec::new(),
        };
        let first = control_plot(&[], &c);
        assert!(first.contains("tolerance limits ±0.90°") && !first.contains("baseline"));
        c.baseline_deg = Some(0.2);
        c.drift_limit_deg = Some(0.35);
        let later = control_plot(&[], &c);
        assert!(
            later.contains("baseline +0.20°") && later.contains("drift limits ±0.35°"),
            "{later}"
        );
    }
}
