//! Which design a plan gives, and the static designs (sweep, factorial).

use super::{MAX_CYCLES, Validator};
use crate::plan::raw::*;
use crate::plan::*;

impl Validator<'_> {
    pub(super) fn design(&mut self, raw: &RawDesign) -> Option<Design> {
        if let Some(c) = &raw.control {
            if raw.sweep.is_some() || raw.factorial.is_some() || raw.offset_table.is_some() {
                self.issue(
                    "design",
                    "give one of `sweep`, `factorial`, `offset_table` or `control`",
                );
                return None;
            }
            return self.control(c);
        }
        if let Some(o) = &raw.offset_table {
            if raw.sweep.is_some() || raw.factorial.is_some() {
                self.issue(
                    "design",
                    "give one of `sweep`, `factorial` or `offset_table`",
                );
                return None;
            }
            if raw.replicates.is_some() {
                self.issue(
                    "design.replicates",
                    "an offset table has its own `replicates`",
                );
            }
            let spec = self.offset(o)?;
            let order = match &raw.order {
                Some(o) if o.randomise => Order::Randomised { seed: o.seed },
                _ => Order::AsWritten,
            };
            return Some(Design::OffsetTable(OffsetDesign { spec, order }));
        }
        if let Some(a) = &raw.adaptive {
            if raw.sweep.is_some() || raw.factorial.is_some() {
                self.issue(
                    "design",
                    "give one of `sweep`, `factorial`, `offset_table`, `control` or `adaptive`",
                );
                return None;
            }
            if raw.replicates.is_some() {
                self.issue(
                    "design.replicates",
                    "an adaptive design decides its own replicates",
                );
            }
            if raw.order.is_some() {
                self.issue(
                    "design.order",
                    "an adaptive design runs its specimens in the order it picks them",
                );
            }
            return self.adaptive(a);
        }
        self.static_design(raw)
    }

    /// A sweep (one factor) or a factorial (several).
    fn static_design(&mut self, raw: &RawDesign) -> Option<Design> {
        let (kind, factors, key) = match (&raw.sweep, &raw.factorial) {
            (Some(s), None) => (StaticKind::Sweep, s, "design.sweep"),
            (None, Some(f)) => (StaticKind::Factorial, f, "design.factorial"),
            (Some(_), Some(_)) => {
                self.issue("design", "give either `sweep` or `factorial`, not both");
                return None;
            }
            (None, None) => {
                self.issue(
                    "design",
                    "no design: give `sweep` (one parameter), `factorial` (several) or `offset_table`",
                );
                return None;
            }
        };
        let mut levels = Vec::new();
        for (f, r) in [
            (Factor::PreheatS, &factors.preheat_s),
            (Factor::HeatingS, &factors.heating_s),
            (Factor::BetaDeg, &factors.beta_deg),
        ] {
            if let Some(r) = r {
                let path = format!("{key}.{}", f.key());
                if let Some(l) = self.levels(&path, f, r) {
                    levels.push(FactorLevels {
                        factor: f,
                        levels: l,
                    });
                }
            }
        }
        let given = [&factors.preheat_s, &factors.heating_s, &factors.beta_deg]
            .iter()
            .filter(|r| r.is_some())
            .count();
        if given == 0 {
            self.issue(
                key,
                "varies no parameter: name one of preheat_s, heating_s, beta_deg",
            );
        }
        if kind == StaticKind::Sweep && given > 1 {
            self.issue(
                key,
                "a sweep varies one parameter; use `factorial` to vary several",
            );
        }
        let replicates = raw.replicates.unwrap_or(1);
        if replicates == 0 {
            self.issue("design.replicates", "must be at least 1");
        }
        let order = self.order(raw.order.as_ref());
        if levels.len() != given {
            return None;
        }
        let design = Design::Schedule(StaticDesign {
            kind,
            factors: levels,
            replicates,
            order,
        });
        if design.cycles() > MAX_CYCLES {
            self.issue(
                "design",
                format!(
                    "expands to {} cycles, more than the {MAX_CYCLES} allowed",
                    design.cycles()
                ),
            );
        }
        Some(design)
    }

    /// A static design's order: as written, or randomised with an optional seed.
    fn order(&mut self, order: Option<&RawOrder>) -> Order {
        match order {
            Some(o) if o.randomise => Order::Randomised { seed: o.seed },
            Some(o) => {
                if o.seed.is_some() {
                    self.issue(
                        "design.order.seed",
                        "a seed without `randomise: true` has no effect",
                    );
                }
                Order::AsWritten
            }
            None => Order::AsWritten,
        }
    }
}
