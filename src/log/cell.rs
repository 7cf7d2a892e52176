//! A cell that logs what it is commanded: every lamp change and every fault,
//! for any cell (simulated or remote), so that the drivers need no logging
//! of their own.

use engine::cell::{BendCommand, BendReport, Cell, CellFault, CellInfo, Measurement};

pub struct LoggedCell(pub Box<dyn Cell>);

/// Logs a step's fault (the interpreter records it and applies the plan's
/// policy; the log keeps it for the people looking after the cell).
fn logged<T>(step: &str, r: Result<T, CellFault>) -> Result<T, CellFault> {
    if let Err(f) = &r {
        tracing::warn!(target: "planrun::fault", step, part = %f.part, reason = %f.message, "cell fault");
    }
    r
}

impl Cell for LoggedCell {
    fn info(&self) -> &CellInfo {
        self.0.info()
    }

    fn clock_s(&self) -> f64 {
        self.0.clock_s()
    }

    fn feed(&mut self, length_mm: f64) -> Result<(), CellFault> {
        logged("feed", self.0.feed(length_mm))
    }

    fn clamp(&mut self) -> Result<(), CellFault> {
        logged("clamp", self.0.clamp())
    }

    fn grip(&mut self) -> Result<(), CellFault> {
        logged("grip", self.0.grip())
    }

    fn preheat(&mut self, preheat_s: f64) -> Result<(), CellFault> {
        tracing::info!(target: "planrun::lamp", lamp = "on", preheat_s, "lamp on: preheat");
        logged("preheat", self.0.preheat(preheat_s))
    }

    fn bend(&mut self, cmd: &BendCommand) -> Result<BendReport, CellFault> {
        tracing::info!(
            target: "planrun::lamp",
            lamp = "on",
            heating_s = cmd.heating_s,
            beta_cmd_deg = cmd.bend.beta_deg,
            "lamp on: heating while the robot bends"
        );
        let r = logged("bend", self.0.bend(cmd));
        if r.is_ok() {
            tracing::info!(target: "planrun::lamp", lamp = "off", "lamp off: heating done");
        }
        r
    }

    fn release(&mut self) -> Result<(), CellFault> {
        logged("release", self.0.release())
    }

    fn measure(&mut self) -> Result<Measurement, CellFault> {
        logged("measure", self.0.measure())
    }

    fn cut(&mut self) -> Result<(), CellFault> {
        logged("cut", self.0.cut())
    }

    fn safe_stop(&mut self) {
        self.0.safe_stop();
        tracing::info!(target: "planrun::lamp", lamp = "off", "lamp off: safe stop");
    }
}
