"""Controller processes: start, supervise, stop, and say what happened when they die.

Each controller runs ``hil controller run LAW --rig CONFIG`` in its own session, so a
Ctrl-C in the terminal reaches only the rig, which then stops the children in order.
Their stdout/stderr go to a log file in the run folder; the last lines are quoted in the
error when a controller crashes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

from hil.errors import ControllerError


def tail(path: Path, lines: int = 12) -> str:
    try:
        with open(path, errors="replace") as f:
            return "".join(deque(f, maxlen=lines)).rstrip()
    except FileNotFoundError:
        return ""


def failure_cause(log_text: str) -> str | None:
    """The line that says why a controller failed: the exception line of its last traceback,
    or its last ``hil controller: error:`` line, whichever came later; None if neither."""
    lines = log_text.splitlines()
    for i in range(len(lines) - 1, -1, -1):
        line = lines[i]
        if line.startswith("hil controller: error:"):
            return line.removeprefix("hil controller: error:").strip()
        if line.startswith("Traceback (most recent call last):"):
            after = [ln for ln in lines[i + 1:] if ln.strip() and not ln[0].isspace()]
            return after[0].strip() if after else None
    return None


class ControllerProcess:
    """One controller child process and its log."""

    def __init__(self, name: str, argv: list[str], log_path: Path, env: dict[str, str] | None = None,
                 table: str = ""):
        self.name = name
        #: its ``[controllers.<name>]`` table ("" for the single ``[controller]``)
        self.table = table
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
        full_env = dict(os.environ)
        full_env.update(env or {})
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        # OpenBLAS's worker threads spin after each call: on a bench PC they take the CPU the rig
        # loop or another controller needs. A law's small matrices gain nothing from them.
        full_env.setdefault("OPENBLAS_NUM_THREADS", "1")
        self.proc = subprocess.Popen(
            argv, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=full_env, start_new_session=True,
        )
        self.pid = self.proc.pid
        self.started_at = time.monotonic()

    def exited(self) -> int | None:
        """Exit status if the process has ended (cheap: one waitpid)."""
        return self.proc.poll()

    def describe_exit(self) -> str:
        rc = self.proc.returncode
        if rc is None:
            return f"controller {self.name!r} (pid {self.pid}) is still running"
        how = f"killed by signal {signal.Signals(-rc).name}" if rc < 0 else f"exited with status {rc}"
        text = f"controller {self.name!r} (pid {self.pid}) {how}"
        cause = failure_cause(tail(self.log_path, 200))
        if cause:
            text += f": {cause}"
        last = tail(self.log_path)
        if last:
            text += f"; last lines of {self.log_path.name}:\n    " + "\n    ".join(last.splitlines())
        return text

    def crashed_error(self) -> ControllerError:
        return ControllerError(self.describe_exit())

    def stop(self, timeout_s: float = 3.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout_s``; returns the exit status."""
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(signal.SIGCONT)  # a stopped (hung) process cannot act on SIGTERM
                self.proc.send_signal(signal.SIGTERM)
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout_s)
            except ProcessLookupError:
                pass
        if not self._log.closed:
            self._log.close()
        return self.proc.returncode


def log_file_name(table: str = "") -> str:
    """The run folder's log of a controller: ``controller.log``, ``controller.<name>.log`` for one of several."""
    return f"controller.{table}.log" if table else "controller.log"


def stats_file_name(table: str = "") -> str:
    """Its statistics at exit: ``controller_stats.json``, ``controller_stats.<name>.json``."""
    return f"controller_stats.{table}.json" if table else "controller_stats.json"


def controller_argv(law: str, config_path: Path, stats_path: Path, controller: str = "") -> list[str]:
    """``hil controller run`` for a child of this process (it exits when this process is gone);
    ``controller``: which ``[controllers.<name>]`` it is."""
    return [sys.executable, "-m", "hil", "controller", "run", law, "--rig", str(config_path),
            "--stats", str(stats_path), "--parent-pid", str(os.getpid()),
            *(("--controller", controller) if controller else ())]
