//! The plan's top level: version, name, material, cell, specimen, the fixed
//! times, the fault policy, the schedule; and the rules between the design
//! and the rest of the plan.

use super::Validator;
use crate::plan::raw::*;
use crate::plan::*;

impl Validator<'_> {
    pub(super) fn plan(&mut self, raw: RawPlan) -> Option<Plan> {
        let cell = self.header(&raw);
        let specimen = self.specimen(&raw.specimen);
        self.fixed(&raw.fixed);
        let design = self.design(&raw.design)?;
        self.times_given(&raw, &design);

        let on_fault = match raw.on_fault {
            None => FaultPolicy::ABORT,
            Some(f) => FaultPolicy {
                retries: f.retries,
                abort: f.then == RawThen::Abort,
            },
        };
        let choose = raw.choose.as_ref().and_then(|c| self.choose(c, &design));
        let mut design = design;
        self.adaptive_choice(&raw, &mut design, choose.as_ref(), specimen.beta_deg);
        if let Some(expr) = &raw.schedule {
            self.schedule(expr);
        }

        let hash = sha256_hex(self.text);
        Some(Plan {
            name: raw.name,
            description: raw.description,
            cell,
            material: raw.material,
            tape_batch: raw.tape_batch,
            seed: raw.seed,
            specimen,
            fixed_preheat_s: raw.fixed.preheat_s,
            fixed_heating_s: raw.fixed.heating_s,
            design,
            on_fault,
            choose,
            schedule: raw.schedule.clone(),
            source: Source {
                file: self.file.to_string(),
                text: self.text.to_string(),
                hash,
            },
        })
    }

    /// Version, name, material and the cell.
    fn header(&mut self, raw: &RawPlan) -> CellRef {
        if raw.version != 1 {
            self.issue(
                "version",
                format!(
                    "plan version {} is not supported; this planrun reads version 1",
                    raw.version
                ),
            );
        }
        if raw.name.trim().is_empty() {
            self.issue("name", "must not be empty");
        } else if !raw
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            self.issue(
                "name",
                "may contain only letters, digits, '_', '-' and '.' (it names run folders)",
            );
        }
        if raw.material.trim().is_empty() {
            self.issue("material", "must not be empty");
        }
        match raw.cell.as_deref() {
            None | Some("sim") => CellRef::Sim,
            Some("") => {
                self.issue("cell", "must be `sim` or the path of a cell file");
                CellRef::Sim
            }
            Some(p) => CellRef::File(p.to_string()),
        }
    }

    fn specimen(&mut self, s: &RawSpecimen) -> Specimen {
        self.positive("specimen.length_mm", s.length_mm, " mm");
        self.positive("specimen.l_mm", s.l_mm, " mm");
        self.finite("specimen.alpha_deg", s.alpha_deg);
        if let Some(b) = s.beta_deg {
            self.finite("specimen.beta_deg", b);
        }
        if s.l_mm >= s.length_mm {
            self.issue(
                "specimen.l_mm",
                format!(
                    "the bending line (l = {} mm) must lie on the strip (length {} mm)",
                    s.l_mm, s.length_mm
                ),
            );
        }
        Specimen {
            length_mm: s.length_mm,
            l_mm: s.l_mm,
            alpha_deg: s.alpha_deg,
            beta_deg: s.beta_deg.unwrap_or(0.0),
        }
    }

    /// The fixed values given (β is the specimen's, not a fixed value).
    fn fixed(&mut self, fixed: &RawFactors<f64>) {
        if fixed.beta_deg.is_some() {
            self.issue(
                "fixed.beta_deg",
                "the target β is the specimen's `beta_deg`; set it there",
            );
        }
        if let Some(p) = fixed.preheat_s {
            self.time("fixed.preheat_s", p);
        }
        if let Some(h) = fixed.heating_s {
            self.time("fixed.heating_s", h);
        }
    }

    /// Each heating time is fixed or varied, once; the target angle is given;
    /// a design on a parameter-file takes no fixed times.
    fn times_given(&mut self, raw: &RawPlan, design: &Design) {
        // An offset table and a control set their own target angles.
        if raw.specimen.beta_deg.is_none()
            && matches!(design, Design::Schedule(_) | Design::Adaptive(_))
            && !design.varies(Factor::BetaDeg)
        {
            self.issue(
                "specimen",
                "give the target `beta_deg` (or vary `beta_deg` in the design)",
            );
        }
        // A control takes its times from the parameter-file.
        let from_params = design.params_file().is_some();
        let times = if from_params {
            vec![]
        } else {
            vec![Factor::PreheatS, Factor::HeatingS]
        };
        if from_params && (raw.fixed.preheat_s.is_some() || raw.fixed.heating_s.is_some()) {
            self.issue(
                "fixed",
                "the heating times come from the parameter-file (`params`); remove `fixed`",
            );
        }
        for f in times {
            let fixed = match f {
                Factor::PreheatS => raw.fixed.preheat_s,
                _ => raw.fixed.heating_s,
            };
            match (design.varies(f), fixed.is_some()) {
                (true, true) => self.issue(
                    &format!("fixed.{}", f.key()),
                    format!("{f} is both fixed and varied by the design; remove one"),
                ),
                (false, false) => self.issue(
                    "fixed",
                    format!("{f} is neither fixed nor varied: give `fixed.{f}`"),
                ),
                _ => {}
            }
        }
    }

    /// An adaptive design searches for the plan's choice, with a strategy that
    /// serves its objective; without target angles, it searches the specimen's.
    fn adaptive_choice(
        &mut self,
        raw: &RawPlan,
        design: &mut Design,
        choose: Option<&Choose>,
        specimen_beta_deg: f64,
    ) {
        if let Design::Adaptive(a) = design {
            if a.targets.is_empty() {
                a.targets = vec![specimen_beta_deg];
            }
            match (&raw.choose, choose) {
                (None, _) => self.issue(
                    "design.adaptive",
                    "an adaptive design searches for the plan's choice: add a `choose:` section with the objective",
                ),
                (Some(_), Some(c)) => {
                    if let Err(e) = a.strategy.serves(&c.objective, a.factors.len()) {
                        self.issue("design.adaptive.strategy", e);
                    }
                }
                _ => {}
            }
        }
    }

    fn schedule(&mut self, expr: &str) {
        use std::str::FromStr;
        if let Err(e) = croner::Cron::from_str(expr) {
            self.issue(
                "schedule",
                format!("not a cron expression ({e}); e.g. `0 2 * * *` for 02:00 every night"),
            );
        }
    }
}
