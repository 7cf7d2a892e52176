//! Taking up an interrupted run from its journal: scrap the specimens that
//! were heated but never measured, rebuild the design's state from the cycles
//! that ended (designs are state machines fed with observations), and, on a
//! deterministic (simulated) cell, replay those cycles so the cell is where
//! the uninterrupted run would have it.

use crate::cell::Cell;
use crate::design::{CyclePoint, DesignState};
use crate::interpreter::run_cycle;
use crate::plan::Plan;
use crate::record::{CycleRecord, CycleStatus, Phase};

/// The record of a specimen whose cycle never ended, if it had been heated.
pub fn scrap(
    seq: u32,
    point: &CyclePoint,
    phase: Phase,
    length_mm: f64,
    l_mm: f64,
    alpha_deg: f64,
) -> Option<CycleRecord> {
    (phase >= Phase::Heating).then(|| CycleRecord {
        status: CycleStatus::Scrap,
        phase,
        reason: Some(format!(
            "the run stopped during this cycle (last phase: {}); the specimen was heated, never measured, and is not heated again",
            phase.as_str()
        )),
        ..CycleRecord::commanded(seq, point, length_mm, l_mm, alpha_deg, 0.0)
    })
}

/// The point a cycle ran.
pub fn point_of(c: &CycleRecord) -> CyclePoint {
    CyclePoint {
        point: c.point,
        replicate: c.replicate,
        preheat_s: c.preheat_s,
        heating_s: c.heating_s,
        beta_target_deg: c.beta_target_deg,
        beta_cmd_deg: c.beta_cmd_deg,
    }
}

/// Feeds the ended cycles (scrap excluded) to a fresh design, checking that
/// it asks for the same points the run ran.
pub fn rebuild(design: &mut dyn DesignState, cycles: &[CycleRecord]) -> Result<(), String> {
    // Retried cycles were never observed: their point was run again.
    for c in cycles
        .iter()
        .filter(|c| c.status != CycleStatus::Scrap && !c.retried)
    {
        match design.next_point() {
            Some(p) if p == point_of(c) => design.observe(c),
            Some(p) => {
                return Err(format!(
                    "cycle {}: the journal ran {:?}, the plan asks for {p:?}",
                    c.seq,
                    point_of(c)
                ));
            }
            None => return Err(format!("cycle {}: the plan has no more points", c.seq)),
        }
    }
    Ok(())
}

/// Runs the ended cycles again on a deterministic cell, discarding them, and
/// checks they come out as the journal has them: then the cell continues
/// exactly as the uninterrupted run would have.
pub fn replay(plan: &Plan, cycles: &[CycleRecord], cell: &mut dyn Cell) -> Result<(), String> {
    let mut sink: Vec<CycleRecord> = Vec::new();
    for c in cycles.iter().filter(|c| c.status != CycleStatus::Scrap) {
        let again =
            run_cycle(plan, c.seq, &point_of(c), cell, &mut sink).map_err(|e| e.to_string())?;
        if again.measured_beta_deg != c.measured_beta_deg || again.status != c.status {
            return Err(format!(
                "cycle {}: the cell gives β {:?} ({}), the journal has {:?} ({}): the cell file or the program changed",
                c.seq,
                again.measured_beta_deg,
                again.status.as_str(),
                c.measured_beta_deg,
                c.status.as_str()
            ));
        }
    }
    Ok(())
}
