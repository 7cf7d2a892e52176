//! The KukaVarProxy (OpenShowVar) variable protocol over TCP (port 7000 on
//! the controller): reading and writing KRL global variables by name, as
//! text. The message formats as pure functions, the client [`KvpClient`]
//! (timeouts on every reply; a reply whose id or format is wrong is an
//! error, never a value), and [`serve`], the server side the cell simulator
//! puts in front of its variable store.
//!
//! Request: `id` (u16), `len` (u16, the bytes after it), `function` (u8: 0
//! read, 1 write), `name_len` (u16), name, and for a write `value_len`
//! (u16), value. Reply: `id` (the request's), `len` (u16, `3 + value_len`),
//! `function` (u8), `value_len` (u16), value (for a write the value written),
//! then a 3-byte tail `00 01 ok` where `ok` is 1 on success. All integers
//! big-endian.

use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::time::Duration;

pub const DEFAULT_PORT: u16 = 7000;

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    Read { name: String },
    Write { name: String, value: String },
}

impl Request {
    pub fn name(&self) -> &str {
        match self {
            Request::Read { name } | Request::Write { name, .. } => name,
        }
    }
}

fn bad(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

fn put_str(out: &mut Vec<u8>, s: &str) -> io::Result<()> {
    let n = u16::try_from(s.len()).map_err(|_| bad("a name or value longer than 65535 bytes"))?;
    out.extend(n.to_be_bytes());
    out.extend(s.as_bytes());
    Ok(())
}

pub fn encode_request(id: u16, r: &Request) -> io::Result<Vec<u8>> {
    let mut body = Vec::new();
    match r {
        Request::Read { name } => {
            body.push(0);
            put_str(&mut body, name)?;
        }
        Request::Write { name, value } => {
            body.push(1);
            put_str(&mut body, name)?;
            put_str(&mut body, value)?;
        }
    }
    let mut out = id.to_be_bytes().to_vec();
    out.extend(
        u16::try_from(body.len())
            .map_err(|_| bad("request too long"))?
            .to_be_bytes(),
    );
    out.extend(body);
    Ok(out)
}

fn take_str(b: &[u8], at: &mut usize) -> io::Result<String> {
    if b.len() < *at + 2 {
        return Err(bad("a length field is cut off"));
    }
    let n = u16::from_be_bytes([b[*at], b[*at + 1]]) as usize;
    *at += 2;
    if b.len() < *at + n {
        return Err(bad("a string is shorter than its length field"));
    }
    let s = std::str::from_utf8(&b[*at..*at + n])
        .map_err(|_| bad("a name or value that is not UTF-8"))?
        .to_string();
    *at += n;
    Ok(s)
}

/// Decodes a request's body (everything after `id` and `len`).
pub fn decode_request_body(body: &[u8]) -> io::Result<Request> {
    let Some(&function) = body.first() else {
        return Err(bad("an empty request"));
    };
    let mut at = 1;
    let name = take_str(body, &mut at)?;
    let r = match function {
        0 => Request::Read { name },
        1 => Request::Write {
            name,
            value: take_str(body, &mut at)?,
        },
        f => return Err(bad(format!("unknown function {f}"))),
    };
    if at != body.len() {
        return Err(bad("bytes after the request"));
    }
    Ok(r)
}

pub fn encode_reply(id: u16, function: u8, value: &str, ok: bool) -> Vec<u8> {
    let v = value.as_bytes();
    let v = &v[..v.len().min(u16::MAX as usize - 3)];
    let mut out = id.to_be_bytes().to_vec();
    out.extend(((3 + v.len()) as u16).to_be_bytes());
    out.push(function);
    out.extend((v.len() as u16).to_be_bytes());
    out.extend(v);
    out.extend([0, 1, ok as u8]);
    out
}

/// A reply: the value and the ok flag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    pub id: u16,
    pub function: u8,
    pub value: String,
    pub ok: bool,
}

/// Decodes a reply's bytes after `id` and `len` (`len + 3` bytes).
pub fn decode_reply_body(id: u16, len: u16, rest: &[u8]) -> io::Result<Reply> {
    if rest.len() != len as usize + 3 || len < 3 {
        return Err(bad("a reply whose length does not match its length field"));
    }
    let function = rest[0];
    let mut at = 1;
    let value = take_str(rest, &mut at)?;
    if at != len as usize {
        return Err(bad(
            "a reply's value length does not match its length field",
        ));
    }
    let tail = &rest[at..];
    if tail[..2] != [0, 1] || tail[2] > 1 {
        return Err(bad(format!("a reply with the tail {tail:02x?}")));
    }
    Ok(Reply {
        id,
        function,
        value,
        ok: tail[2] == 1,
    })
}

/// Why a variable could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum KvpError {
    #[error("no reply within {0:?}")]
    Timeout(Duration),
    #[error("connection: {0}")]
    Io(#[from] io::Error),
    #[error("malformed reply: {0}")]
    Malformed(String),
    /// The controller answered but did not read or write the variable
    /// (unknown name, wrong type, write-protected).
    #[error("the controller refused {0}")]
    Refused(String),
}

/// A connection to a KukaVarProxy server.
pub struct KvpClient {
    stream: TcpStream,
    next_id: u16,
    timeout: Duration,
    addr: String,
}

impl KvpClient {
    pub fn connect(addr: &str, timeout: Duration) -> io::Result<KvpClient> {
        Self::connect_with(addr, timeout, timeout)
    }

    /// Connects within `connect`; every reply must then come within `reply`.
    pub fn connect_with(addr: &str, connect: Duration, reply: Duration) -> io::Result<KvpClient> {
        let timeout = reply;
        let sock = addr
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, format!("no address {addr}")))?;
        let stream = TcpStream::connect_timeout(&sock, connect)?;
        stream.set_nodelay(true)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_write_timeout(Some(timeout))?;
        Ok(KvpClient {
            stream,
            next_id: 1,
            timeout,
            addr: addr.to_string(),
        })
    }

    pub fn addr(&self) -> &str {
        &self.addr
    }

    pub fn read(&mut self, name: &str) -> Result<String, KvpError> {
        self.call(Request::Read { name: name.into() })
    }

    pub fn write(&mut self, name: &str, value: &str) -> Result<String, KvpError> {
        self.call(Request::Write {
            name: name.into(),
            value: value.into(),
        })
    }

    fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), KvpError> {
        self.stream.read_exact(buf).map_err(|e| match e.kind() {
            io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => KvpError::Timeout(self.timeout),
            _ => KvpError::Io(e),
        })
    }

    fn call(&mut self, r: Request) -> Result<String, KvpError> {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        let what = match &r {
            Request::Read { name } => format!("reading {name}"),
            Request::Write { name, .. } => format!("writing {name}"),
        };
        self.stream.write_all(&encode_request(id, &r)?)?;
        let mut head = [0u8; 4];
        self.read_exact(&mut head)?;
        let rid = u16::from_be_bytes([head[0], head[1]]);
        let len = u16::from_be_bytes([head[2], head[3]]);
        if rid != id {
            return Err(KvpError::Malformed(format!(
                "{what}: the reply's id {rid} is not the request's {id}"
            )));
        }
        if len < 3 {
            return Err(KvpError::Malformed(format!("{what}: length field {len}")));
        }
        let mut rest = vec![0u8; len as usize + 3];
        self.read_exact(&mut rest)?;
        let reply = decode_reply_body(rid, len, &rest)
            .map_err(|e| KvpError::Malformed(format!("{what}: {e}")))?;
        let function = matches!(r, Request::Write { .. }) as u8;
        if reply.function != function {
            return Err(KvpError::Malformed(format!(
                "{what}: the reply is for function {}",
                reply.function
            )));
        }
        if !reply.ok {
            return Err(KvpError::Refused(what));
        }
        Ok(reply.value)
    }
}

/// What a server does with one request.
pub enum Response {
    /// Answer with this value and ok flag.
    Value { value: String, ok: bool },
    /// Never answer (a controller that stopped answering); the connection
    /// stays open and later requests are read and ignored.
    Silent,
    /// Answer with bytes that are not a reply (fault injection).
    Garbage,
}

pub type Handler = Arc<dyn Fn(&Request) -> Response + Send + Sync>;

/// Serves KukaVarProxy requests on `listener` (one thread per connection)
/// until the process ends.
pub fn serve(listener: TcpListener, handler: Handler) {
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(stream) = stream else { continue };
            let handler = handler.clone();
            std::thread::spawn(move || {
                let _ = serve_connection(stream, &*handler);
            });
        }
    });
}

fn serve_connection(
    mut stream: TcpStream,
    handler: &(dyn Fn(&Request) -> Response + Send + Sync),
) -> io::Result<()> {
    stream.set_nodelay(true)?;
    let mut silent = false;
    loop {
        let mut head = [0u8; 4];
        stream.read_exact(&mut head)?;
        let id = u16::from_be_bytes([head[0], head[1]]);
        let len = u16::from_be_bytes([head[2], head[3]]) as usize;
        let mut body = vec![0u8; len];
        stream.read_exact(&mut body)?;
        if silent {
            continue;
        }
        let Ok(req) = decode_request_body(&body) else {
            stream.write_all(&encode_reply(
                id,
                body.first().copied().unwrap_or(0),
                "",
                false,
            ))?;
            continue;
        };
        let function = matches!(req, Request::Write { .. }) as u8;
        match handler(&req) {
            Response::Value { value, ok } => {
                stream.write_all(&encode_reply(id, function, &value, ok))?;
            }
            Response::Silent => silent = true,
            Response::Garbage => {
                stream.write_all(&encode_reply(id.wrapping_add(7), function, "?", true))?;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_have_the_openshowvar_layout() {
        let b = encode_request(
            0x30,
            &Request::Read {
                name: "$OV_PRO".into(),
            },
        )
        .unwrap();
        assert_eq!(&b[..7], &[0, 0x30, 0, 10, 0, 0, 7]);
        assert_eq!(&b[7..], b"$OV_PRO");
        let w = Request::Write {
            name: "PR_CMD".into(),
            value: "2".into(),
        };
        let b = encode_request(9, &w).unwrap();
        assert_eq!(u16::from_be_bytes([b[2], b[3]]) as usize, b.len() - 4);
        assert_eq!(decode_request_body(&b[4..]).unwrap(), w);
    }

    #[test]
    fn replies_round_trip_and_bad_ones_are_refused() {
        // py_openshowvar's example: id 48, len 6, read, "100", tail 00 01 01.
        let b = encode_reply(48, 0, "100", true);
        assert_eq!(b, [0, 48, 0, 6, 0, 0, 3, b'1', b'0', b'0', 0, 1, 1]);
        let r = decode_reply_body(48, 6, &b[4..]).unwrap();
        assert_eq!(r.value, "100");
        assert!(r.ok);
        let b = encode_reply(1, 1, "", false);
        assert!(!decode_reply_body(1, 3, &b[4..]).unwrap().ok);
        let mut cut = encode_reply(2, 0, "12", true);
        cut.pop();
        assert!(decode_reply_body(2, 5, &cut[4..]).is_err());
        let mut tail = encode_reply(2, 0, "12", true);
        let n = tail.len();
        tail[n - 2] = 9;
        assert!(decode_reply_body(2, 5, &tail[4..]).is_err());
    }

    fn server(handler: Handler) -> String {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap().to_string();
        serve(l, handler);
        addr
    }

    #[test]
    fn the_client_reads_writes_and_times_out() {
        let store = Arc::new(std::sync::Mutex::new(std::collections::HashMap::<
            String,
            String,
        >::new()));
        let s = store.clone();
        let addr = server(Arc::new(move |r: &Request| {
            let mut m = s.lock().unwrap();
            match r {
                Request::Read { name } if name == "HANG" => Response::Silent,
                Request::Read { name } if name == "JUNK" => Response::Garbage,
                Request::Read { name } => match m.get(name) {
                    Some(v) => Response::Value {
                        value: v.clone(),
                        ok: true,
                    },
                    None => Response::Value {
                        value: String::new(),
                        ok: false,
                    },
                },
                Request::Write { name, value } => {
                    m.insert(name.clone(), value.clone());
                    Response::Value {
                        value: value.clone(),
                        ok: true,
                    }
                }
            }
        }));
        let t = Duration::from_millis(300);
        let mut c = KvpClient::connect(&addr, t).unwrap();
        assert_eq!(c.write("PR_N", "10").unwrap(), "10");
        assert_eq!(c.read("PR_N").unwrap(), "10");
        assert!(matches!(c.read("NOPE"), Err(KvpError::Refused(_))));
        assert!(matches!(c.read("JUNK"), Err(KvpError::Malformed(_))));
        let mut c = KvpClient::connect(&addr, t).unwrap();
        let started = std::time::Instant::now();
        assert!(matches!(c.read("HANG"), Err(KvpError::Timeout(_))));
        assert!(started.elapsed() < Duration::from_secs(2));
    }
}
