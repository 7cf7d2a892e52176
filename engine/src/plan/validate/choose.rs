//! The choice: which parameter, the objective, the model, where it writes.

use super::Validator;
use crate::error::Issue;
use crate::locate::nearest;
use crate::plan::raw::*;
use crate::plan::*;

impl Validator<'_> {
    pub(super) fn choose(&mut self, c: &RawChoose, design: &Design) -> Option<Choose> {
        let params = self.chosen_factors(&c.parameter.0, design)?;
        let surface = match params.len() {
            1 => false,
            2 => true,
            _ => {
                self.issue(
                    "choose.parameter",
                    "name one parameter, or both `[preheat_s, heating_s]`",
                );
                return None;
            }
        };
        let parameter = if surface { Factor::HeatingS } else { params[0] };
        if let Design::Adaptive(a) = design
            && a.factors.len() != params.len()
        {
            self.issue(
                "choose.parameter",
                format!(
                    "the adaptive design searches {}; choose the same parameter(s)",
                    a.factors
                        .iter()
                        .map(|f| f.key())
                        .collect::<Vec<_>>()
                        .join(" and ")
                ),
            );
            return None;
        }
        let objective = self.objective(&c.objective, "choose.objective");
        let model = self.model(c.model.as_deref())?;
        if let Some(w) = &c.write
            && w.trim().is_empty()
        {
            self.issue("choose.write", "must be a file path");
        }
        let calibration = match &c.calibration {
            Some(k) => self.calibration(k, &objective),
            None => Calibration::NONE,
        };
        Some(Choose {
            parameter,
            surface,
            objective,
            model,
            bootstrap: c.bootstrap.unwrap_or(200),
            write: c.write.clone(),
            calibration,
        })
    }

    /// A calibration's factor is positive; its knots run from share 0 to 1,
    /// shares increasing and chances non-decreasing within [0, 1], and exist
    /// only for a `fastest_within` objective.
    fn calibration(&mut self, k: &RawCalibration, objective: &Objective) -> Calibration {
        let path = "choose.calibration";
        let interval_scale = k.interval_scale.unwrap_or(1.0);
        if self.finite(&format!("{path}.interval_scale"), interval_scale) && interval_scale <= 0.0 {
            self.issue(
                &format!("{path}.interval_scale"),
                format!("must be greater than zero (got {interval_scale})"),
            );
        }
        let within = self.knots(&k.within, &format!("{path}.within"), objective);
        let fallback = self.knots(&k.fallback, &format!("{path}.fallback"), objective);
        Calibration {
            interval_scale,
            within,
            fallback,
            source: k.source.clone(),
        }
    }

    /// A map from the share within the tolerance to a chance.
    fn knots(&mut self, k: &Option<Vec<[f64; 2]>>, key: &str, o: &Objective) -> Vec<(f64, f64)> {
        let Some(k) = k else { return Vec::new() };
        let knots: Vec<(f64, f64)> = k.iter().map(|q| (q[0], q[1])).collect();
        if !matches!(o, Objective::FastestWithin { .. }) {
            self.issue(
                key,
                "maps the share within the tolerance: only a `fastest_within` objective has one",
            );
            return Vec::new();
        }
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        let rising = knots
            .windows(2)
            .all(|w| w[1].0 > w[0].0 && w[1].1 >= w[0].1);
        if knots.len() < 2
            || knots[0].0 != 0.0
            || knots[knots.len() - 1].0 != 1.0
            || !knots.iter().all(|q| unit(q.0) && unit(q.1))
            || !rising
        {
            self.issue(
                key,
                "expected [share, chance] pairs within 0..1 from share 0 to share 1, shares increasing and chances not decreasing",
            );
        }
        knots
    }

    /// The parameters `choose` names: process times the design varies, each
    /// once.
    fn chosen_factors(&mut self, names: &[String], design: &Design) -> Option<Vec<Factor>> {
        let keys = Factor::ALL.map(|f| f.key());
        let mut params = Vec::new();
        for name in names {
            let Some(f) = Factor::from_key(name) else {
                self.issues.push(Issue {
                    suggestion: nearest(name, keys).map(str::to_string),
                    ..self.located("choose.parameter", format!("unknown parameter `{name}`"))
                });
                return None;
            };
            if f == Factor::BetaDeg {
                self.issue(
                    "choose.parameter",
                    "β is the target, not a process parameter to choose",
                );
                return None;
            }
            if !design.varies(f) {
                self.issue(
                    "choose.parameter",
                    format!("the design does not vary {f}, so there is nothing to choose"),
                );
                return None;
            }
            if params.contains(&f) {
                self.issue("choose.parameter", format!("{f} is named twice"));
                return None;
            }
            params.push(f);
        }
        Some(params)
    }

    fn model(&mut self, name: Option<&str>) -> Option<ModelSelect> {
        match name {
            None | Some("auto") => Some(ModelSelect::Auto),
            Some("logistic") => Some(ModelSelect::Logistic),
            Some("threshold_exp") => Some(ModelSelect::ThresholdExp),
            Some("threshold_hyp") => Some(ModelSelect::ThresholdHyp),
            Some("shape") => Some(ModelSelect::Shape),
            Some(other) => {
                self.issues.push(Issue {
                    suggestion: nearest(other, ModelSelect::KEYS).map(str::to_string),
                    ..self.located(
                        "choose.model",
                        format!(
                            "unknown model `{other}`; expected one of {}",
                            ModelSelect::KEYS.join(", ")
                        ),
                    )
                });
                None
            }
        }
    }

    pub(super) fn objective(&mut self, o: &RawObjective, key: &str) -> Objective {
        match o {
            RawObjective::LeastDeviation => Objective::LeastDeviation,
            RawObjective::Compromise(k) => {
                for (p, x) in [("per_deg", k.per_deg), ("per_s", k.per_s)] {
                    let path = format!("{key}.compromise.{p}");
                    if self.finite(&path, x) && x < 0.0 {
                        self.issue(&path, "a cost cannot be negative");
                    }
                }
                if k.per_deg <= 0.0 {
                    self.issue(
                        &format!("{key}.compromise.per_deg"),
                        "must be greater than zero, or accuracy would not count",
                    );
                }
                Objective::Compromise {
                    per_deg: k.per_deg,
                    per_s: k.per_s,
                }
            }
            RawObjective::FastestWithin(t) => {
                self.positive(
                    &format!("{key}.fastest_within.tolerance_deg"),
                    t.tolerance_deg,
                    "°",
                );
                let confidence = t.confidence.unwrap_or(0.9);
                if !(confidence > 0.0 && confidence < 1.0) {
                    self.issue(
                        &format!("{key}.fastest_within.confidence"),
                        format!("must be between 0 and 1 (got {confidence})"),
                    );
                }
                Objective::FastestWithin {
                    tolerance_deg: t.tolerance_deg,
                    confidence,
                }
            }
        }
    }
}
