//! A small SVG plotter for the reports: axes with round ticks, points,
//! lines, bands and markers, and a heat map. Hand-written so that a report is
//! plain text with no fonts, scripts or network to load.

use std::fmt::Write;

pub const PALETTE: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];

pub enum Item {
    Points {
        pts: Vec<[f64; 2]>,
        color: String,
        label: String,
    },
    Line {
        pts: Vec<[f64; 2]>,
        color: String,
        dashed: bool,
        label: String,
    },
    /// A vertical band between two x values.
    Band {
        x0: f64,
        x1: f64,
        color: String,
        label: String,
    },
    /// A vertical line with a marker at y.
    Marker {
        x: f64,
        y: f64,
        color: String,
        label: String,
    },
    /// A horizontal line across the plot.
    HLine {
        y: f64,
        color: String,
        dashed: bool,
        label: String,
    },
}

pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub items: Vec<Item>,
}

const W: f64 = 640.0;
const H: f64 = 380.0;
const L: f64 = 64.0;
const R: f64 = 170.0;
const T: f64 = 36.0;
const B: f64 = 48.0;

pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Round tick positions covering [lo, hi].
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-9);
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() * step;
    let mut out = Vec::new();
    let mut t = start;
    while t <= hi + 1e-9 * span {
        out.push(if t.abs() < 1e-12 * span { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(t: f64) -> String {
    let s = format!("{t:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s == "-0" { "0".into() } else { s }
}

impl Plot {
    fn extent(&self) -> ([f64; 2], [f64; 2]) {
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for it in &self.items {
            match it {
                Item::Points { pts, .. } | Item::Line { pts, .. } => {
                    xs.extend(pts.iter().map(|p| p[0]));
                    ys.extend(pts.iter().map(|p| p[1]));
                }
                Item::Band { x0, x1, .. } => xs.extend([*x0, *x1]),
                Item::Marker { x, y, .. } => {
                    xs.push(*x);
                    ys.push(*y);
                }
                Item::HLine { y, .. } => ys.push(*y),
            }
        }
        let range = |v: &[f64]| {
            let lo = v
                .iter()
                .cloned()
                .filter(|x| x.is_finite())
                .fold(f64::INFINITY, f64::min);
            let hi = v
                .iter()
                .cloned()
                .filter(|x| x.is_finite())
                .fold(f64::NEG_INFINITY, f64::max);
            if !lo.is_finite() {
                return [0.0, 1.0];
            }
            // A single value gets a readable range around it.
            let pad = if hi - lo < 1e-9 {
                (lo.abs() * 0.1).max(0.5)
            } else {
                (hi - lo) * 0.06
            };
            [lo - pad, hi + pad]
        };
        (range(&xs), range(&ys))
    }

    pub fn render(&self) -> String {
        let (xr, yr) = self.extent();
        let f = Frame { xr, yr };
        let mut s = String::new();
        self.write_header(&mut s);
        write_ticks(&mut s, &f);
        self.write_axes(&mut s);
        let mut legend = Vec::new();
        write_backgrounds(&mut s, &f, &self.items, &mut legend);
        write_data(&mut s, &f, &self.items, &mut legend);
        legend.retain(|l| !l.1.is_empty());
        write_legend(&mut s, &legend);
        s.push_str("</svg>");
        s
    }

    /// The opening tag, the white page and the title.
    fn write_header(&self, s: &mut String) {
        let _ = write!(
            s,
            r#"<svg class="plot" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W} {H}" width="{W}" height="{H}" role="img"><title>{}</title>"#,
            esc(&self.title)
        );
        let _ = write!(
            s,
            r#"<rect x="0" y="0" width="{W}" height="{H}" fill="white"/>"#
        );
        let _ = write!(
            s,
            r#"<text x="{}" y="20" font-size="14" font-weight="bold">{}</text>"#,
            L,
            esc(&self.title)
        );
    }

    /// The plot area's frame and the two axis labels.
    fn write_axes(&self, s: &mut String) {
        let _ = write!(
            s,
            r##"<rect x="{L}" y="{T}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/>"##,
            W - L - R,
            H - T - B
        );
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{}</text>"#,
            (L + W - R) / 2.0,
            H - 10.0,
            esc(&self.x_label)
        );
        let _ = write!(
            s,
            r#"<text x="16" y="{:.1}" font-size="12" text-anchor="middle" transform="rotate(-90 16 {:.1})">{}</text>"#,
            (T + H - B) / 2.0,
            (T + H - B) / 2.0,
            esc(&self.y_label)
        );
    }
}

/// The data ranges of a plot and the mapping from data to pixels.
struct Frame {
    xr: [f64; 2],
    yr: [f64; 2],
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        L + (x - self.xr[0]) / (self.xr[1] - self.xr[0]) * (W - L - R)
    }

    fn py(&self, y: f64) -> f64 {
        H - B - (y - self.yr[0]) / (self.yr[1] - self.yr[0]) * (H - T - B)
    }
}

/// A legend entry: colour, label and the kind of glyph to draw.
type Legend = Vec<(String, String, &'static str)>;

/// The grid lines and tick labels of both axes.
fn write_ticks(s: &mut String, f: &Frame) {
    for t in ticks(f.xr[0], f.xr[1], 6) {
        let x = f.px(t);
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#e5e5e5"/><text x="{x:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
            T,
            H - B,
            H - B + 15.0,
            fmt_tick(t)
        );
    }
    for t in ticks(f.yr[0], f.yr[1], 6) {
        let y = f.py(t);
        let _ = write!(
            s,
            r##"<line x1="{L}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e5e5e5"/><text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{}</text>"##,
            W - R,
            L - 6.0,
            y + 4.0,
            fmt_tick(t)
        );
    }
}

/// Bands and horizontal lines, drawn first so that the data lies on top.
fn write_backgrounds(s: &mut String, f: &Frame, items: &[Item], legend: &mut Legend) {
    for it in items {
        match it {
            Item::Band {
                x0,
                x1,
                color,
                label,
            } => {
                let _ = write!(
                    s,
                    r#"<rect x="{:.1}" y="{T}" width="{:.1}" height="{:.1}" fill="{color}" opacity="0.15"/>"#,
                    f.px(*x0),
                    (f.px(*x1) - f.px(*x0)).max(1.0),
                    H - T - B
                );
                legend.push((color.clone(), label.clone(), "band"));
            }
            Item::HLine {
                y,
                color,
                dashed,
                label,
            } => {
                let _ = write!(
                    s,
                    r#"<line x1="{L}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="1.2"{}/>"#,
                    f.py(*y),
                    W - R,
                    f.py(*y),
                    if *dashed {
                        r#" stroke-dasharray="5 4""#
                    } else {
                        ""
                    }
                );
                legend.push((color.clone(), label.clone(), "line"));
            }
            _ => {}
        }
    }
}

/// Lines, points and markers, in the order of the items.
fn write_data(s: &mut String, f: &Frame, items: &[Item], legend: &mut Legend) {
    for it in items {
        match it {
            Item::Line {
                pts,
                color,
                dashed,
                label,
            } => {
                let path: Vec<String> = pts
                    .iter()
                    .filter(|p| p[1].is_finite())
                    .map(|p| format!("{:.1},{:.1}", f.px(p[0]), f.py(p[1])))
                    .collect();
                let _ = write!(
                    s,
                    r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="1.8"{}/>"#,
                    path.join(" "),
                    if *dashed {
                        r#" stroke-dasharray="6 4""#
                    } else {
                        ""
                    }
                );
                legend.push((color.clone(), label.clone(), "line"));
            }
            Item::Points { pts, color, label } => {
                for p in pts.iter().filter(|p| p[1].is_finite()) {
                    let _ = write!(
                        s,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="3.2" fill="{color}" fill-opacity="0.75"/>"#,
                        f.px(p[0]),
                        f.py(p[1])
                    );
                }
                legend.push((color.clone(), label.clone(), "point"));
            }
            Item::Marker { x, y, color, label } => {
                let _ = write!(
                    s,
                    r#"<line x1="{0:.1}" y1="{T}" x2="{0:.1}" y2="{1:.1}" stroke="{color}" stroke-dasharray="2 3"/><path d="M {0:.1} {2:.1} l 6 -10 l -12 0 z" fill="{color}"/>"#,
                    f.px(*x),
                    H - B,
                    f.py(*y)
                );
                legend.push((color.clone(), label.clone(), "marker"));
            }
            _ => {}
        }
    }
}

/// The legend right of the plot area, one row per labelled item.
fn write_legend(s: &mut String, legend: &Legend) {
    for (i, (color, label, kind)) in legend.iter().enumerate() {
        let y = T + 12.0 + 18.0 * i as f64;
        let x = W - R + 12.0;
        let glyph = match *kind {
            "point" => format!(
                r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{color}"/>"#,
                x + 8.0,
                y - 4.0
            ),
            "band" => format!(
                r#"<rect x="{x:.1}" y="{:.1}" width="16" height="9" fill="{color}" opacity="0.3"/>"#,
                y - 9.0
            ),
            _ => format!(
                r#"<line x1="{x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="2"/>"#,
                y - 4.0,
                x + 16.0,
                y - 4.0
            ),
        };
        let _ = write!(
            s,
            r#"{glyph}<text x="{:.1}" y="{y:.1}" font-size="11">{}</text>"#,
            x + 22.0,
            esc(label)
        );
    }
}

// A heat map's cell size and the margins left for its labels.
const CW: f64 = 84.0;
const CH: f64 = 34.0;
const HEAT_LEFT: f64 = 110.0;
const HEAT_TOP: f64 = 64.0;

/// A heat map: rows × columns of values, coloured on a blue scale, with the
/// value written in each cell (None: not measured).
pub fn heat_map(
    title: &str,
    row_label: &str,
    rows: &[f64],
    col_label: &str,
    cols: &[f64],
    values: &[Vec<Option<f64>>],
) -> String {
    let finite: Vec<f64> = values.iter().flatten().flatten().map(|v| v.abs()).collect();
    let max = finite.iter().cloned().fold(1e-9, f64::max);
    let mut s = String::new();
    write_heat_header(&mut s, title, row_label, rows.len(), col_label, cols);
    for (i, r) in rows.iter().enumerate() {
        write_heat_row(&mut s, i, *r, cols.len(), values, max);
    }
    s.push_str("</svg>");
    s
}

/// The heat map's opening tag, title, column label and ticks, and row label.
fn write_heat_header(
    s: &mut String,
    title: &str,
    row_label: &str,
    n_rows: usize,
    col_label: &str,
    cols: &[f64],
) {
    let w = HEAT_LEFT + CW * cols.len() as f64 + 20.0;
    let h = HEAT_TOP + CH * n_rows as f64 + 20.0;
    let _ = write!(
        s,
        r#"<svg class="plot heatmap" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w} {h}" width="{w}" height="{h}" role="img"><title>{}</title><rect width="{w}" height="{h}" fill="white"/><text x="10" y="20" font-size="14" font-weight="bold">{}</text>"#,
        esc(title),
        esc(title)
    );
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="40" font-size="12" text-anchor="middle">{}</text>"#,
        HEAT_LEFT + CW * cols.len() as f64 / 2.0,
        esc(col_label)
    );
    for (j, c) in cols.iter().enumerate() {
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="58" font-size="11" text-anchor="middle">{}</text>"#,
            HEAT_LEFT + CW * (j as f64 + 0.5),
            fmt_tick(*c)
        );
    }
    let _ = write!(
        s,
        r#"<text x="10" y="{:.1}" font-size="12">{}</text>"#,
        HEAT_TOP - 8.0,
        esc(row_label)
    );
}

/// Row `i` of the heat map: its tick label and one cell per column.
fn write_heat_row(
    s: &mut String,
    i: usize,
    r: f64,
    n_cols: usize,
    values: &[Vec<Option<f64>>],
    max: f64,
) {
    let y = HEAT_TOP + CH * i as f64;
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{}</text>"#,
        HEAT_LEFT - 8.0,
        y + CH / 2.0 + 4.0,
        fmt_tick(r)
    );
    for j in 0..n_cols {
        let x = HEAT_LEFT + CW * j as f64;
        let v = values.get(i).and_then(|row| row.get(j)).cloned().flatten();
        let (fill, text, ink) = heat_cell(v, max);
        let _ = write!(
            s,
            r#"<rect x="{x:.1}" y="{y:.1}" width="{CW}" height="{CH}" fill="{fill}" stroke="white"/><text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle" fill="{ink}">{text}</text>"#,
            x + CW / 2.0,
            y + CH / 2.0 + 4.0
        );
    }
}

/// A cell's fill, text and ink: darker blue for a larger |value|, grey when
/// not measured.
fn heat_cell(v: Option<f64>, max: f64) -> (String, String, &'static str) {
    match v {
        Some(v) => {
            let t = (v.abs() / max).clamp(0.0, 1.0);
            let c = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
            (
                format!(
                    "#{:02x}{:02x}{:02x}",
                    c(247.0, 8.0),
                    c(251.0, 48.0),
                    c(255.0, 107.0)
                ),
                format!("{v:.1}°"),
                if t > 0.55 { "white" } else { "black" },
            )
        }
        None => ("#eeeeee".into(), "–".into(), "black"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 2.5, 5), vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
        let t = ticks(-44.3, -30.1, 6);
        assert!(
            t.iter()
                .all(|v| (v / 2.5).fract().abs() < 1e-9 || (v / 2.0).fract().abs() < 1e-9),
            "{t:?}"
        );
        assert!(t[0] >= -44.3 && *t.last().unwrap() <= -30.1);
    }

    #[test]
    fn text_is_escaped() {
        let p = Plot {
            title: "a<b & \"c\"".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            items: vec![Item::Points {
                pts: vec![[0.0, 1.0], [1.0, 2.0]],
                color: "#000".into(),
                label: "<pts>".into(),
            }],
        };
        let svg = p.render();
        assert!(svg.contains("a&lt;b &amp; &quot;c&quot;") && svg.contains("&lt;pts&gt;"));
        assert_eq!(svg.matches("<circle").count(), 2 + 1);
    }
}
