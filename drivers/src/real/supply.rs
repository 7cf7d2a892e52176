//! The supply-unit driver: feed, clamp, cover, lamp and cutter commands over
//! a [`CanTransport`], each waiting for its ack (matched by sequence number)
//! with a deadline, and a keep-alive thread without which the unit switches
//! the lamp off by itself. The driver switches the lamp off on every way out:
//! after a fault (the cell's `safe_stop`), and when the driver is dropped
//! (an error return, a panic's unwinding, the end of the command). If the
//! connection is lost it reconnects once to say so; if it cannot, the unit's
//! own keep-alive watchdog does it.

use super::can::{self, AckResult, CanTransport, Command, Message, Status};
use crate::cellfile::RemoteTimeouts;
use engine::cell::CellFault;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Opens (or reopens) the transport.
pub type Connect = Box<dyn Fn() -> std::io::Result<Arc<dyn CanTransport>> + Send>;

struct KeepAlive {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl KeepAlive {
    fn start(t: Arc<dyn CanTransport>, period: Duration) -> KeepAlive {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut counter = 0u8;
            while !flag.load(Ordering::Relaxed) {
                let f = can::encode(&Message::KeepAlive { counter });
                // A failed send shows as a lost connection to the driver's
                // next command; here there is nothing better to do.
                let _ = t.send(&f);
                counter = counter.wrapping_add(1);
                let until = Instant::now() + period;
                while Instant::now() < until && !flag.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(5).min(period));
                }
            }
        });
        KeepAlive {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for KeepAlive {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

pub struct SupplyUnit {
    connect: Connect,
    transport: Option<Arc<dyn CanTransport>>,
    keepalive: Option<KeepAlive>,
    timeouts: RemoteTimeouts,
    seq: u8,
    /// The lamp may be on: switch it off before letting go.
    lamp_may_be_on: bool,
    last_status: Option<Status>,
    describe: String,
}

fn part_of(c: &Command) -> &'static str {
    match c {
        Command::LampOn { .. } | Command::LampHeat { .. } | Command::LampOff => "lamp",
        _ => "supply",
    }
}

impl SupplyUnit {
    pub fn open(connect: Connect, timeouts: RemoteTimeouts) -> Result<SupplyUnit, CellFault> {
        let mut s = SupplyUnit {
            connect,
            transport: None,
            keepalive: None,
            timeouts,
            seq: 0,
            lamp_may_be_on: false,
            last_status: None,
            describe: "supply unit".into(),
        };
        s.transport()?;
        Ok(s)
    }

    pub fn describe(&self) -> &str {
        &self.describe
    }

    fn transport(&mut self) -> Result<Arc<dyn CanTransport>, CellFault> {
        if let Some(t) = &self.transport {
            return Ok(t.clone());
        }
        let t = (self.connect)().map_err(|e| CellFault {
            part: "supply".into(),
            message: format!("cannot connect: {e}"),
        })?;
        self.describe = t.describe();
        let period = Duration::from_secs_f64(self.timeouts.keepalive_period_s);
        self.keepalive = Some(KeepAlive::start(t.clone(), period));
        self.transport = Some(t.clone());
        Ok(t)
    }

    fn lost(&mut self, part: &str, e: std::io::Error) -> CellFault {
        self.keepalive = None;
        self.transport = None;
        CellFault {
            part: part.into(),
            message: format!("connection to the supply unit lost: {e}"),
        }
    }

    /// Sends `cmd` and waits for its ack, at most `expected_s` plus the cell
    /// file's ack timeout.
    pub fn command(&mut self, cmd: Command, expected_s: f64) -> Result<(), CellFault> {
        let part = part_of(&cmd);
        if matches!(cmd, Command::LampOn { .. } | Command::LampHeat { .. }) {
            self.lamp_may_be_on = true;
        }
        let t = self.transport()?;
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        let frame = can::encode(&Message::Command { seq, command: cmd });
        if let Err(e) = t.send(&frame) {
            return Err(self.lost(part, e));
        }
        let wait = expected_s.max(0.0) + self.timeouts.ack_s;
        let deadline = Instant::now() + Duration::from_secs_f64(wait);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(CellFault {
                    part: part.into(),
                    message: format!("no ack for {} within {wait:.1} s", cmd.name()),
                });
            }
            let f = match t.recv(left) {
                Ok(Some(f)) => f,
                Ok(None) => continue,
                Err(e) => return Err(self.lost(part, e)),
            };
            if f.id != can::ID_ACK && f.id != can::ID_STATUS {
                // Heartbeats and other nodes' frames.
                continue;
            }
            match can::decode(&f) {
                Ok(Message::Status(s)) => self.last_status = Some(s),
                Ok(Message::Ack {
                    seq: s,
                    opcode,
                    result,
                    detail,
                }) if s == seq && opcode == cmd.opcode() => {
                    if matches!(cmd, Command::LampOff) && result == AckResult::Done {
                        self.lamp_may_be_on = false;
                    }
                    return match result {
                        AckResult::Done => Ok(()),
                        r => Err(CellFault {
                            part: part.into(),
                            message: format!(
                                "{} {}: {}",
                                cmd.name(),
                                match r {
                                    AckResult::Refused => "refused",
                                    AckResult::Fault => "failed",
                                    _ => "not understood",
                                },
                                can::detail_text(detail)
                            ),
                        }),
                    };
                }
                // A late ack of an earlier command.
                Ok(_) => continue,
                Err(e) => {
                    return Err(CellFault {
                        part: part.into(),
                        message: format!("malformed reply to {}: {e}", cmd.name()),
                    });
                }
            }
        }
    }

    /// Switches the lamp off, reconnecting once if the connection is gone.
    pub fn lamp_off(&mut self) -> Result<(), CellFault> {
        let r = self.command(Command::LampOff, 0.0);
        if r.is_err() && self.transport.is_none() {
            return self.command(Command::LampOff, 0.0);
        }
        r
    }

    /// Asks for a status frame.
    pub fn status(&mut self) -> Result<Status, CellFault> {
        self.last_status = None;
        self.command(Command::Status, 0.0)?;
        let t = self.transport()?;
        let deadline = Instant::now() + Duration::from_secs_f64(self.timeouts.ack_s);
        while self.last_status.is_none() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            match t.recv(left) {
                Ok(Some(f)) if f.id == can::ID_STATUS => {
                    if let Ok(Message::Status(s)) = can::decode(&f) {
                        self.last_status = Some(s);
                    }
                }
                Ok(_) => {}
                Err(e) => return Err(self.lost("supply", e)),
            }
        }
        self.last_status.ok_or_else(|| CellFault {
            part: "supply".into(),
            message: "no status frame after its ack".into(),
        })
    }
}

impl Drop for SupplyUnit {
    fn drop(&mut self) {
        if self.lamp_may_be_on {
            let _ = self.lamp_off();
        }
    }
}
