//! The validated plan: what a plan file means once it has been parsed
//! ([`raw`]) and checked ([`validate`]). Its types carry the invariants the
//! rest of the engine relies on: levels are finite and non-empty, times are
//! non-negative, the chosen parameter is one the design varies.

pub mod locate;
pub mod raw;
mod validate;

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

/// A static design: every point of the factor levels' product, each repeated
/// `replicates` times.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Design {
    pub kind: DesignKind,
    /// Varied factors in canonical order (preheat, heating, β).
    pub factors: Vec<FactorLevels>,
    pub replicates: u32,
    pub order: Order,
    /// The offset-table search, for `DesignKind::OffsetTable`.
    pub offset: Option<crate::offset::OffsetSpec>,
    /// The nightly control, for `DesignKind::Control`.
    pub control: Option<crate::control::ControlSpec>,
    /// The adaptive search, for `DesignKind::Adaptive`; `factors` then hold
    /// each searched parameter's [from, to] (and the target angles).
    pub adaptive: Option<crate::adaptive::AdaptiveSpec>,
}

impl Design {
    pub fn points(&self) -> usize {
        if let Some(a) = &self.adaptive {
            return a.targets.len();
        }
        match (&self.offset, &self.control) {
            (Some(o), _) => o.fulcrums_deg.len(),
            (_, Some(c)) => c.beta_deg.len(),
            _ => self.factors.iter().map(|f| f.levels.len()).product(),
        }
    }

    /// Cycles of a static design; the most an adaptive one may use.
    pub fn cycles(&self) -> usize {
        if let Some(a) = &self.adaptive {
            return a.max_cycles();
        }
        match (&self.offset, &self.control) {
            (Some(o), _) => o.max_cycles(),
            (_, Some(c)) => c.cycles(),
            _ => self.points() * self.replicates as usize,
        }
    }

    pub fn varies(&self, f: Factor) -> bool {
        self.factors.iter().any(|l| l.factor == f)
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
