//! End-to-end tests of `planrun schema`: the shipped JSON Schemas are the
//! generated ones, and an editor validating with them agrees with `planrun validate`.

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{planrun, python_or_skip, repo};

#[test]
fn the_shipped_json_schemas_are_the_generated_ones() {
    let kinds = [
        "plan", "cell", "geometry", "manifest", "journal", "choice", "offsets", "control",
        "summary",
    ];
    for kind in kinds {
        let out = planrun(&repo(), &["schema", kind]);
        assert!(out.status.success());
        let shipped =
            std::fs::read_to_string(repo().join(format!("schema/{kind}.schema.json"))).unwrap();
        assert_eq!(
            String::from_utf8_lossy(&out.stdout),
            shipped,
            "schema/{kind}.schema.json is stale: regenerate it with `planrun schema {kind} > schema/{kind}.schema.json`"
        );
    }
}

/// An editor validating with the JSON Schema and `planrun validate` agree:
/// the example plans pass both, every plan in tests/bad_plans fails both.
#[test]
fn the_json_schema_rejects_what_validate_rejects() {
    let Some(python) = python_or_skip("the_json_schema_rejects_what_validate_rejects") else {
        return;
    };
    let mut good: Vec<PathBuf> = ["plans", "engine/tests/cases"]
        .iter()
        .flat_map(|d| std::fs::read_dir(repo().join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    good.push(repo().join("benches/factorial_100k.yaml"));
    let bad: Vec<PathBuf> = std::fs::read_dir(repo().join("tests/bad_plans"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(good.len() >= 6 && bad.len() >= 15);

    let out = Command::new(python)
        .arg(repo().join("tests/schema_check.py"))
        .arg(repo().join("schema/plan.schema.json"))
        .args(good.iter().chain(&bad))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "schema check failed (the test command installs jsonschema, pyyaml):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let verdicts = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut disagreements = Vec::new();
    for (files, want_ok) in [(&good, true), (&bad, false)] {
        for f in files {
            let schema_ok = verdicts.lines().any(|l| l == format!("ok {}", f.display()));
            let validate_ok = planrun(&repo(), &["validate", f.to_str().unwrap()])
                .status
                .success();
            if schema_ok != want_ok || validate_ok != want_ok {
                disagreements.push(format!(
                    "{}: schema ok {schema_ok}, validate ok {validate_ok}",
                    f.display()
                ));
            }
        }
    }
    assert!(
        disagreements.is_empty(),
        "\n{}\n{verdicts}",
        disagreements.join("\n")
    );
}
