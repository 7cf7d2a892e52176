//! A bend run's preform, planned and as measured: the planned one from the
//! geometry-file it ran, the measured one from each bend's measured l, α, β
//! (the planned values where a bend was not measured); how far apart they
//! are, how far each bend's error moved the preform's end, and how many
//! millimetres the end moves per degree of β at each bend. The report draws
//! them; `planrun bend` writes the measured one as STEP.

use cad::{Preform, Tape};
use engine::kinematics::Bend;
use engine::record::CycleRecord;
use nalgebra::{Point3, Vector3};
use serde::Deserialize;

/// Each bend of a bend run.
#[derive(Debug, Clone)]
pub struct BendFigures {
    pub planned: Bend,
    /// None when the bend was not measured (its planned values are used).
    pub measured: Option<Bend>,
    /// Measured − target β.
    pub beta_error_deg: Option<f64>,
    /// How far this bend's measured l, α, β alone moved the preform's end.
    pub end_moved_mm: f64,
    /// How far the end moves per degree of β at this bend.
    pub mm_per_deg: f64,
}

/// A bend run's preforms.
#[derive(Debug, Clone)]
pub struct BendRun {
    pub planned: Preform,
    pub measured: Preform,
    pub bends: Vec<BendFigures>,
    /// The largest distance between the measured and the planned preform,
    /// and the segment (0-based) where it is.
    pub distance_mm: f64,
    pub distance_at: usize,
    /// How far the measured preform's end is from the planned one's.
    pub end_error_mm: f64,
    pub thickness_mm: f64,
}

/// The part of a cell file that names its tape.
#[derive(Deserialize, Default)]
struct CellTape {
    #[serde(default)]
    tape: Tape,
}

/// A bend run's preforms, when `plan_text` is a geometry-file (a bend run)
/// and its preform can be built; `cell_text` gives the tape (the default
/// tape when it names none).
pub fn of_bend_run(
    plan_file: &str,
    plan_text: &str,
    cell_text: &str,
    cycles: &[CycleRecord],
) -> Option<BendRun> {
    let g = engine::geometry::parse(plan_file, plan_text).ok()?;
    let tape = engine::yaml::from_str::<CellTape>(cell_text)
        .unwrap_or_default()
        .tape;
    let planned: Vec<Bend> = g.bends.iter().map(|b| b.bend()).collect();
    // The last record of each bend (a retried one is run again).
    let mut measured_of: Vec<Option<&CycleRecord>> = vec![None; planned.len()];
    for c in cycles {
        if let Some(slot) = measured_of.get_mut(c.point as usize) {
            *slot = Some(c);
        }
    }
    let measured: Vec<Option<Bend>> = measured_of
        .iter()
        .map(|c| {
            let c = (*c)?;
            Some(Bend {
                l_mm: c.measured_l_mm?,
                alpha_deg: c.measured_alpha_deg?,
                beta_deg: c.measured_beta_deg?,
            })
        })
        .collect();
    let as_built: Vec<Bend> = planned
        .iter()
        .zip(&measured)
        .map(|(p, m)| m.unwrap_or(*p))
        .collect();
    let w = tape.width_mm;
    let planned_p = Preform::from_bends(plan_file, &planned, g.tail_mm, w).ok()?;
    let measured_p = Preform::from_bends(plan_file, &as_built, g.tail_mm, w).ok()?;
    let planned_end = planned_p.end();
    let mut bends = Vec::with_capacity(planned.len());
    for (k, p) in planned.iter().enumerate() {
        let mut one = planned.clone();
        one[k] = as_built[k];
        let end_moved_mm = Preform::from_bends(plan_file, &one, g.tail_mm, w)
            .map(|q| (q.end() - planned_end).norm())
            .unwrap_or(f64::NAN);
        // The end turns about bending line k: per degree, its distance
        // from the line times π/180.
        let f = planned_p.frames[k];
        let c = f * Point3::new(p.l_mm, 0.0, 0.0);
        let d: Vector3<f64> = f * p.line_direction().into_inner();
        let r = planned_end - c;
        let mm_per_deg = (r - d * r.dot(&d)).norm() * std::f64::consts::PI / 180.0;
        bends.push(BendFigures {
            planned: *p,
            measured: measured[k],
            beta_error_deg: measured_of[k].and_then(|c| c.beta_error_deg),
            end_moved_mm,
            mm_per_deg,
        });
    }
    let (distance_mm, distance_at) = measured_p.distance(&planned_p.facets);
    let end_error_mm = (measured_p.end() - planned_end).norm();
    Some(BendRun {
        planned: planned_p,
        measured: measured_p,
        bends,
        distance_mm,
        distance_at,
        end_error_mm,
        thickness_mm: tape.thickness_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GEOMETRY: &str = "version: 1\nname: g\nmaterial: TC960\ntail_mm: 40\nbends:\n  - {l_mm: 60, beta_deg: -45}\n  - {l_mm: 40, beta_deg: 45}\n";

    fn record(point: u32, beta_target: f64, beta: f64) -> CycleRecord {
        let p = engine::record::CyclePoint {
            point,
            replicate: 0,
            preheat_s: 3.0,
            heating_s: 1.0,
            beta_target_deg: beta_target,
            beta_cmd_deg: beta_target,
        };
        let l = if point == 0 { 60.0 } else { 40.0 };
        let mut r = CycleRecord::commanded(point, &p, 140.0, l, 0.0, 0.0);
        r.measured_l_mm = Some(l);
        r.measured_alpha_deg = Some(0.0);
        r.measured_beta_deg = Some(beta);
        r.beta_error_deg = Some(beta - beta_target);
        r
    }

    #[test]
    fn a_bends_error_moves_the_end_by_its_lever_arm() {
        let cycles = [record(0, -45.0, -46.0), record(1, 45.0, 45.0)];
        let r = of_bend_run(
            "g.yaml",
            GEOMETRY,
            "tape: {width_mm: 30, thickness_mm: 0.3}",
            &cycles,
        )
        .unwrap();
        assert_eq!(r.thickness_mm, 0.3);
        // The end is 40 mm from bend 2's line; from bend 1's, it is the
        // 40 + 40 mm beyond it folded by 45° at bend 2: 80·cos 22.5°.
        let (r1, r2) = (80.0 * 22.5f64.to_radians().cos(), 40.0);
        let per_deg = std::f64::consts::PI / 180.0;
        assert!(
            (r.bends[0].mm_per_deg - r1 * per_deg).abs() < 1e-9,
            "{}",
            r.bends[0].mm_per_deg
        );
        assert!((r.bends[1].mm_per_deg - r2 * per_deg).abs() < 1e-9);
        // Bend 1 is 1° off: the end moves by its chord, 2·r1·sin(0.5°).
        let chord = 2.0 * r1 * 0.5f64.to_radians().sin();
        assert!(
            (r.bends[0].end_moved_mm - chord).abs() < 1e-9,
            "{}",
            r.bends[0].end_moved_mm
        );
        assert!(r.bends[1].end_moved_mm < 1e-9);
        assert!((r.end_error_mm - chord).abs() < 1e-9);
        assert!((r.distance_mm - chord).abs() < 1e-6, "{}", r.distance_mm);
        assert_eq!(r.bends[0].beta_error_deg, Some(-1.0));
    }

    #[test]
    fn a_plan_is_not_a_bend_run() {
        assert!(of_bend_run("p.yaml", "version: 1\nname: p\ndesign: {}\n", "", &[]).is_none());
    }
}
