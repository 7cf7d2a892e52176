//! Where the remote cell's measurement comes from: the [`MeasurementSource`]
//! port, and [`SimCamera`], the client of the cell simulator's "sim camera"
//! endpoint. The stereo camera (the stereo crate's) implements it too and is
//! named in a cell file's `remote.camera.stereo`; the binary injects it
//! through [`Cameras`] when it is built with it.
//!
//! The sim camera's protocol is one line each way over TCP:
//! `MEASURE` → `MEASURED <l_mm> <alpha_deg> <beta_deg> [<alpha_sd_deg>
//! <beta_sd_deg>]` | `FAILED <reason>` | `ERROR <message>`; `STATUS` → `OK
//! <text>`. A standard error the measurement does not state is `-`; a reply
//! without the two (an older simulator's) states none. Numbers are written
//! so that they read back to the same `f64`.

use engine::cell::{CellFault, Measurement};
use sim::cellfile::StereoConfig;
use std::io::{self, BufRead, BufReader, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// Measures the specimen that has just been bent and released.
pub trait MeasurementSource {
    fn measure(&mut self) -> Result<Measurement, CellFault>;
    /// A one-line state for `planrun cell check` (moves nothing).
    fn check(&mut self) -> Result<String, CellFault>;
}

/// Opens the stereo camera a cell file's `remote.camera.stereo` names.
pub type OpenStereo = fn(&StereoConfig) -> Result<Box<dyn MeasurementSource>, CellFault>;

/// The camera sources a build has besides the sim camera: the stereo
/// camera where the binary injects it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cameras {
    pub stereo: Option<OpenStereo>,
}

pub fn measurement_line(m: &Result<Measurement, String>) -> String {
    match m {
        Ok(Measurement::Measured {
            l_mm,
            alpha_deg,
            beta_deg,
            alpha_sd_deg,
            beta_sd_deg,
        }) => {
            let sd = |x: &Option<f64>| x.map_or("-".to_string(), |v| v.to_string());
            format!(
                "MEASURED {l_mm} {alpha_deg} {beta_deg} {} {}",
                sd(alpha_sd_deg),
                sd(beta_sd_deg)
            )
        }
        Ok(Measurement::Failed { reason }) => format!("FAILED {}", reason.replace('\n', " ")),
        Err(e) => format!("ERROR {}", e.replace('\n', " ")),
    }
}

pub fn parse_measurement_line(line: &str) -> Result<Result<Measurement, String>, String> {
    let line = line.trim_end_matches(['\r', '\n']);
    let (word, rest) = line.split_once(' ').unwrap_or((line, ""));
    match word {
        "MEASURED" => {
            let words: Vec<&str> = rest.split_whitespace().collect();
            let number = |w: &str| w.parse::<f64>().ok().filter(|x| x.is_finite());
            let sd = |w: &str| match w {
                "-" => Some(None),
                w => number(w).filter(|x| *x >= 0.0).map(Some),
            };
            let bad = || {
                format!(
                    "`{line}`: three finite numbers expected, then two standard errors (a number or `-`) or none"
                )
            };
            let (values, sds) = match words.len() {
                3 => (&words[..], [Some(None), Some(None)]),
                5 => (&words[..3], [sd(words[3]), sd(words[4])]),
                _ => return Err(bad()),
            };
            let v: Vec<f64> = values.iter().filter_map(|w| number(w)).collect();
            match (&v[..], sds) {
                (&[l_mm, alpha_deg, beta_deg], [Some(alpha_sd_deg), Some(beta_sd_deg)]) => {
                    Ok(Ok(Measurement::Measured {
                        l_mm,
                        alpha_deg,
                        beta_deg,
                        alpha_sd_deg,
                        beta_sd_deg,
                    }))
                }
                _ => Err(bad()),
            }
        }
        "FAILED" => Ok(Ok(Measurement::Failed {
            reason: rest.to_string(),
        })),
        "ERROR" => Ok(Err(rest.to_string())),
        _ => Err(format!("`{line}` is not a sim camera reply")),
    }
}

pub struct SimCamera {
    addr: String,
    connect: Duration,
    reply: Duration,
    conn: Option<BufReader<TcpStream>>,
}

fn fault(message: String) -> CellFault {
    CellFault {
        part: "camera".into(),
        message,
    }
}

impl SimCamera {
    pub fn new(addr: &str, connect: Duration, reply: Duration) -> SimCamera {
        SimCamera {
            addr: addr.to_string(),
            connect,
            reply,
            conn: None,
        }
    }

    fn ask(&mut self, request: &str) -> Result<String, CellFault> {
        let r = self.ask_io(request);
        r.map_err(|e| {
            self.conn = None;
            fault(format!("sim camera {}: {e}", self.addr))
        })
    }

    fn ask_io(&mut self, request: &str) -> io::Result<String> {
        if self.conn.is_none() {
            let sock = self
                .addr
                .to_socket_addrs()?
                .next()
                .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, "no such address"))?;
            let s = TcpStream::connect_timeout(&sock, self.connect)?;
            s.set_read_timeout(Some(self.reply))?;
            s.set_write_timeout(Some(self.reply))?;
            s.set_nodelay(true)?;
            self.conn = Some(BufReader::new(s));
        }
        let conn = self.conn.as_mut().expect("connected");
        conn.get_mut()
            .write_all(format!("{request}\n").as_bytes())?;
        let mut line = String::new();
        if conn.read_line(&mut line)? == 0 {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the sim camera closed the connection",
            ));
        }
        Ok(line)
    }
}

impl MeasurementSource for SimCamera {
    fn measure(&mut self) -> Result<Measurement, CellFault> {
        let line = self.ask("MEASURE")?;
        match parse_measurement_line(&line) {
            Ok(Ok(m)) => Ok(m),
            Ok(Err(e)) => Err(fault(e)),
            Err(e) => {
                self.conn = None;
                Err(fault(format!("malformed reply: {e}")))
            }
        }
    }

    fn check(&mut self) -> Result<String, CellFault> {
        let line = self.ask("STATUS")?;
        match line.trim_end().strip_prefix("OK") {
            Some(rest) => Ok(format!("sim camera {}: {}", self.addr, rest.trim())),
            None => Err(fault(format!("status: `{}`", line.trim_end()))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measurement_lines_round_trip_exactly() {
        let m = Measurement::Measured {
            l_mm: 60.123456789012345,
            alpha_deg: -0.1,
            beta_deg: -42.987654321,
            alpha_sd_deg: None,
            beta_sd_deg: Some(0.0712345678901234),
        };
        let line = measurement_line(&Ok(m.clone()));
        assert_eq!(parse_measurement_line(&line).unwrap(), Ok(m));
        assert_eq!(
            parse_measurement_line("MEASURED 60 0 -45").unwrap(),
            Ok(Measurement::Measured {
                l_mm: 60.0,
                alpha_deg: 0.0,
                beta_deg: -45.0,
                alpha_sd_deg: None,
                beta_sd_deg: None,
            }),
            "a reply without standard errors states none"
        );
        let f = Measurement::Failed {
            reason: "no bend found".into(),
        };
        assert_eq!(
            parse_measurement_line(&measurement_line(&Ok(f.clone()))).unwrap(),
            Ok(f)
        );
        assert_eq!(
            parse_measurement_line("ERROR nothing to measure\n").unwrap(),
            Err("nothing to measure".into())
        );
        for bad in [
            "MEASURED 1 2",
            "MEASURED 1 2 x",
            "MEASURED 1 2 NaN",
            "MEASURED 1 2 3 0.1",
            "MEASURED 1 2 3 -0.1 0.1",
            "MEASURED 1 2 3 0.1 x",
            "MEASURED 1 2 3 0.1 0.2 0.3",
            "HELLO",
        ] {
            assert!(parse_measurement_line(bad).is_err(), "{bad}");
        }
    }
}
