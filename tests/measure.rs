//! End-to-end tests of `planrun measure` and `planrun render`: a rendered
//! pair is measured to within the accuracy the benchmark reports, `--json`
//! and `--debug` give what they promise, and every bad input (missing or
//! malformed calibration, a calibration for another image size, images of
//! different sizes, a missing image, a scene without tape) ends with a clear
//! message and its exit code, never a panic.

mod common;
use common::journal_cycles;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("planrun-measure-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn planrun(args: &[&str]) -> Output {
    planrun_in(&std::env::temp_dir(), args)
}

/// Runs planrun in `cwd` (a run writes its plan's parameter-file relative
/// to the working directory); the tests' paths are absolute.
fn planrun_in(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("planrun runs")
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn render(dir: &Path, extra: &[&str]) {
    let mut args = vec!["render", "--out"];
    let d = s(dir);
    args.push(&d);
    args.extend_from_slice(extra);
    let o = planrun(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn measure(dir: &Path, calib: &Path, left: &Path, right: &Path, extra: &[&str]) -> Output {
    let (c, l, r) = (s(calib), s(left), s(right));
    let mut args = vec!["measure", "--calib", &c, &l, &r];
    args.extend_from_slice(extra);
    let _ = dir;
    planrun(&args)
}

#[test]
fn a_rendered_pair_is_measured_with_its_quality_and_debug_images() {
    let d = scratch("ok");
    render(&d, &["--beta", "-45", "--alpha", "10", "--l", "60"]);
    let dbg = d.join("debug");
    let o = measure(
        &d,
        &d.join("calib.yaml"),
        &d.join("0000_left.png"),
        &d.join("0000_right.png"),
        &["--json", "--debug", &s(&dbg)],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "ok");
    let (b, a, l) = (
        v["beta_deg"].as_f64().unwrap(),
        v["alpha_deg"].as_f64().unwrap(),
        v["l_mm"].as_f64().unwrap(),
    );
    assert!((b + 45.0).abs() < 0.5, "β {b}");
    assert!((a - 10.0).abs() < 0.5, "α {a}");
    assert!((l - 60.0).abs() < 1.0, "l {l}");
    assert!(v["quality"]["free_points"].as_u64().unwrap() > 500);
    assert!(v["quality"]["fixed_rms_mm"].as_f64().unwrap() < 0.5);
    for f in [
        "rectified_left.png",
        "rectified_right.png",
        "disparity.png",
        "mask.png",
        "split_error.png",
        "planes.png",
    ] {
        let p = dbg.join(f);
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 100)
                .unwrap_or(false),
            "{} missing",
            p.display()
        );
    }
    // The text form names the numbers and the quality.
    let o = measure(
        &d,
        &d.join("calib.yaml"),
        &d.join("0000_left.png"),
        &d.join("0000_right.png"),
        &[],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("β -4") && out.contains("plane residuals"),
        "{out}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_inputs_give_clear_errors_and_exit_codes() {
    let d = scratch("bad");
    render(&d, &["--beta", "30"]);
    let (l, r) = (d.join("0000_left.png"), d.join("0000_right.png"));
    let calib = d.join("calib.yaml");

    // A missing calibration file.
    let o = measure(&d, &d.join("nope.yaml"), &l, &r, &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("nope.yaml") && stderr(&o).contains("no such file"),
        "{}",
        stderr(&o)
    );

    // A file that is not OpenCV YAML at all.
    let junk = d.join("junk.yaml");
    std::fs::write(&junk, "K1: [1, 2\n  nonsense: {").unwrap();
    let o = measure(&d, &junk, &l, &r, &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("junk.yaml"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));

    // OpenCV YAML without the keys docs/geometry.md requires.
    let partial = d.join("partial.yaml");
    std::fs::write(&partial, "%YAML:1.0\n---\nimage_width: 1280\n").unwrap();
    let o = measure(&d, &partial, &l, &r, &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("`image_height` is missing"),
        "{}",
        stderr(&o)
    );

    // A calibration for another image size.
    let text = std::fs::read_to_string(&calib).unwrap();
    assert!(text.contains("image_width: 1280"), "{text}");
    let other = d.join("other_size.yaml");
    std::fs::write(
        &other,
        text.replace("image_width: 1280", "image_width: 640"),
    )
    .unwrap();
    let o = measure(&d, &other, &l, &r, &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("other_size.yaml") && stderr(&o).contains("640x720"),
        "{}",
        stderr(&o)
    );

    // Images of different sizes (the debug crop is smaller than the frame).
    let dbg = d.join("debug");
    let o = measure(&d, &calib, &l, &r, &["--debug", &s(&dbg)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = measure(&d, &calib, &l, &dbg.join("rectified_right.png"), &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("left image is 1280x720 but the right one is"),
        "{}",
        stderr(&o)
    );

    // A missing image.
    let o = measure(&d, &calib, &l, &d.join("missing.png"), &[]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing.png"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

/// `planrun render --random` writes pairs that each carry their own
/// calibration and their truth with every factor; `planrun measure` on
/// them either gives a number within 1° or declines with its reason.
#[test]
fn a_randomised_set_carries_its_calibrations_and_factors_and_is_measured() {
    let d = scratch("random");
    render(&d, &["--random", "3", "--seed", "5"]);
    let truth = std::fs::read_to_string(d.join("truth.csv")).unwrap();
    let rows: Vec<Vec<&str>> = truth.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4, "{truth}");
    for col in [
        "beta_deg",
        "contrast",
        "blur_px",
        "calib_error",
        "radius_mm",
    ] {
        assert!(rows[0].contains(&col), "{col}: {truth}");
    }
    let beta_col = rows[0].iter().position(|c| *c == "beta_deg").unwrap();
    for (i, row) in rows[1..].iter().enumerate() {
        assert_eq!(row.len(), rows[0].len());
        let o = measure(
            &d,
            &d.join(format!("{i:04}_calib.yaml")),
            &d.join(format!("{i:04}_left.png")),
            &d.join(format!("{i:04}_right.png")),
            &["--json"],
        );
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        if v["status"] == "ok" {
            let beta: f64 = row[beta_col].parse().unwrap();
            let err = v["beta_deg"].as_f64().unwrap() - beta;
            assert!(err.abs() < 1.0, "pair {i}: {v}");
        } else {
            assert_eq!(o.status.code(), Some(8), "{}", stderr(&o));
            assert!(!v["reason"].as_str().unwrap().is_empty(), "{v}");
        }
    }
    // A factor that does not exist is named, with the ones that do.
    let o = planrun(&[
        "render",
        "--out",
        &s(&d),
        "--random",
        "1",
        "--vary",
        "sharpness",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("sharpness") && stderr(&o).contains("blur_px"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_scene_without_tape_is_a_status_not_a_number() {
    let d = scratch("empty");
    render(&d, &["--beta", "30", "--empty"]);
    let o = measure(
        &d,
        &d.join("calib.yaml"),
        &d.join("0000_left.png"),
        &d.join("0000_right.png"),
        &["--json"],
    );
    assert_eq!(o.status.code(), Some(8), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["status"], "too_few_points");
    assert!(
        v["beta_deg"].is_null() && v["alpha_deg"].is_null() && v["l_mm"].is_null(),
        "{v}"
    );
    assert!(v["reason"].as_str().unwrap().contains("tape"), "{v}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// The heat sweep's choice with the cell measuring by rendered stereo pairs
/// agrees with the ideal measurement's (same seed, same specimens).
#[test]
fn the_heat_sweep_on_the_stereo_sim_cell_chooses_as_the_ideal_one() {
    let d = scratch("sweep");
    let repo = std::env::current_dir().expect("the working directory");
    let stereo_cell = stereo_cell(&d);
    let plan = repo.join("plans/heat_sweep.yaml");
    let run = |cell: &str, out: &str| -> Value {
        let (p, o) = (s(&plan), s(&d.join(out)));
        let o = planrun_in(
            &d,
            &[
                "run", &p, "--cell", cell, "--seed", "11", "--out", &o, "--json",
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let ideal = run("sim", "ideal");
    let stereo = run(&s(&stereo_cell), "stereo");
    let h = |v: &Value| v["choice"]["value"].as_f64().unwrap();
    assert!(
        (h(&ideal) - h(&stereo)).abs() <= 0.25,
        "ideal {} s, stereo {} s",
        h(&ideal),
        h(&stereo)
    );
    // The stereo run really measured by the pipeline: every cycle measured,
    // each with the standard errors the pipeline stated; the ideal
    // measurement states none.
    assert_eq!(stereo["specimens"], ideal["specimens"], "{stereo}");
    let sds = |v: &Value| -> Vec<(Value, Value)> {
        journal_cycles(&d.join(v["run_dir"].as_str().unwrap()))
            .into_iter()
            .map(|c| {
                (
                    c["measured_alpha_sd_deg"].clone(),
                    c["measured_beta_sd_deg"].clone(),
                )
            })
            .collect()
    };
    let stated = sds(&stereo);
    assert_eq!(stated.len(), 12);
    for (a, b) in &stated {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!(
            a > 0.0 && a < 1.0 && b > 0.0 && b < 0.25,
            "α sd {a}, β sd {b}"
        );
    }
    assert!(sds(&ideal).iter().all(|(a, b)| a.is_null() && b.is_null()));
    std::fs::remove_dir_all(&d).unwrap();
}

/// cells/sim.yaml measuring by rendered stereo pairs, written into `d`.
fn stereo_cell(d: &Path) -> PathBuf {
    let repo = std::env::current_dir().expect("the working directory");
    let sim = std::fs::read_to_string(repo.join("cells/sim.yaml")).unwrap();
    assert!(
        sim.contains("  mode: ideal "),
        "cells/sim.yaml changed its measurement key"
    );
    let stereo_cell = d.join("stereo.yaml");
    std::fs::write(
        &stereo_cell,
        sim.replace("  mode: ideal ", "  mode: stereo "),
    )
    .unwrap();
    stereo_cell
}

/// `simulate` on the stereo cell judges every measurement's stated
/// standard errors against the specimen's truth: in the summary, the
/// printed text, the report and a table of its own.
#[test]
fn simulate_on_the_stereo_cell_scores_the_stated_standard_errors() {
    let d = scratch("simulate");
    let cell = stereo_cell(&d);
    let plan = d.join("short_sweep.yaml");
    let repo = std::env::current_dir().expect("the working directory");
    let sweep = std::fs::read_to_string(repo.join("plans/heat_sweep.yaml")).unwrap();
    let short = sweep
        .replace(
            "from: 0.0, to: 2.5, step: 0.5",
            "from: 1.0, to: 2.0, step: 0.5",
        )
        .replace("replicates: 2", "replicates: 1");
    assert_ne!(short, sweep, "plans/heat_sweep.yaml changed its sweep");
    std::fs::write(&plan, short).unwrap();
    let out = d.join("out");
    let (p, c, o) = (s(&plan), s(&cell), s(&out));
    let args = [
        "simulate",
        &p,
        "--cell",
        &c,
        "--replicates",
        "1",
        "--seed",
        "4",
        "--out",
        &o,
    ];
    // One run: its printed summary, and the folder it names.
    let run = planrun_in(&d, &args);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(
        text.contains("3 of the 3 specimens measured") && text.contains("|e|/sd"),
        "{text}"
    );
    let report = text
        .lines()
        .find_map(|l| l.strip_prefix("report: "))
        .map(PathBuf::from)
        .expect("the printed summary names the report");
    let folder = report.parent().unwrap();
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap())
            .unwrap();
    let m = &v["summary"]["measurement"];
    assert_eq!(m["specimens"], 3, "{m}");
    assert_eq!(m["measured"]["held"], 3, "{m}");
    for q in ["beta", "alpha"] {
        let z = m[q]["z_median"].as_f64().unwrap();
        assert!(z > 0.0 && z < 4.0, "{q}: {m}");
        let interval = &m[q]["z_median_interval"];
        let (lo, hi) = (interval[0].as_f64().unwrap(), interval[1].as_f64().unwrap());
        assert!(lo <= z && z <= hi, "{q}: {m}");
        assert_eq!(m[q]["within"]["of"], 3, "{m}");
    }
    assert!(folder.join("measurements.parquet").is_file());
    let report = std::fs::read_to_string(report).unwrap();
    assert!(
        report.contains("<h2>Measurements</h2>"),
        "the report shows them"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn camera_commands_name_what_is_missing() {
    let d = scratch("camera");
    let (dir, out) = (s(&d), s(&d.join("calib.yaml")));
    let o = planrun(&[
        "camera",
        "calibrate",
        &dir,
        "--board",
        "9x6",
        "--square",
        "20",
        "--out",
        &out,
    ]);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    assert!(stderr(&o).contains("no pairs"), "{}", stderr(&o));
    let o = planrun(&[
        "camera",
        "calibrate",
        &dir,
        "--board",
        "nine",
        "--square",
        "20",
        "--out",
        &out,
    ]);
    assert!(stderr(&o).contains("COLSxROWS"), "{}", stderr(&o));
    let o = planrun(&[
        "camera",
        "grab",
        "--left",
        "/dev/video-planrun-a",
        "--right",
        "/dev/video-planrun-b",
        "--out",
        &dir,
    ]);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/dev/video-planrun-a") && stderr(&o).contains("no such device"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// `planrun camera calibrate` on rendered checkerboard pairs writes a
/// calibration file good enough to measure the same cameras' tape pairs.
#[test]
fn a_calibration_from_rendered_boards_measures_like_the_true_one() {
    let d = scratch("calibrate");
    let (boards, tape) = (d.join("boards"), d.join("tape"));
    render(&boards, &["--boards"]);
    render(&tape, &["--beta", "-40", "--alpha", "15"]);
    let calib = d.join("calib.yaml");
    let o = planrun(&[
        "camera",
        "calibrate",
        &s(&boards),
        "--board",
        "9x6",
        "--square",
        "20",
        "--out",
        &s(&calib),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let rms: f64 = out
        .split("reprojection error ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(rms < 0.3, "{out}");
    let text = std::fs::read_to_string(&calib).unwrap();
    assert!(
        text.starts_with("%YAML:1.0")
            && text.contains("T_supply_cam1")
            && text.contains("!!opencv-matrix"),
        "{text}"
    );
    let o = measure(
        &d,
        &calib,
        &tape.join("0000_left.png"),
        &tape.join("0000_right.png"),
        &["--json"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let (b, a) = (
        v["beta_deg"].as_f64().unwrap(),
        v["alpha_deg"].as_f64().unwrap(),
    );
    assert!((b + 40.0).abs() < 0.5 && (a - 15.0).abs() < 0.5, "{v}");
    std::fs::remove_dir_all(&d).unwrap();
}
