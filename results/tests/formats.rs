//! The run folder's formats: folders written before the files had a
//! `format_version` (tests/fixtures/v1) still load and render, keeping their
//! shape when written again; what a run writes now reads back whole; a newer
//! version is refused; the shipped schemas are the generated ones, and the
//! files validate against them (with the test Python, `PLANRUN_PYTHON`).

use engine::cell::Recorder;
use engine::plan::Plan;
use engine::record::CycleRecord;
use results::formats::{self, ChoiceFile, ControlFile, Format, OffsetsFile, SummaryFile};
use results::journal::Line;
use results::{Journal, Manifest, SyncPolicy, report, rundir};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    std::env::current_dir()
        .expect("the working directory")
        .join("..")
}

/// The fixture's run folder whose id ends with `-{name}-s3`.
fn fixture(name: &str) -> PathBuf {
    let dir = Path::new("tests/fixtures/v1");
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with(&format!("-{name}-s3")))
        .unwrap_or_else(|| panic!("no fixture run {name} in {}", dir.display()))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("planrun-formats-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json_of(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `v` with the `format_version` a file of today's format carries.
fn versioned(mut v: Value) -> Value {
    v.as_object_mut()
        .unwrap()
        .insert("format_version".into(), 1.into());
    v
}

#[test]
fn a_v1_adaptive_run_loads_and_renders_its_choice_and_search() {
    let d = report::load(&fixture("fx_adaptive")).unwrap();
    assert_eq!(d.manifest.format_version, 1);
    assert_eq!(d.cycles.len(), 3);
    let c = d.choice.as_ref().expect("the fixture has a choice.json");
    assert_eq!(c.format_version, 1);
    assert_eq!(c.choices.len(), 1);
    assert_eq!(c.choices[0].value, 1.53);
    assert_eq!(c.groups[0].models.len(), 4);
    let notes = c.search.as_ref().expect("an adaptive run's notes");
    assert_eq!(notes[0].message, "budget of 5 specimens reached");
    let html = report::render(&d);
    for shown in [
        "<td>1.530</td><td>1.140 – 2.035</td>",
        "budget of 5 specimens reached",
        "logistic 0.58, threshold_exp 0.39, threshold_hyp 0.03",
        "β against heating_s: target -45°",
        "chosen 1.530",
    ] {
        assert!(html.contains(shown), "the report lacks {shown:?}");
    }
}

#[test]
fn a_v1_offset_table_run_loads_and_renders_its_plots() {
    let d = report::load(&fixture("fx_offsets")).unwrap();
    let off = d.offsets.as_ref().expect("the fixture has an offsets.json");
    assert_eq!(off.format_version, 1);
    assert_eq!(off.table.fulcrums.len(), 2);
    assert_eq!(off.rounds.len(), 2);
    assert_eq!(off.rounds[1].angles[0].1, -41.415178);
    let html = report::render(&d);
    assert!(html.contains("correction curve"));
    assert!(html.contains("after, round 1"));
}

#[test]
fn a_v1_control_night_of_one_specimen_loads_its_null_spread() {
    let run = fixture("fx_nightly");
    let d = report::load(&run).unwrap();
    let c = d.control.as_ref().expect("the fixture has a control.json");
    assert!(c.point.sd_deg.is_nan(), "sd_deg is null in the file");
    assert_eq!(c.point.n, 1);
    assert!(report::render(&d).contains("control: in control"));
}

#[test]
fn a_v1_simulation_summary_loads() {
    let s = SummaryFile::read(&fixture("fx_adaptive-simulate")).unwrap();
    assert_eq!(s.format_version, 1);
    assert_eq!(s.summary.chosen, 2);
    assert_eq!(s.vary[0].key, "process.e50_s");
    assert_eq!(s.summary.meets_tolerance, None);
}

/// Reading a v1 file and writing it again changes nothing but the added
/// `format_version`, so that readers of today's files keep working.
#[test]
fn a_v1_file_read_and_written_again_keeps_its_shape() {
    let typed = |path: &Path| -> Value {
        let dir = path.parent().unwrap();
        match path.file_name().unwrap().to_str().unwrap() {
            rundir::MANIFEST => serde_json::to_value(Manifest::read(path).unwrap()),
            rundir::CHOICE => serde_json::to_value(ChoiceFile::read(dir).unwrap()),
            rundir::OFFSETS => serde_json::to_value(OffsetsFile::read(dir).unwrap()),
            rundir::CONTROL => serde_json::to_value(ControlFile::read(dir).unwrap()),
            rundir::SUMMARY => serde_json::to_value(SummaryFile::read(dir).unwrap()),
            _ => return Value::Null,
        }
        .unwrap()
    };
    let mut checked = 0;
    for run in [
        "fx_adaptive",
        "fx_offsets",
        "fx_nightly",
        "fx_adaptive-simulate",
    ] {
        for entry in std::fs::read_dir(fixture(run)).unwrap() {
            let path = entry.unwrap().path();
            let again = typed(&path);
            if again.is_null() {
                continue;
            }
            assert_eq!(again, versioned(json_of(&path)), "{}", path.display());
            checked += 1;
        }
        let journal = std::fs::read_to_string(fixture(run).join(rundir::JOURNAL));
        for line in journal.iter().flat_map(|j| j.lines()) {
            let again = serde_json::to_value(serde_json::from_str::<Line>(line).unwrap());
            assert_eq!(
                again.unwrap(),
                versioned(serde_json::from_str(line).unwrap())
            );
        }
    }
    assert_eq!(checked, 7);
}

/// Cycles of a heating sweep on a made-up logistic response, to fit.
fn sweep_cycles(template: &CycleRecord) -> Vec<CycleRecord> {
    (0..12)
        .map(|i| {
            let h = 0.2 * (i / 2) as f64 + 0.5;
            let beta = -50.0 / (1.0 + (-(h - 1.2) / 0.25_f64).exp()) + 0.3 * (i % 2) as f64;
            CycleRecord {
                seq: i,
                point: i / 2,
                replicate: i % 2,
                heating_s: h,
                measured_beta_deg: Some(beta),
                beta_error_deg: Some(beta - template.beta_target_deg),
                ..template.clone()
            }
        })
        .collect()
}

fn fixture_plan(run: &Path) -> Plan {
    let m = Manifest::read(&run.join(rundir::MANIFEST)).unwrap();
    engine::plan::parse(&m.plan_file, &m.plan_text).unwrap()
}

/// Writes every file a run folder can hold, as a run does now, into `out`:
/// the fits of a made-up sweep with the fixture's search notes, the
/// fixture's offset table and control point, a summary, a journal of a
/// progress mark and a cycle. Returns the journal's cycle.
fn write_fresh(out: &Path) -> CycleRecord {
    let run = fixture("fx_adaptive");
    let d = report::load(&run).unwrap();
    let cycles = sweep_cycles(&d.cycles[0]);
    let fits = engine::fit::choose(&fixture_plan(&run), &cycles, 1).unwrap();
    assert!(!fits.choices.is_empty(), "the made-up sweep is fitted");
    let notes = d.choice.unwrap().search.unwrap();
    ChoiceFile::write(out, &fits, Some(&notes)).unwrap();
    let off = OffsetsFile::read(&fixture("fx_offsets")).unwrap().unwrap();
    OffsetsFile::write(out, &off.table, &off.rounds).unwrap();
    let night = ControlFile::read(&fixture("fx_nightly")).unwrap().unwrap();
    ControlFile::write(out, &night.point).unwrap();
    let s = SummaryFile::read(&fixture("fx_adaptive-simulate")).unwrap();
    SummaryFile {
        format_version: formats::FORMAT_VERSION,
        ..s
    }
    .write(out)
    .unwrap();

    let mut j = Journal::create(&out.join(rundir::JOURNAL), SyncPolicy::EveryCycle).unwrap();
    let point = engine::design::CyclePoint {
        point: 0,
        replicate: 0,
        preheat_s: 3.0,
        heating_s: 1.5,
        beta_target_deg: -45.0,
        beta_cmd_deg: -45.0,
    };
    j.progress(0, &point, engine::record::Phase::Started)
        .unwrap();
    j.record(&cycles[0]).unwrap();
    j.finish().unwrap();
    cycles[0].clone()
}

/// What a run writes now reads back whole: every field written has its
/// place in the types the report reads (the types ignore fields they do not
/// know, so a field missing from them would otherwise go unnoticed).
#[test]
fn what_a_run_writes_reads_back_whole() {
    let out = scratch("fresh");
    let cycle = write_fresh(&out);
    let written = [
        (
            rundir::CHOICE,
            serde_json::to_value(ChoiceFile::read(&out).unwrap()),
        ),
        (
            rundir::OFFSETS,
            serde_json::to_value(OffsetsFile::read(&out).unwrap()),
        ),
        (
            rundir::CONTROL,
            serde_json::to_value(ControlFile::read(&out).unwrap()),
        ),
        (
            rundir::SUMMARY,
            serde_json::to_value(SummaryFile::read(&out).unwrap()),
        ),
    ];
    for (name, read) in written {
        assert_eq!(read.unwrap(), json_of(&out.join(name)), "{name}");
    }
    let text = std::fs::read_to_string(out.join(rundir::JOURNAL)).unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert!(lines.iter().all(|l| l["format_version"] == 1));
    let back = results::journal::read_all(&out.join(rundir::JOURNAL)).unwrap();
    assert_eq!(back.cycles, vec![cycle]);
    assert_eq!(back.unfinished, vec![]);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_file_of_a_newer_format_version_is_refused_with_what_to_do() {
    let out = scratch("newer");
    let mut v = json_of(&fixture("fx_nightly").join(rundir::CONTROL));
    v["format_version"] = 2.into();
    std::fs::write(out.join(rundir::CONTROL), v.to_string()).unwrap();
    let e = ControlFile::read(&out).unwrap_err().to_string();
    assert!(
        e.contains("control.json") && e.contains("format_version 2") && e.contains("newer planrun"),
        "{e}"
    );
    let journal = std::fs::read_to_string(fixture("fx_nightly").join(rundir::JOURNAL)).unwrap();
    let newer = journal.replacen("{\"progress\"", "{\"format_version\":2,\"progress\"", 1);
    std::fs::write(out.join(rundir::JOURNAL), newer).unwrap();
    let e = results::journal::read_all(&out.join(rundir::JOURNAL))
        .unwrap_err()
        .to_string();
    assert!(e.contains("journal.jsonl: line 1: format_version 2"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_shipped_schemas_are_the_generated_ones() {
    for f in Format::ALL {
        let name = f.name();
        let path = repo().join(format!("schema/{name}.schema.json"));
        let shipped = std::fs::read_to_string(&path).unwrap_or_default();
        let generated = serde_json::to_string_pretty(&formats::schema(f)).unwrap() + "\n";
        assert!(
            shipped == generated,
            "{} is stale: regenerate it with `planrun schema {name} > schema/{name}.schema.json`",
            path.display()
        );
    }
}

/// The fixture's files and freshly written ones against the shipped schemas,
/// with tests/schema_check.py (jsonschema), one document per file: each
/// journal line goes to a file of its own.
#[test]
fn the_files_validate_against_their_schemas() {
    let Ok(python) = std::env::var("PLANRUN_PYTHON") else {
        eprintln!("skipped: PLANRUN_PYTHON is unset (scripts/test.sh sets it)");
        return;
    };
    let out = scratch("validate");
    let fresh = out.join("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    write_fresh(&fresh);
    let runs = [
        "fx_adaptive",
        "fx_offsets",
        "fx_nightly",
        "fx_adaptive-simulate",
    ];
    let mut folders: Vec<PathBuf> = runs.iter().map(|r| fixture(r)).collect();
    folders.push(fresh);
    let mut by_schema: Vec<(Format, Vec<PathBuf>)> = Vec::new();
    for (k, dir) in folders.iter().enumerate() {
        for f in Format::ALL {
            let files: Vec<PathBuf> = if f == Format::Journal {
                let Ok(text) = std::fs::read_to_string(dir.join(rundir::JOURNAL)) else {
                    continue;
                };
                text.lines()
                    .enumerate()
                    .map(|(i, l)| {
                        let p = out.join(format!("run{k}-line{i}.json"));
                        std::fs::write(&p, l).unwrap();
                        p
                    })
                    .collect()
            } else {
                let p = dir.join(format!("{}.json", f.name()));
                if !p.exists() {
                    continue;
                }
                vec![p]
            };
            by_schema.push((f, files));
        }
    }
    let mut checked = 0;
    for (f, files) in by_schema {
        let out = std::process::Command::new(&python)
            .arg(repo().join("tests/schema_check.py"))
            .arg(repo().join(format!("schema/{}.schema.json", f.name())))
            .args(&files)
            .output()
            .expect("the test Python runs");
        let verdicts = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        for v in verdicts.lines() {
            assert!(v.starts_with("ok "), "{v}");
            checked += 1;
        }
    }
    assert!(checked >= 25, "{checked} files checked");
    let _ = std::fs::remove_dir_all(&out);
}
