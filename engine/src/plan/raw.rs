//! The plan file as written: serde types that mirror the YAML one to one and
//! refuse unknown keys. Nothing here is checked beyond types; `validate` turns
//! a raw plan into a [`super::Plan`] whose types carry the invariants.

use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "planrun plan",
    description = "An experiment plan for the CFRP tape bending cell (planrun)."
)]
pub struct RawPlan {
    #[schemars(range(min = 1, max = 1))]
    pub version: u32,
    #[schemars(extend("pattern" = "^[A-Za-z0-9_.-]+$"))]
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    /// `sim` for the embedded simulated cell, or a path to a cell file.
    #[serde(default)]
    pub cell: Option<String>,
    #[schemars(length(min = 1))]
    pub material: String,
    #[serde(default)]
    pub tape_batch: Option<String>,
    /// Seed of the run (simulation noise and, unless `design.order.seed` is
    /// given, the randomised order). `--seed` overrides it.
    #[serde(default)]
    pub seed: Option<u64>,
    /// When `planrun schedule` runs the plan: a cron expression (UTC), e.g.
    /// `0 2 * * *` for 02:00 every night.
    #[serde(default)]
    pub schedule: Option<String>,
    pub specimen: RawSpecimen,
    #[serde(default)]
    pub fixed: RawFactors<f64>,
    pub design: RawDesign,
    #[serde(default)]
    pub on_fault: Option<RawFaultPolicy>,
    #[serde(default)]
    pub choose: Option<RawChoose>,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSpecimen {
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub length_mm: f64,
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub l_mm: f64,
    #[serde(default)]
    pub alpha_deg: f64,
    /// The target β; needed unless the design varies it or builds an offset table.
    #[serde(default)]
    pub beta_deg: Option<f64>,
}

/// The parameters a plan may fix or vary; one field per factor so that serde
/// refuses (and names the valid alternatives for) anything else.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, bound(deserialize = "T: Deserialize<'de>"))]
pub struct RawFactors<T> {
    // A minimum constrains numbers only: it applies to fixed times and leaves
    // the ranges (objects) of a design alone.
    #[schemars(range(min = 0))]
    pub preheat_s: Option<T>,
    #[schemars(range(min = 0))]
    pub heating_s: Option<T>,
    pub beta_deg: Option<T>,
}

impl<T> Default for RawFactors<T> {
    fn default() -> Self {
        RawFactors {
            preheat_s: None,
            heating_s: None,
            beta_deg: None,
        }
    }
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [{"required": ["sweep"]}, {"required": ["factorial"]}, {"required": ["offset_table"]}, {"required": ["control"]}, {"required": ["adaptive"]}]))]
pub struct RawDesign {
    /// One parameter varied.
    #[serde(default)]
    #[schemars(extend("minProperties" = 1, "maxProperties" = 1))]
    pub sweep: Option<RawFactors<RawRange>>,
    /// Several parameters varied, every combination.
    #[serde(default)]
    #[schemars(extend("minProperties" = 1))]
    pub factorial: Option<RawFactors<RawRange>>,
    /// An offset table over target angles (springback correction).
    #[serde(default)]
    pub offset_table: Option<RawOffsetTable>,
    /// Nightly control specimens at the current parameters, recalibrating
    /// on drift.
    #[serde(default)]
    pub control: Option<RawControl>,
    /// A search that picks each specimen from the ones measured so far.
    #[serde(default)]
    pub adaptive: Option<RawAdaptive>,
    #[serde(default)]
    #[schemars(range(min = 1))]
    pub replicates: Option<u32>,
    #[serde(default)]
    pub order: Option<RawOrder>,
}

/// An adaptive search over heating_s or preheat_s (the other fixed), or over
/// both, for one or several target angles.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("required" = ["budget"], "anyOf" = [{"required": ["heating_s"]}, {"required": ["preheat_s"]}]))]
pub struct RawAdaptive {
    /// The preheat times searched.
    #[serde(default)]
    pub preheat_s: Option<RawSpan>,
    /// The heating times searched.
    #[serde(default)]
    pub heating_s: Option<RawSpan>,
    /// Several target angles, searched one after the other (default: the
    /// specimen's `beta_deg`).
    #[serde(default)]
    pub beta_deg: Option<RawRange>,
    /// `model` (default: fitted saturating models, each specimen where it
    /// most reduces the decision's uncertainty), `golden` (model-free golden
    /// section on the measured cost) or `bisection` (model-free, for
    /// `fastest_within`).
    #[serde(default)]
    #[schemars(extend("enum" = ["model", "golden", "bisection", null]))]
    pub strategy: Option<String>,
    /// Most specimens per target angle (required).
    #[serde(default)]
    #[schemars(range(min = 1))]
    pub budget: Option<u32>,
    /// Stop early once the decision is known well enough.
    #[serde(default)]
    pub stop: Option<RawStop>,
    /// Space-filling specimens before the first model fit (default 3 for one
    /// parameter, 6 for two).
    #[serde(default)]
    pub pilot: Option<u32>,
    /// Spacing of the candidate times, s (default 0.05).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub step_s: Option<f64>,
    /// β noise per specimen assumed until replicates measure it, degrees
    /// (default 0.8; model-free strategies).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub noise_deg: Option<f64>,
}

/// A closed range of times.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSpan {
    pub from: f64,
    pub to: f64,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawStop {
    /// The decision is wanted to within ± this many seconds.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub resolution_s: Option<f64>,
    /// ... with this probability (default 0.9; model strategy).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 1))]
    pub confidence: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [{"required": ["fulcrums_deg"]}, {"required": ["fulcrums"]}]))]
pub struct RawOffsetTable {
    /// The target angles measured and corrected; between them the correction
    /// is interpolated.
    #[serde(default)]
    #[schemars(length(min = 1))]
    pub fulcrums_deg: Option<Vec<f64>>,
    /// Or let the engine place them.
    #[serde(default)]
    pub fulcrums: Option<RawFulcrumChoice>,
    /// Specimens per fulcrum in the first (uncorrected) round.
    #[serde(default)]
    #[schemars(range(min = 1))]
    pub replicates: Option<u32>,
    /// `fit` (pooled gain fit, damped validation rounds, roll-back) or
    /// `paper` (correct by the mean error where it exceeds `threshold_deg`).
    #[serde(default)]
    pub rule: Option<RawRule>,
    /// For `rule: paper` (default 1.5°).
    #[serde(default)]
    #[schemars(range(min = 0))]
    pub threshold_deg: Option<f64>,
    #[serde(default)]
    pub validation: Option<RawValidation>,
    /// The offset-table file to write when the run completes.
    #[serde(default)]
    pub write: Option<String>,
    /// Take each angle's heating times from this parameter-file (the
    /// production times) instead of `fixed`.
    #[serde(default)]
    pub params: Option<String>,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawFulcrumChoice {
    /// [from, to]: the angles production bends.
    #[schemars(length(equal = 2))]
    pub range_deg: Vec<f64>,
    /// Most specimens the table may use.
    #[schemars(range(min = 1))]
    pub budget: u32,
    /// Degrees of interpolation error one specimen is worth (default 0.01).
    #[serde(default)]
    #[schemars(range(min = 0))]
    pub cost_per_specimen_deg: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawControl {
    /// The control angles, bent with the parameter-file's times.
    #[schemars(length(min = 1))]
    pub beta_deg: Vec<f64>,
    /// Specimens per angle (default 3).
    #[serde(default)]
    #[schemars(range(min = 1))]
    pub replicates: Option<u32>,
    /// The parameter-file whose times are watched.
    pub params: String,
    /// The offset table to apply, if any.
    #[serde(default)]
    pub offsets: Option<String>,
    #[serde(default)]
    pub ewma: Option<RawEwma>,
    /// Plans run in turn when the chart signals drift (e.g. a heating search,
    /// then the offset table).
    #[serde(default)]
    pub recalibrate: Vec<String>,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawEwma {
    /// Weight of the newest night, in (0, 1] (default 0.3).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0, "maximum" = 1))]
    pub lambda: Option<f64>,
    /// The chance that a night on an unchanged cell signals (default 0.01:
    /// one false alarm in 100 nights); the limits are set from it.
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0, "maximum" = 0.2))]
    pub false_alarm_rate: Option<f64>,
    /// Replaced by `false_alarm_rate`; kept only to say so.
    #[serde(default)]
    #[schemars(skip)]
    pub limit_sigma: Option<f64>,
    /// Never narrower than this: smaller errors are not worth recalibrating
    /// for (default 0.5°).
    #[serde(default)]
    #[schemars(range(min = 0))]
    pub tolerance_deg: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawRule {
    Fit,
    Paper,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawValidation {
    /// Specimens per angle in each validation round (default 3).
    #[serde(default)]
    #[schemars(range(min = 1))]
    pub replicates: Option<u32>,
    /// Most validation rounds (default 3).
    #[serde(default)]
    #[schemars(range(min = 1))]
    pub rounds: Option<u32>,
    /// Fraction of each proposed change applied, in (0, 1] (default 1).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0, "maximum" = 1))]
    pub damping: Option<f64>,
    /// Stop when every fulcrum's mean error is within this (default 0.3°).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub tolerance_deg: Option<f64>,
    /// Also validate half-way between neighbouring fulcrums (default true).
    #[serde(default)]
    pub midpoints: Option<bool>,
}

/// A factor's levels: either `values: [...]` or `from`/`to`/`step`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(extend("oneOf" = [{"required": ["values"]}, {"required": ["from", "to", "step"]}]))]
pub struct RawRange {
    #[serde(default)]
    #[schemars(length(min = 1))]
    pub values: Option<Vec<f64>>,
    #[serde(default)]
    pub from: Option<f64>,
    #[serde(default)]
    pub to: Option<f64>,
    #[serde(default)]
    #[schemars(extend("not" = {"const": 0}))]
    pub step: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawOrder {
    #[serde(default)]
    pub randomise: bool,
    #[serde(default)]
    pub seed: Option<u64>,
}

/// `abort` (the default), `continue` (= `skip`), or
/// `{retries: N, then: skip | abort}`: a failed cycle (a cell fault, or a
/// measurement with no result) is run again with a fresh specimen up to N
/// times; then its point is skipped, or a cell fault ends the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawFaultPolicy {
    pub retries: u32,
    pub then: RawThen,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RawThen {
    Skip,
    Abort,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRetry {
    retries: u32,
    #[serde(default = "default_then")]
    then: RawThen,
}

fn default_then() -> RawThen {
    RawThen::Abort
}

impl<'de> Deserialize<'de> for RawFaultPolicy {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawFaultPolicy;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("`abort`, `continue`, `skip` or `{retries: N, then: skip | abort}`")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<RawFaultPolicy, E> {
                let then = match v {
                    "abort" => RawThen::Abort,
                    "continue" | "skip" => RawThen::Skip,
                    other => return Err(E::unknown_variant(other, &["abort", "continue", "skip"])),
                };
                Ok(RawFaultPolicy { retries: 0, then })
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<RawFaultPolicy, A::Error> {
                let r = RawRetry::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(RawFaultPolicy {
                    retries: r.retries,
                    then: r.then,
                })
            }
        }
        d.deserialize_any(V)
    }
}

impl JsonSchema for RawFaultPolicy {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "FaultPolicy".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": "What a failed cycle leads to.",
            "oneOf": [
                {"enum": ["abort", "continue", "skip"]},
                {"type": "object", "properties": {"retries": {"type": "integer", "minimum": 0}, "then": {"enum": ["skip", "abort"]}}, "required": ["retries"], "additionalProperties": false}
            ]
        })
    }
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawChoose {
    /// `heating_s`, `preheat_s`, or both (`[preheat_s, heating_s]`: chosen
    /// together on a fitted surface).
    pub parameter: RawParameter,
    pub objective: RawObjective,
    #[serde(default)]
    #[schemars(extend("enum" = ["auto", "logistic", "threshold_exp", "threshold_hyp", "shape", null]))]
    pub model: Option<String>,
    /// Bootstrap resamples for the interval (default 200; 0 turns it off).
    #[serde(default)]
    pub bootstrap: Option<u32>,
    /// Parameter-file to update when the run completes.
    #[serde(default)]
    pub write: Option<String>,
    /// How the stated uncertainties are calibrated over simulated cells
    /// (`planrun simulate` learns it); none: as the bootstrap states them.
    #[serde(default)]
    pub calibration: Option<RawCalibration>,
}

/// A calibration learned by `planrun simulate` over cells drawn from the
/// engineer's ranges: the interval's factor and the map from the bootstrap's
/// share within the tolerance to the chance the tolerance is met.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawCalibration {
    /// Factor on the 95 % interval's two sides about the chosen value
    /// (default 1).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub interval_scale: Option<f64>,
    /// For `fastest_within`: `[share, chance]` knots from share 0 to share 1,
    /// the chance non-decreasing; linear between them.
    #[serde(default)]
    pub within: Option<Vec<[f64; 2]>>,
    /// For `fastest_within`: the same knots for a choice that claims nothing
    /// (no value reached the confidence), from its value's share.
    #[serde(default)]
    pub fallback: Option<Vec<[f64; 2]>>,
    /// Where the calibration came from: the command and its cells.
    #[serde(default)]
    pub source: Option<String>,
}

/// One parameter name or a list of them. Deserialised by hand so that a
/// plain name and a list both read without tags.
#[derive(Debug, Clone)]
pub struct RawParameter(pub Vec<String>);

impl JsonSchema for RawParameter {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Parameter".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "oneOf": [
                {"enum": ["preheat_s", "heating_s"]},
                {"type": "array", "items": {"enum": ["preheat_s", "heating_s"]}, "minItems": 2, "maxItems": 2, "uniqueItems": true}
            ]
        })
    }
}

impl<'de> Deserialize<'de> for RawParameter {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawParameter;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a parameter name (`heating_s`) or a list (`[preheat_s, heating_s]`)")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<RawParameter, E> {
                Ok(RawParameter(vec![v.to_string()]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<RawParameter, A::Error> {
                let mut out = Vec::new();
                while let Some(s) = seq.next_element::<String>()? {
                    out.push(s);
                }
                Ok(RawParameter(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// `least_deviation`, `{compromise: {...}}` or `{fastest_within: {...}}`.
/// Deserialised by hand: the YAML crate wants tags (`!compromise`) for enums,
/// and plan authors write plain maps.
#[derive(Debug, Clone)]
pub enum RawObjective {
    LeastDeviation,
    Compromise(RawCompromise),
    FastestWithin(RawFastest),
}

const OBJECTIVES: &[&str] = &["least_deviation", "compromise", "fastest_within"];

impl JsonSchema for RawObjective {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Objective".into()
    }

    fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
        let compromise = g.subschema_for::<RawCompromise>();
        let fastest = g.subschema_for::<RawFastest>();
        schemars::json_schema!({
            "description": "What the choice minimises.",
            "oneOf": [
                {"const": "least_deviation"},
                {"type": "object", "properties": {"compromise": compromise}, "required": ["compromise"], "additionalProperties": false},
                {"type": "object", "properties": {"fastest_within": fastest}, "required": ["fastest_within"], "additionalProperties": false},
                {"type": "object", "properties": {"least_deviation": {}}, "required": ["least_deviation"], "additionalProperties": false}
            ]
        })
    }
}

impl<'de> Deserialize<'de> for RawObjective {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawObjective;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("`least_deviation`, `{compromise: {per_deg, per_s}}` or `{fastest_within: {tolerance_deg}}`")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<RawObjective, E> {
                match v {
                    "least_deviation" => Ok(RawObjective::LeastDeviation),
                    "compromise" | "fastest_within" => Err(E::custom(format!(
                        "objective `{v}` needs its settings: `{{{v}: {{...}}}}`"
                    ))),
                    other => Err(E::unknown_variant(other, OBJECTIVES)),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<RawObjective, A::Error> {
                use serde::de::Error;
                let key: String = map
                    .next_key()?
                    .ok_or_else(|| A::Error::custom("empty objective"))?;
                let out = match key.as_str() {
                    "compromise" => RawObjective::Compromise(map.next_value()?),
                    "fastest_within" => RawObjective::FastestWithin(map.next_value()?),
                    "least_deviation" => {
                        let _: serde::de::IgnoredAny = map.next_value()?;
                        RawObjective::LeastDeviation
                    }
                    other => return Err(A::Error::unknown_variant(other, OBJECTIVES)),
                };
                if map.next_key::<String>()?.is_some() {
                    return Err(A::Error::custom("give one objective"));
                }
                Ok(out)
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawCompromise {
    /// Cost per degree of |expected deviation|.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub per_deg: f64,
    /// Cost per second of process time (preheat + heating).
    #[schemars(range(min = 0))]
    pub per_s: f64,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawFastest {
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub tolerance_deg: f64,
    /// How sure the choice must be, over the fit's uncertainty, that the
    /// expected deviation is within the tolerance (default 0.9; 0.5 takes
    /// the fit's best estimate).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0, "exclusiveMaximum" = 1))]
    pub confidence: Option<f64>,
}

/// The plan files' JSON Schema, generated from these types.
pub fn schema() -> schemars::Schema {
    schemars::schema_for!(RawPlan)
}
