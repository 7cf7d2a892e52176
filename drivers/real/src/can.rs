//! The supply unit's CAN frame set, as pure encode/decode functions, and the
//! [`CanTransport`] port that carries frames (SocketCAN or socketcand).
//!
//! All frames are classic CAN 2.0 with 11-bit identifiers; multi-byte fields
//! are little-endian. The full table is in docs/can-frames.md.
//!
//! | id      | direction      | data |
//! |---------|----------------|------|
//! | `0x210` | PC → unit      | command: `seq`, `opcode`, arguments |
//! | `0x290` | unit → PC      | ack: `seq`, `opcode`, `result`, `detail` |
//! | `0x291` | unit → PC      | status: `flags`, `fault`, `lamp_on_ms` (u16), `feeds` (u16) |
//! | `0x710` | PC → unit      | keep-alive: `counter` |
//! | `0x711` | unit → PC      | heartbeat: `counter`, `flags` |
//!
//! A command is acknowledged when its action has finished (a feed when the
//! tape has moved, `LAMP_ON` when the preheat time has passed) or has been
//! refused; the ack carries the command's sequence number, so a late ack of
//! an earlier command is never taken for the current one.

use std::time::Duration;

pub const ID_COMMAND: u32 = 0x210;
pub const ID_ACK: u32 = 0x290;
pub const ID_STATUS: u32 = 0x291;
pub const ID_KEEPALIVE: u32 = 0x710;
pub const ID_HEARTBEAT: u32 = 0x711;

/// One classic CAN frame: an 11-bit id and up to 8 data bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CanFrame {
    pub id: u32,
    pub data: Vec<u8>,
}

impl CanFrame {
    pub fn new(id: u32, data: &[u8]) -> Result<CanFrame, FrameError> {
        if id > 0x7FF {
            return Err(FrameError(format!("id {id:#x} is not an 11-bit id")));
        }
        if data.len() > 8 {
            return Err(FrameError(format!(
                "{} data bytes (a classic frame has at most 8)",
                data.len()
            )));
        }
        Ok(CanFrame {
            id,
            data: data.to_vec(),
        })
    }
}

/// A frame that is not one of the frame set's, or not well formed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad CAN frame: {0}")]
pub struct FrameError(pub String);

/// What the PC asks the supply unit to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Push `um` micrometres of tape beyond the clamp edge.
    Feed {
        um: u32,
    },
    Clamp {
        closed: bool,
    },
    /// The measurement cover (against stray light).
    Cover {
        closed: bool,
    },
    /// Lamp on; the ack comes after `preheat_ms`, and the lamp stays on
    /// (never longer than `cap_ms` in all: the unit's own limit).
    LampOn {
        preheat_ms: u32,
        cap_ms: u16,
    },
    /// Keep the lamp on `heat_ms` more, then off (timed by the unit); acked
    /// at once, so the robot's motion starts with the heating.
    LampHeat {
        heat_ms: u32,
    },
    LampOff,
    /// Cut the tape at the clamp and open the clamp.
    Cut,
    /// Ask for a status frame.
    Status,
}

impl Command {
    pub fn opcode(&self) -> u8 {
        match self {
            Command::Feed { .. } => 0x01,
            Command::Clamp { .. } => 0x02,
            Command::Cover { .. } => 0x03,
            Command::LampOn { .. } => 0x04,
            Command::LampHeat { .. } => 0x05,
            Command::LampOff => 0x06,
            Command::Cut => 0x07,
            Command::Status => 0x08,
        }
    }

    /// The command's name, as in docs/can-frames.md and the simulator's
    /// fault-injection flags.
    pub fn name(&self) -> &'static str {
        opcode_name(self.opcode()).unwrap_or("?")
    }
}

pub fn opcode_name(op: u8) -> Option<&'static str> {
    Some(match op {
        0x01 => "feed",
        0x02 => "clamp",
        0x03 => "cover",
        0x04 => "lamp_on",
        0x05 => "lamp_heat",
        0x06 => "lamp_off",
        0x07 => "cut",
        0x08 => "status",
        _ => return None,
    })
}

/// The outcome an ack reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckResult {
    Done,
    /// Not done: outside the unit's range or not allowed now (`detail` says why).
    Refused,
    /// Started but failed (a jam, a sensor); the unit is in fault.
    Fault,
    /// A frame the unit did not understand.
    BadFrame,
}

impl AckResult {
    fn code(self) -> u8 {
        match self {
            AckResult::Done => 0,
            AckResult::Refused => 1,
            AckResult::Fault => 2,
            AckResult::BadFrame => 3,
        }
    }

    fn from_code(c: u8) -> Option<AckResult> {
        Some(match c {
            0 => AckResult::Done,
            1 => AckResult::Refused,
            2 => AckResult::Fault,
            3 => AckResult::BadFrame,
            _ => return None,
        })
    }
}

/// Why a command was refused or failed (the ack's `detail` byte).
pub fn detail_text(detail: u8) -> &'static str {
    match detail {
        0 => "no detail",
        1 => "outside the unit's range",
        2 => "lamp-on time beyond the unit's limit",
        3 => "not allowed in the unit's state",
        4 => "tape jam",
        5 => "cutter blocked",
        6 => "unknown command",
        _ => "unknown detail code",
    }
}

pub const DETAIL_RANGE: u8 = 1;
pub const DETAIL_LAMP_LIMIT: u8 = 2;
pub const DETAIL_STATE: u8 = 3;
pub const DETAIL_UNKNOWN: u8 = 6;

/// Status flags (status and heartbeat frames).
pub const FLAG_LAMP: u8 = 0x01;
pub const FLAG_CLAMP: u8 = 0x02;
pub const FLAG_COVER: u8 = 0x04;
pub const FLAG_FAULT: u8 = 0x08;
/// The unit switched the lamp off because the PC's keep-alive stopped.
pub const FLAG_KEEPALIVE_TRIPPED: u8 = 0x10;

/// The unit's state, as a status frame reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Status {
    pub flags: u8,
    pub fault: u8,
    /// How long the lamp has been on in its current on-phase, ms (saturating).
    pub lamp_on_ms: u16,
    /// Feeds since power-on (wrapping).
    pub feeds: u16,
}

impl Status {
    pub fn lamp_on(&self) -> bool {
        self.flags & FLAG_LAMP != 0
    }
}

/// Any frame of the set, decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    Command {
        seq: u8,
        command: Command,
    },
    Ack {
        seq: u8,
        opcode: u8,
        result: AckResult,
        detail: u8,
    },
    Status(Status),
    KeepAlive {
        counter: u8,
    },
    Heartbeat {
        counter: u8,
        flags: u8,
    },
}

pub fn encode(m: &Message) -> CanFrame {
    let (id, data): (u32, Vec<u8>) = match *m {
        Message::Command { seq, command } => {
            let mut d = vec![seq, command.opcode()];
            match command {
                Command::Feed { um } => d.extend(um.to_le_bytes()),
                Command::Clamp { closed } | Command::Cover { closed } => d.push(closed as u8),
                Command::LampOn { preheat_ms, cap_ms } => {
                    d.extend(preheat_ms.to_le_bytes());
                    d.extend(cap_ms.to_le_bytes());
                }
                Command::LampHeat { heat_ms } => d.extend(heat_ms.to_le_bytes()),
                Command::LampOff | Command::Cut | Command::Status => {}
            }
            (ID_COMMAND, d)
        }
        Message::Ack {
            seq,
            opcode,
            result,
            detail,
        } => (ID_ACK, vec![seq, opcode, result.code(), detail]),
        Message::Status(s) => {
            let mut d = vec![s.flags, s.fault];
            d.extend(s.lamp_on_ms.to_le_bytes());
            d.extend(s.feeds.to_le_bytes());
            (ID_STATUS, d)
        }
        Message::KeepAlive { counter } => (ID_KEEPALIVE, vec![counter]),
        Message::Heartbeat { counter, flags } => (ID_HEARTBEAT, vec![counter, flags]),
    };
    CanFrame { id, data }
}

fn need(f: &CanFrame, n: usize, what: &str) -> Result<(), FrameError> {
    if f.data.len() == n {
        Ok(())
    } else {
        Err(FrameError(format!(
            "{what} frame {:#05x} has {} data bytes, expected {n}",
            f.id,
            f.data.len()
        )))
    }
}

fn u32_at(d: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([d[i], d[i + 1], d[i + 2], d[i + 3]])
}

fn u16_at(d: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([d[i], d[i + 1]])
}

fn flag(b: u8) -> Result<bool, FrameError> {
    match b {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(FrameError(format!("{b} is not 0 (open) or 1 (closed)"))),
    }
}

pub fn decode(f: &CanFrame) -> Result<Message, FrameError> {
    let d = &f.data;
    match f.id {
        ID_COMMAND => decode_command(f),
        ID_ACK => {
            need(f, 4, "ack")?;
            let result = AckResult::from_code(d[2])
                .ok_or_else(|| FrameError(format!("unknown ack result {}", d[2])))?;
            Ok(Message::Ack {
                seq: d[0],
                opcode: d[1],
                result,
                detail: d[3],
            })
        }
        ID_STATUS => {
            need(f, 6, "status")?;
            Ok(Message::Status(Status {
                flags: d[0],
                fault: d[1],
                lamp_on_ms: u16_at(d, 2),
                feeds: u16_at(d, 4),
            }))
        }
        ID_KEEPALIVE => {
            need(f, 1, "keep-alive")?;
            Ok(Message::KeepAlive { counter: d[0] })
        }
        ID_HEARTBEAT => {
            need(f, 2, "heartbeat")?;
            Ok(Message::Heartbeat {
                counter: d[0],
                flags: d[1],
            })
        }
        id => Err(FrameError(format!("id {id:#05x} is not in the frame set"))),
    }
}

/// A command frame (`ID_COMMAND`): sequence number, opcode, arguments.
fn decode_command(f: &CanFrame) -> Result<Message, FrameError> {
    let d = &f.data;
    if d.len() < 2 {
        return Err(FrameError("a command frame has at least 2 bytes".into()));
    }
    let seq = d[0];
    let command = match d[1] {
        0x01 => {
            need(f, 6, "feed")?;
            Command::Feed { um: u32_at(d, 2) }
        }
        0x02 => {
            need(f, 3, "clamp")?;
            Command::Clamp {
                closed: flag(d[2])?,
            }
        }
        0x03 => {
            need(f, 3, "cover")?;
            Command::Cover {
                closed: flag(d[2])?,
            }
        }
        0x04 => {
            need(f, 8, "lamp_on")?;
            Command::LampOn {
                preheat_ms: u32_at(d, 2),
                cap_ms: u16_at(d, 6),
            }
        }
        0x05 => {
            need(f, 6, "lamp_heat")?;
            Command::LampHeat {
                heat_ms: u32_at(d, 2),
            }
        }
        0x06 => {
            need(f, 2, "lamp_off")?;
            Command::LampOff
        }
        0x07 => {
            need(f, 2, "cut")?;
            Command::Cut
        }
        0x08 => {
            need(f, 2, "status")?;
            Command::Status
        }
        op => return Err(FrameError(format!("unknown opcode {op:#04x}"))),
    };
    Ok(Message::Command { seq, command })
}

/// Millimetres to the feed's micrometres (the unit's resolution).
pub fn mm_to_um(mm: f64) -> Option<u32> {
    let um = (mm * 1000.0).round();
    (um.is_finite() && um >= 0.0 && um <= u32::MAX as f64).then_some(um as u32)
}

/// Seconds to the lamp's milliseconds (the unit's resolution).
pub fn s_to_ms(s: f64) -> Option<u32> {
    let ms = (s * 1000.0).round();
    (ms.is_finite() && ms >= 0.0 && ms <= u32::MAX as f64).then_some(ms as u32)
}

/// How frames reach the bus: Linux SocketCAN, or a socketcand daemon over
/// TCP. Both ends of a transport may be used from two threads at once (the
/// keep-alive thread sends while the driver waits for an ack).
pub trait CanTransport: Send + Sync {
    fn send(&self, frame: &CanFrame) -> std::io::Result<()>;
    /// The next frame, or `None` if none came within `timeout`.
    fn recv(&self, timeout: Duration) -> std::io::Result<Option<CanFrame>>;
    /// Where the frames go, for messages (`socketcand 127.0.0.1:29536 can0`).
    fn describe(&self) -> String;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(m: Message) -> CanFrame {
        let f = encode(&m);
        assert!(f.data.len() <= 8, "{m:?} does not fit a classic frame");
        assert_eq!(decode(&f).unwrap(), m);
        f
    }

    #[test]
    fn every_message_round_trips_and_fits_a_classic_frame() {
        let cmds = [
            Command::Feed { um: 120_000 },
            Command::Clamp { closed: true },
            Command::Cover { closed: false },
            Command::LampOn {
                preheat_ms: 3000,
                cap_ms: 8000,
            },
            Command::LampHeat { heat_ms: 2500 },
            Command::LampOff,
            Command::Cut,
            Command::Status,
        ];
        for (seq, command) in cmds.into_iter().enumerate() {
            let f = round_trip(Message::Command {
                seq: (seq as u8).wrapping_mul(37),
                command,
            });
            assert_eq!(f.id, ID_COMMAND);
        }
        round_trip(Message::Ack {
            seq: 255,
            opcode: 4,
            result: AckResult::Refused,
            detail: DETAIL_LAMP_LIMIT,
        });
        round_trip(Message::Status(Status {
            flags: FLAG_LAMP | FLAG_CLAMP,
            fault: 0,
            lamp_on_ms: 65535,
            feeds: 513,
        }));
        round_trip(Message::KeepAlive { counter: 9 });
        round_trip(Message::Heartbeat {
            counter: 200,
            flags: FLAG_KEEPALIVE_TRIPPED,
        });
    }

    #[test]
    fn the_bytes_are_the_documented_ones() {
        let f = encode(&Message::Command {
            seq: 7,
            command: Command::Feed { um: 120_000 },
        });
        assert_eq!(f.id, 0x210);
        assert_eq!(f.data, vec![7, 0x01, 0xC0, 0xD4, 0x01, 0x00]);
        let f = encode(&Message::Command {
            seq: 8,
            command: Command::LampOn {
                preheat_ms: 3000,
                cap_ms: 8000,
            },
        });
        assert_eq!(f.data, vec![8, 0x04, 0xB8, 0x0B, 0, 0, 0x40, 0x1F]);
        let f = encode(&Message::Ack {
            seq: 8,
            opcode: 0x04,
            result: AckResult::Done,
            detail: 0,
        });
        assert_eq!((f.id, f.data), (0x290, vec![8, 4, 0, 0]));
    }

    #[test]
    fn malformed_frames_are_refused_not_guessed() {
        let bad = [
            CanFrame {
                id: ID_COMMAND,
                data: vec![1],
            },
            CanFrame {
                id: ID_COMMAND,
                data: vec![1, 0x01, 0, 0],
            },
            CanFrame {
                id: ID_COMMAND,
                data: vec![1, 0x02, 2],
            },
            CanFrame {
                id: ID_COMMAND,
                data: vec![1, 0x7F],
            },
            CanFrame {
                id: ID_ACK,
                data: vec![1, 1, 9, 0],
            },
            CanFrame {
                id: ID_STATUS,
                data: vec![0; 5],
            },
            CanFrame {
                id: 0x123,
                data: vec![],
            },
        ];
        for f in bad {
            assert!(decode(&f).is_err(), "{f:?} decoded");
        }
        assert!(CanFrame::new(0x800, &[]).is_err());
        assert!(CanFrame::new(0x210, &[0; 9]).is_err());
    }

    #[test]
    fn units_convert_at_the_units_resolution() {
        assert_eq!(mm_to_um(120.0), Some(120_000));
        assert_eq!(mm_to_um(-1.0), None);
        assert_eq!(s_to_ms(2.5), Some(2500));
        assert_eq!(s_to_ms(f64::NAN), None);
        // Whole milliseconds come back exactly, so the simulator's heating
        // equals the in-process cell's.
        assert_eq!(s_to_ms(0.5).unwrap() as f64 / 1000.0, 0.5);
    }
}
