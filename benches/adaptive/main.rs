//! Benchmark of the heating-time searches: each design (the fine grid over
//! 0–2.5 s at 0.1 s, the grid at 0.5 s, and the adaptive strategies) is run
//! with `planrun simulate` over 200 replicates whose process parameters are
//! drawn from e50_s 2.3..3.3, springback_sat 0.02..0.08 and scatter_deg
//! 0.3..1.0, for two objectives at preheat 3.0 s and target -45°: the
//! compromise (1 per degree, 0.5 per second) and the fastest heating time
//! whose expected |deviation| stays within 3°. It prints, per design,
//! median and 90th-percentile specimens, regret and |chosen − optimum|,
//! how often the choice truly meets the tolerance ("meets"), and how often
//! the choices that claimed the asked confidence (0.9) truly did ("held").
//!
//! After the table it prints the information bound of those objectives on
//! the same kind of cells (bound.rs): how well the fine grid, the coarse grid
//! and a 9-specimen oracle design can know the decision at all.
//!
//! Run with `cargo bench --bench adaptive` (release build; a few minutes on
//! 2 cores). `PLANRUN_BENCH_REPLICATES` changes the 200; `-- --bound` prints
//! only the bound. `-- --calibrated` first learns each tolerance design's
//! calibration (`choose.calibration`) from 1,000 other cells
//! (`PLANRUN_BENCH_LEARN` changes it; seeds from 100,000 on), then judges
//! the calibrated plan on the usual cells.

mod bound;

use bound::Decision;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

const COMPROMISE: &str = "{compromise: {per_deg: 1.0, per_s: 0.5}}";
const WITHIN: &str = "{fastest_within: {tolerance_deg: 3.0}}";

fn plan(name: &str, design: &str, objective: &str) -> String {
    format!(
        "version: 1\nname: {name}\ncell: sim\nmaterial: TC960\n\
         specimen: {{length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}}\n\
         fixed: {{preheat_s: 3.0}}\n\
         design:\n{design}\
         on_fault: abort\n\
         choose:\n  parameter: heating_s\n  objective: {objective}\n"
    )
}

/// The two objectives as the information bound knows them.
fn objectives() -> [(&'static str, Decision); 2] {
    [
        (
            "compromise 1/deg + 0.5/s",
            Decision::Compromise {
                per_deg: 1.0,
                per_s: 0.5,
            },
        ),
        (
            "fastest within 3 deg",
            Decision::Within { tolerance_deg: 3.0 },
        ),
    ]
}

/// The replicates per design: `PLANRUN_BENCH_REPLICATES`, else 200.
fn replicates() -> u32 {
    std::env::var("PLANRUN_BENCH_REPLICATES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

/// The simulation's seed: `PLANRUN_BENCH_SEED`, else 1000. Another seed
/// gives the bench's run-to-run spread.
fn seed() -> String {
    std::env::var("PLANRUN_BENCH_SEED").unwrap_or_else(|_| "1000".into())
}

fn grid(step: f64, reps: u32) -> String {
    format!(
        "  sweep: {{heating_s: {{from: 0.0, to: 2.5, step: {step}}}}}\n  replicates: {reps}\n  order: {{randomise: true}}\n"
    )
}

fn adaptive(strategy: &str, budget: u32, stop: &str) -> String {
    format!(
        "  adaptive:\n    heating_s: {{from: 0.0, to: 2.5}}\n    strategy: {strategy}\n    budget: {budget}\n{stop}"
    )
}

/// The designs compared for one objective, with the names the table shows.
fn designs_for(objective: &str) -> Vec<(&'static str, String)> {
    let stop = "    stop: {resolution_s: 0.1, confidence: 0.9}\n";
    let free = if objective == WITHIN {
        "bisection"
    } else {
        "golden"
    };
    vec![
        ("grid 0.1 s (26)", grid(0.1, 1)),
        ("grid 0.5 s (6)", grid(0.5, 1)),
        ("grid 0.5 s x2 (12)", grid(0.5, 2)),
        ("model, budget 9", adaptive("model", 9, "")),
        ("model, 9, stop 0.1 s", adaptive("model", 9, stop)),
        ("model, budget 6", adaptive("model", 6, "")),
        // Larger budgets: how many specimens the search needs to match
        // the 12- and 26-specimen grids.
        ("model, budget 13", adaptive("model", 13, "")),
        ("model, budget 20", adaptive("model", 20, "")),
        (
            if free == "golden" {
                "golden, budget 9"
            } else {
                "bisection, budget 9"
            },
            adaptive(free, 9, ""),
        ),
    ]
}

fn main() {
    let objectives = objectives();
    if std::env::args().any(|a| a == "--bound") {
        bound::print(200, &objectives);
        return;
    }
    let replicates = replicates();
    let calibrated = std::env::args().any(|a| a == "--calibrated");
    let dir = std::env::temp_dir().join(format!("planrun-bench-adaptive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (oname, objective) in [
        ("compromise 1/deg + 0.5/s", COMPROMISE),
        ("fastest within 3 deg", WITHIN),
    ] {
        print_header(oname, replicates);
        for (i, (name, design)) in designs_for(objective).into_iter().enumerate() {
            let path = dir.join(format!("d{i}.yaml"));
            let text = plan(&format!("bench{i}"), &design, objective);
            std::fs::write(&path, &text).unwrap();
            // The compromise's choice does not depend on its calibration.
            if calibrated && objective == WITHIN {
                // Learned on other cells than the ones it is judged on.
                let learned = simulate(&path, &dir, learn_replicates(), "100000", name);
                std::fs::write(&path, text + &calibration_block(&learned)).unwrap();
            }
            let v = simulate(&path, &dir, replicates, &seed(), name);
            print_row(name, &v);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    bound::print(200, &objectives);
}

/// The objective's line and the table's column heads.
fn print_header(oname: &str, replicates: u32) {
    println!(
        "\nobjective: {oname}; {replicates} replicates; e50_s 2.3..3.3, springback_sat 0.02..0.08, scatter_deg 0.3..1.0"
    );
    println!(
        "{:<22} {:>9} {:>9} {:>11} {:>11} {:>10} {:>10} {:>8} {:>8} {:>7}",
        "design",
        "spec med",
        "spec p90",
        "regret med",
        "regret p90",
        "|err| med",
        "|err| p90",
        "meets",
        "held",
        "wall s"
    );
}

/// The cells a calibration is learned from: `PLANRUN_BENCH_LEARN`, else
/// 1,000.
fn learn_replicates() -> u32 {
    std::env::var("PLANRUN_BENCH_LEARN")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

/// The `calibration:` block a simulation learned, under `choose:`.
fn calibration_block(v: &Value) -> String {
    let dir = Path::new(v["simulation_dir"].as_str().unwrap());
    std::fs::read_to_string(dir.join("calibration.yaml"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("  {l}\n"))
        .collect()
}

/// `planrun simulate --json` of the plan at `path` over the varied
/// processes; its report as JSON.
fn simulate(path: &Path, dir: &Path, replicates: u32, seed: &str, name: &str) -> Value {
    let exe = env!("CARGO_BIN_EXE_planrun");
    let out = Command::new(exe)
        .arg("simulate")
        .arg(path)
        .args(["--replicates", &replicates.to_string()])
        .args(["--seed", seed])
        .args(["--vary", "e50_s=2.3..3.3"])
        .args(["--vary", "springback_sat=0.02..0.08"])
        .args(["--vary", "scatter_deg=0.3..1.0"])
        .arg("--out")
        .arg(dir.join("runs"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// One design's row of the table.
fn print_row(name: &str, v: &Value) {
    let s = &v["summary"];
    let f = |k: &str, q: &str| s[k][q].as_f64().unwrap_or(f64::NAN);
    let pct = |k: &str| {
        s[k].as_f64()
            .map(|m| format!("{:.1}%", 100.0 * m))
            .unwrap_or_else(|| "-".into())
    };
    println!(
        "{:<22} {:>9.1} {:>9.1} {:>11.4} {:>11.4} {:>10.3} {:>10.3} {:>8} {:>8} {:>7.1}",
        name,
        f("specimens", "median"),
        f("specimens", "p90"),
        f("regret", "median"),
        f("regret", "p90"),
        f("abs_error_s", "median"),
        f("abs_error_s", "p90"),
        pct("meets_tolerance"),
        pct("meets_when_confident"),
        v["wall_time_s"].as_f64().unwrap_or(f64::NAN)
    );
}
