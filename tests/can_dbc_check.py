"""Checks can/supply.dbc against frames planrun's codec made, with cantools:
the file's messages, senders, lengths, units and comments; each frame
decoded to the signal values (and value-table names) planrun meant; the
values encoded back to the same bytes; and each frame planrun refuses
refused by the file too (no multiplexer for its opcode, or a value outside
a signal's range). Prints, for tests/can_dbc.rs to decode with planrun
again, one JSON line per accepted frame with cantools' bytes, then a
summary line; failures go to stderr and the exit status is 1.

usage: python3 tests/can_dbc_check.py DBC CASES.jsonl

CASES.jsonl: a header line {"nodes": [...], "frames": [{"id", "name",
"sender", "cycle_time_ms"}]}, then one line per frame: {"n", "id", "data"
(hex), "signals" (raw values), "choices" (value-table names)}, or {"n",
"id", "data", "refused": true}.
"""
import json
import sys

import cantools
from cantools.database.errors import DecodeError, EncodeError
from cantools.database.namedsignalvalue import NamedSignalValue

dbc_path, cases_path = sys.argv[1], sys.argv[2]
failures = []


def fail(what):
    failures.append(what)


raw = open(dbc_path, "rb").read()
# cantools reads a DBC as cp1252 and some viewers as UTF-8: ASCII reads the
# same in all of them.
if not raw.isascii():
    fail("the DBC file is not ASCII")

db = cantools.database.load_file(dbc_path, strict=True)

with open(cases_path) as f:
    header = json.loads(f.readline())
    cases = [json.loads(line) for line in f if line.strip()]

if [n.name for n in db.nodes] != header["nodes"]:
    fail(f"nodes {[n.name for n in db.nodes]}, expected {header['nodes']}")

frames = {fr["id"]: fr for fr in header["frames"]}
if sorted(m.frame_id for m in db.messages) != sorted(frames):
    fail(f"messages {[hex(m.frame_id) for m in db.messages]}, "
         f"expected {[hex(i) for i in frames]}")

for m in db.messages:
    fr = frames.get(m.frame_id)
    if fr is None:
        continue
    where = f"{m.name} ({m.frame_id:#05x})"
    if m.is_extended_frame:
        fail(f"{where}: an extended id (the bus has 11-bit ids)")
    if m.name != fr["name"]:
        fail(f"{where}: named {m.name}, expected {fr['name']}")
    if m.senders != [fr["sender"]]:
        fail(f"{where}: sent by {m.senders}, expected {fr['sender']}")
    if m.cycle_time != fr["cycle_time_ms"]:
        fail(f"{where}: cycle time {m.cycle_time}, expected {fr['cycle_time_ms']}")
    if not m.comment:
        fail(f"{where}: no comment")
    # The declared length is the longest frame planrun sends with the id: a
    # fixed-length frame decodes strictly, the command (2..8 bytes) as
    # truncated.
    lengths = {len(bytes.fromhex(c["data"])) for c in cases
               if c["id"] == m.frame_id and not c.get("refused")}
    if lengths and m.length != max(lengths):
        fail(f"{where}: declared {m.length} bytes, planrun sends {sorted(lengths)}")
    if not m.is_multiplexed() and len(lengths) > 1:
        fail(f"{where}: planrun sends {sorted(lengths)} bytes, but only a "
             f"multiplexed message may vary")
    others = [n for n in header["nodes"] if n != fr["sender"]]
    for s in m.signals:
        sw = f"{where} signal {s.name}"
        if s.byte_order != "little_endian" or s.is_signed or s.is_float:
            fail(f"{sw}: not an unsigned little-endian integer")
        if s.scale != 1 or s.offset != 0:
            fail(f"{sw}: scaled ({s.scale}, {s.offset}); the comment says none is")
        unit = {"_ms": "ms", "_um": "um"}.get(s.name[-3:])
        if s.unit != unit:
            fail(f"{sw}: unit {s.unit!r}, expected {unit!r}")
        if s.receivers != others:
            fail(f"{sw}: received by {s.receivers}, expected {others}")
        if not s.comment:
            fail(f"{sw}: no comment")

checked = refused = 0
for c in cases:
    n, data = c["n"], bytes.fromhex(c["data"])
    where = f"frame {n} ({c['id']:#05x} {data.hex()})"
    try:
        m = db.get_message_by_frame_id(c["id"])
    except KeyError:
        fail(f"{where}: no message with this id")
        continue
    short = len(data) < m.length
    if c.get("refused"):
        # What planrun refuses must not decode and encode back cleanly.
        try:
            got = m.decode(data, decode_choices=False, allow_truncated=short)
        except DecodeError:
            refused += 1
            continue
        try:
            m.encode(got, strict=True)
        except EncodeError:
            refused += 1
            continue
        fail(f"{where}: planrun refuses it, the DBC takes it as {got}")
        continue

    want, names = c["signals"], c["choices"]
    try:
        got = m.decode(data, decode_choices=False, allow_truncated=short,
                       allow_excess=False)
        named = m.decode(data, decode_choices=True, allow_truncated=short,
                         allow_excess=False)
    except DecodeError as e:
        fail(f"{where}: does not decode: {e}")
        continue
    if got != want:
        fail(f"{where}: decodes to {got}, planrun means {want}")
        continue
    got_names = {k: v.name for k, v in named.items()
                 if isinstance(v, NamedSignalValue)}
    if got_names != names:
        fail(f"{where}: value names {got_names}, expected {names}")
        continue

    try:
        enc = m.encode(want, strict=True)
        # The names must encode to the same numbers.
        enc_named = m.encode({**want, **names}, strict=True)
    except (EncodeError, KeyError) as e:
        fail(f"{where}: {want} (names {names}) does not encode: {e!r}")
        continue
    own, rest = enc[:len(data)], enc[len(data):]
    if own != data or any(rest):
        fail(f"{where}: encodes to {enc.hex()}")
    if enc_named != enc:
        fail(f"{where}: with value names encodes to {enc_named.hex()}, not {enc.hex()}")
    checked += 1
    print(json.dumps({"n": n, "data": own.hex(), "full": enc.hex()}))

print(json.dumps({"checked": checked, "refused": refused}))
for f in failures[:40]:
    print(f, file=sys.stderr)
if len(failures) > 40:
    print(f"... and {len(failures) - 40} more", file=sys.stderr)
sys.exit(1 if failures else 0)
