"""The fixed-step loop: one plant step per tick, the controller every ``ratio`` ticks.

One tick ``i`` (plant step ``h``, controller period ``T = ratio·h``, ``t_i = i·h``) is six
named calls; the stages of ``hil.rig.stages`` sit at the marked injection points::

    _pace      wait for the deadline (realtime / scaled) or not at all (lockstep); lateness
    _sense     y = plant.read()  (outputs at t_i); faults switched for this step
    _exchange  every ratio-th tick (controller step k):
                 meas = sensor stages (sensor model, sensor faults) of y
                 send sensor frames (meas) and setpoint frames, counter k   -> send path -> bus
                 receive until the command of k is complete — up to the command window
                 (realtime) or the command timeout (lockstep)    bus -> receive path -> E2E
               otherwise: take whatever command frames are waiting
    _command   newest valid command (zero-order hold) -> watchdog -> limits -> command stages
               (actuator faults) -> u; disturbances of the scenario -> u
    _advance   plant.write(u); plant.step(t_i, h)
    _observe   metrics, trace row, telemetry (none of them waits)

Everything the tick touches is preallocated by ``RigLoop.__init__``; nothing grows with the
run's length (timing statistics are histograms of the trace's timing columns, filled by the
trace writer thread). Around each plant call the loop marks the heartbeat word (step and call,
five stores a step, ~0.4 µs) that the supervisor reads when the loop process hangs or dies.
Frames are judged by ``hil.bus.e2e.E2EChecker`` (identity, CRC, MAC, counter window:
docs/protocol.md); a frame with an ID the rig sends itself, from someone else, stops the rig
(``BusConflictError``). Each controller on the bus is a ``hil.rig.links.ControllerLink``: its
command is taken when its own frames are complete, it has its own watchdog and READY state,
and "the command of step k" is every controller's. ``y`` stays valid through ``_observe``: a
plant's ``read`` buffer only changes at the next ``read`` (``hil.plant.base``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import can
import numpy as np

from hil.bus.e2e import RESYNC_KIND, E2EChecker, E2EProfile, E2EStatus, format_frame_id, id_word
from hil.bus.frameset import PROTOCOL_VERSION, STATE_READY, FrameSet
from hil.errors import BusConflictError, ControllerError, OverrunError, WatchdogTrip
from hil.plant.base import Plant
from hil.rig.boundary import RejectionWatch
from hil.rig.heartbeat import READ, SAFE_STATE, STEP, W_WHERE, WRITE, Heartbeat
from hil.rig.limits import CommandLimits
from hil.rig.links import make_links
from hil.rig.stages import ReceivePath, SendPath, SignalStage
from hil.rig.trace import TraceWriter
from hil.rig.watchdog import CommandWatchdog
from hil.scenario.reference import ReferencePlan, Trajectory

if TYPE_CHECKING:
    from hil.rig.faults.schedule import FaultSchedule

#: a watchdog trip that ends the run first waits this long for a controller that is exiting:
#: a law that raised stops sending at once but needs a moment to print its traceback and exit,
#: and then the cause is the controller, not the silence the watchdog saw
CONTROLLER_EXIT_GRACE_S = 2.0
#: before announcing itself the rig listens this long (at least) for another rig's frames
LISTEN_BEFORE_START_S = 0.1
#: the start frame (session) is repeated this often until the controller is READY
START_INTERVAL_S = 0.05
#: a long wait for frames is cut into slices this long, to notice a controller that died
WAIT_SLICE_NS = 50_000_000
#: the E2E counter's low 16 bits (the ``seq`` field): what a command echoes of step k
SEQ_MASK = 0xFFFF
#: with every command on time, the controller processes are polled every 16th controller step
CHECK_CONTROLLERS_MASK = 0xF
#: frames of a controller with the counter of the one taken and other values before the rig calls
#: it two writers
TWO_WRITERS_FRAMES = 3


@dataclass
class LoopCounters:
    """What the loop counts, for summary.json."""

    steps_done: int = 0
    controller_steps: int = 0
    commands_on_time: int = 0
    commands_missing: int = 0
    commands_late: int = 0
    frames_tx: int = 0
    frames_rx: int = 0
    unknown_frames: int = 0
    overruns: int = 0
    skipped_steps: int = 0
    events: list[tuple[float, str]] = field(default_factory=list)


#: steps of lateness kept for the progress line (a power of two: the slot is ``i & (RECENT_STEPS - 1)``)
RECENT_STEPS = 1024


class Pacer(Protocol):
    """The clock of the loop (``hil.rig.clock``): ``wait(step)`` returns the lateness in ns.
    A paced clock also has ``dt_wall_ns`` and ``deadline_ns(step)``."""

    def start(self) -> None: ...

    def wait(self, step: int) -> int: ...


class TelemetryFeed(Protocol):
    """Where the loop pushes one row per step (``hil.telemetry.rig_sink.RigTelemetryFeed``); never waits."""

    def push(self, i: int, t_ns: int, y: np.ndarray, u: np.ndarray, err: np.ndarray) -> bool: ...


@dataclass
class LoopTiming:
    """Steps and waits. ``paced``: realtime or scaled (the pacer sleeps to deadlines), else lockstep."""

    step_ns: int
    ratio: int
    n_steps: int
    paced: bool = False
    #: realtime: how long after a controller step's deadline the loop waits for its command
    command_window_ns: int = 0
    #: realtime: the window counts from the step's real start (True) or from its deadline
    command_window_from_start: bool = True
    #: lockstep: how long the loop waits for one step's command before the watchdog trips
    command_timeout_ns: int = 2_000_000_000
    overrun_policy: str = "continue"
    overrun_limit: int = 100
    #: "echo": a command answers the sensor frames of step k (its counter is k); "free": ECU
    #: mode (realtime only), the command carries the ECU's own counter and the newest valid one
    #: is applied without waiting (docs/protocol.md, "ECU mode")
    counter: str = "echo"


@dataclass
class LoopFrames:
    """The bus and the frame sets of the rig's roles; ``start`` announces the session (None: the
    DBC has no start frame)."""

    bus: can.BusABC
    sensors: FrameSet
    setpoints: FrameSet
    commands: FrameSet
    status: FrameSet
    start: FrameSet | None = None
    profile: E2EProfile | None = None
    #: the end-of-run frame (sent by ``hil.rig.boundary.send_end_of_run``; None: the DBC has none)
    stop: FrameSet | None = None
    #: several controllers: each one's name, command frame IDs (a run of ``commands``) and status
    #: frame ID (one of ``status``); None: one controller with all of them
    controllers: list[tuple[str, list[int], int]] | None = None


@dataclass
class LoopSafety:
    """What stands between a command and the plant: watchdog and limits."""

    watchdog: CommandWatchdog
    limits: CommandLimits
    #: "zero": safe inputs when the watchdog trips; "hold": keep the last inputs
    watchdog_action: str = "zero"
    watchdog_fails_run: bool = True


@dataclass
class LoopScenario:
    """References (tracked signals, setpoint frames) and disturbances (plant inputs) over time."""

    reference_plan: ReferencePlan
    tracked: dict[str, Trajectory] = field(default_factory=dict)
    disturbances: dict[str, Trajectory] = field(default_factory=dict)


@dataclass
class LoopStages:
    """The injection points (``hil.rig.stages``), built once from the config. Empty lists and
    None paths cost nothing per tick."""

    #: on the measured vector (aligned with ``sensors.names``) at each controller step
    sensor: list[SignalStage] = field(default_factory=list)
    #: on the plant inputs after watchdog and limits, each plant step
    command: list[SignalStage] = field(default_factory=list)
    #: the frames the rig sends / receives (None: none configured)
    send: SendPath | None = None
    receive: ReceivePath | None = None
    #: the faults that switch these stages (None: no ``[[faults]]``)
    faults: FaultSchedule | None = None


class RigLoop:
    """Steps a plant against a controller on the bus; owns every hot-path buffer.

    Built from its parts (frames, timing, safety, scenario, stages) and a pacer; the caller
    attaches ``trace``, ``telemetry`` and the controller processes (``controllers``) before
    :meth:`wait_until_ready` and :meth:`run`."""

    def __init__(self, plant: Plant, frames: LoopFrames, timing: LoopTiming, safety: LoopSafety,
                 scenario: LoopScenario, pacer: Pacer, *, stages: LoopStages | None = None,
                 heartbeat: Heartbeat | None = None):
        self.plant = plant
        self.bus = frames.bus
        self.sensors, self.setpoints = frames.sensors, frames.setpoints
        self.commands, self.status = frames.commands, frames.status
        #: the start frame that announces the session (None: the DBC has none)
        self.start = frames.start
        self.reference_plan = scenario.reference_plan
        self.limits = safety.limits
        self.watchdog = safety.watchdog
        self.watchdog_action = safety.watchdog_action
        self.watchdog_fails_run = safety.watchdog_fails_run
        self.pacer = pacer
        self.paced = timing.paced
        self.step_ns = timing.step_ns
        #: the step in seconds; sim time of step i is ``i * step_s`` everywhere (trace, events,
        #: summary), so the same step gives the same float
        self.step_s = timing.step_ns * 1e-9
        self.ratio = timing.ratio
        self.n_steps = timing.n_steps
        self.command_window_ns = timing.command_window_ns
        self._window_from_start = timing.command_window_from_start
        self._lateness_ns = 0  # of the step under way
        self.command_timeout_ns = timing.command_timeout_ns
        self.overrun_policy = timing.overrun_policy
        self.overrun_limit = timing.overrun_limit
        self.stages = stages or LoopStages()
        self.faults = self.stages.faults
        self.trace: TraceWriter | None = None
        self.telemetry: TelemetryFeed | None = None
        self.controllers: list = []  # the caller appends its processes
        #: the controller's name in errors (the caller sets ``controller.name``)
        self.controller_name = "controller"
        self.heartbeat = heartbeat if heartbeat is not None else Heartbeat.private()
        self.counters = LoopCounters()
        self.wall_start_ns = self.wall_end_ns = 0
        self.profile = frames.profile or E2EProfile()
        sensors, setpoints, commands, status = self.sensors, self.setpoints, self.commands, self.status
        self._own_frames = {**sensors.names_by_id(), **setpoints.names_by_id(),
                            **(self.start.names_by_id() if self.start is not None else {}),
                            **(frames.stop.names_by_id() if frames.stop is not None else {})}
        self.checker = E2EChecker([*commands.specs(), *status.specs()], self.profile, own_keys=self._own_frames)
        self._start_values = np.array([float(self.profile.session)]) if self.start is not None else None
        #: the controllers on the bus (hil.rig.links): one, or one per [controllers.<name>]
        self.cmd_latest = np.zeros(len(commands.names))  # newest complete, valid command set
        self.links = make_links(frames.controllers, commands, status, self.watchdog, self.cmd_latest)
        self._several = len(self.links) > 1
        self._command_link = {key: link for link in self.links for key in link.command_keys}
        self._status_link = {link.status_key: link for link in self.links}
        self._links_done = 0
        #: controller frames with the counter of the one taken but other values (two writers)
        self.conflicting_frames = 0
        #: refused controller frames, named while the rig waits for READY
        self.rejections = RejectionWatch(self.checker, unknown_ids=getattr(self.bus, "private_channel", False))
        #: ECU mode: the command's own counter; its age (arrival to the plant step) per step in ns
        self.ecu_mode = timing.counter == "free"
        self._ecu_new = False  # a new command arrived between controller steps
        self._t_cmd_rx_ns = 0
        self.last_cmd_age_ns = 0
        # frames go to the bus through the send path when one is built, else straight
        self._tx = self.stages.send if self.stages.send is not None else self.bus
        # a bus that can carry a step's sensor and setpoint frames in one message (hil_loopback):
        # the controller wakes once per step instead of once per frame; the frames are the same
        self._hold = getattr(self.bus, "hold", None)
        self._release = getattr(self.bus, "release", None)
        self._held_dropped = 0
        # hil_loopback without send stages: the step's sensor and setpoint frames are laid out
        # once as one message and encoded in place, so sending a step is one call (same bytes)
        self._datagram = None
        if self.stages.send is None and hasattr(self.bus, "datagram"):
            datagram = self.bus.datagram([*sensors.messages(), *setpoints.messages()])
            if datagram is not None:
                sensors.bind(datagram, 0)
                setpoints.bind(datagram, len(sensors.ids))
                self._datagram = datagram
        if self.stages.receive is not None:
            self.stages.receive.connect(self._handle)
            self._rx = self.stages.receive.receive
        else:
            self._rx = self._handle

        out_names = list(plant.output_names)
        in_names = list(plant.input_names)
        self.input_names = in_names
        self.output_names = out_names
        self._sensor_from_y = np.array([out_names.index(n) for n in sensors.names], dtype=np.intp)
        self._input_from_cmd = np.array([in_names.index(n) for n in commands.names], dtype=np.intp)
        self._dist = [(in_names.index(n), tr, np.zeros(5)) for n, tr in scenario.disturbances.items()]
        self._safe = np.array(plant.safe_inputs, dtype=float)
        self.u = self._safe.copy()
        #: the plant outputs of the current step (the plant's own read buffer)
        self.y = np.zeros(len(out_names))
        self.cmd_applied = np.zeros(len(commands.names))
        self._cmd_seq_latest = -1
        self._have_command = False
        #: what the sensor frames of the newest controller step carried (after the sensor stages)
        self.meas = np.zeros(len(sensors.names))
        # tracking errors: reference bases that are plant outputs
        self.tracked_names = [b for b in scenario.tracked if b in out_names]
        self._tracked = [(out_names.index(b), scenario.tracked[b], np.zeros(5)) for b in self.tracked_names]
        nt = len(self._tracked)
        self.err = np.zeros(nt)
        self.err_max = np.zeros(nt)
        self.err_sq = np.zeros(nt)
        self.err_abs = np.zeros(nt)
        self.ref_now = np.zeros(nt)
        # timing of the newest step (telemetry, progress); the whole run's statistics come from
        # the trace (summary.TraceStats), so memory stays flat however long the run is
        self.last_lateness_ns = 0
        self.last_compute_ns = 0
        self.last_rtt_ns = 0
        self.n_rtt = 0
        #: lateness of the last RECENT_STEPS steps (index ``i % RECENT_STEPS``), for the progress line
        self.recent_lateness_ns = np.zeros(RECENT_STEPS, dtype=np.int64)
        self._t_sent_ns = 0
        self._pending_seq = -1
        self._fresh = False
        self._command_done = False
        self._skip_offset = 0
        self._t_wake_ns = 0
        self._waited_ns = 0
        self._frames_out = len(sensors.ids) + len(setpoints.ids)  # per controller step
        self._lockstep_answers = False
        self._row_layout()

    # ----------------------------------------------------------------- layout
    def trace_columns(self) -> list[str]:
        cols = ["step", "t_s", "k_ctrl"]
        cols += [f"y.{n}" for n in self.output_names]
        cols += [f"meas.{n}" for n in self.sensors.names]
        cols += [f"ref.{n}" for n in self.tracked_names]
        cols += [f"sp.{n}" for n in self.setpoints.names]
        cols += [f"cmd.{n}" for n in self.commands.names]
        cols += [f"u.{n}" for n in self.input_names]
        cols += [f"e.{n}" for n in self.tracked_names]
        cols += ["cmd_fresh", "cmd_seq", "lateness_us", "compute_us", "rtt_us"]
        if self.ecu_mode:
            cols.append("cmd_age_us")
        if self.faults is not None:
            cols += [f"fault.{name}" for name in self.faults.names]
        return cols

    def _row_layout(self) -> None:
        """Where the vectors end in a trace row, and where the sensor values are."""
        n_y, n_meas = len(self.output_names), len(self.meas)
        self._row_meas = slice(3 + n_y, 3 + n_y + n_meas)
        self._row_vectors_end = 3 + n_y + n_meas + sum(
            len(v) for v in (self.ref_now, self.reference_plan.values, self.cmd_latest, self.u, self.err))

    # ----------------------------------------------------------------- bus side
    def _handle(self, msg: can.Message) -> None:
        self.counters.frames_rx += 1
        checker = self.checker
        status = checker.check(msg)
        if status:  # rejected: counted by the checker, never decoded
            if status == E2EStatus.FOREIGN_SENDER:
                self._foreign(msg)
            elif status == E2EStatus.UNKNOWN_ID:
                self.counters.unknown_frames += 1
            elif status == E2EStatus.REPEATED_COUNTER and self.stages.receive is None:
                self._repeated(msg)
            return
        key = checker.key
        link = self._command_link.get(key)
        if link is not None:
            commands = self.commands
            seq = commands.accept(key, msg.data)
            # a controller's command is taken once its own frames are complete (the others' may come later)
            if seq != link.seq_latest and commands.complete_frames(seq, link.first, link.stop):
                if self.ecu_mode:  # its own counter: no step to be late for; its age is measured
                    self._t_cmd_rx_ns = time.perf_counter_ns()
                elif seq != self._pending_seq:
                    self.counters.commands_late += 1  # completed after its own tick
                link.latest[:] = link.received
                link.seq_latest = seq
                link.fresh = True
                self._cmd_seq_latest = seq
                self._have_command = True
                self._fresh = True
                if seq == (self._pending_seq & SEQ_MASK) and not link.done:
                    link.done = True
                    self._links_done += 1
                    if self._links_done == len(self.links):
                        self._command_done = True
        else:  # a status frame: the only other frames the checker accepts
            link = self._status_link[key]
            values = self.status.values
            self.status.accept(key, msg.data)
            if link.protocol_slot is not None and values[link.protocol_slot] != PROTOCOL_VERSION:
                self.rejections.protocol_refused += 1  # another protocol: not a heartbeat, never READY
                self.rejections.protocol_got = int(values[link.protocol_slot])
                return
            link.status_frames += 1
            link.state = STATE_READY if link.state_slot is None else values[link.state_slot]

    def _foreign(self, msg: can.Message) -> None:
        key = id_word(msg.arbitration_id, msg.is_extended_id)
        raise BusConflictError(
            f"frame {format_frame_id(key)} ({self._own_frames.get(key, '?')}) arrived from another sender on "
            f"{self.bus.channel_info}: only this rig sends it, so a second rig (or a replay of a recording) "
            f"is on this channel, or {self._controller_names()} sends on the rig's IDs (a controller's frames must "
            "not collide with the rig's: RUN_DIR/bus.json lists whose frame is whose); give each rig its own "
            "channel (bus.channel = \"auto\")")

    def _repeated(self, msg: can.Message) -> None:
        """A command or status frame with the counter of the one already taken: a copy of it is a
        duplicate or a replay (counted, harmless); other values under that counter mean a second
        sender writes the controller's frame — two writers, whose commands would race."""
        key = id_word(msg.arbitration_id, msg.is_extended_id)
        fs = self.commands if self.commands.owns(key) else self.status if self.status.owns(key) else None
        if fs is None:
            return
        i = fs.frame_index(key)
        _, values = fs.codecs[i].decode(msg.data)  # CRC (and MAC) are valid: only the counter was refused
        if np.array_equal(values, fs.values[fs.slot(i)], equal_nan=True):
            return
        self.conflicting_frames += 1
        if self.conflicting_frames < TWO_WRITERS_FRAMES:
            return
        link = self._command_link.get(key) or self._status_link[key]
        self._safe_now()
        raise ControllerError(
            f"two writers on frame {format_frame_id(key)} ({fs.codecs[i].name}) of controller {link.name!r}: "
            f"{self.conflicting_frames} times a second frame came with the counter of the one taken and other "
            "values, so a second sender writes the same IDs; give each controller its own frames "
            "([controllers.<name>], docs/protocol.md#several-controllers) and start each one once")

    def _receive_until(self, deadline_ns: int) -> bool:
        """Handle frames until the pending command is complete or ``deadline_ns`` passes.

        Long waits (lockstep) are cut into slices so a controller that died is noticed at
        once rather than at the end of the command timeout.
        """
        bus = self.bus
        rx = self._rx
        perf = time.perf_counter_ns
        while not self._command_done:
            remaining = deadline_ns - perf()
            if remaining <= 0:
                msg = bus.recv(0.0)
                if msg is None:
                    return False
            else:
                msg = bus.recv(min(remaining, WAIT_SLICE_NS) * 1e-9)
                if msg is None:
                    if remaining > WAIT_SLICE_NS:
                        self._check_controllers()
                    continue
            rx(msg)
        return True

    def _receive_answer(self, deadline_ns: int) -> bool:
        """Lockstep with faults on the bus or the controller: handle frames until the awaited
        answer has arrived (before the receive stages and the E2E check decide what becomes of
        it) or ``deadline_ns`` passes. True if the controller answered (or no answer is due)."""
        path = self.stages.receive
        if path.awaited < 0:
            self._drain()
            return True
        bus = self.bus
        perf = time.perf_counter_ns
        while path.arrived != path.all_arrived:
            remaining = deadline_ns - perf()
            msg = bus.recv(max(0, min(remaining, WAIT_SLICE_NS)) * 1e-9)
            if msg is None:
                if remaining <= 0:
                    return False
                if remaining > WAIT_SLICE_NS:
                    self._check_controllers()
                continue
            path.receive(msg)
        return True

    def _drain(self) -> None:
        bus = self.bus
        rx = self._rx
        while True:
            msg = bus.recv(0.0)
            if msg is None:
                return
            rx(msg)

    def wait_until_ready(self, timeout_s: float) -> None:
        """Listen for another rig first, then announce the session (start frame, repeated)
        until the controller's status frame says READY; check the controller stays alive."""
        start_t = time.monotonic()
        deadline = start_t + timeout_s
        listen_until = start_t + max(LISTEN_BEFORE_START_S, 3 * self.ratio * self.step_s)
        next_start = listen_until
        start_seq = 0
        while True:
            now = time.monotonic()
            if now >= deadline:
                break
            for proc in self.controllers:
                if proc.exited() is not None:
                    raise ControllerError("never became ready: " + proc.describe_exit())
            if self.start is not None and now >= next_start:
                self.start.send(self.bus, start_seq, self._start_values, 0.0)
                start_seq += 1
                next_start = now + START_INTERVAL_S
            wait = min(0.05, deadline - now)
            if self.start is not None:
                wait = min(wait, next_start - now)
            msg = self.bus.recv(max(0.0, wait))
            if msg is not None:
                self._handle(msg)
            if time.monotonic() >= listen_until and all(link.state >= STATE_READY for link in self.links):
                return
            if self.rejections.due(time.monotonic()):  # its frames arrive, but none is taken: say why now
                raise ControllerError(f"{self._controller_names()} is not heard on {self.bus.channel_info}: "
                                      f"{self.rejections.describe()}")
        waiting = [link for link in self.links if link.state < STATE_READY]
        if self._several:
            names = ", ".join(f"controller {link.name!r}" for link in waiting)
            ready = [link.name for link in self.links if link.state >= STATE_READY]
            others = f"; ready: {', '.join(ready)}" if ready else ""
        else:
            names, others = self._controller_names(), ""
        heard = "".join(
            f"; {'its' if not self._several else repr(link.name) + ':'} {link.status_frames} status frames were "
            f"valid but said state {link.state:g}, never READY (1): see docs/protocol.md#ready-and-heartbeat"
            for link in waiting if link.status_frames)
        raise ControllerError(
            f"{names} sent no READY status frame within {timeout_s:.1f} s "
            f"(bus {self.bus.channel_info}){heard}{others}{self._rejected_hint()}")

    def _controller_names(self) -> str:
        return ", ".join(p.name for p in self.controllers) or f"controller {self.controller_name!r}"

    def _silent_names(self) -> str:
        """Several controllers: which ones did not answer this step, as a message's prefix."""
        if not self._several:
            return ""
        silent = [link.name for link in self.links if not link.done]
        return f"controller{'s' if len(silent) > 1 else ''} {', '.join(map(repr, silent))}: "

    def _rejected_hint(self) -> str:
        """Why a controller that sends frames is not heard: its frames' rejections, if any."""
        per_frame = self.checker.report()["per_frame"]
        kinds: dict[str, int] = {}
        for key in (*self.status.ids, *self.commands.ids):
            for kind, n in per_frame.get(format_frame_id(key), {}).items():
                kinds[kind] = kinds.get(kind, 0) + n
        if not kinds:
            return ""
        text = ", ".join(f"{n} {kind}" for kind, n in kinds.items())
        hint = (" (a controller that does not use the run's session needs bus.session = false)"
                if "bad_crc" in kinds and self.profile.session else "")
        return f"; its frames arrived but were rejected: {text}, see docs/protocol.md{hint}"

    def tx_dropped(self) -> int:
        """Frames the rig could not hand to the bus without waiting (dropped, counted)."""
        dropped = sum(fs.tx_dropped for fs in (self.sensors, self.setpoints, self.start) if fs is not None)
        dropped += self._held_dropped
        return dropped + (self.stages.send.tx_dropped if self.stages.send is not None else 0)

    # ----------------------------------------------------------------- the loop
    def run(self) -> str:
        """Run all steps; returns the exit reason ("completed"), raises on faults."""
        ratio = self.ratio
        faults = self.faults
        self._fresh = False
        self._command_done = False
        self._skip_offset = 0
        # lockstep with faults on the bus or the controller waits for what the controller will answer
        self._lockstep_answers = not self.paced and self.stages.receive is not None
        self.pacer.start()
        self.wall_start_ns = time.perf_counter_ns()
        self.watchdog.start(self.wall_start_ns)
        try:
            for i in range(self.n_steps):
                lateness = self._pace(i)
                y = self._sense(i)
                k_ctrl = self._exchange(i, y) if i % ratio == 0 else self._take_waiting()
                self._command(i)
                self._advance(i)
                self._observe(i, k_ctrl, y, lateness)
        finally:
            if faults is not None:
                faults.close(self.counters.steps_done)
        return "completed"

    def _pace(self, i: int) -> int:
        """Wait for step ``i``'s deadline; its lateness in ns (0 in lockstep)."""
        if not self.paced:
            self._t_wake_ns = time.perf_counter_ns()
            return 0
        self._lateness_ns = lateness = self.pacer.wait(i + self._skip_offset)
        self._t_wake_ns = time.perf_counter_ns()
        dt_wall_ns = self.pacer.dt_wall_ns
        if lateness > dt_wall_ns:
            c = self.counters
            c.overruns += 1
            if self.overrun_policy == "stop" and c.overruns > self.overrun_limit:
                raise OverrunError(
                    f"step {i} (t = {i * self.step_s:.3f} s) started {lateness / 1e3:.0f} us late; "
                    f"{c.overruns} overruns exceed clock.overrun_limit = {self.overrun_limit}")
            if self.overrun_policy == "skip":
                missed = int(lateness // dt_wall_ns)
                self._skip_offset += missed
                c.skipped_steps += missed
        return lateness

    def _sense(self, i: int) -> np.ndarray:
        """The plant outputs at t_i; then the faults of this step are switched."""
        hbw = self.heartbeat.words
        where = i << 4
        self._waited_ns = 0
        self._fresh = False
        self.checker.step = i
        faults = self.faults
        if faults is not None:
            if faults.link_down:  # a drive's link outage: no request reaches it, the outputs stay
                faults.update(i)
                return self.y
            hbw[W_WHERE] = where | READ
            self.y = y = self.plant.read()
            hbw[W_WHERE] = where
            faults.update(i)
            return y
        hbw[W_WHERE] = where | READ
        self.y = y = self.plant.read()
        hbw[W_WHERE] = where
        return y

    def _exchange(self, i: int, y: np.ndarray) -> int:
        """Controller step k = i / ratio: sensor stages, frames out, the command of k in."""
        k_ctrl = i // self.ratio
        c = self.counters
        c.controller_steps += 1
        meas = self.meas
        y.take(self._sensor_from_y, out=meas)  # the ndarray method: np.take wraps it in Python
        for stage in self.stages.sensor:
            stage.apply(i, meas)
        sp = self.reference_plan.evaluate(i * self.step_s)
        self._pending_seq = k_ctrl & SEQ_MASK
        self._command_done = False
        self._links_done = 0
        for link in self.links:
            link.done = False
        send, receive = self.stages.send, self.stages.receive
        if send is not None:
            send.tick(k_ctrl)
        if receive is not None:
            receive.tick(k_ctrl)  # frames a stage held are handled now, before this step's
        perf = time.perf_counter_ns
        self._t_sent_ns = t_sent = perf()
        # never waits for the bus: a frame a full queue refuses is dropped and counted
        datagram = self._datagram
        if datagram is not None:
            self.sensors.encode(k_ctrl, meas)
            self.setpoints.encode(k_ctrl, sp)
            try:
                datagram.send(0.0)
            except can.CanOperationError:
                self._held_dropped += self._frames_out
        else:
            tx = self._tx
            held = self._hold is not None and self._hold()
            self.sensors.send(tx, k_ctrl, meas, 0.0)
            self.setpoints.send(tx, k_ctrl, sp, 0.0)
            if held:
                try:
                    self._release(0.0)
                except can.CanOperationError:
                    self._held_dropped += self._frames_out
        c.frames_tx += self._frames_out
        watchdog = self.watchdog
        if self.ecu_mode:
            return self._take_newest(k_ctrl)
        if self.paced:
            deadline = self.pacer.deadline_ns(i + self._skip_offset) + self.command_window_ns
            if self._window_from_start:
                # a late start is the rig's lateness (counted), not the controller's: its whole
                # window still counts, from when the step really began
                deadline += self._lateness_ns
        elif watchdog.tripped_at_step is not None:
            deadline = t_sent  # latched: do not wait on a silent controller again
        else:
            deadline = t_sent + self.command_timeout_ns
        t_wait = perf()
        if self._lockstep_answers:
            receive.expect(self._awaited(k_ctrl))
            answered = self._receive_answer(deadline)
            got = self._command_done
        else:
            got = answered = self._receive_until(deadline)
        self._waited_ns += perf() - t_wait
        if got:
            c.commands_on_time += 1
            self.last_rtt_ns = perf() - t_sent
            self.n_rtt += 1
        else:
            c.commands_missing += 1
            if not answered and not self.paced and watchdog.tripped_at_step is None:
                # lockstep: the controller had command_timeout_s and said nothing
                self._check_controllers()
                watchdog.trip(i)
                refused = self.rejections.describe()  # frames came, but none was taken: say why
                self._trip(i, i * self.step_s, f"{self._silent_names()}no command frames for step {k_ctrl} within "
                                                f"{self.command_timeout_ns / 1e9:.3f} s (lockstep)"
                                                + (f"; {refused}" if refused else ""))
        if not got or k_ctrl & CHECK_CONTROLLERS_MASK == 0:
            # a controller that died is seen at once when its command is missing, else within
            # a few steps (one waitpid a step would cost more than the rest of the bookkeeping)
            self._check_controllers()
        return k_ctrl

    def _take_newest(self, k_ctrl: int) -> int:
        """ECU mode: the ECU runs its own task, so the rig waits for nothing; a controller step
        with a new complete command since the previous one counts as on time, else as missing."""
        seen = self._cmd_seq_latest
        t_wait = time.perf_counter_ns()
        self._drain()
        self._waited_ns += time.perf_counter_ns() - t_wait
        if self._cmd_seq_latest != seen or self._ecu_new:
            self.counters.commands_on_time += 1
        else:
            self.counters.commands_missing += 1
        self._ecu_new = False
        if k_ctrl & CHECK_CONTROLLERS_MASK == 0:  # as in the lockstep and realtime paths
            self._check_controllers()
        return k_ctrl

    def _awaited(self, k_ctrl: int) -> int:
        """Lockstep with faults: the counter whose answer to wait for this step (-1: none)."""
        faults = self.faults
        if faults is not None and faults.controller_paused:
            return -1
        mirror = self.stages.send.mirror if self.stages.send is not None else None
        return mirror.take() if mirror is not None else k_ctrl & SEQ_MASK

    def _take_waiting(self) -> int:
        """Between controller steps: handle the frames that are waiting (ECU mode: note whether
        a new command came, for the controller step's on-time count)."""
        seen = self._cmd_seq_latest
        self._drain()
        if self.ecu_mode:
            self._ecu_new |= self._cmd_seq_latest != seen
        return -1

    def _command(self, i: int) -> None:
        """Plant inputs of step ``i``: the newest valid command (ZOH) unless the watchdog latched
        (a watchdog per controller; the first that trips latches the rig's)."""
        watchdog = self.watchdog
        now = time.perf_counter_ns()
        links = self.links
        if self._fresh:
            for link in links:
                if link.fresh:
                    link.watchdog.feed(i, now)
                    link.fresh = False
        if self.ecu_mode and self._have_command:
            self.last_cmd_age_ns = now - self._t_cmd_rx_ns
        if watchdog.tripped_at_step is None:
            for link in links:
                dog = link.watchdog
                if dog.expired(i, now):
                    dog.trip(i)
                    watchdog.trip(i)
                    who = f" from controller {link.name!r}" if self._several else ""
                    self._trip(i, i * self.step_s, f"no fresh command{who} for {dog.describe()}")
                    break
        u = self.u
        if watchdog.tripped_at_step is not None:
            if self.watchdog_action != "hold":
                u[:] = self._safe  # the safe state bypasses the command stages
        else:
            cmd_applied = self.cmd_applied
            cmd_applied[:] = self.cmd_latest
            self.limits.apply(cmd_applied)
            u[self._input_from_cmd] = cmd_applied
            for stage in self.stages.command:
                stage.apply(i, u)
        if self._dist:
            t_s = i * self.step_s
            for idx, traj, scratch in self._dist:
                traj.evaluate(t_s, scratch)
                u[idx] = scratch[0]

    def _advance(self, i: int) -> None:
        """``plant.write(u)`` and ``plant.step`` from t_i to t_i + h."""
        faults = self.faults
        if faults is not None and faults.link_down:
            return
        hbw = self.heartbeat.words
        where = i << 4
        hbw[W_WHERE] = where | WRITE
        self.plant.write(self.u)
        hbw[W_WHERE] = where | STEP
        step_ns = self.step_ns
        self.plant.step(i * step_ns, step_ns)
        hbw[W_WHERE] = where

    def _observe(self, i: int, k_ctrl: int, y: np.ndarray, lateness: int) -> None:
        """Metrics on the true plant outputs against the reference at t_i, the trace row, telemetry."""
        tracked = self._tracked
        if tracked:
            t_s = i * self.step_s
            err, ref_now = self.err, self.ref_now
            err_max, err_abs, err_sq = self.err_max, self.err_abs, self.err_sq
            # a handful of signals: plain float arithmetic (the same IEEE operations numpy does)
            # costs less than five numpy calls; a NaN error keeps err_max NaN, as np.maximum does
            for j in range(len(tracked)):
                idx, traj, scratch = tracked[j]
                traj.evaluate(t_s, scratch)
                r = float(scratch[0])
                ref_now[j] = r
                e = r - float(y[idx])
                err[j] = e
                a = abs(e)
                m = float(err_max[j])
                if m == m and not a <= m:
                    err_max[j] = a
                err_abs[j] += a
                err_sq[j] += e * e
        trace = self.trace
        done = time.perf_counter_ns()
        compute = done - self._t_wake_ns - self._waited_ns
        if trace is not None:
            self._trace_row(trace.row(), i, k_ctrl, y, lateness, compute)
        # the step is counted before the writer may flush its row: an interrupt between the two
        # leaves a counted step whose row close(keep_rows=steps_done) still writes, never a row
        # on disk for a step the summary does not count
        self.counters.steps_done = i + 1
        if trace is not None:
            trace.rows_done = i + 1
        self.last_lateness_ns = lateness
        self.last_compute_ns = compute
        self.recent_lateness_ns[i & (RECENT_STEPS - 1)] = lateness
        telemetry = self.telemetry
        if telemetry is not None:
            telemetry.push(i, i * self.step_ns, y, self.u, self.err)
        self.wall_end_ns = done
        if self.watchdog.tripped_at_step is not None and self.watchdog_fails_run:
            self._wait_for_controller_exit(CONTROLLER_EXIT_GRACE_S)
            raise WatchdogTrip(self.counters.events[-1][1] if self.counters.events else "watchdog")

    def _trace_row(self, row: np.ndarray, i: int, k_ctrl: int, y: np.ndarray, lateness: int, compute: int) -> None:
        row[0] = i
        row[1] = i * self.step_s
        row[2] = k_ctrl
        # the vectors of the row, in column order, with one C call (seven slice copies cost ~3x)
        o = self._row_vectors_end
        np.concatenate((y, self.meas, self.ref_now, self.reference_plan.values, self.cmd_latest, self.u, self.err),
                       out=row[3:o])
        if k_ctrl < 0:  # no controller step: no sensor frames went out
            row[self._row_meas] = np.nan
        row[o] = 1.0 if self._fresh else 0.0
        row[o + 1] = self._cmd_seq_latest
        row[o + 2] = lateness * 1e-3
        row[o + 3] = compute * 1e-3
        row[o + 4] = self.last_rtt_ns * 1e-3 if k_ctrl >= 0 and self._command_done else np.nan
        o += 5
        if self.ecu_mode:
            row[o] = self.last_cmd_age_ns * 1e-3 if self._have_command else np.nan
            o += 1
        faults = self.faults
        if faults is not None:
            row[o:] = faults.flags

    def _check_controllers(self) -> None:
        for proc in self.controllers:
            if proc.exited() is not None:
                self._safe_now()
                raise proc.crashed_error()

    def _wait_for_controller_exit(self, grace_s: float) -> None:
        """Raise the controller's error if one exits within ``grace_s`` (the plant is already safe)."""
        deadline = time.monotonic() + grace_s
        while self.controllers:
            self._check_controllers()
            if time.monotonic() >= deadline:
                return
            time.sleep(0.02)

    def _safe_now(self) -> None:
        self.u[:] = self._safe
        self.heartbeat.mark(self.counters.steps_done, SAFE_STATE)
        self.plant.safe_state()
        self.heartbeat.mark(self.counters.steps_done, 0)

    def _trip(self, i: int, t_s: float, why: str) -> None:
        self.counters.events.append((t_s, f"watchdog tripped at step {i} (t = {t_s:.4f} s): {why}; "
                               f"plant inputs -> {'held' if self.watchdog_action == 'hold' else 'safe state'}"))
        if self.watchdog_action != "hold":
            self._safe_now()

    # ----------------------------------------------------------------- results
    def metrics(self) -> dict:
        n = max(self.counters.steps_done, 1)
        h_s = self.step_s
        return {
            name: {"max_abs": float(self.err_max[j]), "rms": float(math.sqrt(self.err_sq[j] / n)),
                   "iae": float(self.err_abs[j] * h_s)}
            for j, name in enumerate(self.tracked_names)
        }

    def resync_events(self) -> list[tuple[float, str]]:
        """The E2E counter resynchronisations of the run (the first and last few), as events."""
        first, last, left_out = self.checker.events(RESYNC_KIND)
        out = []
        for ev in (*first, *last):
            step = ev["step"]
            name = ev.get("frame", ev["frame_id"])
            out.append((step * self.step_s if step >= 0 else 0.0,
                        f"E2E counter resync of {name} at step {step}: {ev.get('detail', '')} (the sender "
                        "is back after a gap)"))
        if left_out:
            out.append((out[-1][0], f"... and {left_out} more E2E counter resyncs"))
        return out
