//! can/supply.dbc says what planrun's CAN codec (`real::can`) says: every
//! frame type, opcode, ack result and detail, every flag combination and
//! counter value, and the arguments' boundaries, encoded by planrun, decode
//! with cantools to the signal values planrun meant, encode back to the same
//! bytes, and those bytes decode with planrun to the same message (planrun →
//! DBC → planrun); frames planrun refuses, the DBC refuses too. And the
//! operator's recipes of docs/operating.md: candump lines (and `candump -L`
//! logs) piped to `python3 -m cantools decode`, and a bus recorded through
//! socketcand with python-can's logger.

use real::can::{
    self, AckResult, CanFrame, Command, DETAIL_LAMP_LIMIT, FLAG_CLAMP, FLAG_KEEPALIVE_TRIPPED,
    FLAG_LAMP, Message, Status,
};
use serde_json::{Map, Value, json};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{python_or_skip, repo};

fn dbc() -> PathBuf {
    repo().join("can/supply.dbc")
}

/// The frame set as the DBC must name it: id, message name, sender, cycle
/// time (ms, for the periodic frames).
fn frames() -> Value {
    let keepalive_ms =
        (sim::cellfile::RemoteTimeouts::default().keepalive_period_s * 1000.0).round() as u64;
    let frame = |id: u32, name: &str, sender: &str, cycle: Option<u64>| json!({"id": id, "name": name, "sender": sender, "cycle_time_ms": cycle});
    json!([
        frame(can::ID_COMMAND, "Command", "PC", None),
        frame(can::ID_ACK, "Ack", "SupplyUnit", None),
        frame(can::ID_STATUS, "Status", "SupplyUnit", None),
        frame(can::ID_KEEPALIVE, "KeepAlive", "PC", Some(keepalive_ms)),
        // The unit's period (docs/can-frames.md).
        frame(can::ID_HEARTBEAT, "Heartbeat", "SupplyUnit", Some(200)),
    ])
}

/// The ack result's number and value-table name, as docs/can-frames.md
/// numbers them (the codec's own mapping is private: the bytes test it).
fn result_code(r: AckResult) -> (u8, &'static str) {
    match r {
        AckResult::Done => (0, "done"),
        AckResult::Refused => (1, "refused"),
        AckResult::Fault => (2, "fault"),
        AckResult::BadFrame => (3, "bad_frame"),
    }
}

const RESULTS: [AckResult; 4] = [
    AckResult::Done,
    AckResult::Refused,
    AckResult::Fault,
    AckResult::BadFrame,
];

/// The status flags byte as the DBC's one-bit signals (and the unused bits).
fn flag_signals(flags: u8, s: &mut Map<String, Value>) {
    let names = [
        "flag_lamp_on",
        "flag_clamp_closed",
        "flag_cover_closed",
        "flag_fault",
        "flag_keepalive_lamp_off",
    ];
    for (bit, name) in names.into_iter().enumerate() {
        s.insert(name.into(), json!((flags >> bit) & 1));
    }
    s.insert("flags_reserved".into(), json!(flags >> 5));
}

/// The signal values (raw) and value-table names a message means.
fn meaning(m: &Message) -> (Value, Value) {
    let mut s = Map::new();
    let mut names = Map::new();
    match *m {
        Message::Command { seq, command } => {
            s.insert("seq".into(), json!(seq));
            s.insert("opcode".into(), json!(command.opcode()));
            names.insert("opcode".into(), json!(command.name()));
            let open_closed = |c: bool| if c { "closed" } else { "open" };
            match command {
                Command::Feed { um } => {
                    s.insert("feed_um".into(), json!(um));
                }
                Command::Clamp { closed } => {
                    s.insert("clamp_closed".into(), json!(closed as u8));
                    names.insert("clamp_closed".into(), json!(open_closed(closed)));
                }
                Command::Cover { closed } => {
                    s.insert("cover_closed".into(), json!(closed as u8));
                    names.insert("cover_closed".into(), json!(open_closed(closed)));
                }
                Command::LampOn { preheat_ms, cap_ms } => {
                    s.insert("preheat_ms".into(), json!(preheat_ms));
                    s.insert("cap_ms".into(), json!(cap_ms));
                }
                Command::LampHeat { heat_ms } => {
                    s.insert("heat_ms".into(), json!(heat_ms));
                }
                Command::LampOff | Command::Cut | Command::Status => {}
            }
        }
        Message::Ack {
            seq,
            opcode,
            result,
            detail,
        } => {
            let (code, name) = result_code(result);
            s.insert("seq".into(), json!(seq));
            s.insert("opcode".into(), json!(opcode));
            s.insert("result".into(), json!(code));
            s.insert("detail".into(), json!(detail));
            if let Some(op) = can::opcode_name(opcode) {
                names.insert("opcode".into(), json!(op));
            }
            names.insert("result".into(), json!(name));
            // The DBC's detail names are planrun's own texts, for the codes
            // it knows.
            let text = can::detail_text(detail);
            if text != can::detail_text(u8::MAX) {
                names.insert("detail".into(), json!(text));
            }
        }
        Message::Status(st) => {
            flag_signals(st.flags, &mut s);
            s.insert("fault".into(), json!(st.fault));
            s.insert("lamp_on_ms".into(), json!(st.lamp_on_ms));
            s.insert("feeds".into(), json!(st.feeds));
        }
        Message::KeepAlive { counter } => {
            s.insert("counter".into(), json!(counter));
        }
        Message::Heartbeat { counter, flags } => {
            s.insert("counter".into(), json!(counter));
            flag_signals(flags, &mut s);
        }
    }
    (Value::Object(s), Value::Object(names))
}

/// Every frame type and opcode, ack result and detail, flags byte and
/// counter value, and the arguments at their boundaries.
fn messages() -> Vec<Message> {
    let mut commands = Vec::new();
    let u32s = [0, 1, 120_000, 0x0403_0201, u32::MAX];
    for um in u32s {
        commands.push(Command::Feed { um });
    }
    for closed in [false, true] {
        commands.push(Command::Clamp { closed });
        commands.push(Command::Cover { closed });
    }
    for preheat_ms in u32s {
        for cap_ms in [0, 1, 8000, 0x0201, u16::MAX] {
            commands.push(Command::LampOn { preheat_ms, cap_ms });
        }
    }
    for heat_ms in u32s {
        commands.push(Command::LampHeat { heat_ms });
    }
    commands.extend([Command::LampOff, Command::Cut, Command::Status]);

    let mut out = Vec::new();
    for seq in [0, 1, 0x7F, 0x80, 0xFF] {
        for &command in &commands {
            out.push(Message::Command { seq, command });
        }
    }
    // An ack carries back any opcode, also one the unit does not know, and
    // any detail byte.
    let opcodes = (0..=9).chain([0x7F, 0xFF]);
    let mut i = 0u8;
    for opcode in opcodes {
        for result in RESULTS {
            for detail in (0..=7).chain([0xFF]) {
                i = i.wrapping_add(1);
                out.push(Message::Ack {
                    seq: i.wrapping_mul(37),
                    opcode,
                    result,
                    detail,
                });
            }
        }
    }
    let pick = |values: &[u16], i: usize| values[i % values.len()];
    for flags in 0..=255u8 {
        let i = flags as usize;
        out.push(Message::Status(Status {
            flags,
            fault: [0, 1, 0x80, 0xFF][i % 4],
            lamp_on_ms: pick(&[0, 1, 1500, 0x0201, u16::MAX], i),
            feeds: pick(&[0, 513, u16::MAX], i),
        }));
    }
    // Every counter value, the wrap from 255 to 0 with them; the heartbeat
    // with every flags byte (37 is odd: counter → flags is one to one).
    for counter in 0..=255u8 {
        out.push(Message::KeepAlive { counter });
        out.push(Message::Heartbeat {
            counter,
            flags: counter.wrapping_mul(37),
        });
    }
    out
}

/// Frames planrun's decoder refuses (an unknown opcode, a flag byte that is
/// neither 0 nor 1, an unknown ack result), of the right length.
fn refused_frames() -> Vec<CanFrame> {
    let mut out = Vec::new();
    for op in [0x00, 0x09, 0x7F, 0xFF] {
        out.push(CanFrame {
            id: can::ID_COMMAND,
            data: vec![1, op],
        });
    }
    for op in [0x02, 0x03] {
        for b in [2, 0xFF] {
            out.push(CanFrame {
                id: can::ID_COMMAND,
                data: vec![1, op, b],
            });
        }
    }
    for result in [4, 0xFF] {
        out.push(CanFrame {
            id: can::ID_ACK,
            data: vec![1, 1, result, 0],
        });
    }
    out
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn the_dbc_decodes_and_encodes_every_frame_as_planruns_codec_does() {
    let Some(python) =
        python_or_skip("the_dbc_decodes_and_encodes_every_frame_as_planruns_codec_does")
    else {
        return;
    };
    let messages = messages();
    let refused = refused_frames();
    let mut lines = vec![json!({"nodes": ["PC", "SupplyUnit"], "frames": frames()}).to_string()];
    for (n, m) in messages.iter().enumerate() {
        let f = can::encode(m);
        let (signals, choices) = meaning(m);
        lines.push(
            json!({"n": n, "id": f.id, "data": hex(&f.data), "signals": signals, "choices": choices})
                .to_string(),
        );
    }
    for (i, f) in refused.iter().enumerate() {
        assert!(can::decode(f).is_err(), "planrun decodes {f:?}");
        let n = messages.len() + i;
        lines.push(json!({"n": n, "id": f.id, "data": hex(&f.data), "refused": true}).to_string());
    }
    let dir = common::scratch_for("can_dbc", "codec");
    let cases = dir.join("cases.jsonl");
    std::fs::write(&cases, lines.join("\n") + "\n").unwrap();

    let out = std::process::Command::new(python)
        .arg(repo().join("tests/can_dbc_check.py"))
        .arg(dbc())
        .arg(&cases)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "can/supply.dbc disagrees with planrun's codec (the test Python needs cantools):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let replies: Vec<Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let (summary, frames_back) = replies.split_last().unwrap();
    assert_eq!(
        *summary,
        json!({"checked": messages.len(), "refused": refused.len()}),
        "the script skipped frames"
    );
    assert_eq!(frames_back.len(), messages.len());

    // cantools' bytes, at the frame's own length, are planrun's message.
    let mut short_commands = 0;
    for r in frames_back {
        let m = &messages[r["n"].as_u64().unwrap() as usize];
        let id = can::encode(m).id;
        let data = unhex(r["data"].as_str().unwrap());
        assert_eq!(
            can::decode(&CanFrame {
                id,
                data: data.clone()
            })
            .as_ref(),
            Ok(m),
            "{r}"
        );
        // A frame encoded from the DBC has its declared 8 bytes; the unit
        // wants the opcode's own length (the doc's note on cutting it).
        let full = unhex(r["full"].as_str().unwrap());
        if full.len() > data.len() {
            short_commands += 1;
            assert!(
                can::decode(&CanFrame { id, data: full }).is_err(),
                "{r}: planrun takes the 8-byte frame"
            );
        }
    }
    assert!(short_commands > 0);
    println!(
        "can_dbc: {} frames planrun → DBC → planrun, {} of them commands shorter than the \
         DBC's 8 bytes; {} refused frames refused",
        messages.len(),
        short_commands,
        refused.len()
    );
}

/// A frame as `candump can0` prints it.
fn candump_line(f: &CanFrame) -> String {
    let bytes: Vec<String> = f.data.iter().map(|b| format!("{b:02X}")).collect();
    format!(
        "  can0  {:03X}   [{}]  {}",
        f.id,
        f.data.len(),
        bytes.join(" ")
    )
}

/// What `python3 -m cantools decode ARGS can/supply.dbc` prints for `input`.
fn cantools_decode(python: &str, args: &[&str], input: &str) -> Vec<String> {
    let mut child = std::process::Command::new(python)
        .args(["-m", "cantools", "decode"])
        .args(args)
        .arg(dbc())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python runs");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(String::from)
        .collect()
}

const RECIPE: [&str; 2] = ["--no-strict", "-s"];

#[test]
fn candump_lines_decode_with_the_operators_recipe() {
    let Some(python) = python_or_skip("candump_lines_decode_with_the_operators_recipe") else {
        return;
    };
    let frames: Vec<(CanFrame, &str)> = [
        (
            Message::Command {
                seq: 7,
                command: Command::Feed { um: 120_000 },
            },
            "Command(seq: 7, opcode: feed, feed_um: 120000 um)",
        ),
        (
            Message::Command {
                seq: 8,
                command: Command::LampOn {
                    preheat_ms: 3000,
                    cap_ms: 8000,
                },
            },
            "Command(seq: 8, opcode: lamp_on, preheat_ms: 3000 ms, cap_ms: 8000 ms)",
        ),
        (
            Message::Command {
                seq: 9,
                command: Command::Clamp { closed: true },
            },
            "Command(seq: 9, opcode: clamp, clamp_closed: closed)",
        ),
        (
            Message::Command {
                seq: 10,
                command: Command::LampOff,
            },
            "Command(seq: 10, opcode: lamp_off)",
        ),
        (
            Message::Ack {
                seq: 8,
                opcode: 0x04,
                result: AckResult::Refused,
                detail: DETAIL_LAMP_LIMIT,
            },
            "Ack(seq: 8, opcode: lamp_on, result: refused, detail: lamp-on time beyond the unit's limit)",
        ),
        (
            Message::Status(Status {
                flags: FLAG_LAMP | FLAG_CLAMP,
                fault: 0,
                lamp_on_ms: 1500,
                feeds: 3,
            }),
            "Status(flag_lamp_on: 1, flag_clamp_closed: 1, flag_cover_closed: 0, flag_fault: 0, \
             flag_keepalive_lamp_off: 0, flags_reserved: 0, fault: 0, lamp_on_ms: 1500 ms, feeds: 3)",
        ),
        (
            Message::KeepAlive { counter: 255 },
            "KeepAlive(counter: 255)",
        ),
        (
            Message::Heartbeat {
                counter: 0,
                flags: FLAG_KEEPALIVE_TRIPPED,
            },
            "Heartbeat(counter: 0, flag_lamp_on: 0, flag_clamp_closed: 0, flag_cover_closed: 0, \
             flag_fault: 0, flag_keepalive_lamp_off: 1, flags_reserved: 0)",
        ),
    ]
    .into_iter()
    .map(|(m, text)| (can::encode(&m), text))
    .collect();
    assert_eq!(
        candump_line(&frames[0].0),
        "  can0  210   [6]  07 01 C0 D4 01 00",
        "the doc's example"
    );

    // candump's default format, and its log format (`candump -L`, what a
    // recording holds): each line comes back with the decoded frame.
    let dumped: Vec<String> = frames.iter().map(|(f, _)| candump_line(f)).collect();
    let logged: Vec<String> = frames
        .iter()
        .enumerate()
        .map(|(i, (f, _))| {
            let data: String = f.data.iter().map(|b| format!("{b:02X}")).collect();
            format!("(1700000000.{i:06}) can0 {:03X}#{data}", f.id)
        })
        .collect();
    for lines in [dumped, logged] {
        let got = cantools_decode(&python, &RECIPE, &(lines.join("\n") + "\n"));
        let want: Vec<String> = lines
            .iter()
            .zip(&frames)
            .map(|(l, (_, text))| format!("{l} :: {text}"))
            .collect();
        for (got, want) in got.iter().zip(&want) {
            assert_eq!(got, want);
        }
        assert_eq!(got.len(), want.len(), "{got:#?}");
    }

    // Why the recipe has --no-strict: strictly, cantools takes only frames
    // of the declared length, and a command is shorter than its 8 bytes but
    // for lamp_on.
    let got = cantools_decode(
        &python,
        &["-s"],
        &format!(
            "{}\n{}\n",
            candump_line(&frames[0].0),
            candump_line(&frames[4].0)
        ),
    );
    assert_eq!(
        got[0],
        format!(
            "{} :: Wrong data size: 6 instead of 8 bytes",
            candump_line(&frames[0].0)
        )
    );
    assert!(got[1].ends_with(frames[4].1), "{}", got[1]);
}

/// A child process killed when dropped, so a failing test leaves none behind.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `planrun cell-sim` on loopback; its socketcand address and bus.
fn cell_sim() -> (Killed, String, String) {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_planrun"))
        .args(["cell-sim", "--seed", "5"])
        .args(["--robot", "127.0.0.1:0", "--can", "127.0.0.1:0"])
        .args(["--camera", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("cell-sim starts");
    let out = child.stdout.take().unwrap();
    let sim = Killed(child);
    let mut can = None;
    for line in BufReader::new(out).lines() {
        let line = line.unwrap();
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["can", addr, bus] => can = Some((addr.to_string(), bus.to_string())),
            ["ready"] => break,
            _ => {}
        }
    }
    let (addr, bus) = can.expect("cell-sim names its CAN side");
    (sim, addr, bus)
}

fn wait_for(child: &mut Child, wait: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < wait {
        if child.try_wait().unwrap().is_some() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

#[test]
fn a_bus_recorded_through_socketcand_decodes_with_the_recipe() {
    let Some(python) = python_or_skip("a_bus_recorded_through_socketcand_decodes_with_the_recipe")
    else {
        return;
    };
    let (_sim, addr, bus) = cell_sim();
    let (host, port) = addr.rsplit_once(':').unwrap();
    let dir = common::scratch_for("can_dbc", "socketcand");
    let log: &Path = &dir.join("bus.log");

    // The doc's `python3 -m can.logger ...`, run so that SIGINT ends it as
    // Ctrl-C does: a process started in the background of a non-interactive
    // shell (as a CI runner may start cargo) inherits SIGINT ignored.
    let logger = std::process::Command::new(&python)
        .args([
            "-c",
            "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); \
             runpy.run_module('can.logger', run_name='__main__', alter_sys=True)",
        ])
        .args(["-i", "socketcand", "-c", &bus, "--bus-kwargs"])
        .args([format!("host={host}"), format!("port={port}")])
        .arg("-f")
        .arg(log)
        .env("PYTHONUNBUFFERED", "1")
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(dir.join("logger.stderr")).unwrap())
        .spawn()
        .expect("python runs");
    let mut logger = Killed(logger);
    let stderr = || std::fs::read_to_string(dir.join("logger.stderr")).unwrap_or_default();
    // Kept open until the logger has ended, so that nothing it prints fails.
    let mut out = BufReader::new(logger.0.stdout.take().unwrap());
    let mut line = String::new();
    while !line.starts_with("Can Logger (Started") {
        line.clear();
        assert!(
            out.read_line(&mut line).unwrap() > 0,
            "can.logger ended: {}",
            stderr()
        );
    }
    // The unit's heartbeat comes every 200 ms.
    std::thread::sleep(Duration::from_millis(1100));
    let ok = std::process::Command::new("kill")
        .args(["-INT", &logger.0.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    assert!(
        wait_for(&mut logger.0, Duration::from_secs(10)),
        "can.logger did not stop on SIGINT: {}",
        stderr()
    );
    drop(out);

    let text = std::fs::read_to_string(log).unwrap();
    let got = cantools_decode(&python, &RECIPE, &text);
    assert!(got.len() >= 3, "{got:?}");
    // The simulator's unit at rest: every flag off; a heartbeat counter
    // from 0 for each connection.
    for (i, line) in got.iter().enumerate() {
        let (_stamp, rest) = line.split_once(") ").unwrap();
        assert_eq!(
            rest,
            format!(
                "{bus} 711#{i:02X}00 R :: Heartbeat(counter: {i}, flag_lamp_on: 0, \
                 flag_clamp_closed: 0, flag_cover_closed: 0, flag_fault: 0, \
                 flag_keepalive_lamp_off: 0, flags_reserved: 0)"
            )
        );
    }
}
