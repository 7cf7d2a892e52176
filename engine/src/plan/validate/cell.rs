//! The rules that need the cell: angles, specimen and lamp time within the
//! limits of the cell the plan will run on.

use super::Validator;
use crate::error::Error;
use crate::limits::CellLimits;
use crate::plan::{Design, Factor, Plan};

/// Checks a plan against the limits of the cell it will run on: nothing may
/// move if any of these fails.
pub fn check_against_cell(plan: &Plan, limits: &CellLimits) -> Result<(), Error> {
    let mut v = Validator::new(&plan.source.file, &plan.source.text);
    let d = &plan.design;
    let levels = |f: Factor| -> Vec<f64> {
        d.levels(f)
            .or_else(|| plan.fixed(f).map(|x| vec![x]))
            .unwrap_or_default()
    };
    // Where the plan gives `f`: the design's key, else the fixed value's.
    let path_of = |f: Factor| match d {
        Design::OffsetTable(_) if f == Factor::BetaDeg => {
            "design.offset_table.fulcrums_deg".to_string()
        }
        Design::Control(_) if f == Factor::BetaDeg => "design.control.beta_deg".to_string(),
        // Targets the search took from the specimen are the specimen's.
        Design::Adaptive(a) if f == Factor::BetaDeg && a.targets == [plan.specimen.beta_deg] => {
            "specimen.beta_deg".to_string()
        }
        _ if d.varies(f) => format!("design.{}.{}", d.kind().key(), f.key()),
        _ if f == Factor::BetaDeg => "specimen.beta_deg".to_string(),
        _ => format!("fixed.{}", f.key()),
    };

    let betas = levels(Factor::BetaDeg);
    for b in &betas {
        if !limits.beta_deg.contains(*b) {
            v.issue(
                &path_of(Factor::BetaDeg),
                format!(
                    "β = {b}° is outside the cell's limits [{}°, {}°]",
                    limits.beta_deg.min, limits.beta_deg.max
                ),
            );
            break;
        }
    }
    specimen_within(&mut v, plan, limits);
    let pre = levels(Factor::PreheatS);
    let heat = levels(Factor::HeatingS);
    let max_p = pre.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let max_h = heat.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if max_p + max_h > limits.max_lamp_on_s + 1e-9 {
        let path = if d.varies(Factor::HeatingS) {
            path_of(Factor::HeatingS)
        } else {
            path_of(Factor::PreheatS)
        };
        v.issue(
            &path,
            format!(
                "the lamp would be on for {:.3} s (preheat_s {max_p} + heating_s {max_h}); the cell's lamp limit is {} s",
                max_p + max_h,
                limits.max_lamp_on_s
            ),
        );
    }
    if v.issues.is_empty() {
        Ok(())
    } else {
        Err(v.into_error())
    }
}

/// The specimen's angle, bending line and strip length within the cell's.
fn specimen_within(v: &mut Validator, plan: &Plan, limits: &CellLimits) {
    let s = &plan.specimen;
    let checks = [
        (
            "specimen.alpha_deg",
            s.alpha_deg,
            &limits.alpha_deg,
            "α",
            "°",
        ),
        ("specimen.l_mm", s.l_mm, &limits.l_mm, "l", " mm"),
        (
            "specimen.length_mm",
            s.length_mm,
            &limits.length_mm,
            "strip length",
            " mm",
        ),
    ];
    for (path, x, lim, what, unit) in checks {
        if !lim.contains(x) {
            v.issue(
                path,
                format!(
                    "{what} = {x}{unit} is outside the cell's limits [{}{unit}, {}{unit}]",
                    lim.min, lim.max
                ),
            );
        }
    }
}
