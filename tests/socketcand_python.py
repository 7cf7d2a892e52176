"""Talks to the cell simulator's CAN side with python-can's socketcand
interface, as a third-party socketcand client would: the handshake, the
supply unit's heartbeat, a STATUS, a FEED and a frame with an unknown
opcode, each answered as docs/can-frames.md says. Prints what it received
as one JSON object for tests/remote.rs to check.

usage: python3 tests/socketcand_python.py HOST PORT CHANNEL
"""
import json
import sys
import time

import can

host, port, channel = sys.argv[1], int(sys.argv[2]), sys.argv[3]
bus = can.Bus(interface="socketcand", host=host, port=port, channel=channel)


def recv_until(pred, what, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = bus.recv(timeout=0.1)
        if m is not None and pred(m):
            return m
    raise SystemExit(f"no {what} within {timeout} s")


def command(data):
    bus.send(can.Message(arbitration_id=0x210, data=data, is_extended_id=False))


def ack(seq):
    m = recv_until(lambda m: m.arbitration_id == 0x290 and m.data[0] == seq, f"ack {seq}")
    return list(m.data)


def status():
    return list(recv_until(lambda m: m.arbitration_id == 0x291, "status frame").data)


hb = recv_until(lambda m: m.arbitration_id == 0x711, "heartbeat")
assert not hb.is_extended_id, hb
command([9, 0x08])
st = status()
st_ack = ack(9)
command([10, 0x01] + list((120_000).to_bytes(4, "little")))
feed_ack = ack(10)
command([11, 0x7F])
bad_ack = ack(11)
command([12, 0x08])
st2 = status()
ack(12)
bus.shutdown()
print(
    json.dumps(
        {
            "heartbeat_id": hb.arbitration_id,
            "status": st,
            "status_ack": st_ack,
            "feed_ack": feed_ack,
            "bad_ack": bad_ack,
            "status_after_feed": st2,
        }
    )
)
