"""Whole-rig figures, each as a ratio measured in one run on this machine (not pass/fail),
with the real-time settings (``[clock.realtime]``) on and off.

1. lockstep steps/s of the whole chain (FMU + codec + bus + controller process) against the
   bound ``1 / (FMU step + raw round trip)``: the FMU-only loop's step time plus a raw
   Unix-datagram ping-pong between two processes on the same placement the chain had;
2. realtime 1 kHz: missed commands, overruns and lateness p99 of the rig against a bare
   timer loop (the same pacer, doing nothing) run with the same real-time settings.

"on" is ``[clock.realtime]`` with the defaults plus, where this process may (root or
RLIMIT_RTPRIO), ``policy = "fifo"``, ``mlockall = true`` and ``keep_awake = true``; "off" is every setting off
(placement "inherit", no keep-awake spinner, no GC freeze, no spin, no timer slack or switch
interval change).

    .venv/bin/python benchmarks/bench_rig.py [--seconds 5] [--only lockstep|realtime] [--repeat 5]
                                             [--set KEY=VALUE ...]

``--repeat``: lockstep chains run that many times (this VM's speed wanders by tens of percent
over a minute: one run is no figure), reported as median and best; ``--set``: config overrides
for every chain run (e.g. ``clock.command_window_from='deadline'``).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.config.load import load_rig
from hil.plant.factory import make_plant
from hil.realtime import RealtimeSettings
from hil.rig.clock import WallPacer
from hil.rig.run import run_rig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_bus_roundtrip import bench_raw  # noqa: E402 - the sibling benchmark's raw ping-pong

RIG = Path(__file__).resolve().parent.parent / "rig_config" / "s001_pid.toml"
MAY_FIFO = os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0

OFF = ["clock.realtime.keep_awake=false",
       "clock.realtime.lockstep_placement='inherit'", "clock.realtime.realtime_placement='inherit'",
       "clock.realtime.gc_freeze=false", "clock.realtime.spin_us=0", "clock.realtime.timer_slack_us=0",
       "clock.realtime.switch_interval_us=0"]
ON = (["clock.realtime.policy='fifo'", "clock.realtime.mlockall=true", "clock.realtime.keep_awake=true"]
      if MAY_FIFO else [])


def fmu_step_s(n: int) -> float:
    """Wall time of one FMU-only step (read, write, step) of the rig's plant."""
    rig = load_rig(RIG)
    plant = make_plant(rig)
    plant.configure()
    plant.activate(0)
    u = np.array([0.5, 0.1])
    step_ns = round(rig.config.plant.step_s * 1e9)
    t0 = time.perf_counter()
    for i in range(n):
        plant.read()
        plant.write(u)
        plant.step(i * step_ns, step_ns)
    dt = time.perf_counter() - t0
    plant.close()
    return dt / n


def raw_round_trip_s(pair: bool, n: int = 3000) -> float:
    """Median raw Unix-datagram round trip: both processes on one CPU (``pair``) or as the
    scheduler places them."""
    inherited = os.sched_getaffinity(0)
    cpu = {min(inherited)}
    tmp = Path(tempfile.mkdtemp(prefix="hilbench-", dir="/tmp"))
    try:
        if pair:
            os.sched_setaffinity(0, cpu)
        out = bench_raw(n, 200, tmp, cpu if pair else None)
    finally:
        os.sched_setaffinity(0, inherited)
        shutil.rmtree(tmp, ignore_errors=True)
    return statistics.median(out) * 1e-6


EXTRA: list[str] = []  # --set overrides, for every chain run


def chain(seconds: float, clock: str, out: str, settings: list[str]) -> dict:
    rig = load_rig(RIG, [f"clock.mode='{clock}'", f"scenario.duration_s={seconds}", "telemetry.enabled=false",
                         "watchdog.fail_run=false", *settings, *EXTRA])
    result = run_rig(rig, out_dir=out, progress=False)
    s = result.summary
    # steps/s of the loop itself: realtime_factor x steps per simulated second
    return {"steps_per_s": s["timing"]["realtime_factor"] / rig.config.plant.step_s, "summary": s}


def bare_timer(seconds: float, settings: list[str]) -> np.ndarray:
    """Lateness (µs) of a loop that only waits for 1 kHz deadlines, with the rig's settings."""
    rig = load_rig(RIG, ["clock.mode='realtime'", *settings])
    rt = RealtimeSettings(rig.config.clock.realtime, paced=True, period_ns=1_000_000)
    rt.apply_process()
    pacer = WallPacer(1_000_000, 1.0, rt.spin_ns)
    n = int(seconds * 1000)
    late = np.zeros(n)
    rt.enter_loop()
    try:
        pacer.start()
        for i in range(n):
            late[i] = pacer.wait(i)
    finally:
        rt.close()
    return late / 1e3


def lockstep(seconds: float, out: str, repeat: int = 1) -> None:
    fmu = fmu_step_s(20000)
    for name, settings, pair in (("on", ON, True), ("off", OFF, False)):
        rtt = raw_round_trip_s(pair)
        bound = 1.0 / (fmu + rtt)
        runs = [chain(seconds, "lockstep", out, settings) for _ in range(repeat)]
        speeds = sorted(r["steps_per_s"] for r in runs)
        lock = min(runs, key=lambda r: abs(r["steps_per_s"] - statistics.median(speeds)))
        t = lock["summary"]["timing"]
        cs = lock["summary"]["controller"]["stats"]["compute_us"]
        place = t["realtime_settings"]["placement"]["name"]
        median = statistics.median(speeds)
        spread = f" (median of {repeat}; best {speeds[-1]:.0f}, worst {speeds[0]:.0f})" if repeat > 1 else ""
        print(f"lockstep, settings {name} ({place}): chain {median:.0f} steps/s{spread}; bound "
              f"1/(FMU {fmu * 1e6:.1f} us + raw round trip {rtt * 1e6:.1f} us) = {bound:.0f} steps/s; "
              f"chain/bound = {median / bound:.3f}")
        print(f"  command round trip p50/p99 {t['rtt_us']['p50']:.0f}/{t['rtt_us']['p99']:.0f} us; controller "
              f"compute p50/p99 {cs['p50']:.1f}/{cs['p99']:.1f} us")


def realtime(seconds: float, out: str) -> None:
    for name, settings in (("on", ON), ("off", OFF)):
        bare = bare_timer(seconds, settings)
        rt = chain(seconds, "realtime", out, settings)
        t, b = rt["summary"]["timing"], rt["summary"]["bus"]
        p99_bare = float(np.percentile(bare, 99))
        applied = t["realtime_settings"]["applied"]["loop"]
        print(f"realtime 1 kHz, settings {name} (loop {applied.get('policy')}, CPUs {applied.get('cpus')}, "
              f"not applied: {t['realtime_settings']['not_applied'] or 'none'}):")
        print(f"  lateness p50/p99/max: rig {t['lateness_us']['p50']:.0f}/{t['lateness_us']['p99']:.0f}/"
              f"{t['lateness_us']['max']:.0f} us; bare timer {np.percentile(bare, 50):.0f}/{p99_bare:.0f}/"
              f"{bare.max():.0f} us; p99 rig/bare = {t['lateness_us']['p99'] / max(p99_bare, 1.0):.2f}")
        print(f"  missing commands {b['commands_missing']} of {t['controller_steps']}, late {b['commands_late']}, "
              f"overruns {t['overruns']}, rtt p50 {t['rtt_us']['p50']:.0f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--only", choices=("lockstep", "realtime"))
    ap.add_argument("--repeat", type=int, default=1, help="lockstep chain runs per setting (median, best)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override for the chains")
    args = ap.parse_args()
    EXTRA.extend(args.set)
    print(f"load average {os.getloadavg()[0]:.2f}, CPUs {sorted(os.sched_getaffinity(0))}, "
          f"real-time policy {'allowed' if MAY_FIFO else 'not allowed'}")
    with tempfile.TemporaryDirectory() as out:
        if args.only in (None, "lockstep"):
            lockstep(args.seconds, out, args.repeat)
        if args.only in (None, "realtime"):
            realtime(args.seconds, out)


if __name__ == "__main__":
    main()
