//! Design expansion, data-driven: every plan in tests/cases/ is expanded and
//! its schedule compared with the reviewed snapshot in tests/snapshots/.
//! `cargo insta review` (or INSTA_UPDATE=always) updates them after a
//! deliberate change.

use engine::design::{Schedule, expand, points};
use engine::plan::parse;
use std::fmt::Write;

fn render(file: &str) -> String {
    let text = std::fs::read_to_string(file).unwrap();
    let plan = parse(file, &text).unwrap();
    let schedule = Schedule::new(&plan, 1);
    let mut out = String::new();
    writeln!(
        out,
        "points {} cycles {}",
        plan.design.points(),
        plan.design.cycles()
    )
    .unwrap();
    writeln!(out, "seq point rep preheat_s heating_s beta_deg").unwrap();
    for (i, c) in schedule.cycles().iter().enumerate() {
        writeln!(
            out,
            "{i} {} {} {} {} {}",
            c.point, c.replicate, c.preheat_s, c.heating_s, c.beta_target_deg
        )
        .unwrap();
    }
    out
}

#[test]
fn schedules_match_their_snapshots() {
    let mut files: Vec<_> = std::fs::read_dir("tests/cases")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    files.sort();
    assert!(files.len() >= 3);
    for f in files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        insta::assert_snapshot!(name, render(&f.display().to_string()));
    }
}

/// Properties every static design keeps, whatever its order.
#[test]
fn expansion_is_complete_balanced_and_reproducible() {
    let file = "tests/cases/factorial_randomised.yaml";
    let plan = parse(file, &std::fs::read_to_string(file).unwrap()).unwrap();
    let pts = points(&plan);
    assert_eq!(pts.len(), 2 * 4 * 2);
    let a = expand(&plan, 1);
    assert_eq!(a.len(), plan.design.cycles());
    // Each point appears exactly `replicates` times, once per replicate index.
    for p in &pts {
        let mut reps: Vec<u32> = a
            .iter()
            .filter(|c| c.point == p.point)
            .map(|c| c.replicate)
            .collect();
        reps.sort();
        assert_eq!(reps, vec![0, 1]);
    }
    // The order's own seed fixes the order, whatever the run's seed.
    assert_eq!(a, expand(&plan, 99));
    // ...and it is really shuffled.
    let sorted = {
        let mut s = a.clone();
        s.sort_by_key(|c| (c.replicate, c.point));
        s
    };
    assert_ne!(a, sorted);
    // Levels from from/to/step are exact decimals, not accumulated sums.
    assert!(pts.iter().any(|p| p.heating_s == 0.3));
}
