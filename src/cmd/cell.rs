//! The commands for the real cell: `planrun cell check` (connect to each
//! part, report its state, move nothing) and `planrun cell-sim` (serve the
//! simulated cell over the real cell's protocols on loopback).

use crate::exit::{CELL, RunEnded};
use crate::measurement::{cameras, load_cell, models};
use clap::{Args, Subcommand};
use real::simulator::CommandAt;
use real::{CellSimulator, SimFaults, SimOptions};
use sim::cellfile::CellKind;
use std::io::Write;
use std::time::Duration;

#[derive(Debug, Args)]
pub struct CellArgs {
    #[command(subcommand)]
    pub command: CellCommand,
}

#[derive(Debug, Subcommand)]
pub enum CellCommand {
    /// Connect to each part of CELL (robot, supply unit, camera), read its state and report; moves nothing.
    Check {
        /// The cell file (`sim` for the embedded simulated cell).
        cell: String,
        /// One JSON object per part, a line each.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Args)]
pub struct CellSimArgs {
    /// The simulated cell's file (kind: sim; default: the embedded one).
    #[arg(long, value_name = "FILE", default_value = "sim")]
    pub cell: String,
    /// The simulated cell's seed: give the plan run the same `--seed` to get the in-process run's cycles.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where the KukaVarProxy server listens (port 0: chosen by the OS and printed).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:7000")]
    pub robot: String,
    /// Where the socketcand server listens.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:29536")]
    pub can: String,
    /// Where the sim camera endpoint listens.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:7010")]
    pub camera: String,
    /// The CAN bus name clients open.
    #[arg(long, default_value = "can0")]
    pub bus: String,
    /// The supply unit switches the lamp off when no keep-alive came for this long, s.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub keepalive_timeout: f64,
    /// Fault injection: from bend N (0-based) on, the robot stops answering.
    #[arg(long, value_name = "N")]
    pub robot_hang_at_bend: Option<u32>,
    /// Fault injection: bend N's start gets a malformed reply.
    #[arg(long, value_name = "N")]
    pub robot_garbage_at_bend: Option<u32>,
    /// Fault injection: the CAN connection drops at this command, e.g. `lamp_heat:2`.
    #[arg(long, value_name = "COMMAND:N")]
    pub can_drop_at: Option<CommandAt>,
    /// Fault injection: this command is carried out but never acknowledged.
    #[arg(long, value_name = "COMMAND:N")]
    pub can_no_ack_at: Option<CommandAt>,
}

pub fn cell(args: &CellArgs) -> anyhow::Result<()> {
    let CellCommand::Check { cell, json } = &args.command;
    let cfg = load_cell(cell)?;
    let parts = match cfg.kind {
        CellKind::Sim => vec![real::cell::PartCheck {
            part: "cell",
            ok: true,
            state: "the in-process simulated cell: nothing to connect to".into(),
        }],
        CellKind::Remote => real::cell::check(&cfg, &cameras()),
    };
    for p in &parts {
        if *json {
            let v =
                serde_json::json!({"cell": cfg.name, "part": p.part, "ok": p.ok, "state": p.state});
            println!("{v}");
        } else {
            println!(
                "{:<7} {:<5} {}",
                p.part,
                if p.ok { "ok" } else { "FAIL" },
                p.state
            );
        }
    }
    let failed: Vec<&str> = parts.iter().filter(|p| !p.ok).map(|p| p.part).collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(RunEnded {
            code: CELL,
            message: format!("cell `{}`: {} not ready", cfg.name, failed.join(", ")),
        }
        .into())
    }
}

pub fn cell_sim(args: &CellSimArgs) -> anyhow::Result<()> {
    let cfg = load_cell(&args.cell)?;
    if cfg.kind != CellKind::Sim {
        anyhow::bail!(RunEnded {
            code: crate::exit::INVALID,
            message: format!(
                "{}: the cell simulator needs a simulated cell (kind: sim)",
                args.cell
            ),
        });
    }
    if !(args.keepalive_timeout.is_finite() && args.keepalive_timeout > 0.0) {
        anyhow::bail!(RunEnded {
            code: crate::exit::INVALID,
            message: "--keepalive-timeout must be positive".into(),
        });
    }
    let sim = CellSimulator::start(
        cfg,
        SimOptions {
            seed: args.seed,
            robot: args.robot.clone(),
            can: args.can.clone(),
            camera: args.camera.clone(),
            bus: args.bus.clone(),
            keepalive_timeout: Duration::from_secs_f64(args.keepalive_timeout),
            faults: SimFaults {
                robot_hang_at_bend: args.robot_hang_at_bend,
                robot_garbage_at_bend: args.robot_garbage_at_bend,
                can_drop_at: args.can_drop_at.clone(),
                can_no_ack_at: args.can_no_ack_at.clone(),
            },
            print_events: true,
            models: models(),
        },
    )?;
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "robot {}", sim.robot_addr)?;
        writeln!(out, "can {} {}", sim.can_addr, args.bus)?;
        writeln!(out, "camera {}", sim.camera_addr)?;
        writeln!(out, "ready")?;
        out.flush()?;
    }
    eprintln!(
        "planrun cell-sim: serving the simulated cell (seed {}); stop it with Ctrl-C",
        args.seed
    );
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}
