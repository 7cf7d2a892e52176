//! From a CAD file to a geometry-file's bends: read (STEP, or a polyline),
//! order, invert, and check against the cell (its tape's width, its limits),
//! every refusal naming where in the file; and the geometry-file's text.

use crate::preform::{Chain, Extracted, Tolerance, bends_of, chain};
use crate::{Error, Tape, Where, polyline, step};
use engine::cell::CellLimits;
use std::fmt::Write;

/// What `from_cad` needs besides the file.
#[derive(Debug, Clone)]
pub struct Options {
    pub tape: Tape,
    pub limits: CellLimits,
    /// The face (STEP id) the tape starts with; default: the end face listed
    /// first.
    pub start: Option<u64>,
    pub tol: Tolerance,
    /// How far the CAD tape's width may be from the cell's tape.
    pub width_tol_mm: f64,
}

/// The bends of a CAD file, with where each came from.
#[derive(Debug, Clone)]
pub struct FromCad {
    pub extracted: Extracted,
    /// For each bend, the STEP entity of its fold edge (or the polyline's
    /// vertex), to name in messages.
    pub sources: Vec<Where>,
    pub faces: usize,
    /// The CAD file's facets, in order from the tape's start.
    pub facets: Vec<crate::Facet>,
}

fn is_polyline(file: &str) -> bool {
    let f = file.to_ascii_lowercase();
    f.ends_with(".csv") || f.ends_with(".json")
}

/// The bends a STEP file (`.step`, `.stp`) or polyline (`.csv`, `.json`)
/// describes, checked against the tape and the cell's limits.
pub fn from_cad(file: &str, text: &str, o: &Options) -> Result<FromCad, Error> {
    let polyline = is_polyline(file);
    let c: Chain = if polyline {
        let v = polyline::parse(file, text)?;
        polyline::chain(file, &v, o.tape.width_mm).map_err(polyline::at_vertex)?
    } else {
        chain(file, step::read(file, text, &o.tol)?, o.start, &o.tol)?
    };
    let mut extracted = bends_of(file, &c, &o.tol);
    if polyline {
        extracted = extracted.map_err(polyline::at_vertex);
    }
    let extracted = extracted?;
    let sources: Vec<Where> = c
        .folds
        .iter()
        .enumerate()
        .map(|(k, &(i, _))| {
            if polyline {
                Where::Vertex(k + 1)
            } else {
                match c.facets[k].edge_ids.get(i).copied().flatten() {
                    Some(e) => Where::Entity(e),
                    None => Where::Entity(c.facets[k].id.unwrap_or(k as u64)),
                }
            }
        })
        .collect();
    let at0 = match c.facets[0].id {
        Some(id) if !polyline => Where::Entity(id),
        _ => Where::Vertex(0),
    };
    let w = extracted.preform.width_mm;
    if (w - o.tape.width_mm).abs() > o.width_tol_mm {
        return Err(Error::refused(
            file,
            at0,
            format!(
                "the tape is {w:.3} mm wide; the cell's tape is {} mm (the cell file's tape.width_mm, within {} mm)",
                o.tape.width_mm, o.width_tol_mm
            ),
        ));
    }
    let l = &o.limits;
    for (k, (b, at)) in extracted.bends.iter().zip(&sources).enumerate() {
        let n = k + 1;
        for (what, v, iv, key) in [
            ("l", b.l_mm, l.l_mm, "l_mm"),
            ("α", b.alpha_deg, l.alpha_deg, "alpha_deg"),
            ("β", b.beta_deg, l.beta_deg, "beta_deg"),
        ] {
            // At a limit exactly, up to the file's rounding.
            if v < iv.min - 1e-6 || v > iv.max + 1e-6 {
                return Err(Error::refused(
                    file,
                    at.clone(),
                    format!(
                        "bend {n}: {what} = {v:.3} is outside the cell's {}..{} (limits.{key})",
                        iv.min, iv.max
                    ),
                ));
            }
        }
    }
    let length = extracted.preform.length_mm;
    if length < l.length_mm.min - 1e-6 || length > l.length_mm.max + 1e-6 {
        return Err(Error::refused(
            file,
            Where::File,
            format!(
                "the tape is {length:.3} mm long; the cell takes {}..{} mm (limits.length_mm)",
                l.length_mm.min, l.length_mm.max
            ),
        ));
    }
    Ok(FromCad {
        extracted,
        sources,
        faces: c.facets.len(),
        facets: c.facets,
    })
}

/// A geometry-file of these bends (l to 0.0001 mm, angles to 0.0001°).
pub fn geometry_yaml(name: &str, material: &str, from: &str, r: &FromCad) -> String {
    let e = &r.extracted;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# Made by `planrun geometry from-cad` from {from} ({} faces); the preform\n# of these bends is {:.4} mm from the CAD tape at most.",
        r.faces, e.distance_mm
    );
    let _ = writeln!(o, "version: 1\nname: {name}\nmaterial: {material}");
    let _ = writeln!(o, "tail_mm: {}", round(e.preform.tail_mm));
    o.push_str("bends:\n");
    for b in &e.bends {
        let _ = writeln!(
            o,
            "  - {{l_mm: {}, alpha_deg: {}, beta_deg: {}}}",
            round(b.l_mm),
            round(b.alpha_deg),
            round(b.beta_deg)
        );
    }
    o
}

fn round(x: f64) -> f64 {
    let r = (x * 1e4).round() / 1e4;
    if r == 0.0 { 0.0 } else { r }
}
