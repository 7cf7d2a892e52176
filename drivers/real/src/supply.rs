//! The supply-unit driver: feed, clamp, cover, lamp and cutter commands over
//! a [`CanTransport`], each waiting for its ack (matched by sequence number)
//! with a deadline, and a keep-alive thread without which the unit switches
//! the lamp off by itself. The driver switches the lamp off on every way out:
//! after a fault (the cell's `safe_stop`), and when the driver is dropped
//! (an error return, a panic's unwinding, the end of the command). If the
//! connection is lost it reconnects once to say so; if it cannot, the unit's
//! own keep-alive watchdog does it.

use super::can::{self, AckResult, CanTransport, Command, Message, Status};
use engine::cell::CellFault;
use sim::cellfile::RemoteTimeouts;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::CanFrame;
    use std::collections::VecDeque;
    use std::sync::Mutex;

    /// A bus with a scripted unit: `reply` turns each command into the
    /// frames the unit sends back.
    struct FakeBus {
        sent: Mutex<Vec<Message>>,
        inbox: Mutex<VecDeque<CanFrame>>,
        reply: Box<dyn Fn(u8, Command) -> Vec<Message> + Send + Sync>,
        dead: AtomicBool,
    }

    impl CanTransport for FakeBus {
        fn send(&self, f: &CanFrame) -> std::io::Result<()> {
            if self.dead.load(Ordering::Relaxed) {
                return Err(std::io::Error::new(std::io::ErrorKind::BrokenPipe, "gone"));
            }
            let m = can::decode(f).unwrap();
            if let Message::Command { seq, command } = m {
                let out = (self.reply)(seq, command);
                let mut inbox = self.inbox.lock().unwrap();
                inbox.extend(out.iter().map(can::encode));
            }
            self.sent.lock().unwrap().push(m);
            Ok(())
        }

        fn recv(&self, timeout: Duration) -> std::io::Result<Option<CanFrame>> {
            if let Some(f) = self.inbox.lock().unwrap().pop_front() {
                return Ok(Some(f));
            }
            std::thread::sleep(timeout.min(Duration::from_millis(5)));
            Ok(None)
        }

        fn describe(&self) -> String {
            "fake".into()
        }
    }

    fn ack(seq: u8, c: Command, result: AckResult) -> Message {
        Message::Ack {
            seq,
            opcode: c.opcode(),
            result,
            detail: can::DETAIL_RANGE,
        }
    }

    fn unit(
        reply: impl Fn(u8, Command) -> Vec<Message> + Send + Sync + 'static,
    ) -> (Arc<FakeBus>, SupplyUnit) {
        let bus = Arc::new(FakeBus {
            sent: Mutex::new(Vec::new()),
            inbox: Mutex::new(VecDeque::new()),
            reply: Box::new(reply),
            dead: AtomicBool::new(false),
        });
        let b = bus.clone();
        let timeouts = RemoteTimeouts {
            ack_s: 0.2,
            keepalive_period_s: 0.01,
            ..RemoteTimeouts::default()
        };
        let s = SupplyUnit::open(
            Box::new(move || Ok(b.clone() as Arc<dyn CanTransport>)),
            timeouts,
        )
        .unwrap();
        (bus, s)
    }

    fn commands(bus: &FakeBus) -> Vec<Command> {
        bus.sent
            .lock()
            .unwrap()
            .iter()
            .filter_map(|m| match m {
                Message::Command { command, .. } => Some(*command),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_late_ack_of_an_earlier_command_is_not_taken_for_the_current_one() {
        // The unit acks every command twice: first a stale ack (the
        // previous sequence number), then the real one as refused for feeds.
        let (_bus, mut s) = unit(|seq, c| {
            vec![
                ack(seq.wrapping_sub(1), c, AckResult::Done),
                ack(
                    seq,
                    c,
                    if matches!(c, Command::Feed { .. }) {
                        AckResult::Refused
                    } else {
                        AckResult::Done
                    },
                ),
            ]
        });
        s.command(Command::Clamp { closed: true }, 0.0).unwrap();
        let e = s.command(Command::Feed { um: 5 }, 0.0).unwrap_err();
        assert_eq!(e.part, "supply");
        assert!(
            e.message.contains("feed refused: outside the unit's range"),
            "{e}"
        );
    }

    #[test]
    fn no_ack_is_a_fault_after_the_commands_time_plus_the_ack_timeout() {
        let (_bus, mut s) = unit(|_, _| vec![]);
        let t = Instant::now();
        let e = s.command(Command::Cut, 0.1).unwrap_err();
        assert!(e.message.contains("no ack for cut within 0.3 s"), "{e}");
        let took = t.elapsed();
        assert!(
            took >= Duration::from_millis(290) && took < Duration::from_secs(2),
            "{took:?}"
        );
    }

    #[test]
    fn keep_alives_flow_and_dropping_the_driver_switches_the_lamp_off() {
        let (bus, mut s) = unit(|seq, c| vec![ack(seq, c, AckResult::Done)]);
        s.command(
            Command::LampOn {
                preheat_ms: 10,
                cap_ms: 8000,
            },
            0.0,
        )
        .unwrap();
        std::thread::sleep(Duration::from_millis(60));
        drop(s);
        let sent = bus.sent.lock().unwrap().clone();
        let keepalives = sent
            .iter()
            .filter(|m| matches!(m, Message::KeepAlive { .. }))
            .count();
        assert!(keepalives >= 2, "{keepalives} keep-alives in 60 ms");
        assert_eq!(commands(&bus).last(), Some(&Command::LampOff));
    }

    #[test]
    fn a_driver_that_never_switched_the_lamp_on_sends_nothing_when_dropped() {
        let (bus, mut s) = unit(|seq, c| vec![ack(seq, c, AckResult::Done)]);
        s.command(Command::Clamp { closed: true }, 0.0).unwrap();
        drop(s);
        assert_eq!(commands(&bus), [Command::Clamp { closed: true }]);
    }

    #[test]
    fn a_lost_connection_is_a_fault_and_the_lamp_off_reconnects() {
        let (bus, mut s) = unit(|seq, c| vec![ack(seq, c, AckResult::Done)]);
        s.command(
            Command::LampOn {
                preheat_ms: 10,
                cap_ms: 8000,
            },
            0.0,
        )
        .unwrap();
        bus.dead.store(true, Ordering::Relaxed);
        let e = s
            .command(Command::LampHeat { heat_ms: 5 }, 0.0)
            .unwrap_err();
        assert!(
            e.message.contains("connection to the supply unit lost"),
            "{e}"
        );
        bus.dead.store(false, Ordering::Relaxed);
        s.lamp_off().unwrap();
        assert_eq!(commands(&bus).last(), Some(&Command::LampOff));
    }

    #[test]
    fn a_malformed_ack_is_a_fault() {
        let (bus, mut s) = unit(|_, _| vec![]);
        bus.inbox.lock().unwrap().push_back(CanFrame {
            id: can::ID_ACK,
            data: vec![1, 2],
        });
        let e = s.command(Command::Cut, 0.0).unwrap_err();
        assert!(e.message.contains("malformed reply to cut"), "{e}");
    }
}
