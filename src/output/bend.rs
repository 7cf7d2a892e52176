//! The production program (`planrun bend --dry-run`) and a bend run's
//! bends against their targets.

use super::num;
use engine::interpreter::RunSummary;
use engine::record::CycleRecord;
use results::RunDir;
use std::fmt::Write;

/// The commanded program of `planrun bend --dry-run`.
pub fn program(
    g: &engine::geometry::Geometry,
    p: &engine::geometry::Program,
    params: &std::path::Path,
    offsets: Option<&std::path::Path>,
) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "preform {} ({}), material {}",
        g.name, g.file, g.material
    );
    let _ = writeln!(
        o,
        "heating times from {}; offsets from {}",
        params.display(),
        offsets
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "none (β commanded as targeted)".into())
    );
    let _ = writeln!(
        o,
        "{:>5} {:>8} {:>8} {:>9} {:>9} {:>10} {:>10}",
        "bend", "l_mm", "α", "target_β", "cmd_β", "preheat_s", "heating_s"
    );
    for s in &p.steps {
        let _ = writeln!(
            o,
            "{:>5} {:>8.1} {:>8.2} {:>9.2} {:>9.2} {:>10.3} {:>10.3}",
            s.index,
            s.l_mm,
            s.alpha_deg,
            s.beta_target_deg,
            s.beta_cmd_deg,
            s.preheat_s,
            s.heating_s
        );
    }
    let _ = writeln!(
        o,
        "then feed {:.1} mm and cut: {:.1} mm of tape",
        p.tail_mm, p.length_mm
    );
    o
}

/// The end of `planrun bend`: every bend's result.
pub fn bends(dir: &RunDir, s: &RunSummary, cycles: &[CycleRecord]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "preform {} ({})", dir.id, s.status.as_str());
    let _ = writeln!(
        o,
        "{:>5} {:>9} {:>9} {:>10} {:>8} {:>10}",
        "bend", "target_β", "cmd_β", "measured_β", "error", "status"
    );
    for c in cycles {
        let _ = writeln!(
            o,
            "{:>5} {:>9.2} {:>9.2} {:>10} {:>8} {:>10}",
            c.seq,
            c.beta_target_deg,
            c.beta_cmd_deg,
            num(
                c.measured_beta_deg.unwrap_or(f64::NAN),
                c.measured_beta_deg.is_some()
            ),
            num(
                c.beta_error_deg.unwrap_or(f64::NAN),
                c.beta_error_deg.is_some()
            ),
            c.status.as_str()
        );
    }
    let errs: Vec<f64> = cycles.iter().filter_map(|c| c.beta_error_deg).collect();
    if !errs.is_empty() {
        let _ = writeln!(
            o,
            "mean |error| {:.2}°, max {:.2}°",
            errs.iter().map(|e| e.abs()).sum::<f64>() / errs.len() as f64,
            errs.iter().map(|e| e.abs()).fold(0.0, f64::max)
        );
    }
    let _ = writeln!(o, "results: {}", dir.path.display());
    o
}
