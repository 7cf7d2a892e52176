//! The dry run: what `planrun show` prints of a plan's run.

use super::duration;
use engine::design::{Estimate, Schedule};
use engine::plan::Plan;
use sim::CellFile;
use std::fmt::Write;

pub fn schedule(plan: &Plan, cell: &CellFile, s: &Schedule, e: &Estimate) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "plan {} on cell `{}` ({})",
        plan.name, cell.name, plan.source.file
    );
    let _ = writeln!(
        o,
        "{:>6} {:>6} {:>4} {:>10} {:>10} {:>9} {:>9}",
        "cycle", "point", "rep", "preheat_s", "heating_s", "target_β", "cmd_β"
    );
    for (i, c) in s.cycles().iter().enumerate() {
        let _ = writeln!(
            o,
            "{:>6} {:>6} {:>4} {:>10.3} {:>10.3} {:>9.2} {:>9.2}",
            i, c.point, c.replicate, c.preheat_s, c.heating_s, c.beta_target_deg, c.beta_target_deg
        );
    }
    let _ = writeln!(
        o,
        "{} specimens ({} design points × {} replicates), {:.2} m of tape, estimated cell time {}",
        e.cycles,
        e.points,
        plan.design.replicates,
        e.tape_mm / 1000.0,
        duration(e.cell_time_s)
    );
    o
}
