//! Every shipped file tested as a user would use it. The plans in plans/ and
//! the geometry-files in plans/geometry/ are listed when the test runs, so a
//! new file is covered without a new test: each plan is validated, its
//! `show` is snapshot-tested (tests/snapshots/, one per file) and it runs on
//! the simulated cell (a long one as a shortened copy); each geometry-file's
//! program is snapshot-tested and bent. Beside them, the regressions of
//! `show` on the nightly control and the offset tables, and a check that
//! every subcommand has an end-to-end test.

use serde_json::Value;
use std::path::{Path, PathBuf};

mod common;
use common::{copy_plans, journal_cycles, manifest, planrun, repo, subcommands, write_params};

fn scratch(name: &str) -> PathBuf {
    common::scratch_for("shipped", name)
}

/// The YAML files of the repository's `folder`, sorted.
fn shipped(folder: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(repo().join(folder))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "yaml"))
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A folder as a user's checkout has it after commissioning: a copy of
/// plans/ and a parameter-file (the nightly control and the offset table
/// that takes its heating times from it need one).
fn workshop(name: &str) -> PathBuf {
    let dir = scratch(name);
    copy_plans(&dir);
    write_params(&dir);
    dir
}

fn text(out: &std::process::Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn yaml(path: &Path) -> serde_yaml::Value {
    serde_yaml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The numbers written in `text` (`-70`, `-70.00°`, `[-70, 60]`, `-70..60`).
fn numbers(text: &str) -> Vec<f64> {
    tokens(text).into_iter().map(|(v, _)| v).collect()
}

/// The numbers of `text` that read as angles: signed, with decimals, or
/// with a degree sign (not the cycle numbers and counts around them).
fn angles(text: &str) -> Vec<f64> {
    tokens(text)
        .into_iter()
        .filter(|(_, t)| t.starts_with(['-', '+']) || t.contains('.') || t.ends_with('°'))
        .map(|(v, _)| v)
        .collect()
}

/// Each number of `text` with the token it was read from (a trailing `°`
/// kept).
fn tokens(text: &str) -> Vec<(f64, String)> {
    text.replace("..", " ")
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+' || c == '°'))
        .flat_map(|t| t.split_inclusive('°'))
        .filter_map(|t| {
            let n = t.trim_end_matches('°').trim_end_matches('.');
            n.parse().ok().map(|v| (v, t.to_string()))
        })
        .collect()
}

/// Whether `show` prints `value` (a fraction also as a percentage).
fn prints(show: &str, value: f64) -> bool {
    numbers(show)
        .iter()
        .any(|p| (p - value).abs() < 1e-9 || (p - 100.0 * value).abs() < 1e-6)
}

/// What an adaptive plan's `show` must say beyond its range and budget: its
/// stopping rule (the values of `stop:`). The problems found, if any.
fn adaptive_show_problems(name: &str, plan: &serde_yaml::Value, show: &str) -> Vec<String> {
    let Some(stop) = plan["design"]["adaptive"]["stop"].as_mapping() else {
        return Vec::new();
    };
    stop.iter()
        .filter(|(_, v)| v.as_f64().is_some_and(|v| !prints(show, v)))
        .map(|(k, v)| {
            format!(
                "{name}: show does not print the stopping rule's {} {}",
                k.as_str().unwrap_or("?"),
                v.as_f64().unwrap()
            )
        })
        .collect()
}

/// The lines of `show` that give a cycle a target and a commanded β of
/// zero: what `show` printed for every offset-table cycle before the design
/// was built in one place (no shipped offset table has a fulcrum at 0°).
fn zero_target_lines(show: &str) -> Vec<&str> {
    show.lines()
        .filter(|l| {
            l.split(|c: char| c.is_whitespace() || c == '°')
                .filter(|t| matches!(*t, "0.00" | "-0.00" | "+0.00"))
                .count()
                >= 2
        })
        .collect()
}

/// What an offset-table plan's `show` must say: each fulcrum's target (for
/// a placed table, its range's ends), no cycle targeted at 0°, and the
/// validation rounds' tolerance. The problems found, if any.
fn offset_table_show_problems(name: &str, plan: &serde_yaml::Value, show: &str) -> Vec<String> {
    let o = &plan["design"]["offset_table"];
    let fulcrums: Vec<f64> = match o["fulcrums_deg"].as_sequence() {
        Some(f) => f.iter().map(|v| v.as_f64().unwrap()).collect(),
        None => o["fulcrums"]["range_deg"]
            .as_sequence()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect(),
    };
    let printed = angles(show);
    let mut problems: Vec<String> = fulcrums
        .iter()
        .filter(|a| !printed.iter().any(|p| (p - *a).abs() < 1e-9))
        .map(|a| format!("{name}: show does not print the fulcrum β {a}°"))
        .collect();
    if let Some(t) = o["validation"]["tolerance_deg"].as_f64()
        && !prints(show, t)
    {
        problems.push(format!(
            "{name}: show does not print the validation rounds' tolerance {t}°"
        ));
    }
    let zeros = zero_target_lines(show);
    if !zeros.is_empty() {
        problems.push(format!(
            "{name}: show prints target and commanded β 0.00: {:?}",
            &zeros[..zeros.len().min(3)]
        ));
    }
    problems
}

/// What a nightly control's `show` must say: its control specimens' angles
/// and the recalibration plans a drift signal starts. The problems found.
fn control_show_problems(name: &str, plan: &serde_yaml::Value, show: &str) -> Vec<String> {
    let c = &plan["design"]["control"];
    let printed = angles(show);
    let betas = c["beta_deg"].as_sequence().unwrap();
    let plans = c["recalibrate"].as_sequence().unwrap();
    betas
        .iter()
        .map(|b| b.as_f64().unwrap())
        .filter(|b| !printed.contains(b))
        .map(|b| format!("{name}: show prints no control specimen at {b}°"))
        .chain(
            plans
                .iter()
                .map(|p| p.as_str().unwrap())
                .filter(|p| !show.contains(p))
                .map(|p| format!("{name}: show does not name the recalibration {p}")),
        )
        .collect()
}

/// `planrun validate` and `planrun show` of every shipped plan: both exit 0;
/// `show`'s text is as in tests/snapshots/<plan>.snap. A plan's snapshot is
/// only compared once its `show` has said what the run will do (no panic;
/// an offset table's targets are its fulcrums; an adaptive search's stopping
/// rule; the nightly control's specimens and the plans a drift starts).
#[test]
fn every_shipped_plan_validates_and_shows_what_it_will_do() {
    let dir = workshop("show");
    let names = shipped("plans");
    assert!(names.len() >= 9, "{names:?}");
    let mut problems = Vec::new();
    for name in &names {
        let file = format!("plans/{name}");
        let valid = planrun(&dir, &["validate", &file]);
        if !valid.status.success() {
            problems.push(format!("{name}: validate: {}", text(&valid).1));
            continue;
        }
        let shown = planrun(&dir, &["show", &file]);
        let (out, err) = text(&shown);
        if !shown.status.success() || err.contains("panicked") {
            problems.push(format!(
                "{name}: show exited {:?}: {err}",
                shown.status.code()
            ));
            continue;
        }
        let plan = yaml(&dir.join(&file));
        let d = &plan["design"];
        let p = if d.get("offset_table").is_some() {
            offset_table_show_problems(name, &plan, &out)
        } else if d.get("control").is_some() {
            control_show_problems(name, &plan, &out)
        } else {
            adaptive_show_problems(name, &plan, &out)
        };
        if !p.is_empty() {
            problems.extend(p);
            continue;
        }
        let snapshot = name.trim_end_matches(".yaml").to_string();
        let compared = std::panic::catch_unwind(|| {
            let mut s = insta::Settings::clone_current();
            s.set_prepend_module_to_snapshot(false);
            s.set_description(format!("planrun show {file}"));
            s.set_omit_expression(true);
            s.bind(|| insta::assert_snapshot!(snapshot.as_str(), out));
        });
        if compared.is_err() {
            problems.push(format!(
                "{name}: show differs from tests/snapshots/{snapshot}.snap (review with `cargo insta review`)"
            ));
        }
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A shipped plan made shorter where it is long (the offset tables: fewer
/// replicates and validation rounds, a smaller budget), in YAML.
fn shortened(plan: &serde_yaml::Value) -> Option<String> {
    let o = plan["design"].get("offset_table")?;
    let mut p = plan.clone();
    let s = &mut p["design"]["offset_table"];
    s["replicates"] = 2.into();
    s["validation"]["rounds"] = 1.into();
    s["validation"]["replicates"] = 1.into();
    if o["fulcrums"].get("budget").is_some() {
        s["fulcrums"]["budget"] = 40.into();
    }
    Some(serde_yaml::to_string(&p).unwrap())
}

/// What a completed run of `plan` must have left in `dir`: every cycle in
/// its journal and manifest, its report, and the choice, offset table or
/// control chart the plan asks for (written where it says).
fn run_problems(name: &str, plan: &serde_yaml::Value, dir: &Path, j: &Value) -> Vec<String> {
    let mut problems = Vec::new();
    let run = dir.join(j["run_dir"].as_str().unwrap());
    let run_id = j["run_id"].as_str().unwrap();
    let cycles = journal_cycles(&run).len();
    let m = manifest(&run);
    if cycles == 0 || m["cycles"].as_u64() != Some(cycles as u64) || m["status"] != "completed" {
        problems.push(format!(
            "{name}: {cycles} cycles in the journal, manifest {} ({})",
            m["cycles"], m["status"]
        ));
    }
    let mut wanted: Vec<(&str, Option<&str>)> = vec![("report.html", None)];
    if let Some(c) = plan.get("choose") {
        wanted.push(("choice.json", c["write"].as_str()));
    }
    if let Some(o) = plan["design"].get("offset_table") {
        wanted.push(("offsets.json", o["write"].as_str()));
    }
    if plan["design"].get("control").is_some() {
        wanted.push(("control.json", None));
    }
    for (file, written) in wanted {
        if !run.join(file).is_file() {
            problems.push(format!("{name}: the run wrote no {file}"));
        }
        if let Some(w) = written {
            let t = std::fs::read_to_string(dir.join(w)).unwrap_or_default();
            if !t.contains(run_id) {
                problems.push(format!("{name}: {w} does not name run {run_id}"));
            }
        }
    }
    problems
}

/// Every shipped plan runs to completion on the simulated cell (a long one
/// as a shortened copy) in a checkout with a parameter-file, and leaves
/// what it promises.
#[test]
fn every_shipped_plan_runs_on_the_simulated_cell() {
    let mut problems = Vec::new();
    for name in shipped("plans") {
        let dir = workshop(&format!("run-{}", name.trim_end_matches(".yaml")));
        let file = format!("plans/{name}");
        let plan = yaml(&dir.join(&file));
        if let Some(short) = shortened(&plan) {
            std::fs::write(dir.join(&file), short).unwrap();
        }
        let out = planrun(&dir, &[&file, "--seed", "1", "--json"]);
        let (stdout, err) = text(&out);
        let Ok(j) = serde_json::from_str::<Value>(&stdout) else {
            problems.push(format!("{name}: exited {:?}: {err}", out.status.code()));
            continue;
        };
        if !out.status.success() || j["status"] != "completed" {
            problems.push(format!(
                "{name}: exited {:?}, {}: {err}",
                out.status.code(),
                j["status"]
            ));
            continue;
        }
        problems.extend(run_problems(&name, &plan, &dir, &j));
        std::fs::remove_dir_all(&dir).unwrap();
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// Every shipped geometry-file: its program (`bend --dry-run`) is as in
/// tests/snapshots/geometry-<file>.snap, and it is bent, one cycle a bend.
#[test]
fn every_shipped_geometry_file_shows_its_program_and_bends() {
    let dir = workshop("bend");
    let names = shipped("plans/geometry");
    assert!(names.len() >= 2, "{names:?}");
    let mut problems = Vec::new();
    for name in &names {
        let file = format!("plans/geometry/{name}");
        let dry = planrun(&dir, &["bend", &file, "--dry-run"]);
        let (out, err) = text(&dry);
        if !dry.status.success() {
            problems.push(format!("{name}: bend --dry-run: {err}"));
            continue;
        }
        let snapshot = format!("geometry-{}", name.trim_end_matches(".yaml"));
        let compared = std::panic::catch_unwind(|| {
            let mut s = insta::Settings::clone_current();
            s.set_prepend_module_to_snapshot(false);
            s.set_description(format!("planrun bend {file} --dry-run"));
            s.set_omit_expression(true);
            s.bind(|| insta::assert_snapshot!(snapshot.as_str(), out));
        });
        if compared.is_err() {
            problems.push(format!(
                "{name}: the program differs from tests/snapshots/{snapshot}.snap"
            ));
        }
        let bends = yaml(&dir.join(&file))["bends"].as_sequence().unwrap().len();
        let out = planrun(&dir, &["bend", &file, "--seed", "1", "--json"]);
        let (stdout, err) = text(&out);
        match serde_json::from_str::<Value>(&stdout) {
            Ok(j) if out.status.success() && j["status"] == "completed" => {
                let cycles = journal_cycles(&dir.join(j["run_dir"].as_str().unwrap()));
                if cycles.len() != bends || cycles.iter().any(|c| !c["beta_error_deg"].is_number())
                {
                    problems.push(format!(
                        "{name}: {} bends measured of {bends}",
                        cycles.len()
                    ));
                }
            }
            _ => problems.push(format!(
                "{name}: bend exited {:?}: {err}",
                out.status.code()
            )),
        }
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 16: `show plans/nightly.yaml` panicked ("validated plan fixes
/// every factor it does not vary"). It prints the night's control
/// specimens (its angles) and the plans a drift signal starts.
#[test]
fn show_prints_the_nightly_controls_specimens_and_its_recalibration_plans() {
    let dir = workshop("show-nightly");
    let out = planrun(&dir, &["show", "plans/nightly.yaml"]);
    let (text, err) = text(&out);
    assert!(
        out.status.success() && !err.contains("panicked"),
        "exit {:?}: {err}",
        out.status.code()
    );
    let problems = control_show_problems(
        "nightly.yaml",
        &yaml(&dir.join("plans/nightly.yaml")),
        &text,
    );
    assert!(problems.is_empty(), "{problems:?}\n{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 16: `show plans/offset_table_nightly.yaml` panicked like the
/// nightly control. It prints the fulcrums it bends.
#[test]
fn show_prints_the_nightly_offset_tables_fulcrums() {
    let dir = workshop("show-offsets-nightly");
    let file = "plans/offset_table_nightly.yaml";
    let out = planrun(&dir, &["show", file]);
    let (text, err) = text(&out);
    assert!(
        out.status.success() && !err.contains("panicked"),
        "exit {:?}: {err}",
        out.status.code()
    );
    let problems = offset_table_show_problems(file, &yaml(&dir.join(file)), &text);
    assert!(problems.is_empty(), "{problems:?}\n{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 16: `show plans/offset_table.yaml` printed target β 0.00 and
/// commanded β 0.00 for every cycle. The first round bends each fulcrum as
/// commanded: its targets are the plan's fulcrum angles.
#[test]
fn show_prints_the_offset_tables_fulcrum_targets_not_zero() {
    let dir = workshop("show-offsets");
    let file = "plans/offset_table.yaml";
    let out = planrun(&dir, &["show", file]);
    let (text, err) = text(&out);
    assert!(out.status.success(), "exit {:?}: {err}", out.status.code());
    let problems = offset_table_show_problems(file, &yaml(&dir.join(file)), &text);
    assert!(problems.is_empty(), "{problems:?}\n{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every subcommand (and sub-subcommand) is run by some end-to-end test in
/// tests/: its words appear quoted in one test file. A new command without
/// a test fails here.
#[test]
fn every_subcommand_has_an_end_to_end_test() {
    let commands = subcommands(&[]);
    assert!(commands.len() >= 18, "{commands:?}");
    let files: Vec<String> = std::fs::read_dir(repo().join("tests"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    let untested: Vec<String> = commands
        .iter()
        .filter(|words| {
            !files.iter().any(|f| {
                words
                    .iter()
                    .all(|w| f.contains(&format!("\"{w}\"")) || f.contains(&format!("\"{w} ")))
            })
        })
        .map(|w| w.join(" "))
        .collect();
    assert!(
        untested.is_empty(),
        "no end-to-end test runs `planrun {}`",
        untested.join("`, `planrun ")
    );
}
