"""Cross-checks of a rig config against what it names: FMU, DBC file, law, trajectories.

Each check appends ``ConfigProblem``s; nothing here starts a process or opens a bus.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.config.files import TEXT_FILE_MAX_BYTES, folder_problem, path_problem, regular_file_problem
from hil.config.strict import Problems, describe_value

if TYPE_CHECKING:
    from hil.config.load import LoadedRig

#: what the rig can run: time is integer ns inside the rig, and a step below 1 us is no
#: plant step; a step or period beyond a minute is no control loop
STEP_S_MIN, STEP_S_MAX = 1e-6, 60.0
#: the longest scenario (about 115 days)
DURATION_S_MAX = 1e7
#: clock.command_timeout_s (lockstep: the wait for one step's command)
COMMAND_TIMEOUT_S_MIN, COMMAND_TIMEOUT_S_MAX = 1e-3, 3600.0
#: controller.ready_timeout_s (a controller process needs a moment to start)
READY_TIMEOUT_S_MIN, READY_TIMEOUT_S_MAX = 0.1, 3600.0
#: scaled:F
SPEED_MIN, SPEED_MAX = 1e-3, 1e3

#: ``name`` becomes part of the run folder's name: one plain folder name
NAME_RE = re.compile(r"^[^\W_][\w.+-]{0,99}$")
NAME_RULE = "a name of letters, digits, '_', '.', '+', '-' that starts with a letter or digit (at most 100)"
#: files of the run folder a bus log must not replace
RUN_FOLDER_FILES = ("config.toml", "summary.json", "controller.log", "controller_stats.json", "trace.csv",
                    "trace.parquet", "trace.mf4", "trace.units.csv", "trace.arrows", "rig.dbc")
#: what ``outputs.trace`` may name, and the package each needs
TRACE_FORMATS = {"parquet": "", "csv": "", "mf4": "asammdf"}
#: keys of [bus] the rig passes to python-can itself: not again in bus.options
BUS_KEYS = ("interface", "channel", "bitrate", "data_bitrate", "fd")
#: the options of hil's own loopback interface, and their types
LOOPBACK_OPTIONS: dict[str, type] = {"receive_own_messages": bool, "runtime_dir": str, "can_filters": list}


def check_rig(rig: LoadedRig, problems: Problems, *, external: bool, build_fmu: bool) -> None:
    """Every cross-check; each runs even when an earlier one found problems."""
    c = rig.config
    _guarded(problems, "timing", _check_timing, rig, problems)
    _guarded(problems, "names", _check_names_local, rig, problems)
    if not external:
        _guarded(problems, "checks", _check_verdict_checks, rig, problems, None)
        return
    if c.plant.kind == "fmu" and build_fmu and c.plant.fmu:
        _guarded(problems, "plant.fmu", _check_fmu, rig, problems)  # first: a derived layout reads the FMU
    if c.plant.kind == "system" and build_fmu:
        _guarded(problems, "plant.system", _check_system, rig, problems)
    frames = _guarded(problems, "bus.dbc", _check_dbc, rig, problems)
    _guarded(problems, "checks", _check_verdict_checks, rig, problems, frames)
    _guarded(problems, "scenario", _check_trajectories, rig, problems, frames)
    _guarded(problems, "controller", _check_law, rig, problems, frames)
    if c.plant.kind in ("modbus", "cia402"):
        _guarded(problems, f"plant.{c.plant.kind}", _check_drive_table, rig, problems, build_fmu)
    if c.outputs.bus_log:
        _guarded(problems, "outputs.bus_log", _check_bus_log_library, rig, problems)
    _guarded(problems, "faults", _check_faults, rig, problems, frames)


def _check_faults(rig: LoadedRig, problems: Problems, roles: FrameRoles | None) -> None:
    from hil.rig.faults.check import check_faults

    check_faults(rig, problems, roles)


def _check_verdict_checks(rig: LoadedRig, p: Problems, roles: FrameRoles | None) -> None:
    """``[[checks]]``, ``expect``, ``expect_failing`` (hil.rig.verdict knows each kind's keys)."""
    from hil.rig.verdict import check_checks

    check_checks(rig, p, roles)


def _guarded(problems: Problems, key: str, check, *args):
    """Run one check; a crash caused by an earlier bad value becomes a problem, not a traceback."""
    try:
        return check(*args)
    except Exception as exc:  # noqa: BLE001
        if not problems:
            raise
        problems.add(key, "a value the rig can check", f"not checked further ({type(exc).__name__}: {exc})")
        return None


def is_multiple(period_s: float, step_s: float) -> bool:
    if step_s <= 0:
        return False
    ratio = period_s / step_s
    return round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio)


def _reported(p: Problems, key: str) -> bool:
    return any(prob.key == key for prob in p)


def _in_range(p: Problems, key: str, value: float, lo: float, hi: float, unit: str = "s") -> bool:
    """True if ``lo <= value <= hi``; else one problem (none if the key was already reported)."""
    if lo <= value <= hi:
        return True
    if not _reported(p, key):
        p.add(key, f"a value from {lo:g} {unit} to {hi:g} {unit}", f"{value:g} {unit}")
    return False


def _check_timing(rig: LoadedRig, p: Problems) -> None:
    c = rig.config
    step_ok = _in_range(p, "plant.step_s", c.plant.step_s, STEP_S_MIN, STEP_S_MAX)
    from hil.config.controllers import controller_specs

    specs = controller_specs(c)
    ck = specs[0].key  # several controllers share one period (hil.config.controllers)
    period_ok = _in_range(p, f"{ck}.period_s", c.controller.period_s, STEP_S_MIN, STEP_S_MAX)
    if step_ok and period_ok and not is_multiple(c.controller.period_s, c.plant.step_s):
        p.add(
            f"{ck}.period_s",
            f"a whole multiple of plant.step_s = {c.plant.step_s} s",
            f"{c.controller.period_s} s (ratio {c.controller.period_s / c.plant.step_s:.6g})",
        )
    if not 0 < c.plant.step_timeout_s < float("inf"):
        p.add("plant.step_timeout_s", "a finite timeout > 0 s", c.plant.step_timeout_s)
    if _in_range(p, "scenario.duration_s", c.scenario.duration_s, 0.0, DURATION_S_MAX) and step_ok:
        if round(c.scenario.duration_s / c.plant.step_s) < 1 and not _reported(p, "scenario.duration_s"):
            p.add("scenario.duration_s", f"a duration of at least one plant step (plant.step_s = {c.plant.step_s:g} s)",
                  f"{c.scenario.duration_s:g} s")
    if not 0.0 < c.clock.command_window <= 1.0:
        p.add("clock.command_window", "a fraction in (0, 1]", c.clock.command_window)
    _in_range(p, "clock.command_timeout_s", c.clock.command_timeout_s, COMMAND_TIMEOUT_S_MIN, COMMAND_TIMEOUT_S_MAX)
    for spec in specs:
        _in_range(p, f"{spec.key}.ready_timeout_s", spec.config.ready_timeout_s, READY_TIMEOUT_S_MIN,
                  READY_TIMEOUT_S_MAX)
    if not SPEED_MIN <= rig.clock.speed <= SPEED_MAX:
        p.add("clock.mode", f"'scaled:F' with F from {SPEED_MIN:g} to {SPEED_MAX:g}", repr(c.clock.mode))
    if c.clock.overrun_limit < 0:
        p.add("clock.overrun_limit", "an integer >= 0", c.clock.overrun_limit)
    from hil.realtime import check_config as check_realtime

    check_realtime(c.clock.realtime, p.add)
    if c.plant.kind in ("modbus", "cia402") and (not rig.clock.paced or rig.clock.speed != 1.0):
        p.add("clock.mode", f"'realtime' or 'scaled:1' (plant.kind = {c.plant.kind!r}: a drive runs on its own clock)",
              repr(c.clock.mode))
    if c.watchdog.timeout_periods < 1:
        p.add("watchdog.timeout_periods", "an integer >= 1", c.watchdog.timeout_periods)


def _check_names_local(rig: LoadedRig, p: Problems) -> None:
    c = rig.config
    if c.name and not NAME_RE.match(c.name):
        p.add("name", NAME_RULE, describe_value(c.name))
    if c.plant.kind == "fmu" and not c.plant.fmu:
        p.add("plant.fmu", "an FMU name or path (plant.kind = 'fmu')", "nothing (the key is missing)")
    if c.plant.kind != "system":
        for key in ("ssp", "system"):
            if getattr(c.plant, key):
                p.add(f"plant.{key}", "nothing unless plant.kind = 'system'", f"a value with kind {c.plant.kind!r}")
    else:
        if c.plant.fmu:
            p.add("plant.fmu", "nothing with kind = 'system' (components name their FMUs)", repr(c.plant.fmu))
        for name in c.plant.parameters:
            p.add(f"plant.parameters.{name}", "nothing with kind = 'system': set plant.system.parameters."
                                              "<component>.<name>", "a value")
    if c.plant.kind == "system" and not (c.plant.ssp or c.plant.system.get("components")):
        p.add("plant.ssp", "an SSP file (.ssp / .ssd) or [plant.system.components] (plant.kind = 'system')",
              "nothing (the key is missing)")
    if not c.plant.outputs:
        p.add("plant.outputs", "a non-empty list of plant outputs", c.plant.outputs)
    if not c.plant.inputs:
        p.add("plant.inputs", "a non-empty list of plant inputs", c.plant.inputs)
    for name, lim in c.limits.items():
        if name not in c.plant.inputs:
            p.add(f"limits.{name}", f"a plant input (plant.inputs: {', '.join(c.plant.inputs)})", repr(name))
        if not lim.min < lim.max:
            p.add(f"limits.{name}", "min < max", f"min = {lim.min}, max = {lim.max}")
    for name, value in c.plant.safe_inputs.items():
        if name not in c.plant.inputs:
            p.add(f"plant.safe_inputs.{name}", f"a plant input (plant.inputs: {', '.join(c.plant.inputs)})", repr(name))
        lim = c.limits.get(name)
        if lim is not None and not lim.min <= value <= lim.max:
            p.add(f"plant.safe_inputs.{name}", f"a value within limits.{name} ({lim.min:g} .. {lim.max:g})", value)
    if c.sensor_model.seed < 0:
        p.add("sensor_model.seed", "an integer >= 0", c.sensor_model.seed)
    for name, sig in c.sensor_model.signals.items():
        if name not in c.plant.outputs:
            p.add(f"sensor_model.signals.{name}", f"a plant output (plant.outputs: {', '.join(c.plant.outputs)})",
                  repr(name))
        for field in ("noise_std", "quantum"):
            if getattr(sig, field) < 0:
                p.add(f"sensor_model.signals.{name}.{field}", "a value >= 0", getattr(sig, field))
    for name in c.scenario.disturbance:
        if name not in c.plant.inputs:
            p.add(f"scenario.disturbance.{name}", f"a plant input (plant.inputs: {', '.join(c.plant.inputs)})",
                  repr(name))
    seen = set(c.plant.outputs)
    for name in c.plant.observe:
        if name in seen:
            p.add("plant.observe", "outputs that are not in plant.outputs (observed ones are traced, not sent), "
                  "each once", repr(name))
        seen.add(name)
    if c.plant.observe and c.plant.kind != "fmu":
        p.add("plant.observe", "no observed outputs (plant.kind = 'fmu' only)", c.plant.observe)
    _check_trace_formats(c.outputs.trace, p)
    log = c.outputs.bus_log
    if log and (Path(log).suffix not in (".blf", ".asc", ".log", ".csv", ".mf4") or not NAME_RE.match(log)
                or log in RUN_FOLDER_FILES):
        p.add("outputs.bus_log", "a file name in the run folder (no '/'), ending in .blf, .asc, .log, .csv or "
              f".mf4, none of {', '.join(RUN_FOLDER_FILES)}", describe_value(log))
    problem = folder_problem(c.outputs.dir)
    if problem:
        p.add("outputs.dir", "a folder for run folders (created if missing)",
              f"{describe_value(c.outputs.dir)}: {problem}")
    _check_bus_local(rig, p)
    _check_viewer(rig, p)


def _check_trace_formats(value: str | list[str], p: Problems) -> None:
    """``outputs.trace``: known formats, each one's library installed (an MF4 file is written at
    the end of the run: a missing asammdf would fail only then)."""
    import importlib.util

    formats = [value] if isinstance(value, str) else value
    expected = f"one of {', '.join(map(repr, TRACE_FORMATS))} or a list of them, e.g. [\"parquet\", \"mf4\"]"
    if not formats:
        p.add("outputs.trace", expected, "an empty list")
    for i, fmt in enumerate(formats):
        key = "outputs.trace" if isinstance(value, str) else f"outputs.trace[{i}]"
        if fmt not in TRACE_FORMATS:
            p.add(key, expected, describe_value(fmt))
        elif TRACE_FORMATS[fmt] and importlib.util.find_spec(TRACE_FORMATS[fmt]) is None:
            p.add(key, f"a format whose library is installed ({fmt} needs {TRACE_FORMATS[fmt]}: "
                       f"pip install {TRACE_FORMATS[fmt]})", f"{fmt!r} ({TRACE_FORMATS[fmt]} is not installed here)")


def _check_viewer(rig: LoadedRig, p: Problems) -> None:
    from hil.errors import TelemetryError
    from hil.telemetry.sinks import VIEWER_CHOICES, parse_viewer

    try:
        parse_viewer(rig.config.telemetry.viewer)
    except TelemetryError:
        p.add("telemetry.viewer", f"one of {', '.join(VIEWER_CHOICES)}", describe_value(rig.config.telemetry.viewer))


def _check_bus_local(rig: LoadedRig, p: Problems) -> None:
    """What ``open_bus`` would refuse at run time, refused here: interface, channel, bit
    rates, and ``bus.options`` checked against what the interface's constructor takes."""
    import can

    b = rig.config.bus
    if b.interface not in can.VALID_INTERFACES:
        p.add("bus.interface", f"a python-can interface ({', '.join(sorted(can.VALID_INTERFACES))})",
              describe_value(b.interface))
        return
    if b.interface == "hil_loopback" and b.channel != "auto":
        from hil.bus.loopback import _CHANNEL_RE

        if not _CHANNEL_RE.match(b.channel):
            p.add("bus.channel", "'auto' or a name of letters, digits, '_', '.', '-' (at most 64)",
                  describe_value(b.channel))
    if b.bitrate <= 0:
        p.add("bus.bitrate", "a bit rate > 0", b.bitrate)
    elif b.fd and b.data_bitrate < b.bitrate:
        p.add("bus.data_bitrate", f"a data bit rate >= bus.bitrate = {b.bitrate}", b.data_bitrate)
    known, strict = _bus_parameters(b.interface)
    for key, value in b.options.items():
        where = f"bus.options.{key}"
        if key in BUS_KEYS:
            p.add(where, f"an option that is not a [bus] key (set bus.{key} instead)", describe_value(value))
        elif strict and key not in known:
            p.add(where, f"an option of the {b.interface} interface ({', '.join(sorted(known)) or 'none'})",
                  "an unknown option")
        elif key == "can_filters":
            if not (isinstance(value, list) and all(_is_can_filter(f) for f in value)):
                p.add(where, "a list of tables {can_id = N, can_mask = N, extended = true/false}",
                      describe_value(value))
        elif key in known and b.interface == "hil_loopback":
            if not isinstance(value, LOOPBACK_OPTIONS[key]):
                p.add(where, {bool: "true or false", str: "a string"}[LOOPBACK_OPTIONS[key]], describe_value(value))
            elif key == "runtime_dir":
                problem = folder_problem(value) or _socket_path_problem(value, b.channel)
                if problem:
                    p.add(where, "a folder for the loopback's sockets", f"{describe_value(value)}: {problem}")
        elif not isinstance(value, (str, int, float, bool)):
            p.add(where, "a string, number or true/false (python-can keyword arguments)", describe_value(value))


def _socket_path_problem(runtime_dir: str, channel: str) -> str | None:
    """A loopback socket ``<runtime_dir>/<channel>/<pid>-<token>.sock`` must fit a Unix socket path."""
    from hil.bus.loopback import _SUN_PATH_MAX

    channel_bytes = len("hil-4194304-abcdef") if channel == "auto" else len(channel.encode())
    need = len(str(Path(runtime_dir).absolute()).encode()) + 1 + channel_bytes + 1 + len("4194304-abcdef01.sock")
    return f"socket paths of {need} bytes (at most {_SUN_PATH_MAX})" if need > _SUN_PATH_MAX else None


def _is_can_filter(item: Any) -> bool:
    return (isinstance(item, dict) and set(item) <= {"can_id", "can_mask", "extended"}
            and {"can_id", "can_mask"} <= set(item)
            and all(isinstance(item[k], int) and not isinstance(item[k], bool) and item[k] >= 0
                    for k in ("can_id", "can_mask"))
            and isinstance(item.get("extended", False), bool))


def _bus_parameters(interface: str) -> tuple[set[str], bool]:
    """The keyword arguments an interface's bus class names, and whether that list is all it
    takes (hil_loopback: exactly its options; python-can's interfaces that accept ``**kwargs``
    may read further ones from them, e.g. pcan's FD timing, so only their values are checked)."""
    if interface == "hil_loopback":
        return set(LOOPBACK_OPTIONS), True
    import can

    try:
        module, cls_name = can.interfaces.BACKENDS[interface]
        cls = getattr(importlib.import_module(module), cls_name)
        params = inspect.signature(cls.__init__).parameters.values()
    except Exception:  # noqa: BLE001 - a vendor module that does not import here: values only
        return set(), False
    named = {q.name for q in params if q.kind in (q.POSITIONAL_OR_KEYWORD, q.KEYWORD_ONLY)} - {"self", "channel"}
    takes_more = any(q.kind is q.VAR_KEYWORD for q in params)
    return named | {"can_filters"}, not takes_more


def _check_bus_log_library(rig: LoadedRig, p: Problems) -> None:
    """A bus log format whose writer needs a package (.mf4: asammdf) that is not installed
    would fail only at the start of the run, after the plant and the bus are up."""
    from hil.bus.recorder import missing_format_library

    bus_log = rig.config.outputs.bus_log
    missing = missing_format_library(bus_log)
    if missing:
        p.add("outputs.bus_log", f"a format whose library is installed ({Path(bus_log).suffix} needs {missing})",
              f"{bus_log!r} ({missing.split(':')[0]} is not installed here)")


def dbc_label(rig: LoadedRig) -> str:
    """How messages name the rig's DBC: its file name, or the derived layout."""
    return rig.dbc_path.name if rig.dbc_path is not None else rig.dbc_source


class FrameRoles:
    """Payload signal names of the DBC messages by role (after the DBC check)."""

    def __init__(self) -> None:
        self.sensors: list[str] = []
        self.setpoints: list[str] = []
        self.commands: list[str] = []
        #: the command signals of each controller, by its config key (``controller``, ``controllers.<name>``)
        self.commands_of: dict[str, list[str]] = {}


def _derive(rig: LoadedRig, p: Problems):
    """The derived layout's database (``bus.dbc`` = "auto"); ``[frames]`` is set to its messages
    (and each of several controllers' ``command_frames`` / ``status_frame`` to its own)."""
    from hil.config.controllers import controller_specs
    from hil.config.derive import derive_layout
    from hil.config.schema import FramesConfig
    from hil.controllers.registry import LAWS
    from hil.errors import CodecError, FmuError

    c = rig.config
    if any(prob.key == "plant" or prob.key.startswith(("plant.", "controller")) for prob in p):
        return None  # the layout follows from the plant and the laws: their problems come first
    specs = controller_specs(c)
    for spec in specs:
        cc = spec.config
        if not cc.law and cc.launch == "child":
            return None  # no law to derive from: the law check says so
        if cc.law:
            try:
                LAWS.load(cc.law)(cc.params, cc.period_s)
            except Exception:  # noqa: BLE001 - the law check reports it
                return None
    try:
        layout = derive_layout(rig)
    except (CodecError, FmuError) as exc:
        p.add("bus.dbc", "a frame layout the rig can derive (bus.dbc = 'auto')", str(exc))
        return None
    roles = layout.roles
    rig.layout_dbc = layout.dbc
    c.frames = FramesConfig(sensors=roles["sensors"], setpoints=roles["setpoints"], commands=roles["commands"],
                            status=roles["status"][0], start=roles["start"][0], stop=roles["stop"][0])
    if c.controllers:
        for spec in specs:
            spec.config.command_frames = list(roles[f"commands:{spec.frame_prefix}"])
            spec.config.status_frame = roles[f"status:{spec.frame_prefix}"][0]
    return layout.database()


def _check_dbc(rig: LoadedRig, p: Problems) -> FrameRoles | None:
    from hil.bus.dbc import CRC_SIGNAL, SEQ_SIGNAL, load_dbc, payload_signal_names
    from hil.errors import CodecError

    if rig.derives_layout:
        db = _derive(rig, p)
        if db is None:
            return None
    elif rig.dbc_path is None:
        return None
    else:
        problem = regular_file_problem(rig.dbc_path, TEXT_FILE_MAX_BYTES)
        if problem:
            p.add("bus.dbc", "a DBC file", f"{rig.dbc_path}: {problem}")
            return None
        try:
            db = load_dbc(rig.dbc_path)
        except CodecError as exc:
            p.add("bus.dbc", "a valid DBC file", str(exc))
            return None
    from hil.config.controllers import controller_specs

    c = rig.config
    dbc_name = dbc_label(rig)
    roles = FrameRoles()
    specs = controller_specs(c)
    several = len(specs) > 1
    by_role = [("frames.sensors", c.frames.sensors, roles.sensors),
               ("frames.setpoints", c.frames.setpoints, roles.setpoints)]
    for spec in specs:
        roles.commands_of[spec.key] = own = []
        by_role.append((f"{spec.key}.command_frames" if several else "frames.commands", spec.command_frames, own))
    names_in_db = [m.name for m in db.messages]
    for key, message_names, out in by_role:
        for mname in message_names:
            try:
                msg = db.get_message_by_name(mname)
            except KeyError:
                p.add(key, f"messages of {dbc_name} ({', '.join(names_in_db)})", repr(mname))
                continue
            sig_names = [s.name for s in msg.signals]
            for e2e in (SEQ_SIGNAL, CRC_SIGNAL):
                if e2e not in sig_names:
                    p.add(key, f"message {mname} with the E2E signal {e2e!r}", f"signals {sig_names}")
            out.extend(payload_signal_names(msg))
    writer: dict[str, str] = {}
    for spec in specs:
        for sig in roles.commands_of[spec.key]:
            if sig in writer:  # two controllers would drive one plant input
                p.add(f"{spec.key}.command_frames", f"frames with plant inputs no other controller commands "
                      f"({sig!r} is in {writer[sig]}'s frames too)", repr(list(spec.command_frames)))
            writer[sig] = spec.key
            roles.commands.append(sig)
    status_keys = [(f"{s.key}.status_frame" if several else "frames.status", s.status_frame) for s in specs]
    for key, mname in (*status_keys, ("frames.start", c.frames.start)):
        try:
            msg = db.get_message_by_name(mname)
        except KeyError:
            if key != "frames.start":
                p.add(key, f"a message of {dbc_name} ({', '.join(names_in_db)})", repr(mname))
            continue  # a missing start frame: see _check_e2e
        sig_names = [sig.name for sig in msg.signals]
        for e2e in (SEQ_SIGNAL, CRC_SIGNAL):
            if e2e not in sig_names:  # hil run refuses it when it loads the frames: so does hil check
                p.add(key, f"message {mname} with the E2E signal {e2e!r} (docs/protocol.md, \"Frame layout\")",
                      f"signals {sig_names} in {dbc_name}")
    for name, sig in c.sensor_model.signals.items():
        field = _dbc_signal(db, c.frames.sensors, name)
        if field is not None and not field.is_float and (sig.noise_std or sig.quantum or sig.offset):
            p.add(f"sensor_model.signals.{name}", f"no noise, quantum or offset on {name!r}: its sensor signal is "
                  f"a {field.length}-bit integer in {dbc_name}, which carries integral values only",
                  f"noise_std = {sig.noise_std:g}, quantum = {sig.quantum:g}, offset = {sig.offset:g}")
    for s in roles.sensors:
        if s not in c.plant.outputs:
            observed = " (plant.observe is traced, not sent)" if s in c.plant.observe else ""
            p.add("frames.sensors", f"signals that are plant outputs (plant.outputs: {', '.join(c.plant.outputs)})",
                  f"signal {s!r} in {dbc_name}{observed}")
    for s in roles.commands:
        if s not in c.plant.inputs:
            p.add("frames.commands", f"signals that are plant inputs (plant.inputs: {', '.join(c.plant.inputs)})",
                  f"signal {s!r} in {dbc_name}")
        if s in c.scenario.disturbance:
            p.add(f"scenario.disturbance.{s}", "a plant input the controller does not command", repr(s))
    _check_e2e(rig, db, p)
    return roles


def _dbc_signal(db, message_names, name: str):
    """The DBC signal ``name`` in one of ``message_names``, or None."""
    for mname in message_names:
        try:
            return db.get_message_by_name(mname).get_signal_by_name(name)
        except KeyError:
            continue
    return None


def _check_e2e(rig: LoadedRig, db, p: Problems) -> None:
    """The start frame exists when a session is announced; every frame fits the MAC trailer."""
    from hil.bus.e2e import E2EProfile
    from hil.bus.frameset import FrameSet
    from hil.errors import CodecError

    c = rig.config
    from hil.config.controllers import controller_specs

    names = [*c.frames.sensors, *c.frames.setpoints, *c.frames.commands,
             *(s.status_frame for s in controller_specs(c))]
    if any(m.name == c.frames.stop for m in db.messages):
        names.append(c.frames.stop)
    if any(m.name == c.frames.start for m in db.messages):
        names.append(c.frames.start)
    elif c.bus.session:
        p.add("frames.start", f"a message of {dbc_label(rig)} (the start frame announcing the session), "
              "or bus.session = false", repr(c.frames.start))
    if c.bus.e2e == "mac" and not c.bus.fd:
        p.add("bus.e2e", "'crc' on a classical CAN bus (bus.fd = false): a classical frame carries 8 bytes, "
              "the E2E header takes 4 and the MAC trailer 10 more", repr(c.bus.e2e))
        return
    profile = E2EProfile(c.bus.e2e, key=b"check" if c.bus.e2e == "mac" else None)
    for name in names:
        if not any(m.name == name for m in db.messages):
            continue  # reported above
        try:
            FrameSet(db, [name], fd=c.bus.fd, profile=profile, source=dbc_label(rig))
        except CodecError as exc:
            if "no E2E signal" in str(exc) or "expected unsigned 16-bit" in str(exc):
                if not any(prob.key.startswith("frames.") and name in prob.expected for prob in p):
                    p.add("bus.dbc", "frames with the E2E header (seq, crc)", str(exc))
                continue
            p.add("bus.e2e" if c.bus.e2e == "mac" else "bus.dbc",
                  "frames that fit the bus (bus.fd) and its E2E protection (bus.e2e)", str(exc))


def _check_trajectories(rig: LoadedRig, p: Problems, roles: FrameRoles | None) -> None:
    from hil.scenario.reference import make_trajectory, parse_reference_name

    c = rig.config
    orders: dict[str, int] = {}
    for base, table in c.scenario.reference.items():
        try:
            orders[base] = make_trajectory(table).order
        except Exception as exc:  # noqa: BLE001 - any refusal of the table is a problem of its key
            p.add(f"scenario.reference.{base}", "a valid trajectory table", _reason(exc))
    for name, table in c.scenario.disturbance.items():
        try:
            make_trajectory(table)
        except Exception as exc:  # noqa: BLE001
            p.add(f"scenario.disturbance.{name}", "a valid trajectory table", _reason(exc))
    if roles is None:
        return
    for s in roles.setpoints:
        ref = parse_reference_name(s)
        if ref is None:
            p.add("frames.setpoints", "signals named <x>_ref[_d|_dd|_d3|_d4][_next]", repr(s))
        elif ref.base not in c.scenario.reference:
            p.add(f"scenario.reference.{ref.base}", f"a trajectory (setpoint signal {s!r} needs it)",
                  "nothing (the key is missing)")
        elif ref.base in orders and ref.order > orders[ref.base]:
            p.add(f"scenario.reference.{ref.base}",
                  f"a trajectory with derivatives up to order {ref.order} (for {s!r})",
                  f"kind {c.scenario.reference[ref.base].get('kind')!r} of order {orders[ref.base]}")


def _reason(exc: Exception) -> str:
    """A check's exception as a problem's "got": the message; the type too unless it is a ValueError."""
    return str(exc) if type(exc) is ValueError and str(exc) else f"{type(exc).__name__}: {exc}"


def _check_law(rig: LoadedRig, p: Problems, roles: FrameRoles | None) -> None:
    """Each controller's law: it loads, takes its parameters and finds its signals in the frames."""
    from hil.config.controllers import controller_specs

    specs = controller_specs(rig.config)
    for spec in specs:
        _check_one_law(rig, p, roles, spec, several=len(specs) > 1)


def _check_one_law(rig: LoadedRig, p: Problems, roles: FrameRoles | None, spec, *, several: bool) -> None:
    from hil.controllers.registry import LAWS
    from hil.errors import PluginError
    from hil.registry import UnknownName

    cc, k = spec.config, spec.key
    frames_key = f"{k}.command_frames" if several else "frames.commands"
    commands = roles.commands_of.get(k, roles.commands) if roles is not None else []
    if cc.counter == "free" and not rig.clock.paced:
        p.add(f"{k}.counter", "'echo' in lockstep (the rig waits for the command that echoes step k; "
              "'free', the ECU mode, needs clock.mode realtime or scaled)", repr(cc.counter))
    if not cc.law:
        if cc.launch == "child" and not any(prob.key == k for prob in p):  # (a missing table: said)
            p.add(f"{k}.law", f"a law for hil run to start ({', '.join(LAWS.names())}), or "
                  f"{k}.launch = 'external' for a controller of your own on the bus", "none")
        elif roles is not None:
            for s in cc.setpoints:
                if s not in roles.setpoints:
                    p.add(f"{k}.setpoints", f"setpoint signals of the frames ({', '.join(roles.setpoints)})",
                          repr(s))
            for s in cc.commands:
                if s not in commands:
                    p.add(f"{k}.commands", f"command signals of its frames ({', '.join(commands)})", repr(s))
        return
    try:
        cls = LAWS.load(cc.law)
    except UnknownName as exc:
        p.add(f"{k}.law", f"a known law ({', '.join(LAWS.names())})", repr(cc.law))
        del exc
        return
    except PluginError as exc:  # registered, but its package does not load
        p.add(f"{k}.law", "a law that loads", str(exc))
        return
    try:
        law = cls(cc.params, cc.period_s)
    except Exception as exc:  # noqa: BLE001 - whatever the law's constructor refuses is a parameter problem
        p.add(f"{k}.params", f"parameters law {cc.law!r} accepts", _reason(exc))
        return
    if roles is None:
        return
    for attr, role, have, key in (("sensor_names", "sensors", roles.sensors, "frames.sensors"),
                                  ("setpoint_names", "setpoints", roles.setpoints, "frames.setpoints")):
        for s in getattr(law, attr):
            if s not in have:
                # a name a parameter gave (pid's positions) is that parameter's problem
                p.add(_binding_key(law, cc, k, role, s) or key,
                      f"a signal {s!r} (law {cc.law!r} of {spec.key} reads it)" if several else
                      f"a signal {s!r} (law {cc.law!r} reads it)", f"signals {have}")
    for s in commands:
        # an external controller commands what the frames carry; the law only names its part
        if s not in law.command_names and cc.launch != "external":
            p.add(frames_key, f"signals law {cc.law!r} writes ({', '.join(law.command_names)})", repr(s))
    for s in law.command_names:
        if s not in commands:
            p.add(frames_key, f"a signal {s!r} (law {cc.law!r} writes it)", f"signals {commands}")


def _binding_key(law, cc, key: str, role: str, signal: str) -> str | None:
    """``<key>.params.<name>`` when the law's parameter ``name`` binds ``role`` and gave it
    ``signal`` (as itself or as ``<name>_ref``); else None."""
    for param in getattr(law, "param_specs", ()):
        if role not in param.binds:
            continue
        names = cc.params.get(param.name, param.default)
        if isinstance(names, (list, tuple)) and any(signal in (n, f"{n}_ref") for n in names):
            return f"{key}.params.{param.name}"
    return None


def _check_fmu(rig: LoadedRig, p: Problems) -> None:
    from hil.errors import FmuBuildError, FmuError
    from hil.fmu.build import fmu_names
    from hil.fmu.info import check_names, describe, load_problems
    from hil.fmu.loader import resolve_fmu

    c = rig.config
    problem = path_problem(rig.base_dir / c.plant.fmu)
    if problem:
        p.add("plant.fmu", "an FMU name or the path of a .fmu file", f"{describe_value(c.plant.fmu)}: {problem}")
        return
    try:
        path = resolve_fmu(c.plant.fmu, base_dir=rig.base_dir, fmi_version=c.plant.fmi_version)
    except FmuBuildError as exc:
        p.add("plant.fmu", "an FMU that builds", str(exc))
        return
    except FmuError:
        p.add("plant.fmu", f"a .fmu path or a built-in FMU ({', '.join(fmu_names())})", repr(c.plant.fmu))
        return
    problem = regular_file_problem(path)
    if problem:
        p.add("plant.fmu", "a .fmu file", f"{path}: {problem}")
        return
    rig.fmu_path = path
    try:
        desc = describe(path)
    except FmuError as exc:
        p.add("plant.fmu", "a loadable FMU", str(exc))
        return
    if c.plant.fmi_version is not None and desc.fmi_major != c.plant.fmi_version:
        p.add("plant.fmi_version", f"{desc.fmi_major} (what {path.name} declares) or no fmi_version",
              f"{c.plant.fmi_version}")
    for message in load_problems(desc, c.plant.interface):
        p.add("plant.fmu", "an FMU hil can run here", message)
    for message in check_names(desc, c.plant.inputs, c.plant.outputs, c.plant.parameters):
        p.add(_fmu_problem_key(message), f"what {path.name} declares", message)
    for message in check_names(desc, [], c.plant.observe):
        p.add("plant.observe", f"what {path.name} declares", message)
    _check_units(rig, desc, path.name, p)


def _check_units(rig: LoadedRig, desc, fmu_file: str, p: Problems) -> None:
    """A DBC signal that carries a plant input/output must not give it another unit than the FMU."""
    from hil.bus.dbc import load_dbc
    from hil.errors import CodecError

    if rig.dbc_path is None or not rig.dbc_path.is_file():
        return
    try:
        db = load_dbc(rig.dbc_path)
    except CodecError:
        return  # reported by the DBC check
    crossing = set(rig.config.plant.inputs) | set(rig.config.plant.outputs)
    for msg in db.messages:
        for sig in msg.signals:
            var = desc.variable(sig.name) if sig.name in crossing else None
            if var is None or not sig.unit or not var.unit or sig.unit == var.unit:
                continue
            p.add("bus.dbc", f"signal {sig.name!r} of {msg.name} in the unit {fmu_file} declares ({var.unit!r})",
                  f"unit {sig.unit!r} in {rig.dbc_path.name}")


def _fmu_problem_key(message: str) -> str:
    """The config key an FMU name problem is about (check_names starts with the role)."""
    import re

    m = re.match(r"(input|output|parameter) '([^']+)'", message)
    if not m:
        return "plant"
    role, name = m.groups()
    return {"input": "plant.inputs", "output": "plant.outputs"}.get(role, f"plant.parameters.{name}")


def _check_drive_table(rig: LoadedRig, p: Problems, plant_files: bool) -> None:
    """The drive's register map / object table, parsed the way the adapter will parse it;
    with ``plant_files`` also the EDS file it names (the controller runtime needs no plant)."""
    from hil.errors import ConfigError
    from hil.plant.drive_config import parse_cia402, parse_modbus

    c = rig.config.plant
    parse = parse_modbus if c.kind == "modbus" else parse_cia402
    try:
        parsed = parse(getattr(c, c.kind), file=str(rig.path), inputs=list(c.inputs), outputs=list(c.outputs))
    except ConfigError as exc:
        for prob in exc.problems:
            p.add(prob.key, prob.expected, prob.got)
        return
    eds = getattr(parsed, "eds", "")
    if eds and plant_files:
        problem = regular_file_problem(rig.base_dir / eds, TEXT_FILE_MAX_BYTES)
        if problem:
            p.add("plant.cia402.eds", "the drive's object dictionary file (.eds)", f"{describe_value(eds)}: {problem}")


def _check_system(rig: LoadedRig, p: Problems) -> None:
    """A system of FMUs: the SSP file or [plant.system], every component and connection (hil.cosim)."""
    from hil.cosim.check import check_system

    p.extend(check_system(rig))
