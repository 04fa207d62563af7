"""One finished (or cut short) run folder as ``hil report`` reads it, read-only.

What is read: ``config.toml`` (the resolved config as run), ``summary.json`` (optional: a run
whose process died may have none) and the trace, the first of ``trace.parquet``,
``trace.csv``, ``trace.arrows`` (the streamed trace of a run that was never converted).
Nothing in the folder is written, converted or moved.

The tracked signals are the config's ``[scenario.reference]`` tables and any further
``ref.<x>`` column of the trace; each needs ``ref.<x>``, ``y.<x>`` and ``e.<x>``. The commands
are the ``u.<input>`` (applied) columns of the plant inputs the controller drives.
Units come from the trace's field metadata (``unit``) where it has them, else from the FMU's
model description (``hil.fmu.info.describe``), else they are unknown (``""``).
"""

from __future__ import annotations

import json
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil.errors import ReportError

#: trace files of a run folder, in the order they are looked for
TRACE_FILES = ("trace.parquet", "trace.csv", "trace.arrows")
#: units the rig's own columns always have
FIXED_UNITS = {"t_s": "s", "lateness_us": "us", "compute_us": "us", "rtt_us": "us"}
#: column prefixes whose unit is the unit of the plant variable after the dot
_SIGNAL_PREFIXES = ("y.", "meas.", "ref.", "e.", "u.", "cmd.")


@dataclass
class RunData:
    """One run folder as the report reads it."""

    run_dir: Path
    config: dict[str, Any]
    summary: dict[str, Any]
    trace: dict[str, np.ndarray]
    #: the tracked signals (the scenario's reference tables, then other ref.* columns), in config order
    tracked: list[str]
    #: the plant inputs the controller drives (disturbance inputs left out) that the trace has
    #: a ``u.<input>`` column for, in config order
    inputs: list[str]
    #: the run's case in the published references (e.g. "PID", "FL+MPC robust"); set by the
    #: extension that recognises it (the run folder's name otherwise)
    label: str = ""
    #: anything an extension computes once and reuses (metrics, a law replay...)
    extras: dict[str, Any] = field(default_factory=dict)
    #: unit of each trace column ("" when not known)
    units: dict[str, str] = field(default_factory=dict)
    #: the trace file read
    trace_path: Path | None = None
    #: the run's unique name in legends and tables: run id + law + the settings that differ
    #: from the other runs of the report (set by the report engine)
    legend: str = ""

    @property
    def t_s(self) -> np.ndarray:
        return self.trace["t_s"]

    @property
    def law(self) -> str:
        """The controller that ran: its ``controller.name``, else the law, else "external"."""
        c = self.config.get("controller", {})
        return str(c.get("name") or c.get("law") or ("external" if c.get("launch") == "external" else "?"))

    @property
    def run_id(self) -> str:
        return self.run_dir.name

    @property
    def plant(self) -> str:
        """What is being controlled: the FMU's name (a drive rig names the FMU it stands for),
        else the plant kind."""
        return plant_name(self.config)

    @property
    def duration_s(self) -> float:
        """The scenario's configured duration (the trace may be shorter: a run cut short)."""
        return float(self.config.get("scenario", {}).get("duration_s", float("nan")))

    def unit(self, column: str) -> str:
        return self.units.get(column, "")


def plant_name(config: dict[str, Any]) -> str:
    """The plant of a config: the FMU's file stem or built-in name, else ``plant.kind``."""
    plant = config.get("plant", {})
    fmu = str(plant.get("fmu", ""))
    return Path(fmu).stem if fmu else str(plant.get("kind", "?"))


def find_trace(run_dir: Path) -> Path:
    """The run folder's trace file; ``ReportError`` when it has none."""
    for name in TRACE_FILES:
        if (run_dir / name).exists():
            return run_dir / name
    raise ReportError(f"{run_dir}: no trace ({', '.join(TRACE_FILES)}); a run folder without a trace "
                      "cannot be reported")


def read_columns(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The columns of a trace file and the units its field metadata gives (Parquet, Arrow IPC
    stream — every complete batch of one cut short — or CSV, which carries none)."""
    try:
        if path.suffix == ".csv":
            data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
            if data.dtype.names is None:
                raise ValueError("no header row")
            return {n: np.atleast_1d(data[n]) for n in data.dtype.names}, {}
        import pyarrow as pa
        import pyarrow.parquet as pq

        if path.suffix == ".parquet":
            table = pq.read_table(path)
        else:
            with pa.OSFile(str(path)) as f:
                reader = pa.ipc.open_stream(f)
                batches = []
                try:
                    for batch in reader:
                        batches.append(batch)
                except (pa.ArrowInvalid, OSError):
                    pass  # the cut tail of a stream whose writer died
                table = pa.Table.from_batches(batches, reader.schema)
    except Exception as exc:  # noqa: BLE001 - pyarrow and numpy raise many kinds; the file is named
        raise ReportError(f"{path}: cannot read the trace ({type(exc).__name__}: {exc})") from exc
    units = {}
    for f in table.schema:
        unit = (f.metadata or {}).get(b"unit", b"").decode()
        if unit:
            units[f.name] = unit
    return {n: table.column(n).to_numpy() for n in table.column_names}, units


def fmu_units(config: dict[str, Any]) -> dict[str, str]:
    """Unit of each FMU variable by name, from the model description of the run's FMU; empty
    (with a warning) when it cannot be read."""
    fmu = str(config.get("plant", {}).get("fmu", ""))
    if not fmu:
        return {}
    try:
        from hil.fmu.info import describe
        from hil.fmu.loader import resolve_fmu

        path = Path(fmu) if Path(fmu).exists() else resolve_fmu(Path(fmu).stem)
        return {v.name: v.unit for v in describe(path).variables if v.unit}
    except Exception as exc:  # noqa: BLE001 - units are a nicety: the report goes on without them
        print(f"hil report: warning: units of {fmu} unknown ({exc})", file=sys.stderr)
        return {}


def column_units(names: list[str], from_trace: dict[str, str], variables: dict[str, str]) -> dict[str, str]:
    """Unit per column: the trace's own, else the plant variable's (``y.theta1`` → ``theta1``)."""
    out = {}
    for n in names:
        unit = from_trace.get(n) or FIXED_UNITS.get(n, "")
        if not unit and n.startswith(_SIGNAL_PREFIXES):
            unit = variables.get(n.split(".", 1)[1], "")
        out[n] = unit
    return out


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ReportError(f"{path}: missing (is {path.parent} a run folder?)") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ReportError(f"{path}: cannot read ({exc})") from exc


def _read_summary(path: Path) -> dict[str, Any]:
    if not path.exists():
        return {}  # a run whose process died before writing it: the trace is still reportable
    try:
        summary = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReportError(f"{path}: cannot read ({exc})") from exc
    return summary if isinstance(summary, dict) else {}


def tracked_signals(config: dict[str, Any], names: list[str]) -> list[str]:
    """The config's reference tables, then any other ``ref.<x>`` column of the trace."""
    tracked = list(config.get("scenario", {}).get("reference", {}))
    tracked += [n[4:] for n in names if n.startswith("ref.") and n[4:] not in tracked]
    return tracked


def shared_controller(config: dict[str, Any]) -> dict[str, Any]:
    """A run of several controllers (``[controllers.<name>]``) gets the ``controller`` table a
    report reads (name, period, launch) from theirs, as the rig fills it in (hil.config.controllers)."""
    several = config.get("controllers") or {}
    if several and "controller" not in config:
        tables = list(several.items())
        config["controller"] = {
            "name": ", ".join(str(cc.get("name") or table) for table, cc in tables), "law": "", "params": {},
            "period_s": tables[0][1].get("period_s", 0.001), "counter": tables[0][1].get("counter", "echo"),
            "launch": "external" if all(cc.get("launch") == "external" for _, cc in tables) else "child"}
    return config


def load_run(run_dir: str | Path, *, with_trace: bool = True) -> RunData:
    """Read a run folder; ``ReportError`` names the file that is missing or unreadable, and the
    columns a trace of an older schema lacks. ``with_trace=False`` reads only config and summary
    (the trace stays empty), to decide whether the run is wanted at all."""
    d = Path(run_dir)
    if not d.is_dir():
        raise ReportError(f"{d}: no such run folder")
    config = shared_controller(_read_toml(d / "config.toml"))
    summary = _read_summary(d / "summary.json")
    disturbed = set(config.get("scenario", {}).get("disturbance", {}))
    plant_inputs = [n for n in config.get("plant", {}).get("inputs", []) if n not in disturbed]
    if not with_trace:
        tracked = list(config.get("scenario", {}).get("reference", {}))
        return RunData(d, config, summary, {}, tracked, plant_inputs, label=d.name, legend=d.name)
    path = find_trace(d)
    trace, trace_units = read_columns(path)
    names = list(trace)
    tracked = tracked_signals(config, names)
    missing = ["t_s"] if "t_s" not in trace else []
    missing += [f"{p}.{x}" for x in tracked for p in ("ref", "y", "e") if f"{p}.{x}" not in trace]
    if missing:
        raise ReportError(f"{path}: no column {', '.join(missing)} (tracked by {d / 'config.toml'} "
                          "[scenario.reference]); a trace of an older schema? hil report reads t_s, "
                          "ref.<x>, y.<x>, e.<x> and u.<input>")
    if trace["t_s"].size == 0:
        raise ReportError(f"{path}: the trace has no rows (the run stopped before its first step)")
    inputs = [n for n in plant_inputs if f"u.{n}" in trace]
    units = column_units(names, trace_units, {} if all(trace_units.get(n) for n in names if
                                                      n.startswith(_SIGNAL_PREFIXES)) else fmu_units(config))
    return RunData(d, config, summary, trace, tracked, inputs, label=d.name, units=units, trace_path=path,
                   legend=d.name)
