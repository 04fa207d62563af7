#!/usr/bin/env python3
"""An external controller for a hil rig, written from docs/protocol.md with python-can and
cantools only: it imports nothing of hil. It mirrors hil's built-in ``pid`` law (independent-
joint PID, filtered derivative, output limit) so a run with it gives the built-in law's metrics.

Where the rig is: ``--bus-json RUN_DIR/bus.json`` (the rig writes it, and prints its path on
stdout, before it waits for READY), or ``--channel`` + ``--dbc`` for a fixed channel when this
process starts first (``hil dbc RIG.toml --out FILE`` writes the DBC ahead of the run).

    python pid_controller.py --bus-json runs/<run>/bus.json
    python pid_controller.py --interface hil_loopback --channel bench1 --dbc rig.dbc --period 0.001

Two counter modes (docs/protocol.md, "Commands and clock modes"):

- ``echo`` (default, every clock mode, lockstep included): one command per complete set of
  sensor and setpoint frames, with that set's counter k;
- ``free`` (the ECU mode, realtime): a task of its own every period on the newest frames, the
  command counter free-running (+1 per command), as an ECU's firmware does.

The process ends when the rig's end-of-run frame ``RIG_STOP`` arrives (``--rearm``: it waits
for the next run's start frame instead), or on SIGTERM / Ctrl-C. On a real bus, use
``--interface socketcan --channel can0``.

``bus.e2e = "mac"`` (CAN FD only; docs/protocol.md, "MAC"): the key is the file bus.json's
``key_file`` names (``RUN_DIR/bus.key``: 64 hex digits and a newline), or ``--key-file FILE``
(which also turns the MAC on without bus.json). Every frame then carries the 32-bit counter (its
high half at byte L, the DBC length) and the first 8 bytes of HMAC-SHA256 (stdlib ``hmac``),
zeros up to the CAN FD length, the CRC over all of it; received frames with a bad MAC are
refused, the start frame's too (a start frame refused for its MAC is reported once: the key file
of another run?).
"""

from __future__ import annotations

import argparse
import binascii
import hashlib
import hmac
import json
import signal
import struct
import sys
import time
from pathlib import Path

import can
import cantools

PROTOCOL_VERSION = 1
READY, RUNNING, STOPPING = 1, 2, 3
EXTENDED = 0x8000_0000
WINDOW = 8  # a counter 1..8 ahead of the newest accepted one is taken
READY_INTERVAL_S, HEARTBEAT_INTERVAL_S = 0.05, 0.1
FD_LENGTHS = (8, 12, 16, 20, 24, 32, 48, 64)
MAC_BYTES, TRAILER_BYTES = 8, 10  # bus.e2e = "mac": counter high (2) + MAC (8)


# ----------------------------------------------------------------------------- the frame format


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR)."""
    return binascii.crc_hqx(data, crc)


class Frame:
    """One message of the rig's DBC: its ID word, Data ID and how to pack and unpack it. With a
    MAC ``key`` (``bus.e2e = "mac"``) the counter is 32 bits: its low half in ``seq``, its high
    half and the MAC in the trailer at byte L (the DBC length), zeros up to the CAN FD length."""

    def __init__(self, message, fd: bool, key: bytes | None = None):
        self.message = message
        self.name = message.name
        self.word = message.frame_id | (EXTENDED if message.is_extended_frame else 0)
        attr = message.dbc.attributes.get("HilDataID") if message.dbc is not None else None
        self.data_id = attr.value if attr is not None else crc16(message.name.encode("ascii"))
        self.fd = fd
        self.key = key
        self.dbc_length = message.length  # L
        need = self.dbc_length + (TRAILER_BYTES if key is not None else 0)
        self.length = min(n for n in FD_LENGTHS if n >= need) if fd else need  # on the wire
        self.counter_mask = 0xFFFF_FFFF if key is not None else 0xFFFF
        self.signals = [s.name for s in message.signals if s.name not in ("seq", "crc")]
        self.last = -1  # newest accepted counter
        self.bad_macs = 0  # frames refused for their MAC (a wrong key, or a forgery)

    def crc(self, data: bytes, session: int) -> int:
        prefix = struct.pack("<IHI", self.word, self.data_id, session)
        return crc16(data[4:], crc16(data[:2], crc16(prefix)))

    def mac(self, data: bytes, counter: int, session: int) -> bytes:
        """First 8 bytes of HMAC-SHA256 over ID word, Data ID, session, the 32-bit counter and
        the payload (bytes 4 … L-1)."""
        head = struct.pack("<IHII", self.word, self.data_id, session, counter)
        return hmac.new(self.key, head + data[4:self.dbc_length], hashlib.sha256).digest()[:MAC_BYTES]

    def pack(self, counter: int, values: dict, session: int) -> can.Message:
        counter &= self.counter_mask
        data = bytearray(self.message.encode({"seq": counter & 0xFFFF, "crc": 0, **values}, strict=False))
        if self.key is not None:  # payload, counter high and MAC first, then the CRC over all of it
            data += struct.pack("<H", counter >> 16) + self.mac(data, counter, session)
        data = data.ljust(self.length, b"\0")
        data[2:4] = struct.pack("<H", self.crc(data, session))
        return can.Message(arbitration_id=self.word & 0x1FFF_FFFF, is_extended_id=bool(self.word & EXTENDED),
                           is_fd=self.fd, bitrate_switch=self.fd, data=data)

    def unpack(self, msg: can.Message, session: int) -> tuple[int, dict] | None:
        """(counter, signals) of a valid frame; None if its length, CRC, MAC or counter is wrong."""
        data = bytes(msg.data)
        if msg.is_fd != self.fd or len(data) != self.length:
            return None
        if data[2] | data[3] << 8 != self.crc(data, session):
            return None
        counter = data[0] | data[1] << 8
        if self.key is not None:
            counter |= (data[self.dbc_length] | data[self.dbc_length + 1] << 8) << 16
            tag = data[self.dbc_length + 2:self.dbc_length + TRAILER_BYTES]
            if not hmac.compare_digest(tag, self.mac(data, counter, session)):
                self.bad_macs += 1
                return None
        if self.last >= 0 and not 1 <= (counter - self.last) & self.counter_mask <= WINDOW:
            return None  # repeated, behind, or too far ahead
        self.last = counter
        return counter, self.message.decode(data[:self.dbc_length], decode_choices=False, scaling=True)


# ----------------------------------------------------------------------------- the law


class Pid:
    """hil's ``pid`` law, step for step in the same float64 operations and order: e = ref - y,
    D = (D + N (e - e_prev)) / (1 + N T), u = sat(Kp e + Ki I + Kd D), I += e T (no anti-windup)."""

    def __init__(self, kp, ki, kd, n_per_s: float, limit, period_s: float):
        self.kp, self.ki, self.kd, self.limit = list(kp), list(ki), list(kd), list(limit)
        self.n_per_s, self.period_s = n_per_s, period_s
        self.d_den = 1.0 + n_per_s * period_s
        self.integral = [0.0] * len(self.kp)
        self.deriv = [0.0] * len(self.kp)
        self.err_prev = [0.0] * len(self.kp)

    def reset(self, y, ref) -> None:
        self.integral = [0.0] * len(y)
        self.deriv = [0.0] * len(y)
        self.err_prev = [r - p for r, p in zip(ref, y, strict=True)]

    def update(self, y, ref) -> list[float]:
        out = []
        for j, (p, r) in enumerate(zip(y, ref, strict=True)):
            e = r - p
            self.deriv[j] = ((e - self.err_prev[j]) * self.n_per_s + self.deriv[j]) / self.d_den
            self.err_prev[j] = e
            raw = self.kp[j] * e + self.ki[j] * self.integral[j] + self.kd[j] * self.deriv[j]
            out.append(min(max(raw, -self.limit[j]), self.limit[j]))
            self.integral[j] += e * self.period_s
        return out


# ----------------------------------------------------------------------------- the controller


class Controller:
    """Session from the start frame, READY/RUNNING status, one command per step, end on RIG_STOP."""

    def __init__(self, bus: can.BusABC, db, frames: dict, *, fd: bool, period_s: float, counter: str,
                 use_session: bool, positions: list[str], commands: list[str], pid: Pid, key: bytes | None = None):
        self.bus, self.period_s, self.counter_mode = bus, period_s, counter
        self.use_session = use_session
        get = lambda name: Frame(db.get_message_by_name(name), fd, key)  # noqa: E731
        in_dbc = {m.name for m in db.messages}
        self.start = get(frames["start"]) if frames.get("start") in in_dbc else None  # a DBC may have neither
        self.stop = get(frames["stop"]) if frames.get("stop") in in_dbc else None
        self.sensors = [get(n) for n in frames["sensors"]]
        self.setpoints = [get(n) for n in frames["setpoints"]]
        self.commands = [get(n) for n in frames["commands"]]
        self.status = get(frames["status"])
        self.inputs = {f.word: f for f in self.sensors + self.setpoints}
        self.positions, self.command_names, self.pid = positions, commands, pid
        self.refs = [f"{p}_ref" for p in positions]
        self.stopped = False
        self.updates = 0
        self.compute_us = 0.0

    def send_status(self, state: int) -> None:
        values = {"state": state, "updates": self.updates, "compute_us": self.compute_us,
                  "protocol": PROTOCOL_VERSION}
        self.bus.send(self.status.pack(self.status_seq, {k: v for k, v in values.items()
                                                         if k in self.status.signals}, self.session), timeout=0)
        self.status_seq += 1

    def send_commands(self, counter: int, u: list[float]) -> None:
        values = dict(zip(self.command_names, u, strict=True))
        for frame in self.commands:
            self.bus.send(frame.pack(counter, {n: values.get(n, 0.0) for n in frame.signals}, self.session),
                          timeout=0)

    def run_once(self) -> str:
        """One run: returns "stopped" (the rig's end-of-run frame) or "signal"."""
        self.session = 0
        self.session_known = not self.use_session or self.start is None
        self.status_seq = 0
        for frame in [*self.inputs.values()] + ([self.stop] if self.stop else []):
            frame.last = -1
        values: dict[str, float] = {}
        seqs = {f.word: -1 for f in self.inputs.values()}
        started, last_seq, own_counter = False, -1, 0
        next_status = 0.0
        next_tick = 0.0  # ECU mode: the controller's own task
        while not self.stopped:
            now = time.monotonic()
            if now >= next_status and self.session_known:
                self.send_status(RUNNING if started else READY)
                next_status = now + (HEARTBEAT_INTERVAL_S if started else READY_INTERVAL_S)
            if self.counter_mode == "free" and started and now >= next_tick:
                next_tick = max(next_tick + self.period_s, now)
                self.step(values, own_counter)
                own_counter += 1
            wait = min(next_status - now, next_tick - now) if self.counter_mode == "free" and started else 0.05
            msg = self.bus.recv(max(0.0, min(wait, 0.05)))
            if msg is None or msg.is_error_frame or msg.is_remote_frame:
                continue
            word = msg.arbitration_id | (EXTENDED if msg.is_extended_id else 0)
            if self.start is not None and word == self.start.word:
                if not started and self.use_session:
                    self.start.last = -1  # every announcement is taken until the run begins
                    refused = self.start.bad_macs
                    got = self.start.unpack(msg, 0)
                    if self.start.bad_macs > refused == 0:  # a forged session, or not this run's key
                        print("pid_controller: start frame with a bad MAC refused (the key file of this run?)",
                              flush=True)
                    if got is not None and got[1]["session"] != self.session:
                        self.session, self.session_known = int(got[1]["session"]), True
                        next_status = 0.0
                continue
            if self.stop is not None and word == self.stop.word:
                if self.session_known and self.stop.unpack(msg, self.session) is not None:
                    self.send_status(STOPPING)
                    return "stopped"
                continue
            frame = self.inputs.get(word)
            if frame is None or not self.session_known:
                continue
            got = frame.unpack(msg, self.session)
            if got is None:
                continue
            seq, signals = got
            values.update(signals)
            seqs[word] = seq
            if len(set(seqs.values())) != 1 or seq == last_seq:
                continue  # not yet every frame of step seq
            last_seq = seq
            if not started:
                self.pid.reset([values[p] for p in self.positions], [values[r] for r in self.refs])
                started = True
                next_tick = time.monotonic()
            if self.counter_mode == "echo":
                self.step(values, seq)
        self.send_status(STOPPING)
        return "signal"

    def step(self, values: dict, counter: int) -> None:
        t0 = time.perf_counter()
        u = self.pid.update([values[p] for p in self.positions], [values[r] for r in self.refs])
        self.send_commands(counter, u)
        self.compute_us = (time.perf_counter() - t0) * 1e6
        self.updates += 1


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",")]


def read_key(path: str) -> bytes:
    """The MAC key: a file of 64 hex digits (and a newline), as the rig writes RUN_DIR/bus.key."""
    key = bytes.fromhex(Path(path).read_text(encoding="ascii").strip())
    if len(key) != 32:
        raise ValueError(f"{path}: {len(key)} bytes, expected a 32-byte key (64 hex digits)")
    return key


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bus-json", help="RUN_DIR/bus.json of the run (interface, channel, DBC, period, frames)")
    ap.add_argument("--interface", default="hil_loopback")
    ap.add_argument("--channel")
    ap.add_argument("--dbc")
    ap.add_argument("--fd", type=int, default=1, help="1: CAN FD frames (bus.fd), 0: classical")
    ap.add_argument("--no-session", action="store_true", help="the rig runs with bus.session = false")
    ap.add_argument("--key-file", help='bus.e2e = "mac": the run\'s key (RUN_DIR/bus.key; default: bus.json\'s '
                                       'key_file); without --bus-json it turns the MAC on')
    ap.add_argument("--period", type=float, default=0.001, help="controller period in s")
    ap.add_argument("--counter", choices=("echo", "free"), help="echo: counter k of the sensors; free: ECU mode")
    ap.add_argument("--positions", default="theta1,theta2")
    ap.add_argument("--commands", default="tau1,tau2")
    ap.add_argument("--kp", default="50,30")
    ap.add_argument("--ki", default="20,20")
    ap.add_argument("--kd", default="10,10")
    ap.add_argument("--N", type=float, default=100.0)
    ap.add_argument("--limit", default="5,5")
    ap.add_argument("--rearm", action="store_true", help="after the end of a run, wait for the next one")
    a = ap.parse_args(argv)
    frames = {"start": "RIG_START", "stop": "RIG_STOP", "sensors": ["RIG_SENSORS"], "setpoints": ["RIG_SETPOINTS"],
              "commands": ["CTRL_COMMAND"], "status": "CTRL_STATUS"}
    interface, channel, dbc, fd, period, counter, session = (a.interface, a.channel, a.dbc, bool(a.fd), a.period,
                                                             a.counter or "echo", not a.no_session)
    options: dict = {}
    key_file = a.key_file
    if a.bus_json:
        info = json.loads(Path(a.bus_json).read_text())
        if info["protocol"] != PROTOCOL_VERSION:
            print(f"{a.bus_json}: protocol {info['protocol']}, this controller speaks {PROTOCOL_VERSION}",
                  file=sys.stderr)
            return 2
        if info["e2e"] not in ("crc", "mac"):
            print(f"{a.bus_json}: bus.e2e = {info['e2e']!r}: this example implements 'crc' and 'mac'",
                  file=sys.stderr)
            return 2
        if info["e2e"] == "crc":
            key_file = None
        elif key_file is None:
            key_file = info["key_file"]
        interface, channel, dbc, fd = info["interface"], info["channel"], info["dbc"], info["fd"]
        period, session, options = info["controller"]["period_s"], info["session"], info.get("options", {})
        counter = a.counter or info["controller"]["counter"]
        frames = info["frames"]
    if not channel or not dbc:
        ap.error("give --bus-json, or --channel and --dbc")
    if key_file is not None and not fd:
        ap.error('bus.e2e = "mac" needs CAN FD frames (the 10-byte trailer)')
    key = read_key(key_file) if key_file is not None else None
    db = cantools.database.load_file(dbc)
    pid = Pid(floats(a.kp), floats(a.ki), floats(a.kd), a.N, floats(a.limit), period)
    bus = can.Bus(interface=interface, channel=channel, fd=fd, **options)
    ctl = Controller(bus, db, frames, fd=fd, period_s=period, counter=counter, use_session=session,
                     positions=a.positions.split(","), commands=a.commands.split(","), pid=pid, key=key)

    def on_signal(*_):
        ctl.stopped = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    print(f"pid_controller: {interface} channel {channel}, {dbc}, counter {counter}, "
          f"e2e {'mac' if key is not None else 'crc'}", flush=True)
    try:
        while True:
            how = ctl.run_once()
            print(f"pid_controller: run ended ({how}), {ctl.updates} updates", flush=True)
            if how != "stopped" or not a.rearm:
                return 0
            ctl.updates = 0
    finally:
        bus.shutdown()


if __name__ == "__main__":
    sys.exit(main())
