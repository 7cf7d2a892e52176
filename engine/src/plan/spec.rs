//! The validated specs of the designs that are more than a static schedule:
//! the adaptive search, the offset-table search and the nightly control. They
//! are plain data, checked by [`super::validate`]; the designs that run them
//! live in [`crate::design`].

use super::Factor;
use super::Objective;
use serde::Serialize;

/// How an adaptive design picks its next specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    Model,
    Golden,
    Bisection,
}

impl Strategy {
    pub const KEYS: [&'static str; 3] = ["model", "golden", "bisection"];

    pub fn from_key(k: &str) -> Option<Strategy> {
        match k {
            "model" => Some(Strategy::Model),
            "golden" => Some(Strategy::Golden),
            "bisection" => Some(Strategy::Bisection),
            _ => None,
        }
    }

    /// Whether the strategy can serve `objective` (with `dims` searched
    /// parameters); the reason when not.
    pub fn serves(&self, objective: &Objective, dims: usize) -> Result<(), String> {
        match (self, objective) {
            (Strategy::Model, _) => Ok(()),
            (_, _) if dims > 1 => Err(format!(
                "strategy `{}` searches one parameter; a search over preheat_s and heating_s needs `strategy: model`",
                self.key()
            )),
            (Strategy::Golden, Objective::FastestWithin { .. }) => Err(
                "strategy `golden` minimises a cost; the `fastest_within` objective needs `bisection` (or `model`)"
                    .into(),
            ),
            (Strategy::Bisection, Objective::FastestWithin { .. }) => Ok(()),
            (Strategy::Bisection, _) => Err(
                "strategy `bisection` finds the shortest time within a tolerance; this objective needs `golden` (or `model`)"
                    .into(),
            ),
            (Strategy::Golden, _) => Ok(()),
        }
    }

    pub fn key(&self) -> &'static str {
        match self {
            Strategy::Model => "model",
            Strategy::Golden => "golden",
            Strategy::Bisection => "bisection",
        }
    }
}

/// A validated adaptive design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AdaptiveSpec {
    /// The searched parameters, canonical order (preheat before heating).
    pub factors: Vec<Factor>,
    /// Each searched parameter's [from, to].
    pub ranges: Vec<[f64; 2]>,
    /// Target angles, searched one after the other.
    pub targets: Vec<f64>,
    pub strategy: Strategy,
    /// Most specimens per target angle.
    pub budget: u32,
    /// Stop when the decision is known to within this many seconds.
    pub resolution_s: Option<f64>,
    /// ... with this confidence (model strategy).
    pub confidence: f64,
    /// Space-filling specimens before the first model fit.
    pub pilot: u32,
    /// Candidate spacing (the lamp timer's useful resolution), s.
    pub step_s: f64,
    /// Noise assumed until replicates measure it, degrees (model-free).
    pub noise_deg: f64,
}

impl AdaptiveSpec {
    pub fn max_cycles(&self) -> usize {
        self.budget as usize * self.targets.len()
    }
}

/// How corrections are derived.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Pooled gain fit with damped, rolled-back validation rounds.
    Fit,
    /// The source paper's rule: after the first round, correct by the mean
    /// error only where it exceeds the threshold; one validation round.
    Threshold { threshold_deg: f64 },
}

/// A validated offset-table design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OffsetSpec {
    pub fulcrums_deg: Vec<f64>,
    pub replicates: u32,
    pub rule: Rule,
    pub validation_replicates: u32,
    pub rounds: u32,
    /// Fraction of each proposed change applied (1 = undamped).
    pub damping: f64,
    /// Validation stops early when every fulcrum's mean error is within this.
    pub tolerance_deg: f64,
    /// Also validate half-way between neighbouring fulcrums.
    pub midpoints: bool,
    pub write: Option<String>,
    /// When the engine places the fulcrums: `fulcrums_deg` is then the pilot
    /// set, refined after the first round.
    pub choose: Option<FulcrumChoice>,
    /// Heating times per angle from this parameter-file (the production
    /// times), instead of the plan's fixed ones.
    pub params: Option<String>,
}

/// The engine places fulcrums within a range and a specimen budget where the
/// error curve bends most, as long as the interpolation error a fulcrum
/// removes is worth its specimens at `cost_per_specimen_deg`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FulcrumChoice {
    pub range_deg: [f64; 2],
    pub budget: usize,
    /// Degrees of interpolation error one specimen is worth.
    pub cost_per_specimen_deg: f64,
}

/// Smallest |β| a chosen fulcrum is put at.
pub const MIN_FULCRUM_DEG: f64 = 10.0;

impl FulcrumChoice {
    /// The pilot fulcrums: each side's ends and middle.
    pub fn pilot(&self) -> Vec<f64> {
        let [lo, hi] = self.range_deg;
        let mut out = Vec::new();
        let half = |x: f64| (x * 2.0).round() / 2.0;
        if lo <= -MIN_FULCRUM_DEG {
            out.extend([lo, half((lo - MIN_FULCRUM_DEG) / 2.0), -MIN_FULCRUM_DEG]);
        }
        if hi >= MIN_FULCRUM_DEG {
            out.extend([MIN_FULCRUM_DEG, half((hi + MIN_FULCRUM_DEG) / 2.0), hi]);
        }
        out.sort_by(f64::total_cmp);
        out.dedup();
        out
    }
}

impl OffsetSpec {
    /// Most specimens the search can use.
    pub fn max_cycles(&self) -> usize {
        if let Some(c) = &self.choose {
            return c.budget;
        }
        self.cycles_for(self.fulcrums_deg.len())
    }

    /// Most specimens the first fulcrums take, before any the engine adds.
    pub fn base_cycles(&self) -> usize {
        self.cycles_for(self.fulcrums_deg.len())
    }

    /// Most specimens with `f` fulcrums (with a midpoint between each
    /// neighbouring pair on a side: at most f − 2 of them).
    pub(crate) fn cycles_for(&self, f: usize) -> usize {
        let mids = if self.midpoints {
            f.saturating_sub(2)
        } else {
            0
        };
        f * self.replicates as usize
            + self.rounds as usize * (f + mids) * self.validation_replicates as usize
    }
}

/// A validated control design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlSpec {
    pub beta_deg: Vec<f64>,
    pub replicates: u32,
    /// The parameter-file whose times are watched.
    pub params: String,
    /// The offset table applied, if any.
    pub offsets: Option<String>,
    /// EWMA weight of the newest night, in (0, 1].
    pub lambda: f64,
    /// The chance that a night on an unchanged cell, its error within the
    /// tolerance, signals; the chart's limits are set from it.
    pub false_alarm_rate: f64,
    /// Errors smaller than this are not worth recalibrating for, however
    /// significant (the limits are never narrower).
    pub tolerance_deg: f64,
    /// Plans run in turn when the chart signals.
    pub recalibrate: Vec<String>,
}

impl ControlSpec {
    pub fn cycles(&self) -> usize {
        self.beta_deg.len() * self.replicates as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strategies_refuse_objectives_they_cannot_serve() {
        let within = Objective::FastestWithin {
            tolerance_deg: 3.0,
            confidence: 0.9,
        };
        let comp = Objective::Compromise {
            per_deg: 1.0,
            per_s: 0.5,
        };
        assert!(Strategy::Golden.serves(&within, 1).is_err());
        assert!(Strategy::Bisection.serves(&comp, 1).is_err());
        assert!(Strategy::Golden.serves(&comp, 2).is_err());
        assert!(Strategy::Model.serves(&within, 2).is_ok());
        assert!(Strategy::Bisection.serves(&within, 1).is_ok());
    }
}
