//! A simulation's report: one self-contained page in the simulation's
//! folder, from its summary.json alone: what was simulated, the outcomes'
//! distributions, how the stated uncertainties held, and the reliability
//! plot of the tolerance choices' stated chances against how often they
//! held.

use super::REPORT;
use super::html::{f, head};
use crate::formats::SummaryFile;
use crate::formats::summary::{Bin, Share, Stat};
use crate::svg::{Item, PALETTE, Plot, esc};
use crate::{Error, rundir};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Writes `<dir>/report.html` for the simulation whose record is `s`.
pub fn write_simulation(dir: &Path, s: &SummaryFile) -> Result<PathBuf, Error> {
    let path = dir.join(REPORT);
    rundir::write_atomic(&path, render(s).as_bytes())?;
    Ok(path)
}

fn render(r: &SummaryFile) -> String {
    let s = &r.summary;
    let mut o = head(&format!("planrun: simulation of {}", r.plan), false);
    let _ = write!(
        o,
        "<h1>Simulation of {} <span class=\"note\">{} replicates on cell {}, seed {}</span></h1>",
        esc(&r.plan),
        r.replicates,
        esc(&r.cell),
        r.seed
    );
    if !r.vary.is_empty() {
        let drawn: Vec<String> = r
            .vary
            .iter()
            .map(|v| format!("{} {}..{}", esc(&v.key), v.lo, v.hi))
            .collect();
        let _ = write!(
            o,
            "<p class=\"note\">Each replicate's cell drawn uniformly from: {}.</p>",
            drawn.join(", ")
        );
    }
    o.push_str("<h2>Outcomes</h2><table><tr><th class=\"l\"></th><th>median</th><th>90th pct</th><th>mean</th><th>max</th></tr>");
    for (name, st) in [
        ("specimens", &s.specimens),
        ("cell time, s", &s.cell_time_s),
        ("regret (cost)", &s.regret),
        ("regret / optimum", &s.relative_regret),
        ("|chosen − optimum|, s", &s.abs_error_s),
    ] {
        stat_row(&mut o, name, st);
    }
    o.push_str("</table>");
    o.push_str("<h2>How the stated uncertainties held</h2><table><tr><th class=\"l\">stated</th><th>held</th><th>of</th><th>share</th><th>95 % interval</th></tr>");
    for (name, share) in [
        (
            "95 % interval of the chosen value contains the true optimum",
            &s.interval_holds,
        ),
        (
            "claims of the asked confidence met the tolerance",
            &s.claims_held,
        ),
    ] {
        if let Some(h) = share {
            share_row(&mut o, name, h);
        }
    }
    if let Some(m) = &s.measurement {
        share_row(&mut o, "β measured within 1.96 stated sds", &m.beta.within);
        share_row(&mut o, "α measured within 1.96 stated sds", &m.alpha.within);
    }
    o.push_str("</table>");
    if !s.reliability.is_empty() {
        reliability_section(&mut o, &s.reliability);
    }
    if let Some(l) = &s.calibration {
        calibration_section(&mut o, l);
    }
    if let Some(m) = &s.measurement {
        measurement_section(&mut o, m);
    }
    o.push_str("</body></html>\n");
    o
}

/// The calibration these cells call for, as `calibration.yaml` has it.
fn calibration_section(o: &mut String, l: &crate::formats::summary::Learned) {
    o.push_str("<h2>Calibration these cells call for</h2><p class=\"note\">Learned from the runs' uncalibrated figures; <code>calibration.yaml</code> in this folder is the plan's <code>choose.calibration</code> block.</p><table>");
    let scale = l
        .interval_scale
        .map_or("none reaches 95 %".to_string(), |k| format!("{k:.3}"));
    let _ = write!(
        o,
        "<tr><td class=\"l\">interval_scale (from {} intervals)</td><td>{scale}</td></tr>",
        l.intervals
    );
    for (name, knots, n) in [
        ("within", &l.within, l.choices),
        ("fallback", &l.fallback, l.fallbacks),
    ] {
        if knots.is_empty() {
            continue;
        }
        let text = knots
            .iter()
            .map(|k| format!("{}→{}", k[0], k[1]))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = write!(
            o,
            "<tr><td class=\"l\">{name} (from {n} choices)</td><td class=\"l\">{text}</td></tr>"
        );
    }
    o.push_str("</table>");
}

/// The measurements' errors against their stated standard errors.
fn measurement_section(o: &mut String, m: &crate::formats::summary::MeasurementScore) {
    let _ = write!(
        o,
        "<h2>Measurements</h2><p class=\"note\">{} of the {} specimens measured ({:.1} %; the rest declined, each with its reason in <code>measurements.parquet</code>). Each error is against the specimen's true bend; a normal error has |error| / sd with a median of 0.67 and a 95th percentile of 1.96. In brackets: each figure's 95 % sampling interval.</p><table><tr><th class=\"l\"></th><th>|error| median, °</th><th>|error| max, °</th><th>|error| / sd median</th><th>|error| / sd 95th pct</th></tr>",
        m.measured.held,
        m.specimens,
        100.0 * m.measured.share
    );
    for (name, e) in [("β", &m.beta), ("α", &m.alpha)] {
        let _ = write!(
            o,
            "<tr><td class=\"l\">{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            f(Some(e.abs_error_deg.median), 3),
            f(Some(e.abs_error_deg.max), 3),
            with_interval(e.z_median, e.z_median_interval),
            with_interval(e.z_p95, e.z_p95_interval)
        );
    }
    o.push_str("</table>");
}

/// A quantile of |error| / sd, with its sampling interval where the
/// summary has one.
fn with_interval(x: f64, interval: Option<[f64; 2]>) -> String {
    match interval {
        Some([lo, hi]) => format!("{} ({}..{})", f(Some(x), 2), f(Some(lo), 2), f(Some(hi), 2)),
        None => f(Some(x), 2),
    }
}

fn reliability_section(o: &mut String, bins: &[Bin]) {
    o.push_str("<h2>Reliability</h2><p class=\"note\">The tolerance choices binned by their stated chance of meeting the tolerance (<code>within_probability</code>), against how often they truly did, with the share's binomial 95 % interval. A calibrated bin's interval crosses the diagonal.</p><table><tr><th class=\"l\">stated</th><th>choices</th><th>mean stated</th><th>held</th><th>95 % interval</th><th class=\"l\"></th></tr>");
    for b in bins {
        let _ = write!(
            o,
            "<tr><td class=\"l\">{:.2}..{:.2}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}..{:.3}</td><td class=\"l{}\">{}</td></tr>",
            b.from,
            b.to,
            b.held.of,
            b.claimed,
            b.held.share,
            b.held.lo,
            b.held.hi,
            if b.calibrated { "" } else { " bad" },
            if b.calibrated { "" } else { "off" }
        );
    }
    o.push_str("</table><div class=\"plots\">");
    o.push_str(&reliability_plot(bins));
    o.push_str("</div>");
}

fn stat_row(o: &mut String, name: &str, st: &Stat) {
    let _ = write!(
        o,
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        esc(name),
        f(Some(st.median), 3),
        f(Some(st.p90), 3),
        f(Some(st.mean), 3),
        f(Some(st.max), 3)
    );
}

fn share_row(o: &mut String, name: &str, h: &Share) {
    let _ = write!(
        o,
        "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{:.1} %</td><td>{:.1}..{:.1} %</td></tr>",
        esc(name),
        h.held,
        h.of,
        100.0 * h.share,
        100.0 * h.lo,
        100.0 * h.hi
    );
}

/// Stated chance against the share that held, each bin with its interval,
/// and the diagonal a calibrated statement lies on.
pub fn reliability_plot(bins: &[Bin]) -> String {
    let lo = bins.iter().map(|b| b.from).fold(1.0, f64::min);
    let mut items = vec![Item::Line {
        pts: vec![[lo, lo], [1.0, 1.0]],
        color: "#777".into(),
        dashed: true,
        label: "stated = held".into(),
    }];
    for (k, b) in bins.iter().enumerate() {
        items.push(Item::Line {
            pts: vec![[b.claimed, b.held.lo], [b.claimed, b.held.hi]],
            color: PALETTE[0].into(),
            dashed: false,
            label: if k == 0 {
                "95 % interval".into()
            } else {
                String::new()
            },
        });
    }
    items.push(Item::Points {
        pts: bins.iter().map(|b| [b.claimed, b.held.share]).collect(),
        color: PALETTE[0].into(),
        label: "held".into(),
    });
    Plot {
        title: "reliability of the stated chance".into(),
        x_label: "stated chance of meeting the tolerance".into(),
        y_label: "share that met it".into(),
        items,
    }
    .render()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bin(from: f64, to: f64, claimed: f64, held: usize, of: usize) -> Bin {
        let share = held as f64 / of as f64;
        Bin {
            from,
            to,
            claimed,
            held: Share {
                held,
                of,
                share,
                lo: share - 0.05,
                hi: (share + 0.05).min(1.0),
            },
            calibrated: (share - claimed).abs() < 0.05,
        }
    }

    /// Each bin is drawn at its stated chance with its interval, and a bin
    /// off the diagonal is marked in the table.
    #[test]
    fn the_reliability_plot_and_table_show_each_bin() {
        let bins = [bin(0.5, 0.7, 0.61, 60, 100), bin(0.9, 0.95, 0.91, 80, 100)];
        let svg = reliability_plot(&bins);
        assert!(
            svg.starts_with("<svg") && svg.contains("stated = held"),
            "{svg}"
        );
        // The two bins and the legend's glyph.
        assert_eq!(svg.matches("<circle").count(), 2 + 1, "{svg}");
        let mut page = String::new();
        reliability_section(&mut page, &bins);
        assert_eq!(page.matches(">off<").count(), 1, "{page}");
        assert!(
            page.contains("0.90..0.95") && page.contains("0.800"),
            "{page}"
        );
    }
}
