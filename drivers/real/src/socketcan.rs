//! The supply unit's frames on a local Linux SocketCAN interface (`can0`,
//! `vcan0`), through the `socketcan` crate; built with the real crate's feature
//! `socketcan`. On a kernel without CAN support opening fails with os error
//! 97 (no CAN address family) or 19 (no such device), which [`open_error`]
//! turns into a message that says so.

use super::can::{CanFrame, CanTransport};
use socketcan::{CanSocket, EmbeddedFrame, Frame, Socket, StandardId};
use std::io;
use std::time::Duration;

/// os error 97, EAFNOSUPPORT: the kernel has no CAN sockets.
pub const EAFNOSUPPORT: i32 = 97;
/// os error 19, ENODEV: no such interface.
pub const ENODEV: i32 = 19;

pub struct SocketCanTransport {
    socket: CanSocket,
    iface: String,
}

impl SocketCanTransport {
    pub fn open(iface: &str) -> io::Result<SocketCanTransport> {
        let socket = CanSocket::open(iface).map_err(|e| open_error(iface, e))?;
        Ok(SocketCanTransport {
            socket,
            iface: iface.to_string(),
        })
    }
}

/// Says what an error opening `iface` means; the kind stays the OS's.
pub fn open_error(iface: &str, e: io::Error) -> io::Error {
    let why = match e.raw_os_error() {
        Some(EAFNOSUPPORT) => "this kernel has no SocketCAN support (load the `can` and `can_raw` modules, or use socketcand)".to_string(),
        Some(ENODEV) => format!(
            "no such CAN interface (is the adapter plugged in and the link up: `ip link set {iface} up type can bitrate 500000`?)"
        ),
        _ => "cannot open the CAN interface".to_string(),
    };
    io::Error::new(e.kind(), format!("SocketCAN {iface}: {why}: {e}"))
}

/// Our frame as the crate's (classic data frame, standard id).
pub fn to_socketcan(f: &CanFrame) -> io::Result<socketcan::CanFrame> {
    let id = u16::try_from(f.id)
        .ok()
        .and_then(StandardId::new)
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "not an 11-bit id"))?;
    socketcan::CanFrame::new(id, &f.data)
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "more than 8 data bytes"))
}

/// The crate's frame as ours; extended-id, remote and error frames are not
/// part of the supply unit's set.
pub fn from_socketcan(f: &socketcan::CanFrame) -> Option<CanFrame> {
    match f {
        socketcan::CanFrame::Data(d) if !d.is_extended() => Some(CanFrame {
            id: d.raw_id(),
            data: d.data().to_vec(),
        }),
        _ => None,
    }
}

impl CanTransport for SocketCanTransport {
    fn send(&self, frame: &CanFrame) -> io::Result<()> {
        self.socket.write_frame(&to_socketcan(frame)?)
    }

    fn recv(&self, timeout: Duration) -> io::Result<Option<CanFrame>> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            match self.socket.read_frame_timeout(left) {
                Ok(f) => {
                    if let Some(f) = from_socketcan(&f) {
                        return Ok(Some(f));
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) => return Err(e),
            }
        }
    }

    fn describe(&self) -> String {
        format!("socketcan {}", self.iface)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::{self, Command, Message};

    #[test]
    fn frames_convert_to_and_from_the_crates_frames() {
        let ours = can::encode(&Message::Command {
            seq: 3,
            command: Command::LampOn {
                preheat_ms: 3000,
                cap_ms: 8000,
            },
        });
        let theirs = to_socketcan(&ours).unwrap();
        assert_eq!(theirs.raw_id(), 0x210);
        assert_eq!(theirs.data(), &ours.data[..]);
        assert!(!theirs.is_extended());
        assert_eq!(from_socketcan(&theirs), Some(ours));
        assert!(
            to_socketcan(&CanFrame {
                id: 0x800,
                data: vec![]
            })
            .is_err()
        );
    }

    #[test]
    fn extended_and_remote_frames_are_not_ours() {
        let ext =
            socketcan::CanFrame::new(socketcan::ExtendedId::new(0x210).unwrap(), &[1]).unwrap();
        assert_eq!(from_socketcan(&ext), None);
        let remote = socketcan::CanFrame::new_remote(StandardId::new(0x210).unwrap(), 0).unwrap();
        assert_eq!(from_socketcan(&remote), None);
    }

    /// This machine's kernel has no CAN: opening must fail with the OS's
    /// code (97 or 19) kept, and a message that says what it means.
    #[test]
    fn opening_without_kernel_can_support_says_so() {
        match SocketCanTransport::open("vcan0") {
            Ok(_) => {} // a machine with vcan0 configured: nothing to check here
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains("SocketCAN vcan0"), "{msg}");
                assert!(
                    msg.contains("os error 97") || msg.contains("os error 19"),
                    "{msg}"
                );
            }
        }
        let e = open_error("can0", io::Error::from_raw_os_error(EAFNOSUPPORT));
        assert!(e.to_string().contains("no SocketCAN support"));
        let e = open_error("can0", io::Error::from_raw_os_error(ENODEV));
        assert!(e.to_string().contains("no such CAN interface"));
    }
}
