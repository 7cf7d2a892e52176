//! Raw plan → validated plan. Every rule that can be checked without a cell is
//! checked here, and all broken rules are reported at once, each with its key
//! path and position. Rules that need the cell (angle limits, the lamp limit)
//! are in [`check_against_cell`], run before the first cycle.

use super::raw::*;
use super::*;
use crate::error::{Error, Issue};
use crate::limits::CellLimits;
use crate::locate::{issue_at, nearest};
use crate::yaml;

/// Upper bound on a design's size: far beyond any real plan, low enough that a
/// typo in a step cannot fill the disk.
pub const MAX_CYCLES: usize = 10_000_000;

/// Parses and validates plan `text` read from `file`.
pub fn parse(file: &str, text: &str) -> Result<Plan, Error> {
    let raw: RawPlan = yaml::parse_file(file, text)?;
    let mut v = Validator::new(file, text);
    let plan = v.plan(raw);
    match plan {
        Some(p) if v.issues.is_empty() => Ok(p),
        _ => Err(v.into_error()),
    }
}

/// Parses an objective written as in a plan's `choose.objective` (e.g.
/// `{compromise: {per_deg: 1, per_s: 0.25}}`), for commands that choose again.
pub fn parse_objective(what: &str, text: &str) -> Result<Objective, Error> {
    let raw: RawObjective = yaml::parse_file(what, text)?;
    let mut v = Validator::new(what, text);
    let o = v.objective(&raw, "objective");
    if v.issues.is_empty() {
        Ok(o)
    } else {
        Err(v.into_error())
    }
}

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

struct Validator<'a> {
    file: &'a str,
    text: &'a str,
    issues: Vec<Issue>,
}

impl<'a> Validator<'a> {
    fn new(file: &'a str, text: &'a str) -> Self {
        Validator {
            file,
            text,
            issues: Vec::new(),
        }
    }

    fn issue(&mut self, path: &str, message: impl Into<String>) {
        self.issues.push(issue_at(self.text, path, message));
    }

    fn into_error(self) -> Error {
        Error::Invalid {
            file: self.file.to_string(),
            issues: self.issues,
        }
    }

    fn finite(&mut self, path: &str, x: f64) -> bool {
        if x.is_finite() {
            true
        } else {
            self.issue(path, "must be a finite number");
            false
        }
    }

    fn time(&mut self, path: &str, x: f64) {
        if self.finite(path, x) && x < 0.0 {
            self.issue(path, format!("a time cannot be negative (got {x} s)"));
        }
    }

    fn positive(&mut self, path: &str, x: f64, unit: &str) {
        if self.finite(path, x) && x <= 0.0 {
            self.issue(path, format!("must be greater than zero (got {x}{unit})"));
        }
    }

    fn plan(&mut self, raw: RawPlan) -> Option<Plan> {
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
        let cell = match raw.cell.as_deref() {
            None | Some("sim") => CellRef::Sim,
            Some("") => {
                self.issue("cell", "must be `sim` or the path of a cell file");
                CellRef::Sim
            }
            Some(p) => CellRef::File(p.to_string()),
        };

        let s = &raw.specimen;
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
        let specimen = Specimen {
            length_mm: s.length_mm,
            l_mm: s.l_mm,
            alpha_deg: s.alpha_deg,
            beta_deg: s.beta_deg.unwrap_or(0.0),
        };

        if raw.fixed.beta_deg.is_some() {
            self.issue(
                "fixed.beta_deg",
                "the target β is the specimen's `beta_deg`; set it there",
            );
        }
        if let Some(p) = raw.fixed.preheat_s {
            self.time("fixed.preheat_s", p);
        }
        if let Some(h) = raw.fixed.heating_s {
            self.time("fixed.heating_s", h);
        }

        let design = self.design(&raw.design)?;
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

        let on_fault = match raw.on_fault {
            None => FaultPolicy::ABORT,
            Some(f) => FaultPolicy {
                retries: f.retries,
                abort: f.then == RawThen::Abort,
            },
        };
        let choose = raw.choose.as_ref().and_then(|c| self.choose(c, &design));
        let mut design = design;
        if let Design::Adaptive(a) = &mut design {
            if a.targets.is_empty() {
                a.targets = vec![specimen.beta_deg];
            }
            match (&raw.choose, &choose) {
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
        if let Some(expr) = &raw.schedule {
            use std::str::FromStr;
            if let Err(e) = croner::Cron::from_str(expr) {
                self.issue(
                    "schedule",
                    format!("not a cron expression ({e}); e.g. `0 2 * * *` for 02:00 every night"),
                );
            }
        }

        let hash = super::sha256_hex(self.text);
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

    fn design(&mut self, raw: &RawDesign) -> Option<Design> {
        if let Some(c) = &raw.control {
            if raw.sweep.is_some() || raw.factorial.is_some() || raw.offset_table.is_some() {
                self.issue(
                    "design",
                    "give one of `sweep`, `factorial`, `offset_table` or `control`",
                );
                return None;
            }
            let key = "design.control";
            let mut ok = true;
            for (i, b) in c.beta_deg.iter().enumerate() {
                if !self.finite(&format!("{key}.beta_deg[{i}]"), *b) || b.abs() < 3.0 {
                    self.issue(
                        &format!("{key}.beta_deg"),
                        format!("{b}° is not a control angle (|β| ≥ 3°)"),
                    );
                    ok = false;
                }
            }
            if c.beta_deg.is_empty() {
                self.issue(
                    &format!("{key}.beta_deg"),
                    "is empty: give at least one angle",
                );
                ok = false;
            }
            let e = c.ewma.clone().unwrap_or(RawEwma {
                lambda: None,
                limit_sigma: None,
                tolerance_deg: None,
            });
            let tolerance = e.tolerance_deg.unwrap_or(0.5);
            if !(tolerance.is_finite() && tolerance >= 0.0) {
                self.issue(&format!("{key}.ewma.tolerance_deg"), "cannot be negative");
                ok = false;
            }
            let lambda = e.lambda.unwrap_or(0.3);
            let limit = e.limit_sigma.unwrap_or(3.0);
            if !(lambda > 0.0 && lambda <= 1.0) {
                self.issue(
                    &format!("{key}.ewma.lambda"),
                    format!("must be in (0, 1] (got {lambda})"),
                );
                ok = false;
            }
            if !(limit.is_finite() && limit > 0.0) {
                self.issue(
                    &format!("{key}.ewma.limit_sigma"),
                    "must be greater than zero",
                );
                ok = false;
            }
            let replicates = c.replicates.unwrap_or(3);
            if replicates == 0 {
                self.issue(&format!("{key}.replicates"), "must be at least 1");
                ok = false;
            }
            if !ok {
                return None;
            }
            return Some(Design::Control(ControlSpec {
                beta_deg: c.beta_deg.clone(),
                replicates,
                params: c.params.clone(),
                offsets: c.offsets.clone(),
                lambda,
                limit_sigma: limit,
                tolerance_deg: tolerance,
                recalibrate: c.recalibrate.clone(),
            }));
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
        let order = match &raw.order {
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
        };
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

    fn adaptive(&mut self, a: &RawAdaptive) -> Option<Design> {
        let key = "design.adaptive";
        let mut ok = true;
        let mut factors = Vec::new();
        let mut ranges = Vec::new();
        for (f, span) in [
            (Factor::PreheatS, &a.preheat_s),
            (Factor::HeatingS, &a.heating_s),
        ] {
            let Some(r) = span else { continue };
            let path = format!("{key}.{}", f.key());
            let good = self.finite(&format!("{path}.from"), r.from)
                & self.finite(&format!("{path}.to"), r.to);
            if good && r.from < 0.0 {
                self.issue(&format!("{path}.from"), "a time cannot be negative");
                ok = false;
            } else if good && r.to <= r.from {
                self.issue(
                    &format!("{path}.to"),
                    format!("must be greater than `from` ({})", r.from),
                );
                ok = false;
            }
            ok &= good;
            factors.push(FactorLevels {
                factor: f,
                levels: vec![r.from, r.to],
            });
            ranges.push([r.from, r.to]);
        }
        if factors.is_empty() {
            self.issue(
                key,
                "searches no parameter: give `heating_s: {from, to}` and/or `preheat_s: {from, to}`",
            );
            return None;
        }
        let dims = factors.len();
        let strategy = match a.strategy.as_deref() {
            None => Strategy::Model,
            Some(k) => match Strategy::from_key(k) {
                Some(s) => s,
                None => {
                    self.issues.push(Issue {
                        suggestion: nearest(k, Strategy::KEYS).map(str::to_string),
                        ..self.located(
                            &format!("{key}.strategy"),
                            format!(
                                "unknown strategy `{k}`; expected one of {}",
                                Strategy::KEYS.join(", ")
                            ),
                        )
                    });
                    return None;
                }
            },
        };
        let pilot = a.pilot.unwrap_or(if dims == 1 { 3 } else { 6 });
        let least_pilot = if dims == 1 { 3 } else { 5 };
        if strategy == Strategy::Model && pilot < least_pilot {
            self.issue(
                &format!("{key}.pilot"),
                format!(
                    "at least {least_pilot} pilot specimens are needed to fit the first model over {dims} parameter(s)"
                ),
            );
            ok = false;
        }
        let budget = match a.budget {
            None => {
                self.issue(
                    key,
                    "an adaptive design needs a specimen budget: add `budget: N` (the most specimens per target angle)",
                );
                return None;
            }
            Some(0) => {
                self.issue(&format!("{key}.budget"), "must be at least 1");
                return None;
            }
            Some(b) => b,
        };
        if strategy == Strategy::Model && budget <= pilot {
            self.issue(
                &format!("{key}.budget"),
                format!("{budget} leaves no specimen after the {pilot} pilot specimens"),
            );
            ok = false;
        }
        let step_s = a.step_s.unwrap_or(0.05);
        if !(step_s.is_finite() && step_s > 0.0) {
            self.issue(&format!("{key}.step_s"), "must be greater than zero");
            ok = false;
        }
        let noise_deg = a.noise_deg.unwrap_or(0.8);
        if !(noise_deg.is_finite() && noise_deg > 0.0) {
            self.issue(&format!("{key}.noise_deg"), "must be greater than zero");
            ok = false;
        }
        let (resolution_s, confidence) = match &a.stop {
            None => (None, 0.9),
            Some(st) => {
                if let Some(r) = st.resolution_s
                    && !(r.is_finite() && r > 0.0)
                {
                    self.issue(
                        &format!("{key}.stop.resolution_s"),
                        "must be greater than zero",
                    );
                    ok = false;
                }
                let c = st.confidence.unwrap_or(0.9);
                if !(c > 0.0 && c < 1.0) {
                    self.issue(
                        &format!("{key}.stop.confidence"),
                        format!("must be between 0 and 1 (got {c})"),
                    );
                    ok = false;
                }
                if st.confidence.is_some() && st.resolution_s.is_none() {
                    self.issue(
                        &format!("{key}.stop"),
                        "a confidence needs the `resolution_s` it is about",
                    );
                    ok = false;
                }
                (st.resolution_s, c)
            }
        };
        let mut targets = Vec::new();
        if let Some(r) = &a.beta_deg {
            let path = format!("{key}.beta_deg");
            if let Some(l) = self.levels(&path, Factor::BetaDeg, r) {
                for b in &l {
                    if b.abs() < 3.0 {
                        self.issue(&path, format!("{b}° is too small a target to search for"));
                        ok = false;
                    }
                }
                targets = l.clone();
                factors.push(FactorLevels {
                    factor: Factor::BetaDeg,
                    levels: l,
                });
            } else {
                ok = false;
            }
        }
        if !ok {
            return None;
        }
        Some(Design::Adaptive(AdaptiveSpec {
            factors: factors
                .iter()
                .map(|f| f.factor)
                .filter(|f| *f != Factor::BetaDeg)
                .collect(),
            ranges,
            // Filled in from the specimen when the design gives none.
            targets,
            strategy,
            budget,
            resolution_s,
            confidence,
            pilot,
            step_s,
            noise_deg,
        }))
    }

    fn offset(&mut self, o: &RawOffsetTable) -> Option<OffsetSpec> {
        let key = "design.offset_table";
        let mut ok = true;
        let choice = match (&o.fulcrums_deg, &o.fulcrums) {
            (Some(_), Some(_)) | (None, None) => {
                self.issue(key, "give either `fulcrums_deg` (the angles) or `fulcrums` (a range and a budget for the engine to place them)");
                return None;
            }
            (Some(_), None) => None,
            (None, Some(c)) => {
                let range = match c.range_deg.as_slice() {
                    [lo, hi]
                        if lo.is_finite()
                            && hi.is_finite()
                            && lo < hi
                            && (*lo <= -10.0 || *hi >= 10.0) =>
                    {
                        [*lo, *hi]
                    }
                    _ => {
                        self.issue(
                            &format!("{key}.fulcrums.range_deg"),
                            "must be [from, to] with from < to, reaching |β| ≥ 10°",
                        );
                        return None;
                    }
                };
                let cost = c.cost_per_specimen_deg.unwrap_or(0.01);
                if !(cost.is_finite() && cost >= 0.0) {
                    self.issue(
                        &format!("{key}.fulcrums.cost_per_specimen_deg"),
                        "cannot be negative",
                    );
                    return None;
                }
                Some(FulcrumChoice {
                    range_deg: range,
                    budget: c.budget as usize,
                    cost_per_specimen_deg: cost,
                })
            }
        };
        let fulcrums = match &choice {
            Some(c) => c.pilot(),
            None => o.fulcrums_deg.clone().unwrap_or_default(),
        };
        if fulcrums.is_empty() {
            self.issue(
                &format!("{key}.fulcrums_deg"),
                "is empty: give at least one angle",
            );
            return None;
        }
        let mut sorted = fulcrums.clone();
        sorted.sort_by(f64::total_cmp);
        for (i, t) in fulcrums.iter().enumerate() {
            let p = format!("{key}.fulcrums_deg[{i}]");
            if !self.finite(&p, *t) {
                ok = false;
            } else if t.abs() < 3.0 {
                self.issue(
                    &format!("{key}.fulcrums_deg"),
                    format!("{t}° is too small a bend to correct (|β| ≥ 3°)"),
                );
                ok = false;
            }
        }
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            self.issue(&format!("{key}.fulcrums_deg"), "lists an angle twice");
            ok = false;
        }
        let replicates = o.replicates.unwrap_or(3);
        if replicates == 0 {
            self.issue(&format!("{key}.replicates"), "must be at least 1");
            ok = false;
        }
        let v = o.validation.clone().unwrap_or(RawValidation {
            replicates: None,
            rounds: None,
            damping: None,
            tolerance_deg: None,
            midpoints: None,
        });
        let damping = v.damping.unwrap_or(1.0);
        if !(damping > 0.0 && damping <= 1.0) {
            self.issue(
                &format!("{key}.validation.damping"),
                format!("must be in (0, 1] (got {damping})"),
            );
            ok = false;
        }
        for (k, x) in [("replicates", v.replicates), ("rounds", v.rounds)] {
            if x == Some(0) {
                self.issue(&format!("{key}.validation.{k}"), "must be at least 1");
                ok = false;
            }
        }
        let tolerance = v.tolerance_deg.unwrap_or(0.3);
        if !(tolerance.is_finite() && tolerance > 0.0) {
            self.issue(
                &format!("{key}.validation.tolerance_deg"),
                "must be greater than zero",
            );
            ok = false;
        }
        let rule = match (o.rule.unwrap_or(RawRule::Fit), o.threshold_deg) {
            (RawRule::Fit, Some(_)) => {
                self.issue(
                    &format!("{key}.threshold_deg"),
                    "applies to `rule: paper` only",
                );
                ok = false;
                Rule::Fit
            }
            (RawRule::Fit, None) => Rule::Fit,
            (RawRule::Paper, t) => Rule::Threshold {
                threshold_deg: t.unwrap_or(1.5),
            },
        };
        if let Some(w) = &o.write
            && w.trim().is_empty()
        {
            self.issue(&format!("{key}.write"), "must be a file path");
            ok = false;
        }
        let spec = OffsetSpec {
            fulcrums_deg: sorted,
            replicates,
            rule,
            validation_replicates: v.replicates.unwrap_or(3),
            rounds: v.rounds.unwrap_or(3),
            damping,
            tolerance_deg: tolerance,
            midpoints: v.midpoints.unwrap_or(true),
            write: o.write.clone(),
            choose: choice,
            params: o.params.clone(),
        };
        if let Some(c) = &spec.choose
            && spec.base_cycles() > c.budget
        {
            self.issue(
                &format!("{key}.fulcrums.budget"),
                format!(
                    "{} specimens cannot cover the pilot fulcrums and their validation ({} needed)",
                    c.budget,
                    spec.base_cycles()
                ),
            );
            ok = false;
        }
        ok.then_some(spec)
    }

    fn levels(&mut self, path: &str, f: Factor, r: &RawRange) -> Option<Vec<f64>> {
        let ranged = r.from.is_some() || r.to.is_some() || r.step.is_some();
        let levels = match (&r.values, ranged) {
            (Some(_), true) => {
                self.issue(path, "give either `values` or `from`/`to`/`step`, not both");
                return None;
            }
            (None, false) => {
                self.issue(path, "give `values: [...]` or `from`, `to` and `step`");
                return None;
            }
            (Some(v), false) => {
                if v.is_empty() {
                    self.issue(
                        &format!("{path}.values"),
                        "is empty: give at least one value",
                    );
                    return None;
                }
                v.clone()
            }
            (None, true) => {
                let (Some(from), Some(to), Some(step)) = (r.from, r.to, r.step) else {
                    let missing: Vec<&str> = [("from", r.from), ("to", r.to), ("step", r.step)]
                        .iter()
                        .filter(|(_, x)| x.is_none())
                        .map(|(k, _)| *k)
                        .collect();
                    self.issue(
                        path,
                        format!(
                            "a range needs `from`, `to` and `step`; missing {}",
                            missing.join(", ")
                        ),
                    );
                    return None;
                };
                let ok = [("from", from), ("to", to), ("step", step)]
                    .iter()
                    .all(|(k, x)| self.finite(&format!("{path}.{k}"), *x));
                if !ok {
                    return None;
                }
                if step == 0.0 {
                    self.issue(&format!("{path}.step"), "a step of zero never reaches `to`");
                    return None;
                }
                if (to - from) * step < 0.0 {
                    self.issue(
                        path,
                        format!("the range from {from} to {to} with step {step} is empty (the step points away from `to`)"),
                    );
                    return None;
                }
                let n = ((to - from) / step + 1e-9).floor();
                if n + 1.0 > MAX_CYCLES as f64 {
                    self.issue(
                        &format!("{path}.step"),
                        format!("gives {} levels; the step is too small", n + 1.0),
                    );
                    return None;
                }
                // Rounded so that 0.1-steps give 0.3, not 0.30000000000000004.
                (0..=n as usize)
                    .map(|i| ((from + i as f64 * step) * 1e9).round() / 1e9)
                    .collect()
            }
        };
        let mut ok = true;
        for (i, x) in levels.iter().enumerate() {
            let p = format!("{path}.values[{i}]");
            if !self.finite(&p, *x) {
                ok = false;
            } else if f.is_time() && *x < 0.0 {
                self.issue(path, format!("a time cannot be negative (got {x} s)"));
                ok = false;
            }
        }
        let mut sorted = levels.clone();
        sorted.sort_by(f64::total_cmp);
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            self.issue(
                path,
                "lists a value twice; use `replicates` to repeat points",
            );
            ok = false;
        }
        ok.then_some(levels)
    }

    fn choose(&mut self, c: &RawChoose, design: &Design) -> Option<Choose> {
        let keys = Factor::ALL.map(|f| f.key());
        let names = &c.parameter.0;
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
        let model = match c.model.as_deref() {
            None | Some("auto") => ModelSelect::Auto,
            Some("logistic") => ModelSelect::Logistic,
            Some("threshold_exp") => ModelSelect::ThresholdExp,
            Some("threshold_hyp") => ModelSelect::ThresholdHyp,
            Some("shape") => ModelSelect::Shape,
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
                return None;
            }
        };
        if let Some(w) = &c.write
            && w.trim().is_empty()
        {
            self.issue("choose.write", "must be a file path");
        }
        Some(Choose {
            parameter,
            surface,
            objective,
            model,
            bootstrap: c.bootstrap.unwrap_or(200),
            write: c.write.clone(),
        })
    }

    fn objective(&mut self, o: &RawObjective, key: &str) -> Objective {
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

    fn located(&self, path: &str, message: String) -> Issue {
        issue_at(self.text, path, message)
    }
}
