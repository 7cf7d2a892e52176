//! The parameter-file the production bending program reads: per material, the
//! heating times to use for each target angle, with the run that set them.
//! This module is the model, its update rule and the lookup of an angle's
//! times ([`heating_for`]); writing the file atomically is the recording
//! layer's job.

use serde::{Deserialize, Serialize};

/// How far (degrees) a parameter-file entry reaches on its side of 0°.
pub const ENTRY_REACH_DEG: f64 = 20.0;

/// One target angle's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamEntry {
    pub beta_deg: f64,
    pub preheat_s: f64,
    pub heating_s: f64,
    /// The run that chose these values.
    pub run_id: String,
    /// RFC 3339, UTC.
    pub updated_at: String,
    /// Expected β at these parameters, from the run's fit.
    #[serde(default)]
    pub expected_beta_deg: Option<f64>,
    /// Why they changed (the plan and its objective, a recalibration, ...).
    #[serde(default)]
    pub reason: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamFile {
    pub version: u32,
    pub material: String,
    /// Sorted by beta_deg; production interpolates between entries.
    pub entries: Vec<ParamEntry>,
}

impl ParamFile {
    pub fn new(material: &str) -> Self {
        ParamFile {
            version: 1,
            material: material.to_string(),
            entries: Vec::new(),
        }
    }

    /// Sets the entry for `entry.beta_deg`, replacing one at the same angle.
    pub fn upsert(&mut self, entry: ParamEntry) {
        self.entries
            .retain(|e| (e.beta_deg - entry.beta_deg).abs() > 1e-9);
        self.entries.push(entry);
        self.entries
            .sort_by(|a, b| a.beta_deg.total_cmp(&b.beta_deg));
    }

    pub fn parse(text: &str) -> Result<Self, crate::yaml::YamlError> {
        crate::yaml::from_str(text)
    }

    pub fn to_yaml(&self) -> String {
        let body = crate::yaml::to_string(self).expect("a parameter-file always serialises");
        format!(
            "# planrun parameter-file: heating times per target angle; written by planrun, do not edit by hand\n{body}"
        )
    }
}

/// The heating times for `beta` from the parameter-file: the entries on its
/// side within reach, interpolated between the two nearest.
pub fn heating_for(params: &ParamFile, beta: f64) -> Option<(f64, f64)> {
    let mut near: Vec<&ParamEntry> = params
        .entries
        .iter()
        .filter(|e| {
            e.beta_deg.signum() == beta.signum() && (e.beta_deg - beta).abs() <= ENTRY_REACH_DEG
        })
        .collect();
    near.sort_by(|a, b| a.beta_deg.total_cmp(&b.beta_deg));
    let below = near.iter().rev().find(|e| e.beta_deg <= beta);
    let above = near.iter().find(|e| e.beta_deg >= beta);
    match (below, above) {
        (Some(a), Some(b)) if b.beta_deg > a.beta_deg => {
            let u = (beta - a.beta_deg) / (b.beta_deg - a.beta_deg);
            Some((
                a.preheat_s + u * (b.preheat_s - a.preheat_s),
                a.heating_s + u * (b.heating_s - a.heating_s),
            ))
        }
        (Some(e), _) | (_, Some(e)) => Some((e.preheat_s, e.heating_s)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(beta: f64, h: f64) -> ParamEntry {
        ParamEntry {
            beta_deg: beta,
            preheat_s: 3.0,
            heating_s: h,
            run_id: "r".into(),
            updated_at: "t".into(),
            expected_beta_deg: None,
            reason: None,
        }
    }

    #[test]
    fn upsert_replaces_same_angle_and_sorts() {
        let mut p = ParamFile::new("TC960");
        p.upsert(entry(-30.0, 1.0));
        p.upsert(entry(-45.0, 1.5));
        p.upsert(entry(-30.0, 2.0));
        assert_eq!(p.entries.len(), 2);
        assert_eq!(p.entries[0].beta_deg, -45.0);
        assert_eq!(p.entries[1].heating_s, 2.0);
        let back = ParamFile::parse(&p.to_yaml()).unwrap();
        assert_eq!(back, p);
    }
}
