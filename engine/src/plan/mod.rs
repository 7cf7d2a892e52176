//! The validated plan: what a plan file means once it has been parsed
//! ([`raw`]) and checked ([`validate`]). Its types carry the invariants the
//! rest of the engine relies on: levels are finite and non-empty, times are
//! non-negative, the chosen parameter is one the design varies.

pub mod raw;
pub mod spec;
mod validate;

pub use spec::{
    AdaptiveSpec, ControlSpec, FulcrumChoice, MIN_FULCRUM_DEG, OffsetSpec, Rule, Strategy,
};

pub use validate::{check_against_cell, parse, parse_objective};

use serde::Serialize;
use std::fmt;

/// A parameter a design can vary.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Factor {
    PreheatS,
    HeatingS,
    BetaDeg,
}

impl Factor {
    pub const ALL: [Factor; 3] = [Factor::PreheatS, Factor::HeatingS, Factor::BetaDeg];

    pub fn key(&self) -> &'static str {
        match self {
            Factor::PreheatS => "preheat_s",
            Factor::HeatingS => "heating_s",
            Factor::BetaDeg => "beta_deg",
        }
    }

    pub fn from_key(key: &str) -> Option<Factor> {
        Factor::ALL.into_iter().find(|f| f.key() == key)
    }

    pub fn is_time(&self) -> bool {
        !matches!(self, Factor::BetaDeg)
    }
}

impl fmt::Display for Factor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

/// Which cell a plan runs on.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CellRef {
    /// The embedded default simulated cell.
    Sim,
    /// A cell file, relative to the plan's folder unless absolute.
    File(String),
}

/// The standard one-bend specimen.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Specimen {
    pub length_mm: f64,
    pub l_mm: f64,
    pub alpha_deg: f64,
    /// Target β unless the design varies it.
    pub beta_deg: f64,
}

/// One varied factor and its levels, in the order written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FactorLevels {
    pub factor: Factor,
    pub levels: Vec<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DesignKind {
    Sweep,
    Factorial,
    OffsetTable,
    Control,
    Adaptive,
}

impl DesignKind {
    pub fn key(&self) -> &'static str {
        match self {
            DesignKind::Sweep => "sweep",
            DesignKind::Factorial => "factorial",
            DesignKind::OffsetTable => "offset_table",
            DesignKind::Control => "control",
            DesignKind::Adaptive => "adaptive",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    AsWritten,
    /// Completely randomised; the seed defaults to the run's seed.
    Randomised {
        seed: Option<u64>,
    },
}

/// Sweep (one factor) or factorial (several).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StaticKind {
    Sweep,
    Factorial,
}

/// A static design: every point of the factor levels' product, each repeated
/// `replicates` times.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticDesign {
    pub kind: StaticKind,
    /// Varied factors in canonical order (preheat, heating, β).
    pub factors: Vec<FactorLevels>,
    pub replicates: u32,
    pub order: Order,
}

impl StaticDesign {
    pub fn points(&self) -> usize {
        self.factors.iter().map(|f| f.levels.len()).product()
    }
}

/// The offset-table search and the order of each round's specimens.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetDesign {
    pub spec: OffsetSpec,
    pub order: Order,
}

/// A validated plan's design: each kind holds exactly its own spec.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// A sweep or a factorial, run in a fixed order.
    Schedule(StaticDesign),
    /// A search for the plan's choice over one or two heating times.
    Adaptive(AdaptiveSpec),
    /// The search that builds an offset table.
    OffsetTable(OffsetDesign),
    /// The nightly control: a few specimens at the parameter-file's times.
    Control(ControlSpec),
}

impl Design {
    pub fn kind(&self) -> DesignKind {
        match self {
            Design::Schedule(s) => match s.kind {
                StaticKind::Sweep => DesignKind::Sweep,
                StaticKind::Factorial => DesignKind::Factorial,
            },
            Design::Adaptive(_) => DesignKind::Adaptive,
            Design::OffsetTable(_) => DesignKind::OffsetTable,
            Design::Control(_) => DesignKind::Control,
        }
    }

    /// Distinct design points: the static design's, the search's target
    /// angles, the offset table's first fulcrums, the control's angles.
    pub fn points(&self) -> usize {
        match self {
            Design::Schedule(s) => s.points(),
            Design::Adaptive(a) => a.targets.len(),
            Design::OffsetTable(o) => o.spec.fulcrums_deg.len(),
            Design::Control(c) => c.beta_deg.len(),
        }
    }

    /// How often each point is bent (the first round's, for an offset
    /// table; an adaptive search decides its own).
    pub fn replicates(&self) -> u32 {
        match self {
            Design::Schedule(s) => s.replicates,
            Design::Adaptive(_) => 1,
            Design::OffsetTable(o) => o.spec.replicates,
            Design::Control(c) => c.replicates,
        }
    }

    /// Cycles of a static design; the most an adaptive one may use.
    pub fn cycles(&self) -> usize {
        match self {
            Design::Schedule(s) => s.points() * s.replicates as usize,
            Design::Adaptive(a) => a.max_cycles(),
            Design::OffsetTable(o) => o.spec.max_cycles(),
            Design::Control(c) => c.cycles(),
        }
    }

    /// Whether the design sets `f` itself: a static design's levels, an
    /// adaptive search's ranges and target angles, the angles of an offset
    /// table or a control.
    pub fn varies(&self, f: Factor) -> bool {
        self.levels(f).is_some()
    }

    /// The values the design gives `f`: a static design's levels, the ends
    /// of an adaptive search's range or its target angles, the angles of an
    /// offset table (its first fulcrums) or a control; `None` where the plan
    /// fixes `f` (or, for the designs that read a parameter-file, where the
    /// times come from it).
    pub fn levels(&self, f: Factor) -> Option<Vec<f64>> {
        match self {
            Design::Schedule(s) => s
                .factors
                .iter()
                .find(|l| l.factor == f)
                .map(|l| l.levels.clone()),
            Design::Adaptive(a) => match f {
                Factor::BetaDeg => (!a.targets.is_empty()).then(|| a.targets.clone()),
                _ => a
                    .factors
                    .iter()
                    .zip(&a.ranges)
                    .find(|(g, _)| **g == f)
                    .map(|(_, r)| r.to_vec()),
            },
            Design::OffsetTable(o) => (f == Factor::BetaDeg).then(|| o.spec.fulcrums_deg.clone()),
            Design::Control(c) => (f == Factor::BetaDeg).then(|| c.beta_deg.clone()),
        }
    }

    /// The parameter-file the design takes its heating times from.
    pub fn params_file(&self) -> Option<&str> {
        match self {
            Design::OffsetTable(o) => o.spec.params.as_deref(),
            Design::Control(c) => Some(&c.params),
            _ => None,
        }
    }
}

/// What a failed cycle (a cell fault, a measurement without result) leads to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FaultPolicy {
    /// Times a failed cycle's point is run again with a fresh specimen.
    pub retries: u32,
    /// After the retries: a cell fault ends the run (`true`), or the point is
    /// skipped. A measurement without result never ends a run.
    pub abort: bool,
}

impl FaultPolicy {
    pub const ABORT: FaultPolicy = FaultPolicy {
        retries: 0,
        abort: true,
    };
    pub const CONTINUE: FaultPolicy = FaultPolicy {
        retries: 0,
        abort: false,
    };
}

/// What the choice minimises.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Least |expected deviation| from the target.
    LeastDeviation,
    /// per_deg · |expected deviation| + per_s · process time, where process
    /// time is the overall heating time (preheat + heating), the part of the
    /// cycle the parameters change.
    Compromise { per_deg: f64, per_s: f64 },
    /// The shortest process time whose |expected deviation| ≤ tolerance,
    /// with `confidence` over the fit's uncertainty (its bootstrap).
    FastestWithin { tolerance_deg: f64, confidence: f64 },
}

/// Which fitted model the choice uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelSelect {
    /// The parametric models averaged with Akaike weights (AICc).
    Auto,
    Logistic,
    ThresholdExp,
    ThresholdHyp,
    Shape,
}

impl ModelSelect {
    pub const KEYS: [&'static str; 5] = [
        "auto",
        "logistic",
        "threshold_exp",
        "threshold_hyp",
        "shape",
    ];

    pub fn from_key(k: &str) -> Option<ModelSelect> {
        match k {
            "auto" => Some(ModelSelect::Auto),
            "logistic" => Some(ModelSelect::Logistic),
            "threshold_exp" => Some(ModelSelect::ThresholdExp),
            "threshold_hyp" => Some(ModelSelect::ThresholdHyp),
            "shape" => Some(ModelSelect::Shape),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Choose {
    /// The parameter chosen; heating_s when both are (`surface`).
    pub parameter: Factor,
    /// Choose preheat_s and heating_s together on a fitted surface.
    pub surface: bool,
    pub objective: Objective,
    pub model: ModelSelect,
    pub bootstrap: u32,
    pub write: Option<String>,
    pub calibration: Calibration,
}

/// How a choice's stated uncertainties are calibrated: the interval's factor
/// and, for `fastest_within`, the map from the bootstrap's share within the
/// tolerance to the chance of meeting it. [`Calibration::NONE`] states them
/// as the bootstrap gives them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    pub interval_scale: f64,
    /// `(share, chance)` knots from share 0 to 1, both non-decreasing; empty:
    /// the chance is the share.
    pub within: Vec<(f64, f64)>,
    /// The same for a choice that claims nothing (no value reached the
    /// confidence): its share is that of the best estimate's value, a
    /// population of its own; empty: as `within`.
    pub fallback: Vec<(f64, f64)>,
    pub source: Option<String>,
}

impl Calibration {
    pub const NONE: Calibration = Calibration {
        interval_scale: 1.0,
        within: Vec::new(),
        fallback: Vec::new(),
        source: None,
    };

    /// The chance of meeting the tolerance that a bootstrap share states.
    pub fn chance(&self, share: f64) -> f64 {
        interpolate(&self.within, share)
    }

    /// The least share (to 0.001) whose chance reaches `confidence`: what a
    /// claim needs.
    pub fn share_for(&self, confidence: f64) -> Option<f64> {
        (0..=1000)
            .map(|i| i as f64 / 1000.0)
            .find(|s| self.chance(*s) >= confidence - 1e-12)
    }

    /// The chance stated for a choice that claims nothing.
    pub fn fallback_chance(&self, share: f64) -> f64 {
        if self.fallback.is_empty() {
            self.chance(share)
        } else {
            interpolate(&self.fallback, share)
        }
    }

    /// The stated interval: `raw`'s sides about `x` scaled, within `range`.
    pub fn interval(&self, raw: [f64; 2], x: f64, range: [f64; 2]) -> [f64; 2] {
        let s = self.interval_scale;
        [
            (x - s * (x - raw[0])).max(range[0]).min(x),
            (x + s * (raw[1] - x)).min(range[1]).max(x),
        ]
    }
}

/// Linear between `(x, y)` knots, the ends' y beyond them; no knots: `x`.
fn interpolate(k: &[(f64, f64)], x: f64) -> f64 {
    let Some(last) = k.last() else { return x };
    match k.iter().position(|q| q.0 > x) {
        Some(0) => k[0].1,
        Some(j) => {
            let (a, b) = (k[j - 1], k[j]);
            a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
        }
        None => last.1,
    }
}

/// A plan's source, kept with every run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Source {
    pub file: String,
    pub text: String,
    /// SHA-256 of the text, hex.
    pub hash: String,
}

/// SHA-256 of a file's text, hex: how runs name the exact plan they ran.
pub fn sha256_hex(text: &str) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A validated plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    pub name: String,
    pub description: Option<String>,
    pub cell: CellRef,
    pub material: String,
    pub tape_batch: Option<String>,
    pub seed: Option<u64>,
    pub specimen: Specimen,
    /// Fixed values of the factors the design does not vary.
    pub fixed_preheat_s: Option<f64>,
    pub fixed_heating_s: Option<f64>,
    pub design: Design,
    pub on_fault: FaultPolicy,
    pub choose: Option<Choose>,
    /// Cron expression for `planrun schedule`.
    pub schedule: Option<String>,
    #[serde(skip)]
    pub source: Source,
}

impl Plan {
    /// The value of `f` where the design does not vary it.
    pub fn fixed(&self, f: Factor) -> Option<f64> {
        match f {
            Factor::PreheatS => self.fixed_preheat_s,
            Factor::HeatingS => self.fixed_heating_s,
            Factor::BetaDeg => Some(self.specimen.beta_deg),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Calibration;

    /// Linear between knots, the ends' chances beyond them; no knots: the
    /// share itself.
    #[test]
    fn a_calibration_maps_shares_between_its_knots() {
        let c = Calibration {
            within: vec![(0.0, 0.1), (0.8, 0.5), (1.0, 0.9)],
            ..Calibration::NONE
        };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(c.chance(0.0), 0.1));
        assert!(close(c.chance(0.4), 0.3));
        assert!(close(c.chance(0.8), 0.5));
        assert!(close(c.chance(0.9), 0.7));
        assert!(close(c.chance(1.0), 0.9));
        assert!(close(Calibration::NONE.chance(0.37), 0.37));
        // Sides scaled about the choice, cut at the range, never past it.
        let k = Calibration {
            interval_scale: 2.0,
            ..Calibration::NONE
        };
        assert_eq!(k.interval([0.9, 1.2], 1.0, [0.0, 1.3]), [0.8, 1.3]);
    }
}
