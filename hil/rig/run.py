"""``hil run``: one rig run from a checked config to a complete run folder.

A flat list of steps a reader can follow (as Drake's hardware_sim does). Whatever goes
wrong is caught in one place: the plant goes to its safe state and is deactivated, the
controllers are stopped, the trace is converted and the summary written, and the error is
re-raised for the CLI. ``hil run`` calls :func:`run_rig` in a child process under
:mod:`hil.rig.supervise`, which writes the folder itself when this process dies or hangs.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import signal
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.bus.factory import open_bus
from hil.bus.frameset import role_frames
from hil.bus.load import LOAD_WARN_FRACTION
from hil.bus.session import KEY_FILE_NAME, rig_profile
from hil.bus.session import child_env as e2e_child_env
from hil.config.controllers import controller_specs
from hil.config.dump import dumps
from hil.config.load import LoadedRig, to_plain
from hil.errors import BusConflictError, ConfigError, HilError, RunFolderError, RunInterrupted
from hil.plant.factory import make_plant
from hil.realtime import RealtimeSettings
from hil.rig import heartbeat as hb_words
from hil.rig.boundary import announce_line, send_end_of_run, write_bus_json
from hil.rig.clock import FreeRunning, WallPacer
from hil.rig.columns import describe_trace_columns, run_identity
from hil.rig.faults.build import bind as bind_faults
from hil.rig.faults.build import build_stages
from hil.rig.faults.manual import start_fault_control
from hil.rig.heartbeat import Heartbeat, child_pids
from hil.rig.limits import CommandLimits
from hil.rig.loop import RECENT_STEPS, LoopFrames, LoopSafety, LoopScenario, LoopTiming, RigLoop
from hil.rig.sensor_model import SensorModel, SensorModelStage
from hil.rig.summary import EXIT_REASONS, TraceStats, bus_load_of, reserve_space, write_summary
from hil.rig.supervisor import ControllerProcess, controller_argv, log_file_name, stats_file_name
from hil.rig.trace import STREAM_NAME, TraceWriter, chunk_rows_for, convert_trace
from hil.rig.verdict import exit_code_of, verdict_lines
from hil.rig.watchdog import CommandWatchdog
from hil.scenario.reference import ReferencePlan, make_trajectory, parse_reference_name

#: the run's DBC file in the run folder
RUN_DBC_NAME = "rig.dbc"


@dataclass
class RunResult:
    """What ``run_rig`` hands back to the CLI."""

    run_dir: Path
    exit_reason: str
    exit_code: int
    summary: dict
    error: BaseException | None = None


def make_run_dir(rig: LoadedRig, out_dir: str | None) -> Path:
    base = Path(out_dir or rig.config.outputs.dir)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    name = rig.config.name or rig.path.stem
    run_dir = base / f"{name}-{stamp}-{uuid.uuid4().hex[:4]}"
    try:
        run_dir.mkdir(parents=True, exist_ok=False)
    except OSError as exc:  # a read-only or full file system: a clear error, not a traceback
        from hil.errors import ConfigError, ConfigProblem

        raise ConfigError(ConfigProblem(str(rig.path), "outputs.dir", "a folder hil can create run folders in",
                                        f"{base}: {exc.strerror}")) from None
    return run_dir


def prepare_run_dir(rig: LoadedRig, out_dir: str | None) -> tuple[Path, str]:
    """A new run folder with the resolved ``config.toml``; returns it and the bus channel."""
    run_dir = make_run_dir(rig, out_dir)
    write_run_dbc(rig, run_dir)
    channel = rig.config.bus.channel
    if channel == "auto":
        channel = f"hil-{os.getpid()}-{uuid.uuid4().hex[:6]}"
    (run_dir / "config.toml").write_text(dumps(resolved_config(rig, channel)))
    return run_dir, channel


def write_run_dbc(rig: LoadedRig, run_dir: Path) -> Path:
    """``RUN_DIR/rig.dbc``: the run's frames, for the controller runtime, an external controller
    and python-can/cantools tools. A derived layout is written there (and the run uses that file
    from now on); a configured DBC is copied."""
    path = (run_dir / RUN_DBC_NAME).resolve()  # the run's config.toml names it: absolute
    if rig.layout_dbc is not None:
        path.write_text(rig.layout_dbc, encoding="utf-8")
        rig.dbc_path = path
    elif rig.dbc_path is not None:
        shutil.copyfile(rig.dbc_path, path)
    return path


def controller_groups(c, commands, status) -> list[tuple[str, list[int], int]] | None:
    """Several controllers: each one's name, command frame IDs and status frame ID (``LoopFrames``)."""
    if not c.controllers:
        return None
    ids = {**{name: key for key, name in commands.names_by_id().items()},
           **{name: key for key, name in status.names_by_id().items()}}
    return [(s.name, [ids[f] for f in s.command_frames], ids[s.status_frame]) for s in controller_specs(c)]


def trace_formats(rig: LoadedRig) -> tuple[str, ...]:
    """What the trace stream becomes at the end: Parquet always, CSV and MF4 too when
    ``outputs.trace`` names them (a string or a list)."""
    value = rig.config.outputs.trace
    wanted = [value] if isinstance(value, str) else list(value)
    return ("parquet",) + tuple(f for f in ("csv", "mf4") if f in wanted)


def finish_trace(run_dir: Path, formats: tuple[str, ...], *, exit_reason: str) -> int:
    """The end of a run's trace: the stream converted (Parquet, CSV), then the MF4 copy made
    from the Parquet file (an MF4 file is valid only once saved whole: never during the run),
    its header naming ``exit_reason``."""
    rows = convert_trace(run_dir, formats)
    if "mf4" in formats:
        from hil.rig.export import write_run_mf4

        write_run_mf4(run_dir, source=run_dir / "trace.parquet", exit_reason=exit_reason)
    return rows


def resolved_config(rig: LoadedRig, channel: str) -> dict:
    """The config as run: overrides applied, paths absolute, the bus channel fixed."""
    data = to_plain(rig.config)
    data["bus"]["channel"] = channel
    if data["controllers"]:  # [controller] and the frame lists are then what the controllers
        del data["controller"]  # share and name: filled in again on loading
        del data["frames"]["commands"], data["frames"]["status"]
    if rig.dbc_path:
        data["bus"]["dbc"] = str(rig.dbc_path)
    if rig.fmu_path:
        data["plant"]["fmu"] = str(rig.fmu_path)
    if data["plant"]["cia402"].get("eds"):
        data["plant"]["cia402"]["eds"] = str((rig.base_dir / data["plant"]["cia402"]["eds"]).resolve())
    if rig.config.plant.kind == "system":
        from hil.cosim.config import absolute_paths

        data["plant"] = absolute_paths(data["plant"], rig.base_dir)
    return data


class _Progress(threading.Thread):
    """Prints one progress line per second from the loop's counters (never from the loop)."""

    def __init__(self, loop: RigLoop, stream=sys.stderr):
        super().__init__(name="progress", daemon=True)
        self.loop, self.stream = loop, stream
        self.halt = threading.Event()

    def run(self) -> None:
        tty = self.stream.isatty()
        while not self.halt.wait(1.0):
            c = self.loop.counters
            n = self.loop.n_steps
            i = c.steps_done
            t = i * self.loop.step_s
            late = self.loop.recent_lateness_ns[:min(i, RECENT_STEPS)]
            p99 = float(np.percentile(late, 99)) / 1e3 if late.size else 0.0
            line = (f"  {100 * i / n:5.1f} %  t = {t:7.3f} s  step {i}/{n}  late p99 {p99:7.1f} us  "
                    f"missing {c.commands_missing}  overruns {c.overruns}")
            self.stream.write(("\r" + line) if tty else line + "\n")
            self.stream.flush()
        if tty:
            self.stream.write("\n")


#: the heartbeat of the run in this process, for the signal handler's acknowledgement
_heartbeat: Heartbeat | None = None


def _interrupt_once(signum, frame):  # noqa: ARG001 - signal handler signature
    """The first SIGINT / SIGTERM stops the run; any later one only says so. Switched here, in
    the handler, so a second Ctrl-C that comes quickly (people press it twice) finds no
    moment in which it could cut the shutdown short. The heartbeat tells a supervisor that
    the signal was seen (a loop stuck in C never runs this: the supervisor then kills it)."""
    signal.signal(signal.SIGINT, _still_stopping)
    signal.signal(signal.SIGTERM, _still_stopping)
    if _heartbeat is not None:
        _heartbeat.set(hb_words.W_SIGNAL, signum)
        _heartbeat.set(hb_words.W_STATE, hb_words.STOPPING)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt  # a BaseException, as Python's own: no `except Exception` swallows it
    raise RunInterrupted(f"stopped by {signal.Signals(signum).name}")


def _still_stopping(signum, frame):  # noqa: ARG001 - signal handler signature
    print("hil run: stopping safely (plant safe, controller stopping, writing the run folder) ...",
          file=sys.stderr, flush=True)


def _plant_call(heartbeat: Heartbeat, step: int, call: int, fn):
    """A plant life-cycle call, marked in the heartbeat (a crash inside it is named)."""
    heartbeat.mark(step, call)
    try:
        return fn()
    finally:
        heartbeat.mark(step, 0)


def _check_free_space(run_dir: Path, n_steps: int, n_columns: int, events: list) -> None:
    """Warn (stderr and the summary's events) when the disk cannot take this run's trace: the
    stream and its Parquet copy, 8 bytes a value, plus a margin."""
    need = 2 * n_steps * n_columns * 8 + 16 * 2**20
    free = shutil.disk_usage(run_dir).free
    if free < need:
        text = (f"warning: {run_dir} has {free / 2**20:.1f} MiB free; this run's trace needs about "
                f"{need / 2**20:.1f} MiB ({n_steps} rows x {n_columns} columns x 8 bytes, stream and "
                f"Parquet, + 16 MiB): it may stop when the disk is full")
        print(text, file=sys.stderr)
        events.append((0.0, text))


def run_rig(rig: LoadedRig, *, out_dir: str | None = None, viewer: str | None = None,
            progress: bool = True, run_dir: Path | None = None, channel: str | None = None,
            heartbeat: Heartbeat | None = None,
            replay_faults: list[tuple[int, str, bool | None]] | None = None) -> RunResult:
    """Run one rig config to the end (or to its first fault) in this process. Never leaves
    children behind. ``run_dir``/``channel`` come from :func:`prepare_run_dir` when a
    supervisor made the folder; ``heartbeat`` is the block it reads. ``replay_faults`` are
    switches by hand of an earlier run, (step, fault name, state), applied at their steps
    (``hil.rig.faults.manual.replay_of``)."""
    global _heartbeat
    c = rig.config
    if run_dir is None:
        run_dir, channel = prepare_run_dir(rig, out_dir)
    config_path = run_dir / "config.toml"
    hb = heartbeat or Heartbeat.private()

    step_ns = round(c.plant.step_s * 1e9)
    ratio = round(c.controller.period_s / c.plant.step_s)
    n_steps = round(c.scenario.duration_s / c.plant.step_s)
    hb.set(hb_words.W_PLANNED, n_steps)
    hb.set(hb_words.W_PID, os.getpid())

    started_at = time.time()
    exit_reason, error = "error", None
    plant = bus = trace = loop = recorder = telemetry = load = frames = realtime = None
    stats = TraceStats()
    controllers: list[ControllerProcess] = []
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous_sigterm = previous_sigint = None
    if in_main_thread:
        _heartbeat = hb
        previous_sigterm = signal.signal(signal.SIGTERM, _interrupt_once)
        previous_sigint = signal.signal(signal.SIGINT, _interrupt_once)
    progress_thread = control = None
    try:
        reserve_space(run_dir)
        # 0. real-time settings of this process (CPU, memory, timers; hil.realtime)
        realtime = RealtimeSettings(c.clock.realtime, paced=rig.clock.paced, period_ns=round(step_ns / rig.clock.speed))
        realtime.apply_process()
        # 1. plant
        plant = make_plant(rig)
        _plant_call(hb, 0, hb_words.CONFIGURE, plant.configure)
        _plant_call(hb, 0, hb_words.ACTIVATE, lambda: plant.activate(0))
        # 2. bus and frames
        db = rig.database()
        fd = c.bus.fd
        profile = rig_profile(c.bus, run_dir)  # the run's session (and MAC key): docs/protocol.md
        if profile.mac:
            print(f"bus.e2e = mac: the key for external controllers is {run_dir / KEY_FILE_NAME}", file=sys.stderr)
        frames = role_frames(db, c, profile, source=rig.dbc_source)
        sensors, setpoints, commands, status = frames.sensors, frames.setpoints, frames.commands, frames.status
        bus = open_bus(c.bus.interface, channel, bitrate=c.bus.bitrate, data_bitrate=c.bus.data_bitrate,
                       fd=fd, **c.bus.options)
        load = bus_load_of(rig, db)
        if load["fraction"] > LOAD_WARN_FRACTION:
            print(f"warning: the frame schedule loads the bus to {100 * load['fraction']:.0f} % "
                  f"at {c.bus.bitrate} bit/s (> {100 * LOAD_WARN_FRACTION:.0f} %)", file=sys.stderr)
        if c.outputs.bus_log:
            from hil.bus.recorder import BusRecorder

            recorder = BusRecorder(dict(interface=c.bus.interface, channel=channel, bitrate=c.bus.bitrate,
                                        data_bitrate=c.bus.data_bitrate, fd=fd, **c.bus.options),
                                   run_dir / c.outputs.bus_log, dbc=rig.dbc_path)
            recorder.start()
        # 3. scenario
        tracked = {base: make_trajectory(t) for base, t in c.scenario.reference.items()}
        disturbances = {name: make_trajectory(t) for name, t in c.scenario.disturbance.items()}
        ref_signals = [parse_reference_name(n) for n in setpoints.names]
        plan = ReferencePlan({b: tracked[b] for b in tracked}, ref_signals, c.controller.period_s)
        # 4. the loop's parts
        pacer = WallPacer(step_ns, rig.clock.speed, realtime.spin_ns) if rig.clock.paced else FreeRunning()
        watchdog = CommandWatchdog(
            c.watchdog.timeout_periods * ratio,
            round(c.watchdog.timeout_periods * c.controller.period_s * 1e9 / rig.clock.speed)
            if rig.clock.paced else None)
        sensor_model = SensorModel(c.sensor_model, sensors.names)
        loop_frames = LoopFrames(bus, sensors, setpoints, commands, status, start=frames.start, profile=profile,
                                 stop=frames.stop, controllers=controller_groups(c, commands, status))
        stages, fault_ctx = build_stages(rig, plant, loop_frames,
                                         [SensorModelStage(sensor_model)] if sensor_model.active else [],
                                         lockstep=not rig.clock.paced, controllers=controllers, events=[],
                                         replay=replay_faults or ())
        timing = LoopTiming(
            step_ns=step_ns, ratio=ratio, n_steps=n_steps, paced=rig.clock.paced,
            command_window_ns=round(c.clock.command_window * step_ns / rig.clock.speed),
            command_window_from_start=c.clock.command_window_from == "start",
            command_timeout_ns=round(c.clock.command_timeout_s * 1e9),
            overrun_policy=c.clock.overrun, overrun_limit=c.clock.overrun_limit, counter=c.controller.counter)
        loop = RigLoop(
            plant, loop_frames, timing,
            LoopSafety(watchdog, CommandLimits(c.limits, commands.names, safe=c.plant.safe_inputs),
                       watchdog_action=c.watchdog.action, watchdog_fails_run=c.watchdog.fail_run),
            LoopScenario(plan, tracked, disturbances),
            pacer, stages=stages, heartbeat=hb)
        loop.controllers = controllers
        loop.controller_name = c.controller.display_name
        if fault_ctx is not None:
            bind_faults(fault_ctx, loop)
        columns = describe_trace_columns(loop.trace_columns(), plant, sensors=sensors, setpoints=setpoints,
                                         commands=commands)
        _check_free_space(run_dir, n_steps, len(columns), loop.counters.events)
        trace = TraceWriter(run_dir / STREAM_NAME, columns, chunk_rows=chunk_rows_for(c.plant.step_s),
                            observers=(stats.observe,), on_flush=lambda rows: hb.set(hb_words.W_ROWS, rows),
                            run=run_identity(rig, run_dir, started_at))
        loop.trace = trace
        # 5. telemetry (optional, never blocking)
        telemetry = _start_telemetry(rig, run_dir, loop, viewer)
        loop.telemetry = telemetry
        # 6. controller process(es); bus.json and the stdout line tell an external one where the rig is
        run_dbc = run_dir / RUN_DBC_NAME
        write_bus_json(run_dir, rig, channel, frames, dbc=run_dbc,
                       key_file=run_dir / KEY_FILE_NAME if profile.mac else None)
        specs = controller_specs(c)
        if any(s.config.launch == "external" for s in specs):
            print(announce_line(rig, channel, run_dir, run_dbc), flush=True)
        env = {**(telemetry.child_env() if telemetry is not None else {}), **e2e_child_env(profile)}
        for spec in specs:
            if spec.config.launch != "child":
                continue
            law = spec.config.law
            argv = controller_argv(law, config_path, run_dir / stats_file_name(spec.table), spec.table)
            controllers.append(ControllerProcess(spec.name, argv, run_dir / log_file_name(spec.table), env=env or None,
                                                 table=spec.table))
            realtime.place_controller(controllers[-1].pid)
        # what this process started, for a supervisor that outlives it
        hb.publish_children(child_pids(os.getpid()))
        loop.wait_until_ready(c.controller.ready_timeout_s)
        realtime.place_helpers()  # the loggers; before fault helpers, which keep their own CPUs
        if loop.faults is not None:
            loop.faults.prepare()  # helper processes started, values to restore read
            control = start_fault_control(run_dir, loop.faults)
        # 7. run
        if progress:
            progress_thread = _Progress(loop)
            progress_thread.start()
        hb.set(hb_words.W_STATE, hb_words.RUNNING)
        realtime.enter_loop()
        try:
            exit_reason = loop.run()
        finally:
            realtime.leave_loop()
    except KeyboardInterrupt:
        exit_reason, error = "interrupted", RunInterrupted("stopped by Ctrl-C (SIGINT)")
    except RunInterrupted as exc:
        exit_reason, error = "interrupted", exc
    except HilError as exc:
        exit_reason, error = _reason_of(exc), exc
    except BaseException as exc:  # a bug: still leave a safe plant and a complete folder
        exit_reason, error = "error", exc
    finally:
        # Every step runs even when an earlier one fails: a failing bus log must not leave the
        # controller running or the trace unwritten. The first failure is reported.
        cleanup = _Cleanup()
        if in_main_thread:
            # a Ctrl-C now (the run ended on its own, or this is the second one) must not cut
            # the shutdown short: the controller would be left running and the trace unwritten
            signal.signal(signal.SIGTERM, _still_stopping)
            signal.signal(signal.SIGINT, _still_stopping)
        if progress_thread is not None:
            progress_thread.halt.set()
            progress_thread.join()
        hb.set(hb_words.W_STATE, hb_words.STOPPING)
        done = loop.counters.steps_done if loop is not None else 0
        if control is not None:
            cleanup.run("closing the fault control", control.stop)
        if loop is not None:
            if loop.faults is not None:
                loop.faults.close(done)  # idempotent: a run that ended early gets its faults ended too
            loop.counters.events.extend(loop.resync_events())
        # the drives are disabled before the controllers stop (that takes ~0.3 s each)
        if plant is not None:
            _plant_call(hb, done, hb_words.SAFE_STATE, plant.safe_state)
            cleanup.run("deactivating the plant", lambda: _plant_call(hb, done, hb_words.DEACTIVATE, plant.deactivate))
        # the end of the run, on the bus: a controller exits or re-arms (not on a channel another rig owns)
        if bus is not None and frames is not None and not isinstance(error, BusConflictError):
            cleanup.run("sending the end-of-run frame", lambda: send_end_of_run(bus, frames.stop, exit_reason))
        for proc in controllers:
            cleanup.run(f"stopping controller {proc.name!r}", proc.stop)
        if plant is not None:
            cleanup.run("closing the plant", lambda: _plant_call(hb, done, hb_words.CLOSE, plant.close))
        rows = 0
        if trace is not None:
            written = cleanup.run("writing the trace", lambda: trace.close(keep_rows=done))
            rows = trace.rows_written if written is None else written
            converted = cleanup.run("converting the trace", lambda: finish_trace(run_dir, trace_formats(rig),
                                                                                   exit_reason=exit_reason))
            if converted is not None:
                rows = converted
        if recorder is not None:
            cleanup.run("closing the bus log", recorder.stop)
        if telemetry is not None and loop is not None:
            for t_ev, text in loop.counters.events:
                # the step too, so the event sits on the step timeline where it happened
                telemetry.event(text, "WARN", step=round(t_ev * 1e9 / step_ns), t_ns=round(t_ev * 1e9))
            end = loop.counters.steps_done
            telemetry.event(f"run ended: {exit_reason}" + (f" ({error})" if error else ""),
                            "INFO" if exit_reason == "completed" else "ERROR", step=end, t_ns=end * step_ns)
        dropped = cleanup.run("closing the recording", telemetry.close) if telemetry is not None else None
        if bus is not None:
            cleanup.run("closing the bus", bus.shutdown)
        if cleanup.error is not None and error is None:
            exit_reason, error = _reason_of(cleanup.error), cleanup.error
        rows = rows or 0
        if realtime is not None:
            cleanup.run("restoring the real-time settings", realtime.close)
    try:
        try:
            summary = write_summary(run_dir, rig, loop, exit_reason, error, rows=rows, started_at=started_at,
                                    telemetry_dropped=dropped, bus_load=load,
                                    plant_link=plant.link_report() if plant is not None else None, stats=stats,
                                    realtime_settings=realtime.report() if realtime is not None else None)
        except RunFolderError as exc:  # the folder is gone or full: say what happened here instead
            if error is None:
                exit_reason, error = "write_failed", exc
            message = f"{type(error).__name__}: {error}" + ("" if error is exc else f"; {exc}")
            print(f"hil run: {exit_reason}: {message}", file=sys.stderr)
            summary = {"exit_reason": exit_reason, "message": message}
        hb.set(hb_words.W_REASON, EXIT_REASONS.index(exit_reason))
        hb.set(hb_words.W_STATE, hb_words.DONE)
    finally:
        if in_main_thread:  # only now: the summary is part of what a late Ctrl-C must not lose
            _heartbeat = None
            signal.signal(signal.SIGTERM, previous_sigterm)
            signal.signal(signal.SIGINT, previous_sigint)
    # the exit code table (README "Verdicts and exit codes"): exit reason x verdict
    code = exit_code_of(exit_reason, summary.get("verdict", "none"))
    if isinstance(error, ConfigError):  # a config problem only the run could find
        code = error.exit_code
    return RunResult(run_dir, exit_reason, code, summary, error)


class _Cleanup:
    """Runs shutdown steps, keeping the first failure instead of stopping at it."""

    def __init__(self) -> None:
        self.error: BaseException | None = None

    def run(self, what: str, step):
        try:
            return step()
        except Exception as exc:  # noqa: BLE001 - reported once all steps ran
            if self.error is None:
                self.error = exc if isinstance(exc, HilError) else HilError(f"{what}: {type(exc).__name__}: {exc}")
            return None


def _reason_of(exc: HilError) -> str:
    from hil.errors import ControllerError, OverrunError, PlantTerminated, RunFolderError, WatchdogTrip

    if isinstance(exc, PlantTerminated):  # the FMU ended the simulation itself
        return "plant_terminated"
    if isinstance(exc, RunFolderError):
        return "write_failed"
    if isinstance(exc, WatchdogTrip):
        return "watchdog"
    if isinstance(exc, ControllerError):
        return "controller_failed"
    if isinstance(exc, OverrunError):
        return "overrun"
    return "error"


def _start_telemetry(rig: LoadedRig, run_dir: Path, loop: RigLoop, viewer: str | None):
    """Rerun streaming + .rrd; None when disabled."""
    if not rig.config.telemetry.enabled:
        return None
    from hil.controllers.registry import LAWS
    from hil.telemetry.rig_sink import start_rig_telemetry

    # the internals a child law logs itself; an external controller logs none into the recording
    internals = [name for spec in controller_specs(rig.config) if spec.config.launch == "child"
                 for name in LAWS.load(spec.config.law)(spec.config.params, spec.config.period_s).internal_names]
    announce = lambda text: print(text, file=sys.stderr)  # noqa: E731 - stdout carries the summary
    return start_rig_telemetry(rig, run_dir, loop, viewer or rig.config.telemetry.viewer, internals, announce)


def summary_line(result: RunResult) -> str:
    s = result.summary
    t = s.get("timing", {})
    lines = [f"run {result.exit_reason}: {result.run_dir}"]
    for name, m in s.get("metrics", {}).items():
        # units on every figure: a radian and a metre never sit side by side unlabelled
        unit = m.get("unit", "")
        u, us = (f" {unit}", f" {unit}.s") if unit else ("", "")
        lines.append(f"  {name:>10}: max |e| {m['max_abs']:.4g}{u}  rms {m['rms']:.4g}{u}  iae {m['iae']:.4g}{us}")
    late = t.get("lateness_us", {})
    if t:
        lines.append(f"  steps {t.get('steps', 0)}  lateness p50/p99/max {late.get('p50', 0):.0f}/"
                     f"{late.get('p99', 0):.0f}/{late.get('max', 0):.0f} us  overruns {t.get('overruns', 0)}  "
                     f"rtt p50 {t.get('rtt_us', {}).get('p50', 0):.0f} us")
    link = s.get("plant", {}).get("link")
    if link:
        rt = link["round_trip_us"]
        wire = f", wire time {link['wire_time_us']:.0f} us" if link["wire_time_us"] > 0 else ""
        lines.append(f"  plant link: {link['where']}: round trip p50/p99 {rt['p50']:.0f}/{rt['p99']:.0f} us"
                     f"{wire} (measured at start)")
    b = s.get("bus")
    if b is not None:
        rejected = {kind: n for kind, n in b.get("rejected", {}).items() if n}
        lines.append(f"  bus: {b.get('frames_tx', 0)} tx, {b.get('frames_rx', 0)} rx, rejected "
                     f"{json.dumps(rejected)}, load {100 * b.get('load', {}).get('fraction', 0):.1f} %")
    if (result.run_dir / "recording").is_dir():
        lines.append(f"  recording: {result.run_dir / 'recording'}  (open it: hil view {result.run_dir})")
    if s.get("message"):
        lines.append(f"  {s['message']}")
    elif result.error is not None:
        lines.append(f"  {type(result.error).__name__}: {result.error}")
    lines.extend(f"  {line}" for line in verdict_lines(s))
    return "\n".join(lines)
