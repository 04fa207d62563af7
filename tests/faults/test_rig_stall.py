"""The host stalls the rig for 30 ms (the fault FMU sleeps once inside ``fmi2DoStep``) in a
paced run: the steps that follow start late — lateness and overruns say so — and, with the
command window counted from each step's real start (``clock.command_window_from = "start"``,
the default), the controller still answers every one of them in time; counted from the
deadlines (``"deadline"``) the same stall turns into missing commands the controller never
had a chance to send."""

from __future__ import annotations

import os
import resource

import numpy as np
import pytest

from hil.rig.trace import read_trace
from tests.faults.conftest import HilRun
from tests.faults.fault_fmu import fault_overrides

STALL_STEP = 200  # the 201st plant step sleeps 30 ms: 6 wall steps of 5 ms
# a 5 ms wall step (scaled to a fifth of real time): the window (0.8 of it) dwarfs the command
# round trip even on a loaded machine, so only the stall can make a command miss. At SCHED_FIFO
# (loop and controller on one CPU) the controller runs only when the loop waits: without it the
# kernel may let the woken controller answer inside the loop's send, before a deadline-mode
# loop looks, and the deadline case would pass or fail by chance
ARGS = ["--clock", "scaled:0.2", "--set", "telemetry.enabled=false", "--set", "scenario.duration_s=0.4",
        "--set", "clock.realtime.policy='fifo'"]
MAY_FIFO = os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0
pytestmark = pytest.mark.skipif(not MAY_FIFO, reason="needs SCHED_FIFO (root or RLIMIT_RTPRIO)")


def _run(tmp_path, fault_fmu, window_from: str):
    overrides = [a for o in fault_overrides(fault_fmu, "stall", STALL_STEP) for a in ("--set", o)]
    run = HilRun(tmp_path, [*ARGS, *overrides, "--set", f"clock.command_window_from='{window_from}'"])
    assert run.finish() == 0, run.output()
    trace = read_trace(run.run_dir / "trace.parquet")
    after = slice(STALL_STEP + 1, STALL_STEP + 5)  # steps that start late (from ~25 ms down to ~10 ms)
    assert (trace["lateness_us"][after] > 5000).all(), trace["lateness_us"][after]  # the stall happened
    assert run.summary["timing"]["overruns"] >= 4
    return run.summary, np.isnan(trace["rtt_us"][after])


def test_a_late_start_still_gives_the_controller_its_whole_window(tmp_path, fault_fmu):
    summary, missing_after = _run(tmp_path, fault_fmu, "start")
    assert not missing_after.any()  # every late step got its command
    assert summary["bus"]["commands_missing"] < 4, summary["bus"]


def test_counted_from_the_deadline_a_late_start_leaves_the_controller_no_time(tmp_path, fault_fmu):
    summary, missing_after = _run(tmp_path, fault_fmu, "deadline")
    assert missing_after.all()  # deadline + window had passed before the frames went out
    assert summary["bus"]["commands_missing"] >= 4
