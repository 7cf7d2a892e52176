//! `planrun geometry from-cad` and `planrun geometry export`: the preform
//! between CAD and geometry-files (docs/cad.md). The reading, inverting and
//! checking are the cad crate's; this module reads and writes the files and
//! prints what was found.

use crate::cli::{ExportArgs, FromCadArgs, GeometryArgs, GeometryCommand};
use crate::measurement::load_cell;
use crate::open;
use anyhow::Context;
use cad::design::{self, Options};
use cad::preform::Tolerance;
use std::path::Path;

pub fn geometry(args: &GeometryArgs) -> anyhow::Result<()> {
    match &args.command {
        GeometryCommand::FromCad(a) => from_cad(a),
        GeometryCommand::Export(a) => export(a),
    }
}

/// A name a geometry-file accepts, from a file's stem.
fn name_from(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy())
        .unwrap_or_default();
    let name: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_.-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if name.is_empty() {
        "preform".into()
    } else {
        name
    }
}

fn from_cad(a: &FromCadArgs) -> anyhow::Result<()> {
    let file = a.input.display().to_string();
    let text = open::read_text(&a.input)?;
    let cell = load_cell(a.cell.as_deref().unwrap_or("sim"))?;
    let o = Options {
        tape: cell.tape,
        limits: cell.limits.clone(),
        start: a.start,
        tol: Tolerance {
            shape_mm: a.tolerance_mm,
            ..Tolerance::default()
        },
        width_tol_mm: 0.1,
    };
    let found = design::from_cad(&file, &text, &o)?;
    let name = a.name.clone().unwrap_or_else(|| name_from(&a.out));
    let yaml = design::geometry_yaml(&name, &a.material, &file, &found);
    // What is written is a geometry-file planrun reads: checked as one.
    engine::geometry::parse(&a.out.display().to_string(), &yaml)
        .context("the geometry-file made from the CAD file")?;
    results::rundir::write_atomic(&a.out, yaml.as_bytes())?;
    if let Some(page) = &a.report {
        results::rundir::write_atomic(
            page,
            results::report::from_cad_page(&file, &found).as_bytes(),
        )?;
    }
    let e = &found.extracted;
    println!(
        "{}: {} faces, tape {:.3} mm wide, {:.3} mm long: {} bends",
        file,
        found.faces,
        e.preform.width_mm,
        e.preform.length_mm,
        e.bends.len()
    );
    println!("  bend  l_mm      alpha_deg  beta_deg   fold edge");
    for (k, (b, at)) in e.bends.iter().zip(&found.sources).enumerate() {
        println!(
            "  {:>4}  {:>8.3}  {:>9.3}  {:>8.3}   {at}",
            k + 1,
            b.l_mm,
            // No "-0.000".
            b.alpha_deg + 0.0,
            b.beta_deg + 0.0
        );
    }
    println!(
        "  tail {:.3} mm; the preform of these bends is {:.4} mm from the CAD tape at most",
        e.preform.tail_mm, e.distance_mm
    );
    println!("written: {}", a.out.display());
    if let Some(page) = &a.report {
        println!("report: {}", page.display());
    }
    Ok(())
}

fn export(a: &ExportArgs) -> anyhow::Result<()> {
    if a.step.is_none() && a.stl.is_none() {
        anyhow::bail!(crate::exit::RunEnded {
            code: crate::exit::USAGE,
            message: "geometry export: say what to write: --step FILE and/or --stl FILE".into(),
        });
    }
    let file = a.geometry.display().to_string();
    let text = open::read_text(&a.geometry)?;
    let g = engine::geometry::parse(&file, &text)?;
    let cell = load_cell(a.cell.as_deref().unwrap_or("sim"))?;
    let tape = cell.tape;
    let bends: Vec<engine::kinematics::Bend> = g.bends.iter().map(|b| b.bend()).collect();
    let preform = cad::Preform::from_bends(&file, &bends, g.tail_mm, tape.width_mm)?;
    let program = format!("planrun {}", env!("CARGO_PKG_VERSION"));
    if let Some(out) = &a.step {
        let now = results::rfc3339(time::OffsetDateTime::now_utc());
        let step = cad::step::write(&g.name, &preform, &program, &now);
        results::rundir::write_atomic(out, step.as_bytes())?;
        println!(
            "written: {} (the mid-surface, {} faces, supply frame, mm)",
            out.display(),
            preform.facets.len()
        );
    }
    if let Some(out) = &a.stl {
        let stl = cad::stl::write(&g.name, &preform, tape.thickness_mm);
        results::rundir::write_atomic(out, stl.as_bytes())?;
        println!(
            "written: {} (the tape {} mm thick, supply frame, mm)",
            out.display(),
            tape.thickness_mm
        );
    }
    Ok(())
}
