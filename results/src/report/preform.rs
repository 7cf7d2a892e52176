//! A bend run's preform on its page: the planned and the measured preform
//! drawn in 3-D (an isometric SVG of the mid-surface's facets, overlaid),
//! the distance between them, and per bend its β error, how far it moved
//! the preform's end and how many millimetres the end moves per degree of
//! β there (the bends that need the tightest angles).

use super::html::f;
use crate::preform::BendRun;
use cad::Facet;
use nalgebra::{Point3, Vector3};
use std::fmt::Write;

const W: f64 = 640.0;
const H: f64 = 380.0;
const MARGIN: f64 = 20.0;

/// The view: from the front right, above (the supply frame's +x to the
/// right and away, z up).
fn camera() -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let eye = Vector3::new(0.9, -1.4, 1.0).normalize();
    let forward = -eye;
    let right = forward.cross(&Vector3::z()).normalize();
    let up = right.cross(&forward);
    (right, up, forward)
}

/// The isometric drawing of both preforms, fitted to the picture: `planned`
/// dashed, `made` filled.
pub(super) fn svg(planned: &[Facet], made: &[Facet], title: &str) -> String {
    let (right, up, forward) = camera();
    let all: Vec<&Facet> = planned.iter().chain(made).collect();
    let pts: Vec<(f64, f64)> = all
        .iter()
        .flat_map(|fa| fa.corners.iter())
        .map(|p| (p.coords.dot(&right), -p.coords.dot(&up)))
        .collect();
    let (x0, x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let scale =
        ((W - 2.0 * MARGIN) / (x1 - x0).max(1e-9)).min((H - 2.0 * MARGIN) / (y1 - y0).max(1e-9));
    let at = |p: &Point3<f64>| {
        (
            MARGIN + (p.coords.dot(&right) - x0) * scale,
            MARGIN + (-p.coords.dot(&up) - y0) * scale,
        )
    };
    let mut o = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"preform3d\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" role=\"img\"><title>{}</title>",
        crate::svg::esc(title)
    );
    // Far facets first, so near ones cover them.
    let depth = |fa: &Facet| {
        fa.corners
            .iter()
            .map(|p| p.coords.dot(&forward))
            .sum::<f64>()
            / fa.corners.len() as f64
    };
    let mut measured: Vec<&Facet> = made.iter().collect();
    measured.sort_by(|a, b| depth(b).total_cmp(&depth(a)));
    let polygon = |o: &mut String, fa: &Facet, style: &str, class: &str| {
        let pts: Vec<String> = fa
            .corners
            .iter()
            .map(|p| {
                let (x, y) = at(p);
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = write!(
            o,
            "<polygon class=\"{class}\" points=\"{}\" {style}/>",
            pts.join(" ")
        );
    };
    for fa in &measured {
        polygon(
            &mut o,
            fa,
            "fill=\"#4a7fd4\" fill-opacity=\"0.45\" stroke=\"#1f4f9a\" stroke-width=\"1\"",
            "measured",
        );
    }
    for fa in planned {
        polygon(
            &mut o,
            fa,
            "fill=\"none\" stroke=\"#333\" stroke-width=\"1\" stroke-dasharray=\"4 3\"",
            "planned",
        );
    }
    // The frame's axes at its origin.
    let origin = at(&Point3::origin());
    for (v, name) in [
        (Vector3::x(), "x"),
        (Vector3::y(), "y"),
        (Vector3::z(), "z"),
    ] {
        let (x, y) = at(&Point3::from(v * 20.0));
        let _ = write!(
            o,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{y:.1}\" stroke=\"#b00\" stroke-width=\"1.5\"/><text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"11\" fill=\"#b00\">{name}</text>",
            origin.0, origin.1
        );
    }
    o.push_str("</svg>");
    o
}

/// The preform section of a bend run's page.
pub(super) fn section(o: &mut String, r: &BendRun) {
    o.push_str("<h2>Preform</h2>");
    let _ = write!(
        o,
        "<p class=\"preform-distance\">The measured preform is at most <b>{:.2} mm</b> from the planned one (segment {}); its end is {:.2} mm from where it was planned. The planned preform is the geometry-file's (from CAD: within the distance <code>planrun geometry from-cad</code> wrote into it). The measured one is in <code>measured.step</code>.</p>",
        r.distance_mm, r.distance_at, r.end_error_mm
    );
    o.push_str(&svg(
        &r.planned.facets,
        &r.measured.facets,
        "The preform in 3-D: planned (dashed) and measured (blue)",
    ));
    o.push_str("<table class=\"preform\"><tr><th>bend</th><th>l planned</th><th>α planned</th><th>β planned</th><th>l measured</th><th>α measured</th><th>β measured</th><th>β error °</th><th>end moved mm</th><th>end mm per ° of β</th></tr>");
    let worst = r.bends.iter().map(|b| b.mm_per_deg).fold(0.0, f64::max);
    for (k, b) in r.bends.iter().enumerate() {
        let m = b.measured;
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td{}>{:.2}</td></tr>",
            k + 1,
            b.planned.l_mm,
            b.planned.alpha_deg,
            b.planned.beta_deg,
            f(m.map(|m| m.l_mm), 2),
            f(m.map(|m| m.alpha_deg), 2),
            f(m.map(|m| m.beta_deg), 2),
            f(b.beta_error_deg, 2),
            f(Some(b.end_moved_mm), 2),
            if b.mm_per_deg == worst {
                " class=\"bad\""
            } else {
                ""
            },
            b.mm_per_deg
        );
    }
    o.push_str("</table><p class=\"note\">End moved: how far this bend's measured l, α, β alone move the preform's end. Per ° of β: the end's distance from the bending line × π/180; the largest (red) is the bend whose angle matters most.</p>");
}

/// The page of `planrun geometry from-cad --report`: the CAD tape (dashed)
/// and the preform of the bends found (blue), in the CAD file's frame; the
/// bends with the fold edge each came from; the distance between them.
pub fn from_cad_page(file: &str, found: &cad::design::FromCad) -> String {
    let e = &found.extracted;
    let mut o = super::html::head(&format!("planrun: {file}"), false);
    let _ = write!(
        o,
        "<h1>From CAD <span class=\"note\">{}</span></h1><p class=\"preform-distance\">{} faces, a tape {:.3} mm wide and {:.3} mm long. The preform of these bends is at most <b>{:.4} mm</b> from the CAD tape.</p>",
        crate::svg::esc(file),
        found.faces,
        e.preform.width_mm,
        e.preform.length_mm,
        e.distance_mm
    );
    o.push_str(&svg(
        &found.facets,
        &e.preform.facets,
        "The CAD tape (dashed) and the preform of the bends found (blue)",
    ));
    o.push_str("<table class=\"preform\"><tr><th>bend</th><th>l mm</th><th>α °</th><th>β °</th><th class=\"l\">fold edge</th></tr>");
    for (k, (b, at)) in e.bends.iter().zip(&found.sources).enumerate() {
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td class=\"l\">{}</td></tr>",
            k + 1,
            b.l_mm,
            b.alpha_deg + 0.0,
            b.beta_deg + 0.0,
            crate::svg::esc(&at.to_string())
        );
    }
    let _ = writeln!(
        o,
        "</table><p class=\"note\">Tail {:.3} mm.</p></body></html>",
        e.preform.tail_mm
    );
    o
}
