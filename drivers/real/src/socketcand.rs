//! socketcand's ASCII protocol over TCP: the elements (`< hi >`, `< open
//! can0 >`, `< rawmode >`, `< send 210 2 01 08 >`, `< frame 290
//! 1700000000.000123 01080000 >`, `< error ... >`), a reader that splits a
//! byte stream into elements, and [`SocketcandTransport`], the client side
//! (the same exchange python-can's `socketcand` interface has with the
//! daemon). The cell simulator uses the same elements for its server side.

use super::can::{CanFrame, CanTransport};
use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The daemon's usual port.
pub const DEFAULT_PORT: u16 = 29536;

/// One `< ... >` element of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Element {
    Hi,
    Ok,
    Open(String),
    RawMode,
    Echo,
    /// A frame to put on the bus (client to daemon).
    Send(CanFrame),
    /// A frame seen on the bus (daemon to client), with its time stamp (s).
    Frame(CanFrame, f64),
    Error(String),
    Other(String),
}

fn bad(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

fn hex_byte(s: &str) -> io::Result<u8> {
    u8::from_str_radix(s, 16).map_err(|_| bad(format!("`{s}` is not a hex byte")))
}

fn frame_id(s: &str) -> io::Result<u32> {
    let id = u32::from_str_radix(s, 16).map_err(|_| bad(format!("`{s}` is not a hex CAN id")))?;
    if id > 0x7FF {
        return Err(bad(format!("CAN id {s} is not an 11-bit id")));
    }
    Ok(id)
}

impl Element {
    /// The element's text, `< ... >` included.
    pub fn to_text(&self) -> String {
        let inner = match self {
            Element::Hi => "hi".to_string(),
            Element::Ok => "ok".to_string(),
            Element::Open(bus) => format!("open {bus}"),
            Element::RawMode => "rawmode".to_string(),
            Element::Echo => "echo".to_string(),
            Element::Send(f) => {
                // Three hex digits: python-can tells standard from extended ids by
                // the id's width.
                let mut s = format!("send {:03X} {}", f.id, f.data.len());
                for b in &f.data {
                    s.push_str(&format!(" {b:02X}"));
                }
                s
            }
            Element::Frame(f, t) => {
                let secs = t.floor();
                let micros = ((t - secs) * 1e6).round().min(999_999.0);
                let data: String = f.data.iter().map(|b| format!("{b:02X}")).collect();
                format!(
                    "frame {:03X} {}.{:06} {data}",
                    f.id, secs as u64, micros as u64
                )
            }
            Element::Error(m) => format!("error {m}"),
            Element::Other(s) => s.clone(),
        };
        format!("< {inner} >")
    }

    /// Parses the inside of one element (without `<` and `>`).
    pub fn parse(inner: &str) -> io::Result<Element> {
        let words: Vec<&str> = inner.split_whitespace().collect();
        Ok(match words.as_slice() {
            ["hi"] => Element::Hi,
            ["ok"] => Element::Ok,
            ["open", bus] => Element::Open(bus.to_string()),
            ["rawmode"] => Element::RawMode,
            ["echo"] => Element::Echo,
            ["send", id, len, bytes @ ..] => {
                let n: usize = len
                    .parse()
                    .map_err(|_| bad(format!("`{len}` is not a frame length")))?;
                if n != bytes.len() || n > 8 {
                    return Err(bad(format!(
                        "send says {n} bytes and gives {}",
                        bytes.len()
                    )));
                }
                let data = bytes
                    .iter()
                    .map(|b| hex_byte(b))
                    .collect::<io::Result<_>>()?;
                Element::Send(CanFrame {
                    id: frame_id(id)?,
                    data,
                })
            }
            ["frame", id, time, rest @ ..] => {
                let data_hex = match rest {
                    [] => "",
                    [d] => d,
                    _ => return Err(bad("a frame's data is one hex word")),
                };
                if data_hex.len() % 2 != 0 || data_hex.len() > 16 {
                    return Err(bad(format!("`{data_hex}` is not up to 8 hex bytes")));
                }
                let data = (0..data_hex.len())
                    .step_by(2)
                    .map(|i| hex_byte(&data_hex[i..i + 2]))
                    .collect::<io::Result<_>>()?;
                let t: f64 = time
                    .parse()
                    .map_err(|_| bad(format!("`{time}` is not a time stamp")))?;
                Element::Frame(
                    CanFrame {
                        id: frame_id(id)?,
                        data,
                    },
                    t,
                )
            }
            ["error", rest @ ..] => Element::Error(rest.join(" ")),
            _ => Element::Other(inner.trim().to_string()),
        })
    }
}

/// Splits a byte stream into elements; keeps a partial element across reads
/// that time out.
pub struct ElementReader<R> {
    inner: R,
    buf: Vec<u8>,
}

/// No element is longer than this; a peer that sends more is not socketcand.
const MAX_ELEMENT: usize = 256;

impl<R: Read> ElementReader<R> {
    pub fn new(inner: R) -> Self {
        ElementReader {
            inner,
            buf: Vec::new(),
        }
    }

    pub fn get_ref(&self) -> &R {
        &self.inner
    }

    fn take_element(&mut self) -> io::Result<Option<Element>> {
        let Some(start) = self.buf.iter().position(|&b| b == b'<') else {
            if self.buf.iter().any(|b| !b.is_ascii_whitespace()) {
                return Err(bad("bytes outside an element"));
            }
            self.buf.clear();
            return Ok(None);
        };
        if self.buf[..start].iter().any(|b| !b.is_ascii_whitespace()) {
            return Err(bad("bytes outside an element"));
        }
        let Some(len) = self.buf[start..].iter().position(|&b| b == b'>') else {
            if self.buf.len() - start > MAX_ELEMENT {
                return Err(bad("an element longer than any socketcand sends"));
            }
            return Ok(None);
        };
        let end = start + len;
        let inner = std::str::from_utf8(&self.buf[start + 1..end])
            .map_err(|_| bad("an element that is not text"))?
            .to_string();
        self.buf.drain(..=end);
        Element::parse(&inner).map(Some)
    }

    /// The next element. A read timeout of the underlying stream comes back
    /// as `WouldBlock`/`TimedOut`; the end of the stream as `UnexpectedEof`.
    pub fn next_element(&mut self) -> io::Result<Element> {
        loop {
            if let Some(e) = self.take_element()? {
                return Ok(e);
            }
            let mut chunk = [0u8; 512];
            let n = self.inner.read(&mut chunk)?;
            if n == 0 {
                return Err(io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    "the socketcand peer closed the connection",
                ));
            }
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }
}

pub fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
    )
}

/// A CAN bus reached through a socketcand daemon (or the cell simulator).
pub struct SocketcandTransport {
    writer: Mutex<TcpStream>,
    reader: Mutex<ElementReader<TcpStream>>,
    describe: String,
}

impl SocketcandTransport {
    /// Connects, opens `bus` and switches to raw mode; each step waits at
    /// most `timeout`.
    pub fn connect(addr: &str, bus: &str, timeout: Duration) -> io::Result<SocketcandTransport> {
        let sock = addr
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, format!("no address {addr}")))?;
        let stream = TcpStream::connect_timeout(&sock, timeout)?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        let mut writer = stream.try_clone()?;
        let mut reader = ElementReader::new(stream);
        let expect = |reader: &mut ElementReader<TcpStream>, what: &str| -> io::Result<()> {
            match reader.next_element()? {
                Element::Hi if what == "hi" => Ok(()),
                Element::Ok if what == "ok" => Ok(()),
                other => Err(bad(format!(
                    "socketcand at {addr}: expected `< {what} >`, got `{}`",
                    other.to_text()
                ))),
            }
        };
        expect(&mut reader, "hi")?;
        writer.write_all(Element::Open(bus.to_string()).to_text().as_bytes())?;
        expect(&mut reader, "ok")?;
        writer.write_all(Element::RawMode.to_text().as_bytes())?;
        expect(&mut reader, "ok")?;
        Ok(SocketcandTransport {
            writer: Mutex::new(writer),
            reader: Mutex::new(reader),
            describe: format!("socketcand {addr} {bus}"),
        })
    }
}

impl CanTransport for SocketcandTransport {
    fn send(&self, frame: &CanFrame) -> io::Result<()> {
        let text = Element::Send(frame.clone()).to_text();
        let mut w = self.writer.lock().unwrap_or_else(|p| p.into_inner());
        w.write_all(text.as_bytes())
    }

    fn recv(&self, timeout: Duration) -> io::Result<Option<CanFrame>> {
        let deadline = Instant::now() + timeout;
        let mut r = self.reader.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            r.get_ref().set_read_timeout(Some(left))?;
            match r.next_element() {
                Ok(Element::Frame(f, _)) => return Ok(Some(f)),
                Ok(Element::Error(m)) => return Err(bad(format!("socketcand error: {m}"))),
                // Echoes and other elements carry no frame for the driver.
                Ok(_) => continue,
                Err(e) if is_timeout(&e) => return Ok(None),
                Err(e) => return Err(e),
            }
        }
    }

    fn describe(&self) -> String {
        self.describe.clone()
    }
}

impl Drop for SocketcandTransport {
    fn drop(&mut self) {
        let w = self.writer.lock().unwrap_or_else(|p| p.into_inner());
        let _ = w.shutdown(std::net::Shutdown::Both);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_round_trip_through_their_text() {
        let f = CanFrame {
            id: 0x123,
            data: vec![0xde, 0xad, 0xbe, 0xef],
        };
        assert_eq!(
            Element::Send(f.clone()).to_text(),
            "< send 123 4 DE AD BE EF >"
        );
        let text = Element::Frame(f.clone(), 12.5).to_text();
        assert_eq!(text, "< frame 123 12.500000 DEADBEEF >");
        for e in [
            Element::Hi,
            Element::Ok,
            Element::Open("vcan0".into()),
            Element::RawMode,
            Element::Send(f.clone()),
            Element::Frame(f, 12.5),
            Element::Error("no such bus".into()),
            Element::Send(CanFrame {
                id: 0x7FF,
                data: vec![],
            }),
            Element::Frame(
                CanFrame {
                    id: 0x10,
                    data: vec![],
                },
                3.0,
            ),
        ] {
            let t = e.to_text();
            let inner = &t[1..t.len() - 1];
            assert_eq!(Element::parse(inner).unwrap(), e, "{t}");
        }
    }

    #[test]
    fn python_cans_spelling_is_understood() {
        // python-can writes bytes unpadded and lower-case.
        let e = Element::parse("send 210 2 1 8").unwrap();
        assert_eq!(
            e,
            Element::Send(CanFrame {
                id: 0x210,
                data: vec![1, 8]
            })
        );
        let f = CanFrame {
            id: 0x10,
            data: vec![],
        };
        assert_eq!(Element::Frame(f, 1.0).to_text(), "< frame 010 1.000000  >");
    }

    #[test]
    fn the_reader_splits_and_joins_elements_across_reads() {
        let stream: &[u8] = b"< hi >< ok >\n< frame 290 1.000001 01020304 ><fr";
        let mut r = ElementReader::new(stream);
        assert_eq!(r.next_element().unwrap(), Element::Hi);
        assert_eq!(r.next_element().unwrap(), Element::Ok);
        let Element::Frame(f, t) = r.next_element().unwrap() else {
            panic!()
        };
        assert_eq!((f.id, f.data, t), (0x290, vec![1, 2, 3, 4], 1.000001));
        let e = r.next_element().unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::UnexpectedEof);
    }

    #[test]
    fn malformed_elements_are_errors() {
        for inner in [
            "send 123 3 01 02",
            "send 800 0",
            "send 12 1 GG",
            "frame 123 x 00",
            "frame 123 1.0 0",
        ] {
            assert!(Element::parse(inner).is_err(), "{inner}");
        }
        let mut r = ElementReader::new(&b"garbage < hi >"[..]);
        assert!(r.next_element().is_err());
    }
}
