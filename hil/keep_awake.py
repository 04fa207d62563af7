"""Keep a run's CPUs out of their idle states while a paced loop runs (``clock.realtime.keep_awake``).

A CPU with nothing to run goes idle: on bare metal into a C-state (tens to hundreds of µs to
wake from), on a VM the hypervisor halts the virtual CPU and may give the core to someone else
(this project's 2-vCPU VM: an idle machine's timer wake-ups are late by ~0.5–1 ms at p99, a
busy one's by tens of µs). The kernel's ``idle=poll`` keeps every CPU polling; this does the
same for the rig's CPUs only, from user space and without privileges: one process per CPU
that spins at ``SCHED_IDLE``, in a session of its own at autogroup nice 19. It is used only when
the loop (and a controller on the same CPU) run at a real-time policy, which always preempts
it: with the kernel's autogroups (``/proc/sys/kernel/sched_autogroup_enabled``) a SCHED_IDLE
task still gets its session's share against other sessions' SCHED_OTHER threads, and on this
VM it starved a SCHED_OTHER controller for seconds. The CPUs show 100 % busy and draw full
power while the loop runs; nothing else changes.

A spinner ends when it is stopped (:meth:`KeepAwake.stop`) or when the thread that started it
is gone (``PR_SET_PDEATHSIG``; and it compares its parent with the one it was given).
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

CGROUP_ROOT = Path("/sys/fs/cgroup")

#: the spinner (-S -I: no site packages, no environment; os and ctypes only). It puts itself on
#: SCHED_IDLE first (a child of a FIFO thread would start at FIFO); the parent also does, and
#: pins it, right after the spawn
_SPIN = ("import ctypes,os,sys\n"
         "os.sched_setscheduler(0,os.SCHED_IDLE,os.sched_param(0))\n"  # whatever it was started at
         "parent=int(sys.argv[1])\n"
         "ctypes.CDLL(None).prctl(1,9)\n"  # PR_SET_PDEATHSIG, SIGKILL: the kernel ends it with its parent
         "if os.getppid()!=parent: sys.exit()\n"  # the parent died before that
         "n=0\n"
         "while True:\n"
         "    n+=1\n"
         "    if not n&0xFFFF and os.getppid()!=parent: break\n")


def _lowest_autogroup(pid: int) -> None:
    """Nice 19 for the spinner's autogroup (kernels with CONFIG_SCHED_AUTOGROUP weigh sessions
    against each other; without it there is no such file and nothing to do)."""
    try:
        Path(f"/proc/{pid}/autogroup").write_text("19")
    except OSError:
        pass


def cpu_quota(cgroup_file: Path = Path("/proc/self/cgroup"), root: Path = CGROUP_ROOT) -> str | None:
    """The CPU quota of this process's cgroup or one above it (``"200000 100000"``: 2 CPUs'
    worth), None if there is none. A spinner would spend such a quota and get the whole group,
    the loop included, throttled: with one, there is no keep-awake."""
    try:
        lines = cgroup_file.read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        _, controllers, path = line.split(":", 2)
        if controllers == "":  # cgroup v2: cpu.max is "max PERIOD" or "QUOTA PERIOD"
            name, base = "cpu.max", root
        elif "cpu" in controllers.split(","):  # v1: cpu.cfs_quota_us is -1 or the quota
            name, base = "cpu.cfs_quota_us", root / controllers
        else:
            continue
        where = base / path.lstrip("/")
        while True:
            try:
                value = (where / name).read_text().strip()
            except OSError:
                value = ""
            if value and not value.startswith(("max", "-1")):
                return f"{where / name} = {value}"
            if where == base or base not in where.parents:
                break
            where = where.parent
    return None


class KeepAwake:
    """One SCHED_IDLE spinner per CPU in ``cpus``; ``started`` lists the CPUs that got one and
    ``failed`` says why the others did not."""

    def __init__(self, cpus: list[int]):
        self.cpus = sorted(set(cpus))
        self.pids: list[int] = []
        self.started: list[int] = []
        self.failed: list[str] = []

    def start(self) -> None:
        me = str(os.getpid())
        for cpu in self.cpus:
            try:
                # a session of its own (its own autogroup, at nice 19 below): what it shares with
                # other SCHED_OTHER work of the machine is as little as the kernel allows
                pid = os.posix_spawn(sys.executable, [sys.executable, "-S", "-I", "-c", _SPIN, me], {}, setsid=True)
            except OSError as exc:
                self.failed.append(f"CPU {cpu}: {exc.strerror}")
                continue
            self.pids.append(pid)
            try:
                os.sched_setscheduler(pid, os.SCHED_IDLE, os.sched_param(0))
                os.sched_setaffinity(pid, {cpu})
                _lowest_autogroup(pid)
            except OSError as exc:
                self.failed.append(f"CPU {cpu}: {exc.strerror}")
                self._end(pid)
                self.pids.remove(pid)
                continue
            self.started.append(cpu)

    def stop(self) -> None:
        for pid in self.pids:
            self._end(pid)
        self.pids = []

    @staticmethod
    def _end(pid: int) -> None:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
