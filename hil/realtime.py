"""Real-time settings of a run (``[clock.realtime]``): where each process runs, at which
scheduling policy, and what the loop does about memory, garbage collection and timers.

The settings are applied by the process they concern and reported, never assumed:

* **placement** (CPU affinity, no privileges needed): the rig loop and the controller on one
  CPU ("pair": they strictly alternate, and a same-CPU wake-up costs ~8 µs on a VM against
  ~85 µs across CPUs), or on two ("apart"); the logger / telemetry processes and the loop's
  helper threads (trace writer, progress) on the other CPUs. CPUs are chosen among those the
  process inherited; the pair's CPU is claimed with a lock file, so parallel campaign cases
  spread over the CPUs instead of all landing on the first one. ``loop_cpus`` /
  ``controller_cpus`` / ``logger_cpus`` name absolute CPUs and override the placement.
* **scheduling** (paced clocks only; needs CAP_SYS_NICE or RLIMIT_RTPRIO): SCHED_FIFO or
  SCHED_RR for the loop thread and the controller's main thread while the loop runs, back to
  SCHED_OTHER afterwards. Never above the priority the machine allows (RLIMIT_RTPRIO for an
  unprivileged user, 98 at most). Lockstep has no deadlines: a FIFO lockstep loop would only
  hold a CPU, so it stays SCHED_OTHER.
* **memory and GC**: ``mlockall`` (needs CAP_IPC_LOCK or a large RLIMIT_MEMLOCK);
  ``gc.freeze()`` of everything built before the loop and no collection while it runs.
* **the GIL**: a shorter switch interval while the loop runs, so a helper thread of the loop
  process (trace writer) gives the GIL back within ~0.2 ms instead of 5 ms.
* **idle states** (``keep_awake``, paced clocks with policy fifo / rr only): a SCHED_IDLE spinner
  on the loop's and the controller's CPUs while the loop runs, so a wake-up never starts from an
  idle CPU (``hil.keep_awake``).
* **timers**: a timer slack of ``timer_slack_us`` (Linux rounds a SCHED_OTHER thread's sleeps
  up by 50 µs by default) and a bounded spin: the pacer sleeps to ``spin_us`` before each
  deadline and spins only that last part, so even at FIFO the loop sleeps most of each period
  and RT throttling (``/proc/sys/kernel/sched_rt_runtime_us``, never changed here) stays the
  last line of defence.

What could not be applied is one line on stderr and ``summary.json``
``timing.realtime_settings.not_applied``; ``kernel`` says whether it is a PREEMPT_RT kernel
and whether RT throttling is on.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import gc
import os
import platform
import resource
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from hil.keep_awake import KeepAwake, cpu_quota

if TYPE_CHECKING:
    from hil.config.schema import RealtimeConfig

#: the highest real-time priority the rig asks for: 99 belongs to the kernel's own threads
PRIORITY_MAX = 98
#: the spin before a deadline is at most this fraction of the period (the rest is a sleep)
SPIN_FRACTION_MAX = 0.25
#: spin_us and timer_slack_us are refused above these (config check)
SPIN_US_MAX = 500.0
TIMER_SLACK_US_MAX = 50_000.0
PLACEMENTS = ("pair", "apart", "inherit")
POLICIES = {"other": os.SCHED_OTHER, "fifo": os.SCHED_FIFO, "rr": os.SCHED_RR}
POLICY_NAMES = {v: k for k, v in POLICIES.items()}
PR_SET_TIMERSLACK = 29
PR_GET_TIMERSLACK = 30
MCL_CURRENT, MCL_FUTURE = 1, 2
RT_RUNTIME = Path("/proc/sys/kernel/sched_rt_runtime_us")
RT_PERIOD = Path("/proc/sys/kernel/sched_rt_period_us")


# ----------------------------------------------------------------- the machine
def kernel_report() -> dict:
    """PREEMPT_RT or not, and RT throttling (``sched_rt_runtime_us`` of ``sched_rt_period_us``;
    -1: throttling off, which the rig reports but never sets)."""
    version = platform.uname().version
    try:
        preempt_rt = Path("/sys/kernel/realtime").read_text().strip() == "1"
    except OSError:
        preempt_rt = "PREEMPT_RT" in version
    runtime_us = _read_int(RT_RUNTIME)
    period_us = _read_int(RT_PERIOD)
    return {"release": platform.release(), "preempt_rt": preempt_rt,
            "rt_throttling": {"on": runtime_us is not None and runtime_us >= 0,
                              "runtime_us": runtime_us, "period_us": period_us}}


def _read_int(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None


def allowed_priority(wanted: int) -> tuple[int, str]:
    """The real-time priority this process may use for ``wanted`` (1..98): clamped to
    RLIMIT_RTPRIO when that is set (an unprivileged user), and why ("" when not clamped).
    Root (CAP_SYS_NICE) is not limited by the rlimit; the kernel is the judge there."""
    top = min(wanted, PRIORITY_MAX, os.sched_get_priority_max(os.SCHED_FIFO))
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if os.geteuid() != 0 and soft != resource.RLIM_INFINITY and 0 < soft < top:
        return soft, f"priority {wanted} lowered to {soft} (RLIMIT_RTPRIO)"
    return top, "" if top == wanted else f"priority {wanted} lowered to {top}"


def inherited_cpus() -> list[int]:
    """The CPUs this process may run on, as it inherited them (taskset, cgroup, a campaign)."""
    return sorted(os.sched_getaffinity(0))


def threads_of(pid: int) -> list[int]:
    """The thread ids of process ``pid`` (empty when it is gone)."""
    try:
        return [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return []


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (children, their children, ...), from /proc."""
    parent_of: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent_of[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    found, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent_of.items() if pp == p]
        found += kids
        frontier += kids
    return found


def set_process_affinity(pid: int, cpus: list[int]) -> None:
    """Every thread of ``pid`` onto ``cpus`` (a process's affinity is per thread in Linux;
    threads it creates later inherit it). Raises OSError."""
    for tid in threads_of(pid) or [pid]:
        try:
            os.sched_setaffinity(tid, cpus)
        except ProcessLookupError:  # a thread that just ended
            continue


def _libc():
    return ctypes.CDLL(None, use_errno=True)


# ----------------------------------------------------------------- claiming a CPU
class CpuClaim:
    """A lock file per CPU (``/tmp/hil-cpus-<uid>/cpuN.lock``): the first CPU of the given list
    nobody else holds, kept until :meth:`release` or the process ends (the kernel drops an
    flock with its last file descriptor, so a crashed run frees its CPU)."""

    def __init__(self, cpus: list[int], folder: Path | None = None):
        self.folder = folder or Path(tempfile.gettempdir()) / f"hil-cpus-{os.getuid()}"
        self.cpu: int | None = None
        self._fd: int | None = None
        self.shared = False
        for cpu in cpus:
            try:
                self.folder.mkdir(mode=0o700, exist_ok=True)
                fd = os.open(self.folder / f"cpu{cpu}.lock", os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
            except OSError:  # no writable temp folder: runs cannot coordinate, share by pid
                break
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self.cpu, self._fd = cpu, fd
            return
        # every CPU is claimed (more parallel runs than CPUs): share one, chosen by pid
        self.cpu = cpus[os.getpid() % len(cpus)]
        self.shared = True

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


# ----------------------------------------------------------------- the plan
@dataclass
class Placement:
    """CPUs per role (absolute CPU numbers); an empty list: left as inherited."""

    loop: list[int] = field(default_factory=list)
    controller: list[int] = field(default_factory=list)
    logger: list[int] = field(default_factory=list)
    name: str = "inherit"


def plan_placement(cfg: RealtimeConfig, *, paced: bool, inherited: list[int],
                   claim_cpu: int | None) -> tuple[Placement, list[str]]:
    """Which CPUs each role gets, and the problems found (CPUs that do not exist or are not
    allowed, everything on one CPU in realtime). ``claim_cpu``: the CPU claimed for the loop."""
    notes: list[str] = []
    name = cfg.realtime_placement if paced else cfg.lockstep_placement
    place = Placement(name=name)
    if name != "inherit" and claim_cpu is not None:
        others = [c for c in inherited if c != claim_cpu] or [claim_cpu]
        place.loop = [claim_cpu]
        if name == "pair":
            place.controller = [claim_cpu]
            place.logger = others
        else:  # apart: the controller on the next CPU, the logger with it
            place.controller = [others[0]]
            place.logger = others
    for role in ("loop", "controller", "logger"):
        wanted = getattr(cfg, f"{role}_cpus")
        if not wanted:
            continue
        ok = [c for c in wanted if c in inherited]
        bad = [c for c in wanted if c not in inherited]
        if bad:
            notes.append(f"clock.realtime.{role}_cpus: CPU {', '.join(map(str, bad))} "
                         f"{'does' if len(bad) == 1 else 'do'} not exist or may not be used "
                         f"(this process may use CPUs {_cpu_list(inherited)})")
        setattr(place, role, ok if ok else getattr(place, role))
    if paced and len(inherited) > 1:
        sets = [set(place.loop), set(place.controller), set(place.logger)]
        if all(s and s == sets[0] and len(s) == 1 for s in sets):
            notes.append(f"loop, controller and logger all on CPU {_cpu_list(place.loop)} in realtime: the "
                         "logger competes with the loop for its deadlines (give logger_cpus another CPU)")
    return place, notes


def _cpu_list(cpus: list[int]) -> str:
    return ",".join(map(str, sorted(cpus))) or "-"


class RealtimeSettings:
    """The real-time settings of one run, applied step by step by ``hil run``'s loop process
    and reported as ``timing.realtime_settings``:

    1. :meth:`apply_process` at the start (affinity of this process, mlockall, timer slack);
    2. :meth:`place_controller` right after a controller process started (affinity);
    3. :meth:`place_helpers` once the controller is ready, before fault helpers start (a
       ``controller.cpu_hog`` process keeps the controller's CPU): the processes this one
       started other than the controllers (loggers, a viewer) onto the logger CPUs;
    4. :meth:`enter_loop` just before the first step (this process's helper threads placed,
       GC frozen and off, the scheduling policy of the loop thread and the controllers);
    5. :meth:`leave_loop` right after the last step (SCHED_OTHER, GC on), also after an error;
    6. :meth:`close` at the very end (this process back on its inherited CPUs).
    """

    def __init__(self, cfg: RealtimeConfig, *, paced: bool, period_ns: int, stream=None):
        self.cfg = cfg
        self.paced = paced
        self.period_ns = period_ns
        self.stream = stream if stream is not None else sys.stderr
        self.inherited = inherited_cpus()
        self.claim: CpuClaim | None = None
        name = cfg.realtime_placement if paced else cfg.lockstep_placement
        if name != "inherit":
            self.claim = CpuClaim(self.inherited)
        self.placement, self.not_applied = plan_placement(
            cfg, paced=paced, inherited=self.inherited, claim_cpu=self.claim.cpu if self.claim else None)
        self.kernel = kernel_report()
        self.applied: dict = {"loop": {}, "controller": {}, "logger": {}}
        self.controller_pids: list[int] = []
        self._policy_on: list[int] = []  # thread ids put on a real-time policy
        self._gc_was_enabled = True
        self._switch_interval_s = sys.getswitchinterval()
        self._slack_before = -1
        self._said = False
        self.spin_ns = self._spin_ns()
        self._awake: KeepAwake | None = None

    # --------------------------------------------------------------- steps
    def apply_process(self) -> None:
        """This (the loop's) process: affinity, mlockall, timer slack of the loop thread."""
        loop = self.applied["loop"]
        if self.placement.loop:
            self._affinity(os.getpid(), self.placement.loop, "loop", loop)
        else:
            loop["cpus"] = sorted(os.sched_getaffinity(0))
        if self.cfg.mlockall:
            loop["mlockall"] = self._mlockall()
        else:
            loop["mlockall"] = False
        slack_ns = round(self.cfg.timer_slack_us * 1000)
        if slack_ns > 0:
            self._slack_before = _libc().prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
            if _libc().prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) == 0:
                loop["timer_slack_us"] = self.cfg.timer_slack_us
            else:
                why = os.strerror(ctypes.get_errno())
                self.not_applied.append(f"timer slack {self.cfg.timer_slack_us:g} us: {why}")
        loop["spin_us"] = self.spin_ns / 1000
        if self.claim is not None and self.claim.shared:
            loop["cpu_shared_with_other_runs"] = True

    def place_controller(self, pid: int) -> None:
        """A controller process just started: onto the controller's CPUs."""
        self.controller_pids.append(pid)
        ctl = self.applied["controller"]
        ctl["pid"] = pid
        if self.placement.controller:
            self._affinity(pid, self.placement.controller, "controller", ctl)
        else:
            ctl["cpus"] = sorted(os.sched_getaffinity(pid))

    def enter_loop(self) -> None:
        """Just before the first step; says in one line what could not be applied."""
        self._place_threads()
        if self.cfg.gc_freeze:
            gc.collect()
            gc.freeze()
            self._gc_was_enabled = gc.isenabled()
            gc.disable()
            self.applied["loop"]["gc"] = f"frozen ({gc.get_freeze_count()} objects), off in the loop"
        else:
            self.applied["loop"]["gc"] = "on"
        if self.cfg.switch_interval_us > 0:
            self._switch_interval_s = sys.getswitchinterval()
            sys.setswitchinterval(self.cfg.switch_interval_us * 1e-6)
            self.applied["loop"]["switch_interval_us"] = self.cfg.switch_interval_us
        # spinners first, while this thread is still SCHED_OTHER: a child started by a FIFO thread
        # would begin life at FIFO; they are SCHED_IDLE before the loop gets its policy
        self._keep_awake()
        self._scheduling()
        self._keep_awake_check()
        self._say()

    def leave_loop(self) -> None:
        """Right after the last step (or an error): SCHED_OTHER again, GC back on, the CPUs
        free to idle."""
        if self._awake is not None:
            self._awake.stop()
            self._awake = None
        for tid in self._policy_on:
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass  # a controller that already ended
        self._policy_on = []
        sys.setswitchinterval(self._switch_interval_s)
        if self.cfg.gc_freeze and self._gc_was_enabled:
            gc.enable()

    def close(self) -> None:
        """The end of the run: this process back on the CPUs it inherited (``run_rig`` may run
        inside a longer-lived process: a test, a benchmark), the claimed CPU released."""
        self.leave_loop()
        if self.placement.loop:
            try:
                set_process_affinity(os.getpid(), self.inherited)
            except OSError:
                pass
        if self._slack_before > 0:
            _libc().prctl(PR_SET_TIMERSLACK, self._slack_before, 0, 0, 0)
        if self.applied["loop"].get("mlockall"):
            _libc().munlockall()
        gc.unfreeze()
        if self.claim is not None:
            self.claim.release()

    # --------------------------------------------------------------- parts
    def _spin_ns(self) -> int:
        if not self.paced:
            return 0
        return round(min(self.cfg.spin_us * 1000, SPIN_FRACTION_MAX * self.period_ns))

    def _affinity(self, pid: int, cpus: list[int], role: str, into: dict) -> None:
        try:
            set_process_affinity(pid, cpus)
        except OSError as exc:
            self.not_applied.append(f"CPU affinity {_cpu_list(cpus)} for the {role}: {exc.strerror}")
        try:
            into["cpus"] = sorted(os.sched_getaffinity(pid))
        except OSError:
            into["cpus"] = []

    def _mlockall(self) -> bool:
        if _libc().mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            return True
        err = ctypes.get_errno()
        limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
        why = ("no CAP_IPC_LOCK and RLIMIT_MEMLOCK is "
               f"{limit // 1024} KiB" if err in (errno.ENOMEM, errno.EPERM) else os.strerror(err))
        self.not_applied.append(f"mlockall: {why} (see README, bench PC set-up)")
        return False

    def _place_threads(self) -> None:
        """This process's other threads (trace writer, progress, fault control) onto the
        logger CPUs: they must not take the loop's CPU."""
        cpus = self.placement.logger
        if not cpus:
            return
        me = threading.get_native_id()
        for tid in threads_of(os.getpid()):
            if tid != me:
                try:
                    os.sched_setaffinity(tid, cpus)
                except OSError:
                    continue

    def place_helpers(self) -> None:
        """Every process this one started except the controllers (the loggers, a viewer, a
        controller's own logger) onto the logger CPUs."""
        cpus = self.placement.logger
        logger = self.applied["logger"]
        if not cpus:
            logger["cpus"] = sorted(os.sched_getaffinity(0))
            return
        pids = [p for p in descendants(os.getpid()) if p not in self.controller_pids]
        failed = []
        for pid in pids:
            try:
                set_process_affinity(pid, cpus)
            except OSError:
                failed.append(pid)
        if failed:
            self.not_applied.append(f"CPU affinity {_cpu_list(cpus)} for the logger processes {failed}")
        logger["cpus"] = cpus
        logger["processes"] = len(pids) - len(failed)

    def _keep_awake(self) -> None:
        loop = self.applied["loop"]
        if not self.cfg.keep_awake:
            return
        if not self.paced:
            loop["keep_awake_note"] = "not used in lockstep (the loop never waits for a deadline)"
            return
        if self.cfg.policy == "other":
            # under SCHED_OTHER the kernel's autogroups weigh the spinner's session against the
            # controller's as equals: SCHED_IDLE then does not make it yield, and it can starve
            # the controller (seen here: 2 s without a command). A real-time thread always preempts it.
            loop["keep_awake_note"] = "not used: needs policy fifo or rr (a spinner can starve SCHED_OTHER threads)"
            return
        # only CPUs the placement gave the loop and the controller: "inherit" pins nothing (a
        # spinner on every CPU of a large machine would be a waste)
        cpus = [*self.placement.loop, *self.placement.controller]
        if not cpus:
            loop["keep_awake_note"] = "not used: the placement pins neither the loop nor the controller"
            return
        quota = cpu_quota()
        if quota is not None:
            self.not_applied.append(f"keep_awake: the cgroup has a CPU quota ({quota}) a spinner would use up")
            return
        self._awake = KeepAwake(cpus)
        self._awake.start()
        loop["keep_awake_cpus"] = self._awake.started
        if self._awake.failed:
            self.not_applied.append("keep_awake: " + "; ".join(self._awake.failed))

    def _keep_awake_check(self) -> None:
        """The spinners stay only if every thread on their CPUs got the real-time policy (one
        that was refused, say for lack of CAP_SYS_NICE, must not share a CPU with a spinner)."""
        if self._awake is None:
            return
        loop, ctl = self.applied["loop"], self.applied["controller"]
        rt = ("fifo", "rr")
        if loop.get("policy") in rt and (ctl.get("policy") in rt or not self.controller_pids):
            return
        self._awake.stop()
        self._awake = None
        loop["keep_awake_cpus"] = []
        self.not_applied.append("keep_awake: stopped, the loop or the controller did not get the real-time policy")

    def _scheduling(self) -> None:
        cfg = self.cfg
        loop, ctl = self.applied["loop"], self.applied["controller"]
        loop["policy"] = ctl["policy"] = "other"
        if cfg.policy == "other":
            return
        if not self.paced:
            loop["policy_note"] = f"{cfg.policy} not used in lockstep (no deadlines to keep)"
            return
        policy = POLICIES[cfg.policy]
        wanted = [("loop", threading.get_native_id(), cfg.priority, loop)]
        wanted += [("controller", pid, cfg.controller_priority or cfg.priority, ctl) for pid in self.controller_pids]
        for role, tid, prio, into in wanted:
            prio, lowered = allowed_priority(prio)
            if lowered:
                self.not_applied.append(f"{role}: {lowered}")
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(prio))
            except PermissionError:
                soft = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
                self.not_applied.append(f"SCHED_{cfg.policy.upper()} {prio} for the {role}: refused (no CAP_SYS_NICE, "
                                        f"RLIMIT_RTPRIO = {soft}; see README, bench PC set-up)")
                continue
            except OSError as exc:
                self.not_applied.append(f"SCHED_{cfg.policy.upper()} {prio} for the {role}: {exc.strerror}")
                continue
            self._policy_on.append(tid)
            into["policy"], into["priority"] = cfg.policy, os.sched_getparam(tid).sched_priority
        if self._policy_on and not self.kernel["rt_throttling"]["on"]:
            self.not_applied.append("RT throttling is off (sched_rt_runtime_us = -1): the rig leaves it as it is, "
                                    "but a runaway real-time thread can now hold a CPU")

    def _say(self) -> None:
        """One line on stderr when something asked for was not applied (once)."""
        if self._said or not self.not_applied:
            return
        self._said = True
        kernel = "" if self.kernel["preempt_rt"] else "; not a PREEMPT_RT kernel"
        if self.cfg.policy == "other" or not self.paced:
            kernel = ""
        print("hil run: real-time settings not applied: " + "; ".join(self.not_applied) + kernel,
              file=self.stream, flush=True)

    # --------------------------------------------------------------- report
    def report(self) -> dict:
        """``summary.json`` ``timing.realtime_settings``."""
        cfg = self.cfg
        return {
            "requested": {"policy": cfg.policy, "priority": cfg.priority,
                          "controller_priority": cfg.controller_priority or cfg.priority,
                          "mlockall": cfg.mlockall, "gc_freeze": cfg.gc_freeze, "spin_us": cfg.spin_us,
                          "keep_awake": cfg.keep_awake,
                          "timer_slack_us": cfg.timer_slack_us, "switch_interval_us": cfg.switch_interval_us,
                          "placement": self.placement.name},
            "inherited_cpus": self.inherited,
            "placement": {"name": self.placement.name, "loop": self.placement.loop,
                          "controller": self.placement.controller, "logger": self.placement.logger},
            "applied": self.applied,
            "not_applied": list(self.not_applied),
            "kernel": self.kernel,
        }


# ----------------------------------------------------------------- a controller process
def apply_in_controller(cfg: RealtimeConfig) -> dict:
    """What a controller process applies to itself before its loop: mlockall, timer slack,
    GC frozen and off. (Its CPUs and scheduling policy are set by the rig, which knows the
    placement and when the loop runs.) Returns what was applied, for its stats."""
    out: dict = {"not_applied": []}
    if cfg.mlockall:
        ok = _libc().mlockall(MCL_CURRENT | MCL_FUTURE) == 0
        out["mlockall"] = ok
        if not ok:
            out["not_applied"].append(f"mlockall: {os.strerror(ctypes.get_errno())}")
    slack_ns = round(cfg.timer_slack_us * 1000)
    if slack_ns > 0 and _libc().prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) == 0:
        out["timer_slack_us"] = cfg.timer_slack_us
    if cfg.gc_freeze:
        gc.collect()
        gc.freeze()
        gc.disable()
        out["gc"] = f"frozen ({gc.get_freeze_count()} objects), off in the loop"
    return out


def check_config(cfg: RealtimeConfig, add) -> None:
    """Config checks of ``[clock.realtime]``; ``add(key, expected, got)`` records a problem."""
    for key in ("priority", "controller_priority"):
        value = getattr(cfg, key)
        if value is None:
            continue
        if not 1 <= value <= PRIORITY_MAX:
            add(f"clock.realtime.{key}", f"a real-time priority from 1 to {PRIORITY_MAX}", value)
    if not 0 <= cfg.spin_us <= SPIN_US_MAX:
        add("clock.realtime.spin_us", f"0 to {SPIN_US_MAX:g} us (the loop sleeps, then spins at most this)",
            cfg.spin_us)
    if not 0 <= cfg.switch_interval_us <= 1e6:
        add("clock.realtime.switch_interval_us", "0 to 1e6 us", cfg.switch_interval_us)
    if not 0 <= cfg.timer_slack_us <= TIMER_SLACK_US_MAX:
        add("clock.realtime.timer_slack_us", f"0 to {TIMER_SLACK_US_MAX:g} us", cfg.timer_slack_us)
    # a CPU this machine lacks is no config error (the config may be meant for the bench PC):
    # the run says so and places that role as the placement would
    for role in ("loop", "controller", "logger"):
        cpus = getattr(cfg, f"{role}_cpus")
        if any(c < 0 for c in cpus):
            add(f"clock.realtime.{role}_cpus", "CPU numbers >= 0", cpus)
