"""The controller runtime: a process that is bus in, law, bus out — nothing else.

``hil controller run LAW --rig RIG.toml`` opens the rig's bus, takes the run's session from
the rig's start frame (``bus.session``), announces itself with a status frame (state READY)
until the first sensor frames arrive, then for every complete set of sensor + setpoint
frames with counter k it runs the law once and sends the command frames with counter k.
Every frame is judged by ``E2EChecker`` first (docs/protocol.md); a rejected one is counted,
never decoded. It imports nothing from the plant or the loop, so the same process runs on
another machine on a real bus.

A law that returns NaN or ±inf does not stop the process: the value is sent as it is (an IEEE
float on the wire, counted here), and the rig applies that input's safe value instead and
counts it in ``summary.json`` ``limits.nonfinite`` — the same as for any ECU on the bus. A
command signal that cannot carry NaN (a scaled integer in the DBC) gets the safe value here.
A law that raises ends the process with its traceback printed first, so the rig can quote it.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from hil.bus.e2e import E2EChecker, E2EStatus
from hil.bus.factory import open_bus
from hil.bus.frameset import PROTOCOL_VERSION, STATE_READY, STATE_RUNNING, STATE_STOPPING, role_frames
from hil.bus.session import controller_profile
from hil.config.load import LoadedRig, load_rig
from hil.controllers.law import ControlLaw, check_law_output
from hil.controllers.registry import LAWS
from hil.errors import HilError
from hil.percentiles import percentiles_us
from hil.realtime import apply_in_controller


def select_controller(rig: LoadedRig, name: str) -> None:
    """Make ``rig`` the view of controller ``name`` (``[controllers.<name>]``); ``ConfigError``
    naming the tables there are when the name is none of them, or missing with several."""
    from hil.config.controllers import select
    from hil.errors import ConfigError, ConfigProblem

    try:
        select(rig.config, name)
    except KeyError:
        tables = ", ".join(rig.config.controllers) or "none: the rig has one [controller]"
        raise ConfigError(ConfigProblem(str(rig.path), "--controller", f"one of its [controllers.<name>] ({tables})",
                                        repr(name) if name else "nothing")) from None


READY_INTERVAL_S = 0.05
HEARTBEAT_INTERVAL_S = 0.1
MAX_TIMING_SAMPLES = 1 << 20


class ControllerRuntime:
    """Runs one law against the rig's frames until stopped."""

    def __init__(self, rig: LoadedRig, law_name: str | None = None, parent_pid: int | None = None,
                 process_name: str = ""):
        c = rig.config
        self.rig = rig
        #: one of several controllers: its table name (its recording file is named after it)
        self.process_name = process_name
        self.law_name = law_name or c.controller.law
        law_cls = LAWS.load(self.law_name)
        self.law: ControlLaw = law_cls(c.controller.params, c.controller.period_s)
        db = rig.database()  # the run's rig.dbc (or, outside a run, the derived layout)
        fd = c.bus.fd
        self.profile = controller_profile(c.bus)
        # NaN/inf commands go on the wire as they are: the rig decides (safe value) and counts
        frames = role_frames(db, c, self.profile, source=rig.dbc_source, nonfinite_commands=True)
        self.sensors, self.setpoints, self.commands, self.status = (
            frames.sensors, frames.setpoints, frames.commands, frames.status)
        self.start = frames.start
        self.stop_frame = frames.stop  # the rig's end-of-run frame: this process ends with the run
        # with a session, nothing is sent before the rig's start frame told us its value
        self.session_known = not c.bus.session
        self._start_key = self.start.ids[0] if self.start is not None else None
        self._stop_key = self.stop_frame.ids[0] if self.stop_frame is not None else None
        #: how the rig said the run ended (its RIG_STOP ``reason``), None until it did
        self.end_reason: int | None = None
        own = {**self.commands.names_by_id(), **self.status.names_by_id()}
        self.checker = E2EChecker(
            [*self.sensors.specs(), *self.setpoints.specs(), *(self.start.specs() if self.start else []),
             *(self.stop_frame.specs() if self.stop_frame else [])],
            self.profile, own_keys=own)
        self._y_idx = self.sensors.index(self.law.sensor_names)
        self._ref_idx = self.setpoints.index(self.law.setpoint_names)
        self._cmd_idx = self.commands.index(self.law.command_names)
        self._y = np.zeros(len(self._y_idx))
        self._ref = np.zeros(len(self._ref_idx))
        self._status_values = np.zeros(len(self.status.names))
        self._status_slot = {n: i for i, n in enumerate(self.status.names)}
        self.compute_ns = np.zeros(MAX_TIMING_SAMPLES, dtype=np.int64)
        self.updates = 0
        #: command values the law returned as NaN or ±inf (each signal of each update counts)
        self.nonfinite = 0
        self._finite = np.zeros(len(self.commands.names), dtype=bool)
        safe = c.plant.safe_inputs
        self._safe_commands = np.array([float(safe.get(n, 0.0)) for n in self.commands.names])
        self._status_seq = 0
        self.use_session = c.bus.session
        self._stop = False
        self.parent_pid = parent_pid
        self.bus = open_bus(c.bus.interface, c.bus.channel, bitrate=c.bus.bitrate,
                            data_bitrate=c.bus.data_bitrate, fd=fd, **c.bus.options)
        # hil_loopback: the command frames laid out once as one message, encoded in place
        datagram = self.bus.datagram(self.commands.messages()) if hasattr(self.bus, "datagram") else None
        if datagram is not None:
            self.commands.bind(datagram)
        self.telemetry = self._start_telemetry()
        self.realtime: dict = {}

    def _start_telemetry(self):
        """Join the run's recording when the rig asked for it (environment); else None."""
        names = list(self.law.internal_names)
        if not names:
            return None
        from hil.telemetry.run import start_child_telemetry

        # one recording file per controller process: several of one law are told apart by name
        return start_child_telemetry(self.process_name or self.law_name, {"controller": names})

    def request_stop(self, *_: object) -> None:
        self._stop = True

    def _send_status(self, state: float) -> None:
        v = self._status_values
        slot = self._status_slot
        if "state" in slot:
            v[slot["state"]] = state
        if "updates" in slot:
            v[slot["updates"]] = float(self.updates)
        if "protocol" in slot:
            v[slot["protocol"]] = PROTOCOL_VERSION
        if "compute_us" in slot and self.updates:
            v[slot["compute_us"]] = self.compute_ns[(self.updates - 1) % MAX_TIMING_SAMPLES] / 1000.0
        self.status.send(self.bus, self._status_seq, v, 0.0)
        self._status_seq += 1  # the codec keeps the counter's 16 (crc) or 32 (mac) bits

    def _take_session(self, data) -> bool:
        """The rig's start frame: use its session from now on. Returns True if it changed."""
        assert self.start is not None
        self.start.accept(self._start_key, data)
        session = int(self.start.values[0])
        if self.session_known and session == self.profile.session:
            return False
        for fs in (self.sensors, self.setpoints, self.commands, self.status, self.stop_frame):
            if fs is None:
                continue
            fs.set_session(session)
            fs.reset()
        self.checker.set_session(session)  # also forgets counter positions: a new run
        self.session_known = True
        print(f"controller {self.law_name}: session 0x{session:08X} from the rig's start frame", flush=True)
        return True

    def _parent_gone(self) -> bool:
        return self.parent_pid is not None and os.getppid() != self.parent_pid

    def run(self) -> int:
        """The loop. Returns the number of law updates done."""
        law = self.law
        bus = self.bus
        sensors, setpoints, commands = self.sensors, self.setpoints, self.commands
        checker = self.checker
        y, ref = self._y, self._ref
        y_idx, ref_idx, cmd_idx = self._y_idx, self._ref_idx, self._cmd_idx
        cmd_values = commands.values
        sensor_values, setpoint_values = sensors.values, setpoints.values
        period_s = self.rig.config.controller.period_s
        period_ns = round(period_s * 1e9)
        ratio = max(1, round(period_s / self.rig.config.plant.step_s))
        tel_writer = self.telemetry.writer if self.telemetry is not None else None
        start_key, stop_key = self._start_key, self._stop_key
        sensor_keys = frozenset(sensors.ids)
        last_seq = -1
        k_total = -1
        started = False
        next_status = 0.0
        perf = time.perf_counter_ns
        # memory, timers, GC of this process (its CPUs and policy are the rig's to set)
        self.realtime = apply_in_controller(self.rig.config.clock.realtime)
        while not self._stop:
            msg = bus.recv(HEARTBEAT_INTERVAL_S if started else READY_INTERVAL_S)
            now = time.monotonic()
            if now >= next_status:
                if self.session_known:
                    self._send_status(STATE_RUNNING if started else STATE_READY)
                next_status = now + (HEARTBEAT_INTERVAL_S if started else READY_INTERVAL_S)
                if self._parent_gone():
                    break
            if msg is None:
                continue
            if checker.check(msg):
                continue  # rejected (counted): never decoded, never applied
            key = checker.key
            if key == start_key:
                # the session of a run is fixed once it runs: a start frame later on (a replay
                # of an earlier run) changes nothing
                if not started and self.use_session and self._take_session(msg.data):
                    next_status = 0.0  # say READY with the new session at once
                continue
            if key == stop_key:  # the rig's end of the run (valid for this session only)
                self.stop_frame.accept(key, msg.data)
                self.end_reason = int(self.stop_frame.values[0])
                print(f"controller {self.law_name}: the rig ended the run (reason {self.end_reason})", flush=True)
                break
            if key in sensor_keys:
                seq = sensors.accept(key, msg.data)
            else:
                seq = setpoints.accept(key, msg.data)
            if seq == last_seq or not (sensors.complete(seq) and setpoints.complete(seq)):
                continue
            counter = checker.counter  # the full counter (32 bits with a MAC) of step seq
            # the ndarray methods: np.take is a Python wrapper around them
            sensor_values.take(y_idx, out=y)
            setpoint_values.take(ref_idx, out=ref)
            k_total = seq if k_total < 0 else k_total + ((seq - last_seq) & 0xFFFF)
            if not started:
                law.reset(y, ref)
                started = True
                print(f"controller {self.law_name}: running (first frames of step {seq})", flush=True)
            t0 = perf()
            u = law.update(k_total * period_s, y, ref)
            if self.updates == 0:  # the law's output contract, checked once
                check_law_output(law, u, self.law_name)
            cmd_values[cmd_idx] = u
            for v in cmd_values.tolist():
                if v - v != 0.0:  # NaN or ±inf; a few floats compared cost less than np.isfinite().all()
                    np.isfinite(cmd_values, out=self._finite)
                    self._nonfinite_command(cmd_values, k_total)
                    break
            commands.send(bus, counter, cmd_values, 0.0)  # never waits: a full queue drops, counted
            self.compute_ns[self.updates % MAX_TIMING_SAMPLES] = perf() - t0
            self.updates += 1
            if tel_writer is not None:
                tel_writer.push(k_total * ratio, k_total * period_ns, time.time_ns(), law.internals())
            last_seq = seq
        if self.session_known:
            self._send_status(STATE_STOPPING)
        return self.updates

    def _nonfinite_command(self, cmd_values: np.ndarray, k: int) -> None:
        """Rare path: count NaN/inf commands, say so once, and put the safe value into any
        signal that cannot carry them on the wire."""
        bad = ~self._finite
        if not self.nonfinite:
            names = [f"{n} = {v}" for n, v, b in zip(self.commands.names, cmd_values.tolist(), bad, strict=True) if b]
            print(f"controller {self.law_name}: the law returned {', '.join(names)} at controller step {k}; "
                  "sent as it is, the rig applies the safe input (further ones are only counted)", flush=True)
        self.nonfinite += int(bad.sum())
        stuck = bad & ~self.commands.carries_nonfinite
        if stuck.any():
            cmd_values[stuck] = self._safe_commands[stuck]

    def stats(self) -> dict:
        n = min(self.updates, MAX_TIMING_SAMPLES)
        rejected = {s.name: self.checker.counts[s] for s in E2EStatus if s is not E2EStatus.OK}
        tx_dropped = sum(fs.tx_dropped for fs in (self.commands, self.status))
        return {"law": self.law_name, "updates": self.updates, "nonfinite_commands": self.nonfinite,
                "compute_us": {**percentiles_us(self.compute_ns[:n]), "n": n}, "rejected_frames": rejected,
                "resyncs": self.checker.resyncs, "tx_dropped": tx_dropped,
                "session": self.profile.session if self.session_known else None, "realtime": self.realtime}

    def close(self) -> None:
        self.bus.shutdown()
        if self.telemetry is not None:
            self.telemetry.close()


def run_controller(law: str | None, rig_path: str, overrides: list[str], stats_path: str | None,
                   parent_pid: int | None = None, *, controller: str = "") -> int:
    """Entry of ``hil controller run``; returns the process exit status. ``controller``: which
    ``[controllers.<name>]`` this process is (its law's params and its frames)."""
    rig = load_rig(rig_path, overrides, check_external=True, build_fmu=False)
    select_controller(rig, controller)
    runtime = ControllerRuntime(rig, law, parent_pid, process_name=controller)
    signal.signal(signal.SIGTERM, runtime.request_stop)
    signal.signal(signal.SIGINT, runtime.request_stop)
    status = 0
    try:
        runtime.run()
    except HilError as exc:  # the cause first, before the slower shutdown: the rig quotes it
        print(f"hil controller: error: {exc}", file=sys.stderr, flush=True)
        status = exc.exit_code
    except Exception:  # noqa: BLE001 - a failing law: its traceback is what the rig reports
        traceback.print_exc()
        sys.stderr.flush()
        status = 1
    finally:
        runtime.close()
        stats = runtime.stats()
        if stats_path:
            Path(stats_path).write_text(json.dumps(stats, indent=2))
        cu = stats["compute_us"]
        print(f"controller {runtime.law_name}: {stats['updates']} updates, compute p50 {cu['p50']:.1f} us, "
              f"p99 {cu['p99']:.1f} us", flush=True)
    return status
