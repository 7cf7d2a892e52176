//! End-to-end tests of `planrun geometry from-cad` and `planrun geometry
//! export`: every shipped geometry-file and a random set go to STEP and back
//! to the same bends; a centre line (CSV, JSON) gives its bends; every shape
//! that cannot be bent is refused with the entity or vertex and the limit,
//! and nothing is written.

use cad::{Facet, Preform};
use engine::kinematics::Bend;
use nalgebra::Unit;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

mod common;
use common::{planrun, repo};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("geometry", name)
}

fn bends_of(path: &Path) -> (Vec<Bend>, f64) {
    let g = engine::geometry::parse("g", &std::fs::read_to_string(path).unwrap()).unwrap();
    (g.bends.iter().map(|b| b.bend()).collect(), g.tail_mm)
}

fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A geometry-file to STEP and back: the same bends within 0.01 mm and 0.01°.
fn round_trip(dir: &Path, geometry: &Path) {
    let step = dir.join("preform.step");
    let back = dir.join("back.yaml");
    let _ = std::fs::remove_file(&back);
    let g = geometry.display().to_string();
    ok(&planrun(
        dir,
        &[
            "geometry",
            "export",
            &g,
            "--step",
            "preform.step",
            "--stl",
            "preform.stl",
        ],
    ));
    assert!(dir.join("preform.stl").is_file());
    let said = ok(&planrun(
        dir,
        &[
            "geometry",
            "from-cad",
            "preform.step",
            "--out",
            "back.yaml",
            "--material",
            "TC960",
        ],
    ));
    assert!(said.contains("0.0000 mm from the CAD tape"), "{said}");
    let (want, want_tail) = bends_of(geometry);
    let (got, tail) = bends_of(&back);
    assert_eq!(got.len(), want.len(), "{}", geometry.display());
    for (k, (a, b)) in got.iter().zip(&want).enumerate() {
        assert!(
            (a.l_mm - b.l_mm).abs() < 0.01
                && (a.alpha_deg - b.alpha_deg).abs() < 0.01
                && (a.beta_deg - b.beta_deg).abs() < 0.01,
            "{} bend {}: {a:?} from STEP, {b:?} in the file",
            geometry.display(),
            k + 1
        );
    }
    assert!((tail - want_tail).abs() < 0.01);
    let _ = step;
}

#[test]
fn every_shipped_geometry_file_goes_to_step_and_back() {
    let dir = scratch("shipped");
    let mut n = 0;
    for e in std::fs::read_dir(repo().join("plans/geometry")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "yaml") {
            round_trip(&dir, &p);
            // The geometry-file made from STEP is one `planrun bend` takes.
            common::write_params(&dir);
            let program = ok(&planrun(&dir, &["bend", "back.yaml", "--dry-run"]));
            assert!(program.contains("bend"), "{program}");
            n += 1;
        }
    }
    assert!(n >= 2);
}

#[test]
fn random_preforms_within_the_cells_limits_go_to_step_and_back() {
    let dir = scratch("random");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
    let mut made = 0;
    while made < 25 {
        let n: usize = rng.random_range(1..=12);
        let tail = rng.random_range(20.0..40.0);
        // The simulated cell takes 300 mm of tape, l from 20 mm.
        let room = (300.0 - tail) / n as f64;
        let bends: Vec<Bend> = (0..n)
            .map(|_| {
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                Bend {
                    l_mm: rng.random_range(20.0..room.min(120.0)),
                    alpha_deg: rng.random_range(-45.0..45.0),
                    beta_deg: sign * rng.random_range(1.0..90.0),
                }
            })
            .collect();
        // Bending lines that meet within the tape cannot be bent: drawn
        // again (export refuses them; a test below shows it).
        if Preform::from_bends("t", &bends, tail, 30.0).is_err() {
            continue;
        }
        let mut yaml =
            format!("version: 1\nname: r{made}\nmaterial: TC960\ntail_mm: {tail}\nbends:\n");
        for b in &bends {
            yaml += &format!(
                "  - {{l_mm: {}, alpha_deg: {}, beta_deg: {}}}\n",
                b.l_mm, b.alpha_deg, b.beta_deg
            );
        }
        let g = dir.join("random.yaml");
        std::fs::write(&g, yaml).unwrap();
        round_trip(&dir, &g);
        made += 1;
    }
}

#[test]
fn a_centre_line_as_csv_or_json_gives_its_bends() {
    let dir = scratch("polyline");
    let (want, tail) = bends_of(&repo().join("plans/geometry/skewed.yaml"));
    let p = Preform::from_bends("t", &want, tail, 30.0).unwrap();
    let v = p.centre_line();
    let mut csv = String::from("x,y,z,nx,ny,nz\n");
    for (q, n) in &v {
        csv += &format!("{},{},{},{},{},{}\n", q.x, q.y, q.z, n.x, n.y, n.z);
    }
    std::fs::write(dir.join("line.csv"), csv).unwrap();
    let json = serde_json::json!({
        "points": v.iter().map(|(q, _)| [q.x, q.y, q.z]).collect::<Vec<_>>(),
        "normals": v.iter().map(|(_, n)| [n.x, n.y, n.z]).collect::<Vec<_>>(),
    });
    std::fs::write(dir.join("line.json"), json.to_string()).unwrap();
    for f in ["line.csv", "line.json"] {
        ok(&planrun(
            &dir,
            &[
                "geometry",
                "from-cad",
                f,
                "--out",
                "g.yaml",
                "--material",
                "TC960",
            ],
        ));
        let (got, got_tail) = bends_of(&dir.join("g.yaml"));
        for (a, b) in got.iter().zip(&want) {
            assert!((a.l_mm - b.l_mm).abs() < 0.01, "{f}: {a:?} {b:?}");
            assert!((a.alpha_deg - b.alpha_deg).abs() < 0.01, "{f}: {a:?} {b:?}");
            assert!((a.beta_deg - b.beta_deg).abs() < 0.01, "{f}: {a:?} {b:?}");
        }
        assert!((got_tail - tail).abs() < 0.01);
    }
}

/// `from-cad` on a STEP file of `facets` is refused (exit 3) with all of
/// `says`, and writes nothing.
fn refused(dir: &Path, name: &str, text: &str, says: &[&str]) {
    let file = format!("{name}.step");
    std::fs::write(dir.join(&file), text).unwrap();
    let out = planrun(
        dir,
        &[
            "geometry",
            "from-cad",
            &file,
            "--out",
            "never.yaml",
            "--material",
            "TC960",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{name}: {err}");
    for s in says {
        assert!(err.contains(s), "{name}: {err} lacks {s}");
    }
    assert!(
        !dir.join("never.yaml").exists(),
        "{name}: a file was written"
    );
}

fn step_of(facets: Vec<Facet>) -> String {
    let p = Preform {
        facets,
        frames: Vec::new(),
        width_mm: 30.0,
        length_mm: 0.0,
        tail_mm: 0.0,
    };
    cad::step::write("bad", &p, "test", "2026-12-19T00:00:00Z")
}

fn preform(bends: &[Bend], tail: f64, width: f64) -> Preform {
    Preform::from_bends("t", bends, tail, width).unwrap()
}

fn b(l: f64, a: f64, be: f64) -> Bend {
    Bend {
        l_mm: l,
        alpha_deg: a,
        beta_deg: be,
    }
}

/// The entity number of the `n`th (0-based) line of `text` with `what`.
fn entity(text: &str, what: &str, n: usize) -> String {
    let line = text.lines().filter(|l| l.contains(what)).nth(n).unwrap();
    line.split('=').next().unwrap().to_string()
}

#[test]
fn what_cannot_be_bent_is_refused_with_where_and_why() {
    let dir = scratch("refused");
    let two = preform(&[b(60.0, 0.0, 45.0), b(60.0, 0.0, -45.0)], 40.0, 30.0);

    // A face off its plane: one corner of the last face lifted 0.5 mm.
    let mut warped = two.facets.clone();
    let lift = warped[2].normal.into_inner() * 0.5;
    warped[2].corners[1] += lift;
    let text = step_of(warped);
    let face = entity(&text, "ADVANCED_FACE", 2);
    refused(
        &dir,
        "warped",
        &text,
        &[
            &face,
            "not planar",
            "0.500 mm off its plane",
            "tolerance 0.01 mm",
        ],
    );

    // A fold edge that does not cross the whole width: the next face is
    // narrower, joined along part of the line.
    let mut narrow = two.facets.clone();
    let f = &mut narrow[1];
    let (c0, c3) = (f.corners[0], f.corners[3]);
    let y = (c3 - c0).normalize();
    let (c1, c2) = (f.corners[1], f.corners[2]);
    f.corners = vec![c0 + y * 5.0, c1 + y * 5.0, c2, c3];
    let text = step_of(narrow);
    refused(
        &dir,
        "narrow",
        &text,
        &["does not cross the whole width", "of the tape's ±15.000 mm"],
    );

    // A branch: a face on the middle face's side.
    let m = &two.facets[1];
    let (a, c) = (m.corners[0], m.corners[1]);
    let out = m.normal.into_inner() * 20.0;
    let mut branched = two.facets.clone();
    branched.push(Facet {
        corners: vec![c, a, a + out, c + out],
        normal: Unit::new_normalize((a - c).cross(&out)),
        id: None,
        edge_ids: vec![None; 4],
    });
    let text = step_of(branched);
    refused(
        &dir,
        "branch",
        &text,
        &[
            &entity(&text, "ADVANCED_FACE", 1),
            "a branch",
            "joins 3 faces",
        ],
    );

    // A gap: the middle face left out.
    let text = step_of(vec![two.facets[0].clone(), two.facets[2].clone()]);
    let (f0, f1) = (
        entity(&text, "ADVANCED_FACE", 0),
        entity(&text, "ADVANCED_FACE", 1),
    );
    refused(&dir, "gap", &text, &[&format!("{f0} and {f1}: a gap")]);

    // The cell's limits: l below 20 mm, α beyond 45°, β beyond 90°; each
    // at the fold edge of its bend.
    for (name, bends, says) in [
        (
            "short",
            vec![b(60.0, 0.0, 45.0), b(12.0, 0.0, -45.0)],
            "bend 2: l = 12.000 is outside the cell's 20..250 (limits.l_mm)",
        ),
        (
            "oblique",
            vec![b(60.0, 50.0, 45.0)],
            "bend 1: α = 50.000 is outside the cell's -45..45 (limits.alpha_deg)",
        ),
        (
            "steep",
            vec![b(60.0, 0.0, 120.0)],
            "bend 1: β = 120.000 is outside the cell's -90..90 (limits.beta_deg)",
        ),
    ] {
        let p = preform(&bends, 40.0, 30.0);
        let text = step_of(p.facets.clone());
        refused(&dir, name, &text, &[says, "#"]);
    }
    // Another tape's width.
    let text = step_of(preform(&[b(60.0, 0.0, 45.0)], 40.0, 25.0).facets);
    refused(
        &dir,
        "width",
        &text,
        &["25.000 mm wide; the cell's tape is 30 mm", "tape.width_mm"],
    );
    // Not STEP.
    refused(&dir, "text", "hello", &["not a STEP file"]);
}

#[test]
fn export_refuses_lines_that_meet_and_wants_a_format() {
    let dir = scratch("export");
    std::fs::write(
        dir.join("g.yaml"),
        "version: 1\nname: g\nmaterial: TC960\nbends:\n  - {l_mm: 50, alpha_deg: 40, beta_deg: 30}\n  - {l_mm: 10, alpha_deg: -40, beta_deg: 30}\n",
    )
    .unwrap();
    let out = planrun(&dir, &["geometry", "export", "g.yaml", "--step", "x.step"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("bending lines 1 and 2 meet within the tape")
    );
    assert!(!dir.join("x.step").exists());
    let out = planrun(&dir, &["geometry", "export", "g.yaml"]);
    assert_eq!(out.status.code(), Some(2));
}

/// The tape's bends as cad_check.py takes them.
fn bend_list(bends: &[Bend]) -> String {
    bends
        .iter()
        .map(|b| format!("{},{},{}", b.l_mm, b.alpha_deg, b.beta_deg))
        .collect::<Vec<_>>()
        .join(";")
}

fn python(py: &str, dir: &Path, args: &[&str]) -> String {
    let out = std::process::Command::new(py)
        .arg(repo().join("tests/cad_check.py"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cad_check.py {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The shipped geometry-files and a few drawn ones.
fn test_geometries() -> Vec<(Vec<Bend>, f64)> {
    let mut all = Vec::new();
    for name in ["zigzag.yaml", "skewed.yaml"] {
        all.push(bends_of(&repo().join("plans/geometry").join(name)));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    while all.len() < 8 {
        let n: usize = rng.random_range(1..=6);
        let bends: Vec<Bend> = (0..n)
            .map(|_| {
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                b(
                    rng.random_range(25.0..40.0),
                    rng.random_range(-40.0..40.0),
                    sign * rng.random_range(2.0..88.0),
                )
            })
            .collect();
        if Preform::from_bends("t", &bends, 30.0, 30.0).is_ok() {
            all.push((bends, 30.0));
        }
    }
    all
}

/// A folded tape built by another CAD kernel (OpenCascade, through
/// CadQuery) as a sheet of planar faces gives its bends.
#[test]
fn a_tape_folded_by_opencascade_gives_its_bends() {
    let Some(py) = common::python_or_skip("geometry: OpenCascade") else {
        return;
    };
    let dir = scratch("opencascade");
    let all = test_geometries();
    let specs: Vec<String> = all
        .iter()
        .enumerate()
        .map(|(i, (bends, tail))| format!("occ{i}.step|{tail}|{}", bend_list(bends)))
        .collect();
    let mut args = vec!["make", "30"];
    args.extend(specs.iter().map(String::as_str));
    python(&py, &dir, &args);
    for (i, (want, tail)) in all.iter().enumerate() {
        let step = format!("occ{i}.step");
        let said = ok(&planrun(
            &dir,
            &[
                "geometry",
                "from-cad",
                &step,
                "--out",
                "occ.yaml",
                "--material",
                "TC960",
                "--report",
                "occ.html",
            ],
        ));
        // The page draws the CAD tape and the preform found, a facet each
        // per segment, and says how far apart they are.
        let page = std::fs::read_to_string(dir.join("occ.html")).unwrap();
        for class in ["planned", "measured"] {
            assert_eq!(
                page.matches(&format!("<polygon class=\"{class}\"")).count(),
                want.len() + 1,
                "{i}: {class}"
            );
        }
        assert!(page.contains("mm</b> from the CAD tape"), "{i}");
        let (got, got_tail) = bends_of(&dir.join("occ.yaml"));
        assert_eq!(got.len(), want.len(), "{i}: {said}");
        for (a, w) in got.iter().zip(want) {
            assert!(
                (a.l_mm - w.l_mm).abs() < 0.05
                    && (a.alpha_deg - w.alpha_deg).abs() < 0.05
                    && (a.beta_deg - w.beta_deg).abs() < 0.05,
                "{i}: {a:?} from OpenCascade's STEP, {w:?} folded"
            );
        }
        assert!((got_tail - tail).abs() < 0.05, "{i}");
    }
}

/// What `planrun geometry export` writes, OpenCascade reads as one valid
/// shell of the tape's area.
#[test]
fn opencascade_reads_an_exported_preform_as_one_shell_of_the_tapes_area() {
    let Some(py) = common::python_or_skip("geometry: OpenCascade") else {
        return;
    };
    let dir = scratch("export-occ");
    let all = test_geometries();
    let mut files = Vec::new();
    for (i, (bends, tail)) in all.iter().enumerate() {
        let mut yaml =
            format!("version: 1\nname: g{i}\nmaterial: TC960\ntail_mm: {tail}\nbends:\n");
        for b in bends {
            yaml += &format!(
                "  - {{l_mm: {}, alpha_deg: {}, beta_deg: {}}}\n",
                b.l_mm, b.alpha_deg, b.beta_deg
            );
        }
        std::fs::write(dir.join("g.yaml"), yaml).unwrap();
        let step = format!("g{i}.step");
        ok(&planrun(
            &dir,
            &["geometry", "export", "g.yaml", "--step", &step],
        ));
        files.push(step);
    }
    let mut args = vec!["check"];
    args.extend(files.iter().map(String::as_str));
    let said = python(&py, &dir, &args);
    let lines: Vec<&str> = said.lines().collect();
    assert_eq!(lines.len(), all.len());
    for (i, ((bends, tail), line)) in all.iter().zip(lines).enumerate() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let length: f64 = bends.iter().map(|b| b.l_mm).sum::<f64>() + tail;
        assert_eq!(v["valid"], true, "{i}: {v}");
        assert_eq!(v["shells"], 1, "{i}: {v}");
        assert_eq!(v["faces"], bends.len() + 1, "{i}: {v}");
        let area = v["area"].as_f64().unwrap();
        assert!(
            (area - 30.0 * length).abs() < 1e-6 * area,
            "{i}: area {area}, want {}",
            30.0 * length
        );
    }
}

/// A preform made from STEP is bent on the simulated cell: the run writes
/// the measured preform as STEP (read back, it is the bends as measured), and
/// its report draws both preforms in 3-D with their distance and the
/// per-bend figures, as Chromium shows it.
#[test]
fn a_preform_from_step_is_bent_and_its_report_draws_it() {
    let dir = scratch("bend");
    common::write_params(&dir);
    let zigzag = repo()
        .join("plans/geometry/zigzag.yaml")
        .display()
        .to_string();
    ok(&planrun(
        &dir,
        &["geometry", "export", &zigzag, "--step", "zigzag.step"],
    ));
    ok(&planrun(
        &dir,
        &[
            "geometry",
            "from-cad",
            "zigzag.step",
            "--out",
            "part.yaml",
            "--material",
            "TC960",
        ],
    ));
    let j = common::json(&planrun(
        &dir,
        &["bend", "part.yaml", "--seed", "3", "--json"],
    ));
    assert_eq!(j["status"], "completed");
    let run = dir.join(j["run_dir"].as_str().unwrap());
    assert!(run.join("measured.stl").is_file());
    // The measured preform, read back, is the journal's measured bends
    // (on a cell that takes its tape: measured, it may be a little longer
    // than the 300 mm planned).
    let measured = run.join("measured.step").display().to_string();
    let sim = std::fs::read_to_string(repo().join("cells/sim.yaml")).unwrap();
    let long = sim.replace(
        "length_mm: {min: 40.0, max: 300.0}",
        "length_mm: {min: 40.0, max: 400.0}",
    );
    assert_ne!(sim, long);
    std::fs::write(dir.join("long.yaml"), long).unwrap();
    ok(&planrun(
        &dir,
        &[
            "geometry",
            "from-cad",
            &measured,
            "--out",
            "measured.yaml",
            "--material",
            "TC960",
            "--cell",
            "long.yaml",
            "--tolerance-mm",
            "0.01",
        ],
    ));
    let (got, _) = bends_of(&dir.join("measured.yaml"));
    let cycles = common::journal_cycles(&run);
    assert_eq!(got.len(), cycles.len());
    for (g, c) in got.iter().zip(&cycles) {
        for (v, key) in [
            (g.l_mm, "measured_l_mm"),
            (g.alpha_deg, "measured_alpha_deg"),
            (g.beta_deg, "measured_beta_deg"),
        ] {
            let want = c[key].as_f64().unwrap();
            assert!(
                (v - want).abs() < 1e-3,
                "{key}: {v} from measured.step, {want} measured"
            );
        }
    }
    let Some(py) = common::python_or_skip("geometry: the bend run's report") else {
        return;
    };
    let report = run.join("report.html");
    let out = std::process::Command::new(py)
        .arg(repo().join("tests/report_check.py"))
        .arg(format!(
            "{}:1:{}:{}",
            report.display(),
            cycles.len(),
            cycles.len() + 1
        ))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
