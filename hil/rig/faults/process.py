"""Controller process faults: pause (SIGSTOP, then SIGCONT when the fault ends), kill
(SIGKILL), and a CPU hog beside it.

The hog is a process started before the run, stopped until its fault goes on, pinned to the
CPUs the controller may run on, at normal priority (``SCHED_OTHER``, nice 0 — never real-time):
it competes with the controller, it cannot starve the machine. It ends with its fault, with the
run, and by itself when the rig is gone.

A paused controller answers nothing: a lockstep rig does not wait for it (the watchdog counts
steps), and models its receive queue as ``PAUSED_QUEUE_FRAMES`` frames — the rest are lost, as
a full socket buffer loses them — so the catch-up after SIGCONT (and the E2E counter
resynchronisation it needs) is the same in every lockstep run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from hil.rig.faults.schedule import Fault

#: lockstep: frames a paused controller's receive queue takes before the bus drops the rest
PAUSED_QUEUE_FRAMES = 64
#: how long a killed controller has to be gone (so the run ends at the step of the kill)
KILL_WAIT_S = 2.0
#: how long a hog may take to start and stop itself before the run
HOG_START_S = 10.0


def _controller(ctx, fault: Fault):
    """The process the fault acts on: the controller it names (``controller = "<name>"`` of
    several), else the first one hil started."""
    if not ctx.controllers:
        raise RuntimeError("no controller process to act on (controller.launch = 'child' starts one)")
    table = fault.config.controller
    for proc in ctx.controllers:
        if not table or proc.table == table:
            return proc
    raise RuntimeError(f"fault {fault.name!r}: no controller process {table!r}")


class Pause:
    def __init__(self, fault: Fault, ctx):
        self.ctx = ctx
        self.fault = fault
        fault.on_hooks.append(self.on)
        fault.off_hooks.append(self.off)

    def on(self, i: int) -> None:
        proc = _controller(self.ctx, self.fault)
        if proc.exited() is None:
            os.kill(proc.pid, signal.SIGSTOP)
        self.ctx.schedule.controller_paused = True
        if self.ctx.send_end is not None and self.ctx.lockstep:
            self.ctx.send_end.queue_left = PAUSED_QUEUE_FRAMES

    def off(self, i: int) -> None:
        proc = _controller(self.ctx, self.fault)
        if proc.exited() is None:
            os.kill(proc.pid, signal.SIGCONT)
        self.ctx.schedule.controller_paused = False
        if self.ctx.send_end is not None:
            self.ctx.send_end.queue_left = None


class Kill:
    def __init__(self, fault: Fault, ctx):
        self.ctx = ctx
        self.fault = fault
        fault.on_hooks.append(self.on)

    def on(self, i: int) -> None:
        proc = _controller(self.ctx, self.fault)
        if proc.exited() is None:
            os.kill(proc.pid, signal.SIGKILL)
            try:
                proc.proc.wait(KILL_WAIT_S)
            except subprocess.TimeoutExpired:
                pass


class CpuHog:
    """One spinning process per CPU the controller may use (2 cores: at most 2)."""

    def __init__(self, fault: Fault, ctx):
        self.ctx = ctx
        self.fault = fault
        self.procs: list[subprocess.Popen] = []
        fault.on_hooks.append(lambda i: self._signal(signal.SIGCONT))
        fault.off_hooks.append(lambda i: self._signal(signal.SIGSTOP))
        ctx.schedule.prepare_hooks.append(self.start)
        ctx.schedule.close_hooks.append(self.stop)

    def start(self) -> None:
        pid = _controller(self.ctx, self.fault).pid
        try:
            cpus = sorted(os.sched_getaffinity(pid))
        except OSError:
            cpus = sorted(os.sched_getaffinity(0))
        for cpu in cpus:
            self.procs.append(subprocess.Popen(
                [sys.executable, "-m", "hil.rig.faults.hog", "--parent", str(os.getpid()), "--cpu", str(cpu)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True))
        deadline = time.monotonic() + HOG_START_S
        for proc in self.procs:  # each stops itself once set up: wait for that
            while _state(proc.pid) not in ("T", "t") and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)

    def _signal(self, sig: int) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                os.kill(proc.pid, sig)

    def stop(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5.0)


def _state(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "?"


def build(fault: Fault, ctx) -> None:
    {"controller.pause": Pause, "controller.kill": Kill, "controller.cpu_hog": CpuHog}[fault.kind](fault, ctx)
