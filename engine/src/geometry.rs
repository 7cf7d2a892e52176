//! Geometry-files and the production bending program: the bends of a preform
//! in production order (docs/geometry.md: l from the previous bending
//! line, α and β in the frame of the segment before), turned into the
//! commanded program with the parameter-file's heating times for each bend's
//! angle and the offset table's correction. Everything is checked before the
//! first bend: a bend outside the cell's limits, an angle no parameter-file
//! entry covers, or an offset table of another material refuses the program.

use crate::error::{Error, Issue};
use crate::limits::CellLimits;
use crate::locate::issue_at;
use crate::offsets::OffsetTable;
use crate::params::{ENTRY_REACH_DEG, ParamFile, heating_for};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawGeometry {
    #[schemars(range(min = 1, max = 1))]
    pub version: u32,
    #[schemars(extend("pattern" = "^[A-Za-z0-9_.-]+$"))]
    pub name: String,
    pub material: String,
    /// Tape fed after the last bend, before the cut (default 40 mm).
    #[serde(default)]
    pub tail_mm: Option<f64>,
    #[schemars(length(min = 1))]
    pub bends: Vec<RawBend>,
}

#[derive(Debug, Clone, Copy, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBend {
    /// From the previous bending line (the first: from the start of the tape).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub l_mm: f64,
    #[serde(default)]
    pub alpha_deg: f64,
    pub beta_deg: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub name: String,
    pub material: String,
    pub tail_mm: f64,
    pub bends: Vec<RawBend>,
    pub file: String,
    pub text: String,
}

impl RawBend {
    /// The bend in the kinematic model's terms.
    pub fn bend(&self) -> crate::kinematics::Bend {
        crate::kinematics::Bend {
            l_mm: self.l_mm,
            alpha_deg: self.alpha_deg,
            beta_deg: self.beta_deg,
        }
    }
}

impl PartialEq for RawBend {
    fn eq(&self, o: &Self) -> bool {
        self.l_mm == o.l_mm && self.alpha_deg == o.alpha_deg && self.beta_deg == o.beta_deg
    }
}

/// One bend of the commanded program.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    pub index: usize,
    pub l_mm: f64,
    pub alpha_deg: f64,
    pub beta_target_deg: f64,
    pub beta_cmd_deg: f64,
    pub preheat_s: f64,
    pub heating_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Program {
    pub steps: Vec<Step>,
    pub tail_mm: f64,
    /// Tape the preform takes, mm.
    pub length_mm: f64,
}

fn located(text: &str, path: &str, message: String) -> Issue {
    issue_at(text, path, message)
}

/// Parses and validates a geometry-file.
pub fn parse(file: &str, text: &str) -> Result<Geometry, Error> {
    let raw: RawGeometry = crate::yaml::parse_file(file, text)?;
    let mut issues = Vec::new();
    if raw.version != 1 {
        issues.push(located(
            text,
            "version",
            format!(
                "geometry-file version {} is not supported; this planrun reads version 1",
                raw.version
            ),
        ));
    }
    if raw.bends.is_empty() {
        issues.push(located(text, "bends", "has no bends".into()));
    }
    for (i, b) in raw.bends.iter().enumerate() {
        if !(b.l_mm.is_finite() && b.l_mm > 0.0) {
            issues.push(located(
                text,
                "bends",
                format!("bend {i}: l_mm must be greater than zero (got {})", b.l_mm),
            ));
        }
        if !(b.alpha_deg.is_finite() && b.beta_deg.is_finite()) {
            issues.push(located(
                text,
                "bends",
                format!("bend {i}: angles must be finite"),
            ));
        }
    }
    let tail = raw.tail_mm.unwrap_or(40.0);
    if !(tail.is_finite() && tail >= 0.0) {
        issues.push(located(text, "tail_mm", "must not be negative".into()));
    }
    if !issues.is_empty() {
        return Err(Error::Invalid {
            file: file.into(),
            issues,
        });
    }
    Ok(Geometry {
        name: raw.name,
        material: raw.material,
        tail_mm: tail,
        bends: raw.bends,
        file: file.into(),
        text: text.into(),
    })
}

/// The commanded program, or every reason it cannot run.
pub fn program(
    g: &Geometry,
    params: &ParamFile,
    offsets: Option<&OffsetTable>,
    limits: &CellLimits,
) -> Result<Program, Error> {
    let mut issues = Vec::new();
    let mut bad = |path: &str, message: String| issues.push(located(&g.text, path, message));
    if params.material != g.material {
        bad(
            "material",
            format!(
                "the parameter-file is for {}, the geometry for {}",
                params.material, g.material
            ),
        );
    }
    if let Some(t) = offsets
        && t.material != g.material
    {
        bad(
            "material",
            format!(
                "the offset table is for {}, the geometry for {}",
                t.material, g.material
            ),
        );
    }
    let mut steps = Vec::new();
    for (i, b) in g.bends.iter().enumerate() {
        let path = format!("bends[{i}]");
        let cmd = offsets.map(|t| t.command(b.beta_deg)).unwrap_or(b.beta_deg);
        for message in limit_issues(i, b, cmd, limits) {
            bad(&path, message);
        }
        let Some((preheat_s, heating_s)) = heating_for(params, b.beta_deg) else {
            bad(
                &path,
                format!(
                    "bend {i}: no parameter-file entry covers beta_deg {}° (entries reach {ENTRY_REACH_DEG}° on their side)",
                    b.beta_deg
                ),
            );
            continue;
        };
        if preheat_s + heating_s > limits.max_lamp_on_s {
            bad(
                &path,
                format!(
                    "bend {i}: the lamp would be on {:.2} s, over the cell's limit of {} s",
                    preheat_s + heating_s,
                    limits.max_lamp_on_s
                ),
            );
        }
        steps.push(Step {
            index: i,
            l_mm: b.l_mm,
            alpha_deg: b.alpha_deg,
            beta_target_deg: b.beta_deg,
            beta_cmd_deg: (cmd * 1e4).round() / 1e4,
            preheat_s,
            heating_s,
        });
    }
    if !issues.is_empty() {
        return Err(Error::Invalid {
            file: g.file.clone(),
            issues,
        });
    }
    let length_mm = g.bends.iter().map(|b| b.l_mm).sum::<f64>() + g.tail_mm;
    Ok(Program {
        steps,
        tail_mm: g.tail_mm,
        length_mm,
    })
}

/// What of bend `i` (commanded at `cmd`) is outside the cell's limits.
fn limit_issues(i: usize, b: &RawBend, cmd: f64, limits: &CellLimits) -> Vec<String> {
    let mut out = Vec::new();
    if !limits.beta_deg.contains(b.beta_deg) || !limits.beta_deg.contains(cmd) {
        out.push(format!(
            "bend {i}: beta_deg {}° (commanded {cmd:.2}°) is outside the cell's limits [{}°, {}°]",
            b.beta_deg, limits.beta_deg.min, limits.beta_deg.max
        ));
    }
    if !limits.alpha_deg.contains(b.alpha_deg) {
        out.push(format!(
            "bend {i}: alpha_deg {}° is outside the cell's limits [{}°, {}°]",
            b.alpha_deg, limits.alpha_deg.min, limits.alpha_deg.max
        ));
    }
    if b.l_mm > limits.l_mm.max {
        out.push(format!(
            "bend {i}: l_mm {} mm is beyond the feed's reach ({} mm)",
            b.l_mm, limits.l_mm.max
        ));
    }
    out
}

/// The geometry-files' JSON Schema.
pub fn schema() -> schemars::Schema {
    schemars::schema_for!(RawGeometry)
}
