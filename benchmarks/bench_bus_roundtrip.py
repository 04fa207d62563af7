"""Command round trip between two processes: a 64-byte CAN FD frame ping-pong through the
``hil_loopback`` python-can bus, against a raw Unix-datagram ping-pong of the same 72 bytes
(8-byte header + 64 data) in the same run, each on the same placement: both processes on
one CPU (as ``clock.realtime`` places rig and controller, "pair"), on two CPUs ("apart"),
and where the scheduler puts them ("inherit"). Prints median and p99 in µs and the ratios.

Two ways through hil_loopback: "can" sends a ``can.Message`` with ``bus.send`` (any
python-can program), "datagram" writes the frame's data in place into a
``LoopbackBus.datagram`` and sends that (what the rig and the controller runtime do); both
receive with ``bus.recv`` and put the same bytes on the wire.

    .venv/bin/python benchmarks/bench_bus_roundtrip.py [--n 5000]

Figures only: nothing here asserts a speed (timer and scheduler latency vary under load).
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PING_ID = 0x100
PONG_ID = 0x101
STOP_ID = 0x7FF
DATAGRAM = 72


def echo_loopback(channel: str, runtime_dir: str, datagram: bool = False) -> None:
    import can

    with can.Bus(interface="hil_loopback", channel=channel, runtime_dir=runtime_dir) as bus:
        # joined once the constructor returned (its socket file shows up a little earlier)
        print("ready", flush=True)
        pong = can.Message(arbitration_id=PONG_ID, is_fd=True, bitrate_switch=True, data=bytes(64))
        if datagram:
            out = bus.datagram([pong])
            data = out.data[0]
            while True:
                msg = bus.recv()
                if msg.arbitration_id == STOP_ID:
                    return
                data[:] = msg.data
                out.send()
        while True:
            msg = bus.recv()
            if msg.arbitration_id == STOP_ID:
                return
            pong.data = msg.data
            bus.send(pong)


def echo_raw(here: str, there: str) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(here)
    try:
        buf = bytearray(DATAGRAM + 1)
        peer: socket.socket | None = None
        while True:
            n = sock.recv_into(buf)
            if n == 1:  # stop
                return
            if peer is None:
                peer = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
                peer.connect(there)
            peer.send(memoryview(buf)[:n])
    finally:
        sock.close()


def _wait_for(predicate, what: str, proc: subprocess.Popen) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + 20
    while not predicate():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"benchmark: {what} did not come up")
        time.sleep(0.005)


def _pinned(cpus: set[int] | None):  # type: ignore[no-untyped-def]
    """``preexec_fn`` putting the echo process on ``cpus`` (None: left to the scheduler)."""
    if cpus is None:
        return None
    return lambda: os.sched_setaffinity(0, cpus)


def bench_loopback(n: int, warmup: int, tmp: Path, echo_cpus: set[int] | None = None,
                   datagram: bool = False) -> list[float]:
    import can

    channel = "bench"
    echo = subprocess.Popen(
        [sys.executable, __file__, "--echo-datagram" if datagram else "--echo-loopback", channel, str(tmp)],
        stdout=subprocess.PIPE, text=True, preexec_fn=_pinned(echo_cpus),
    )
    try:
        assert echo.stdout is not None
        if echo.stdout.readline().strip() != "ready":
            raise SystemExit("benchmark: loopback echo did not come up")
        # joining after the echo: this bus lists it, and the echo's next send re-lists for us
        with can.Bus(interface="hil_loopback", channel=channel, runtime_dir=tmp) as bus:
            ping = can.Message(arbitration_id=PING_ID, is_fd=True, bitrate_switch=True, data=bytearray(64))
            if datagram:
                frame = bus.datagram([ping])
                data, send = frame.data[0], frame.send
            else:
                data = ping.data

                def send() -> None:
                    bus.send(ping)
            out = []
            for k in range(n + warmup):
                data[0] = k & 0xFF
                t0 = time.perf_counter_ns()
                send()
                reply = bus.recv(2.0)
                t1 = time.perf_counter_ns()
                if reply is None or reply.data[0] != k & 0xFF:
                    raise SystemExit(f"benchmark: loopback reply {k} lost")
                if k >= warmup:
                    out.append((t1 - t0) / 1000)
            bus.send(can.Message(arbitration_id=STOP_ID, data=b""))
        echo.wait(10)
        return out
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()


def bench_raw(n: int, warmup: int, tmp: Path, echo_cpus: set[int] | None = None) -> list[float]:
    here, there = str(tmp / "a.sock"), str(tmp / "b.sock")
    for stale in (here, there):
        Path(stale).unlink(missing_ok=True)
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(here)
    echo = subprocess.Popen([sys.executable, __file__, "--echo-raw", there, here], preexec_fn=_pinned(echo_cpus))
    try:
        _wait_for(lambda: Path(there).exists(), "raw echo", echo)
        peer = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        peer.connect(there)
        frame = bytearray(DATAGRAM)
        buf = bytearray(DATAGRAM + 1)
        out = []
        for k in range(n + warmup):
            frame[8] = k & 0xFF
            t0 = time.perf_counter_ns()
            peer.send(frame)
            sock.recv_into(buf)
            t1 = time.perf_counter_ns()
            if buf[8] != k & 0xFF:
                raise SystemExit(f"benchmark: raw reply {k} lost")
            if k >= warmup:
                out.append((t1 - t0) / 1000)
        peer.send(b"x")
        echo.wait(10)
        peer.close()
        return out
    finally:
        sock.close()
        if echo.poll() is None:
            echo.kill()
            echo.wait()


def _p99(xs: list[float]) -> float:
    return statistics.quantiles(xs, n=100)[98]


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] in ("--echo-loopback", "--echo-datagram"):
        echo_loopback(sys.argv[2], sys.argv[3], datagram=sys.argv[1] == "--echo-datagram")
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--echo-raw":
        echo_raw(sys.argv[2], sys.argv[3])
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5000, help="round trips measured per transport")
    parser.add_argument("--warmup", type=int, default=200)
    args = parser.parse_args()
    inherited = sorted(os.sched_getaffinity(0))
    a, b = inherited[0], inherited[-1]
    placements = {"same CPU (pair)": ({a}, {a})}
    if b != a:
        placements["two CPUs (apart)"] = ({a}, {b})
    placements["scheduler's choice (inherit)"] = (None, None)
    print(f"round trip of a 64-byte CAN FD frame between two processes, n={args.n}, CPUs {inherited}")
    tmp = Path(tempfile.mkdtemp(prefix="hilbench-", dir="/tmp"))
    try:
        for name, (mine, echo) in placements.items():
            os.sched_setaffinity(0, mine if mine is not None else set(inherited))
            raw = bench_raw(args.n, args.warmup, tmp, echo)
            loop = bench_loopback(args.n, args.warmup, tmp, echo)
            fast = bench_loopback(args.n, args.warmup, tmp, echo, datagram=True)
            med_raw = statistics.median(raw)
            print(f"{name}:")
            print(f"  raw Unix datagram        median {med_raw:8.1f} us   p99 {_p99(raw):8.1f} us")
            for label, xs in (("hil_loopback (can)", loop), ("hil_loopback (datagram)", fast)):
                med = statistics.median(xs)
                print(f"  {label:23s}  median {med:8.1f} us   p99 {_p99(xs):8.1f} us   "
                      f"ratio to raw: median {med / med_raw:5.2f}, p99 {_p99(xs) / _p99(raw):5.2f}")
    finally:
        os.sched_setaffinity(0, set(inherited))
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
