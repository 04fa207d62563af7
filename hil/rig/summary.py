"""``summary.json`` of a run: metrics, timing, bus statistics, exit reason.

The schema is documented in the README ("Run folder"); keep the two in step. Two writers: the
loop process at the end of its run (:func:`write_summary`, with everything the loop counted),
and the supervisor when the loop process died (:func:`write_crash_summary`, with what the trace
on disk says). Timing statistics come from the trace's rows in both cases (:class:`TraceStats`),
so they cost the loop nothing and their memory does not grow with the run.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from hil.bus.layout import END_REASONS
from hil.config.controllers import controller_specs
from hil.config.load import LoadedRig
from hil.errors import RunFolderError
from hil.percentiles import LogHistogram

SUMMARY_SCHEMA = "hil.summary/1"
#: every ``exit_reason`` a summary can have
#: how a run ends; the end-of-run frame RIG_STOP carries the index (docs/protocol.md, "End of a run")
EXIT_REASONS = END_REASONS
#: bytes kept free in the run folder (``.reserve``) so a full disk still gets its summary.json
RESERVE_BYTES = 256 * 1024


class TraceStats:
    """Statistics of trace rows, fed batch by batch (``observe``) by the trace writer thread or
    by a reader of a finished trace: timing histograms (p50/p99 within 0.4 %, max exact, fixed
    memory), rows, controller steps, and the tracking-error metrics of the ``e.*`` columns."""

    #: timing samples are binned in blocks of at least this many rows (binning has a fixed cost)
    BIN_ROWS = 16384

    def __init__(self) -> None:
        self.lateness = LogHistogram()
        self.compute = LogHistogram()
        self.rtt = LogHistogram()
        #: ECU mode only (a ``cmd_age_us`` column): how old the applied command was
        self.cmd_age: LogHistogram | None = None
        self.rows = 0
        self.controller_steps = 0
        self._err: dict[str, np.ndarray] = {}  # name -> [max |e|, sum e^2, sum |e|]
        self._pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._pending_rows = 0

    def observe(self, cols: dict[str, np.ndarray]) -> None:
        age = cols.get("cmd_age_us")
        if age is not None:
            if self.cmd_age is None:
                self.cmd_age = LogHistogram()
            age = np.asarray(age)
            self.cmd_age.add(np.rint(age[np.isfinite(age)] * 1e3))
        self._pending.append((cols["lateness_us"], cols["compute_us"], cols["rtt_us"]))
        self._pending_rows += len(cols["lateness_us"])
        if self._pending_rows >= self.BIN_ROWS:
            self._bin()
        self.rows += len(cols["lateness_us"])
        self.controller_steps += int(np.count_nonzero(np.asarray(cols["k_ctrl"]) >= 0))
        for name, e in cols.items():
            if name.startswith("e.") and len(e):
                acc = self._err.setdefault(name[2:], np.zeros(3))
                a = np.abs(e)
                acc[0] = max(acc[0], float(a.max()))
                acc[1] += float(np.dot(e, e))
                acc[2] += float(a.sum())

    def _bin(self) -> None:
        if not self._pending:
            return
        late, compute, rtt = (np.concatenate(parts) for parts in zip(*self._pending, strict=True))
        self._pending, self._pending_rows = [], 0
        self.lateness.add(np.rint(late * 1e3))
        self.compute.add(np.rint(compute * 1e3))
        self.rtt.add(np.rint(rtt[np.isfinite(rtt)] * 1e3))

    def timing(self) -> dict[str, dict[str, float]]:
        self._bin()
        out = {"lateness_us": self.lateness.summary_us(), "step_compute_us": self.compute.summary_us(),
               "rtt_us": self.rtt.summary_us()}
        if self.cmd_age is not None:
            out["command_age_us"] = self.cmd_age.summary_us()
        return out

    def metrics(self, step_s: float) -> dict[str, dict[str, float]]:
        """max |e|, RMS and IAE per tracked signal, as ``RigLoop.metrics`` computes them."""
        n = max(self.rows, 1)
        return {name: {"max_abs": float(a[0]), "rms": float(np.sqrt(a[1] / n)), "iae": float(a[2] * step_s)}
                for name, a in self._err.items()}

    @classmethod
    def of_trace(cls, path: Path) -> TraceStats:
        """Statistics of a trace file (Parquet or a stream, batch by batch)."""
        from hil.rig.trace import iter_batches

        stats = cls()
        for batch in iter_batches(path):
            stats.observe({name: col.to_numpy(zero_copy_only=False)
                           for name, col in zip(batch.schema.names, batch.columns, strict=True)})
        return stats


def reserve_space(run_dir: Path) -> None:
    """Set aside :data:`RESERVE_BYTES` so the summary can be written on a disk that filled up."""
    try:
        fd = os.open(run_dir / ".reserve", os.O_WRONLY | os.O_CREAT, 0o600)
        try:
            os.posix_fallocate(fd, 0, RESERVE_BYTES)
        finally:
            os.close(fd)
    except OSError:
        pass  # a folder that cannot even take this fails loudly at the trace's first write


def write_json(run_dir: Path, summary: dict) -> None:
    """``summary.json``, complete or not at all (written beside, then renamed); the reserve is
    released first."""
    try:
        (run_dir / ".reserve").unlink()
    except FileNotFoundError:
        pass
    except OSError:
        pass
    path = run_dir / "summary.json"
    part = run_dir / "summary.json.part"
    try:
        part.write_text(json.dumps(summary, indent=2))
        os.replace(part, path)
    except OSError as exc:
        raise RunFolderError(f"{path}: cannot write the summary: {exc}") from exc


def bus_load_of(rig: LoadedRig, db) -> dict:
    """Bus load of the rig's frame schedule at the configured bitrate(s)."""
    from hil.bus.codec import wire_length
    from hil.bus.load import schedule_load

    c = rig.config
    rate = 1.0 / c.controller.period_s
    mac = c.bus.e2e == "mac"
    frames = []
    for name in [*c.frames.sensors, *c.frames.setpoints, *c.frames.commands]:
        m = db.get_message_by_name(name)
        frames.append((wire_length(m.length, fd=c.bus.fd, mac=mac), rate, c.bus.fd, c.bus.fd, m.is_extended_frame))
    status = [spec.status_frame for spec in controller_specs(c)]
    for name in status:  # a heartbeat every 100 ms, once running
        m = db.get_message_by_name(name)
        frames.append((wire_length(m.length, fd=c.bus.fd, mac=mac), 10.0, c.bus.fd, c.bus.fd, m.is_extended_frame))
    fraction = schedule_load(frames, c.bus.bitrate, c.bus.data_bitrate if c.bus.fd else None)
    return {"fraction": float(fraction), "bitrate": c.bus.bitrate,
            "data_bitrate": c.bus.data_bitrate if c.bus.fd else None, "fd": c.bus.fd,
            "frames_per_s": float(rate * (len(frames) - len(status)) + 10.0 * len(status))}


def _frame_report(loop) -> dict:
    """What happened to frames: rejections per kind and per frame ID, the first and last few
    events of each kind (with step, simulated and wall time) and how many were left out,
    counter resynchronisations, and frames the rig dropped rather than wait for the bus."""
    checker = loop.checker
    report = checker.report()
    for kind in report["events"].values():
        for event in (*kind["first"], *kind["last"]):
            event["t_s"] = event["step"] * loop.step_s if event["step"] >= 0 else None
    receivers = getattr(loop.bus, "tx_drops", None)
    return {
        "e2e": {"mode": loop.profile.mode, "session": bool(loop.profile.session)},
        "rejected_per_frame": report["per_frame"],
        "rejected_events": report["events"],
        "resyncs": checker.resyncs,
        "tx_dropped": loop.tx_dropped(),
        "tx_dropped_by_receiver": dict(receivers) if isinstance(receivers, dict) else {},
    }


def _head(rig: LoadedRig, exit_reason: str, message: str, rows: int, started_at: float,
          plant_link: dict | None) -> dict:
    c = rig.config
    return {
        "schema": SUMMARY_SCHEMA,
        "name": c.name or rig.path.stem,
        "config": str(rig.path),
        "exit_reason": exit_reason,
        "message": message,
        "clock": c.clock.mode,
        "plant": {"kind": c.plant.kind, "fmu": str(rig.fmu_path or c.plant.fmu), "step_s": c.plant.step_s,
                  "link": plant_link},
        "controller": {"name": c.controller.display_name, "law": c.controller.law, "launch": c.controller.launch,
                       "counter": c.controller.counter, "period_s": c.controller.period_s},
        # several controllers: each one as "controller" describes the one (stats added at the end)
        **({"controllers": [{"name": s.name, "table": s.table, "law": s.config.law, "launch": s.config.launch,
                             "command_frames": list(s.command_frames), "status_frame": s.status_frame}
                            for s in controller_specs(c)]} if c.controllers else {}),
        "wall_time_s": time.time() - started_at,
        "trace_rows": rows,
    }


def write_summary(run_dir: Path, rig: LoadedRig, loop, exit_reason: str, error: BaseException | None, *,
                  rows: int, started_at: float, telemetry_dropped: int | None, bus_load: dict | None,
                  plant_link: dict | None = None, stats: TraceStats | None = None,
                  realtime_settings: dict | None = None) -> dict:
    """The summary of a run the loop process finished (also by an error or Ctrl-C);
    ``realtime_settings``: ``hil.realtime.RealtimeSettings.report()``."""
    message = f"{type(error).__name__}: {error}" if error is not None else ""
    summary = _head(rig, exit_reason, message, rows, started_at, plant_link)
    stats = stats or TraceStats()
    if loop is not None:
        n = loop.counters.steps_done
        cnt = loop.counters
        sim_s = n * loop.step_s
        summary["duration_s"] = sim_s
        schema = loop.trace.schema if loop.trace is not None else None
        summary["metrics"] = with_units(loop.metrics(), _units_of(schema))
        summary["timing"] = {
            "steps": n,
            "steps_planned": loop.n_steps,
            "controller_steps": cnt.controller_steps,
            **stats.timing(),
            "overruns": cnt.overruns,
            "skipped_steps": cnt.skipped_steps,
            # simulated time over the wall time of the loop itself (start-up and shutdown excluded)
            "realtime_factor": sim_s / ((loop.wall_end_ns - loop.wall_start_ns) * 1e-9)
            if loop.wall_end_ns > loop.wall_start_ns else 0.0,
        }
        if realtime_settings is not None:
            summary["timing"]["realtime_settings"] = realtime_settings
        checker = loop.checker
        from hil.bus.e2e import E2EStatus

        summary["bus"] = {
            "frames_tx": cnt.frames_tx,
            "frames_rx": cnt.frames_rx,
            "commands_on_time": cnt.commands_on_time,
            "commands_late": cnt.commands_late,
            "commands_missing": cnt.commands_missing,
            "rejected": {s.name.lower(): checker.counts[s] for s in E2EStatus if s is not E2EStatus.OK},
            "load": bus_load or {},
        }
        summary["bus"].update(_frame_report(loop))
        summary["limits"] = {"clamped": loop.limits.counts(), "nonfinite": loop.limits.nonfinite}
        tripped = loop.watchdog.tripped_at_step  # the watchdog latches: at most one trip a run
        summary["watchdog"] = {"trips": int(tripped is not None), "step": tripped,
                               "t_s": tripped * loop.step_s if tripped is not None else None}
        summary["events"] = [{"t_s": t, "text": text} for t, text in sorted(cnt.events, key=lambda e: e[0])]
        if loop.faults is not None:
            summary["faults"] = loop.faults.report()
    _add_controller_stats(run_dir, summary)
    if telemetry_dropped is not None:
        summary["telemetry"] = {"dropped_rows": telemetry_dropped}
    add_verdict(run_dir, rig, summary)
    write_json(run_dir, summary)
    return summary


def write_crash_summary(run_dir: Path, rig: LoadedRig, exit_reason: str, message: str, *, crash: dict,
                        rows: int, stats: TraceStats, started_at: float, steps_planned: int) -> dict:
    """The summary of a run whose loop process died or was killed (``plant_crashed``,
    ``plant_hung``, or ``interrupted`` while stuck in a plant call): what the trace on disk
    says (metrics, timing), and ``crash`` (signal, FMI function, last step). The loop's own
    counters (bus, limits, watchdog) died with it and are left out."""
    step_s = rig.config.plant.step_s
    summary = _head(rig, exit_reason, message, rows, started_at, None)
    summary["duration_s"] = stats.rows * step_s
    summary["metrics"] = with_units(stats.metrics(step_s), _units_of(_trace_schema(run_dir)))
    summary["timing"] = {"steps": stats.rows, "steps_planned": steps_planned,
                         "controller_steps": stats.controller_steps, **stats.timing()}
    summary["crash"] = crash
    _add_controller_stats(run_dir, summary)
    add_verdict(run_dir, rig, summary)
    write_json(run_dir, summary)
    return summary


def add_verdict(run_dir: Path, rig: LoadedRig, summary: dict) -> None:
    """``verdict``, ``verdict_reason`` and ``checks``: the config's ``[[checks]]`` judged from the
    trace on disk and this summary (after the run, off the loop; hil.rig.verdict)."""
    from hil.rig.verdict import judge

    try:
        summary.update(judge(rig, summary, run_dir))
    except Exception as exc:  # noqa: BLE001 - a bug in judging must not cost the run its summary
        summary.update({"verdict": "error", "checks": [],
                        "verdict_reason": f"the checks could not be judged ({type(exc).__name__}: {exc})"})


def with_units(metrics: dict[str, dict], units: dict[str, str]) -> dict[str, dict]:
    """Each tracked signal's metrics with its ``unit`` (max |e| and RMS are in it, IAE in it times s)."""
    return {name: {**m, "unit": units.get(name, "")} for name, m in metrics.items()}


def _units_of(schema) -> dict[str, str]:
    """Tracked signal -> unit, from the trace's ``e.<signal>`` columns (whose units come from the plant:
    ``Plant.signal_info``, an FMU's declared unit): the trace and the summary say the same."""
    return {c.name[2:]: c.unit for c in schema or () if c.name.startswith("e.")}


def _trace_schema(run_dir: Path):
    from hil.rig.trace import read_trace_columns, trace_path

    try:
        return read_trace_columns(trace_path(run_dir))
    except Exception:  # noqa: BLE001 - a trace that cannot be read gives no units, the summary still comes
        return None


def _add_controller_stats(run_dir: Path, summary: dict) -> None:
    from hil.rig.supervisor import stats_file_name

    for entry in [summary["controller"], *summary.get("controllers", [])]:
        stats_path = run_dir / stats_file_name(entry.get("table", ""))
        if stats_path.exists():
            try:
                entry["stats"] = json.loads(stats_path.read_text())
            except (json.JSONDecodeError, OSError):
                pass
