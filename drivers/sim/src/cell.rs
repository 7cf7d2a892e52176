//! The simulated cell: a [`Cell`] that bends tape as the process model says,
//! on a simulated clock, with the scatter and measurement noise of its cell
//! file, from one seed. The same cell file and seed give the same run,
//! specimen for specimen. It measures with the model its cell file names
//! (crate::measure).

use crate::cellfile::CellFile;
use crate::measure::{Checked, MeasurementModel, Models, Specimen};
use crate::process;
use engine::cell::{BendCommand, BendReport, Cell, CellFault, CellInfo, Measurement};
use engine::kinematics::Bend;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// A bent specimen waiting to be measured.
#[derive(Debug, Clone, Copy)]
struct Bent {
    l_mm: f64,
    alpha_deg: f64,
    beta_deg: f64,
}

pub struct SimCell {
    info: CellInfo,
    cfg: CellFile,
    rng: ChaCha8Rng,
    clock_s: f64,
    /// Specimens (pieces of tape) cut so far: the index of the one being
    /// bent. The batch schedule and the fault injection count these.
    specimens: u64,
    /// The ambient random walk's current offset, °C.
    walk_c: f64,
    walk_at_s: f64,
    preheat_s: Option<f64>,
    bent: Option<Bent>,
    lamp_on: bool,
    faulted: bool,
    /// Injected faults' own random stream.
    fault_rng: ChaCha8Rng,
    seed: u64,
    /// The tape fed for the current specimen, mm (what the camera sees).
    fed_mm: f64,
    /// The measurement the cell file names.
    model: Box<dyn MeasurementModel>,
    /// Every specimen the model measured, with its truth (the injected
    /// failures are not the model's and are left out).
    checked: Vec<Checked>,
}

impl SimCell {
    /// The cell a cell file describes, measuring with the models every
    /// build has (a stereo cell file's measurements fail: see
    /// [`SimCell::with_models`]).
    pub fn new(cfg: CellFile, seed: u64) -> Self {
        Self::with_models(cfg, seed, &Models::default())
    }

    /// The cell a cell file describes, measuring with `models`' model for
    /// the file's `measurement`.
    pub fn with_models(cfg: CellFile, seed: u64, models: &Models) -> Self {
        let model = models.model(&cfg.measurement);
        SimCell {
            info: CellInfo {
                name: cfg.name.clone(),
                kind: cfg.kind.as_str().into(),
                limits: cfg.limits.clone(),
                timing: cfg.timing.clone(),
            },
            cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            clock_s: 0.0,
            specimens: 0,
            walk_c: 0.0,
            walk_at_s: 0.0,
            preheat_s: None,
            bent: None,
            lamp_on: false,
            faulted: false,
            fault_rng: ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_FA17_FA17_FA17),
            seed,
            fed_mm: 0.0,
            model,
            checked: Vec::new(),
        }
    }

    pub fn config(&self) -> &CellFile {
        &self.cfg
    }

    /// Ambient temperature now, °C.
    pub fn ambient_c(&self) -> f64 {
        let e = &self.cfg.environment;
        let hour = e.start_hour + self.clock_s / 3600.0;
        let daily = e.ambient_daily_c * (std::f64::consts::TAU * (hour - 9.0) / 24.0).sin();
        e.ambient_c + daily + self.walk_c
    }

    /// The E50 offset of the batch the current specimen comes from.
    pub fn batch_offset_s(&self) -> f64 {
        let current = self.specimens;
        self.cfg
            .batches
            .iter()
            .filter(|b| current >= b.after_specimens)
            .map(|b| b.e50_offset_s)
            .sum()
    }

    /// The expected achieved β under the current conditions (the truth a
    /// choice is judged against).
    pub fn expected_beta(&self, preheat_s: f64, heating_s: f64, beta_cmd_deg: f64) -> f64 {
        process::expected_beta(
            &self.cfg.process,
            preheat_s,
            heating_s,
            beta_cmd_deg,
            self.ambient_c(),
            self.batch_offset_s(),
        )
    }

    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    fn advance(&mut self, s: f64) {
        self.clock_s += s;
        if self.cfg.real_time > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(s * self.cfg.real_time));
        }
    }

    fn fault(part: &str, message: impl Into<String>) -> CellFault {
        CellFault {
            part: part.into(),
            message: message.into(),
        }
    }
}

impl Cell for SimCell {
    fn info(&self) -> &CellInfo {
        &self.info
    }

    fn clock_s(&self) -> f64 {
        self.clock_s
    }

    fn feed(&mut self, length_mm: f64) -> Result<(), CellFault> {
        if !(length_mm > 0.0 && length_mm <= self.info.limits.length_mm.max) {
            return Err(Self::fault(
                "supply",
                format!("a feed of {length_mm} mm is outside the feed's range"),
            ));
        }
        let dt_h = (self.clock_s - self.walk_at_s) / 3600.0;
        let z = self.normal();
        self.walk_c += self.cfg.environment.ambient_walk_c_per_sqrt_h * dt_h.sqrt() * z;
        self.walk_at_s = self.clock_s;
        // A piece whose cycle faulted is scrapped, not cut: the next feed
        // starts a new one.
        if self.faulted {
            self.faulted = false;
            self.specimens += 1;
        }
        self.bent = None;
        self.preheat_s = None;
        self.fed_mm = length_mm;
        let t = self.info.timing.feed_s(length_mm);
        self.advance(t);
        Ok(())
    }

    fn clamp(&mut self) -> Result<(), CellFault> {
        self.advance(self.info.timing.clamp_s);
        Ok(())
    }

    fn grip(&mut self) -> Result<(), CellFault> {
        self.advance(self.info.timing.grip_s);
        Ok(())
    }

    fn preheat(&mut self, preheat_s: f64) -> Result<(), CellFault> {
        if preheat_s > self.info.limits.max_lamp_on_s {
            return Err(Self::fault("lamp", "preheat beyond the lamp limit refused"));
        }
        self.lamp_on = true;
        self.preheat_s = Some(preheat_s);
        self.advance(preheat_s);
        Ok(())
    }

    fn bend(&mut self, cmd: &BendCommand) -> Result<BendReport, CellFault> {
        let Some(p) = self.preheat_s else {
            self.lamp_on = false;
            return Err(Self::fault("robot", "bend commanded before preheat"));
        };
        if p + cmd.heating_s > self.info.limits.max_lamp_on_s + 1e-9 {
            self.lamp_on = false;
            return Err(Self::fault(
                "lamp",
                "lamp-on time beyond the lamp limit refused",
            ));
        }
        let robot_draw: f64 = rand::Rng::random(&mut self.fault_rng);
        if self.cfg.faults.robot_at_specimens.contains(&self.specimens)
            || robot_draw < self.cfg.faults.robot_rate
        {
            self.lamp_on = false;
            self.faulted = true;
            self.advance(self.info.timing.bend_s(cmd.bend.beta_deg, cmd.heating_s) / 2.0);
            return Err(Self::fault(
                "robot",
                "injected fault: motion stopped during the bend",
            ));
        }
        if cmd.trajectory.poses.len() < 2 {
            self.lamp_on = false;
            return Err(Self::fault("robot", "empty hinge trajectory"));
        }
        let b = cmd.bend.beta_deg;
        let ambient = self.ambient_c();
        let expected = self.expected_beta(p, cmd.heating_s, b);
        let pr = &self.cfg.process;
        let (s_beta, s_alpha, s_l) = (pr.scatter_deg, pr.alpha_scatter_deg, pr.feed_scatter_mm);
        let overheated = process::dose(pr, p, cmd.heating_s) > pr.overheat_s;
        let (zb, za, zl) = (self.normal(), self.normal(), self.normal());
        self.bent = Some(Bent {
            beta_deg: expected + s_beta * zb,
            alpha_deg: cmd.bend.alpha_deg + s_alpha * za,
            l_mm: cmd.bend.l_mm + s_l * zl,
        });
        let t = self.info.timing.bend_s(b, cmd.heating_s);
        self.advance(t);
        self.lamp_on = false;
        Ok(BendReport {
            overheated,
            ambient_c: Some(ambient),
        })
    }

    fn release(&mut self) -> Result<(), CellFault> {
        self.advance(self.info.timing.release_s);
        Ok(())
    }

    fn measure(&mut self) -> Result<Measurement, CellFault> {
        let Some(b) = self.bent else {
            return Err(Self::fault("camera", "nothing to measure"));
        };
        let (zb, za, zl) = (self.normal(), self.normal(), self.normal());
        self.advance(self.info.timing.measure_s);
        let measure_draw: f64 = rand::Rng::random(&mut self.fault_rng);
        if self
            .cfg
            .faults
            .measurement_at_specimens
            .contains(&self.specimens)
            || measure_draw < self.cfg.faults.measurement_rate
        {
            return Ok(Measurement::Failed {
                reason: "injected failure: no reliable bend found".into(),
            });
        }
        let specimen = Specimen {
            bend: Bend {
                l_mm: b.l_mm,
                alpha_deg: b.alpha_deg,
                beta_deg: b.beta_deg,
            },
            fed_mm: self.fed_mm,
            seed: self.seed ^ self.specimens.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            normals: [zl, za, zb],
        };
        let measurement = self.model.measure(&specimen);
        self.checked.push(Checked {
            truth: specimen.bend,
            measurement: measurement.clone(),
        });
        Ok(measurement)
    }

    fn cut(&mut self) -> Result<(), CellFault> {
        self.bent = None;
        self.specimens += 1;
        if self.cfg.faults.crash_after_cycles == Some(self.specimens) {
            // An injected power cut: no unwinding, no cleanup, like the real one.
            std::process::abort();
        }
        self.advance(self.info.timing.cut_s + self.info.timing.return_s);
        Ok(())
    }

    fn safe_stop(&mut self) {
        self.lamp_on = false;
        self.preheat_s = None;
    }
}

impl SimCell {
    /// The bend stopped outside the simulated process (the cell simulator's
    /// robot stopped answering): the piece is scrap, as after a robot fault,
    /// and the next feed starts a new one.
    pub fn abandon_bend(&mut self) {
        self.faulted = true;
    }

    /// Every measurement the cell's model made, beside its truth, in order.
    pub fn checked(&self) -> &[Checked] {
        &self.checked
    }

    /// Whether the simulated lamp is on (for safety tests).
    pub fn lamp_on(&self) -> bool {
        self.lamp_on
    }
}
