"""Reading a rig config: TOML file + ``--set`` overrides -> a checked ``RigConfig``.

``load_rig`` collects *every* problem (syntax, unknown keys, types, then the cross-checks
against the FMU, the DBC file, the law and the trajectories) into one ``ConfigError``
before any process starts.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from hil.config.files import TEXT_FILE_MAX_BYTES, path_problem, regular_file_problem
from hil.config.schema import RigConfig
from hil.config.strict import Problems, load_dataclass
from hil.errors import ConfigError, ConfigProblem

#: deepest nesting of tables and arrays a rig config may have (the schema needs 5)
MAX_NESTING = 32
#: the ``bus.dbc`` value (also the default) that makes the rig derive its frame layout
DERIVED_DBC = "auto"


@dataclasses.dataclass(frozen=True)
class ClockMode:
    """The parsed ``clock.mode``: kind plus the wall-speed factor of ``scaled:F``."""

    kind: str  # "realtime" | "lockstep"
    speed: float = 1.0

    @property
    def paced(self) -> bool:
        return self.kind == "realtime"


def parse_clock_mode(text: str) -> ClockMode | None:
    if text == "realtime":
        return ClockMode("realtime", 1.0)
    if text == "lockstep":
        return ClockMode("lockstep", 1.0)
    if text.startswith("scaled:"):
        try:
            speed = float(text.removeprefix("scaled:"))
        except ValueError:
            return None
        if speed > 0:
            return ClockMode("realtime", speed)
    return None


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b.c=value"`` -> (["a","b","c"], value); the value is read as TOML, else a string."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(ConfigProblem("--set", text, "KEY=VALUE", repr(text)))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = raw
    return key.strip().split("."), value


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Set each ``key=value`` into a copy of the raw TOML data (before schema checks)."""
    data = copy.deepcopy(data)
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(ConfigProblem("--set", ".".join(keys), "a table at " + k, repr(node)))
        node[keys[-1]] = value
    return data


@dataclasses.dataclass
class LoadedRig:
    """A checked rig config plus where it came from."""

    config: RigConfig
    path: Path
    clock: ClockMode
    #: resolved paths (absolute)
    dbc_path: Path | None
    fmu_path: Path | None = None
    #: the DBC text of the derived frame layout (``bus.dbc`` omitted or "auto"); a run writes it
    #: to ``RUN_DIR/rig.dbc`` and sets ``dbc_path`` to that file
    layout_dbc: str | None = None

    @property
    def base_dir(self) -> Path:
        return self.path.parent

    @property
    def derives_layout(self) -> bool:
        """Whether the rig derives its frames (no DBC file named)."""
        return self.config.bus.dbc in ("", DERIVED_DBC)

    def database(self):
        """The rig's DBC as a cantools database: the file it names, else the derived layout."""
        from hil.bus.dbc import load_dbc

        if self.dbc_path is not None:
            return load_dbc(self.dbc_path)
        import cantools.database

        return cantools.database.load_string(self.layout_dbc or "", database_format="dbc", strict=True)

    @property
    def dbc_source(self) -> str:
        """How messages name the rig's DBC."""
        return str(self.dbc_path) if self.dbc_path is not None else "the derived layout (bus.dbc = 'auto')"


def read_toml(path: Path) -> dict:
    """The TOML tables of a rig config file; ``ConfigError`` for anything that is not one
    (missing, a folder or device, too large, not UTF-8, bad syntax, nested too deep)."""
    problem = regular_file_problem(path, TEXT_FILE_MAX_BYTES)
    if problem:
        raise ConfigError(ConfigProblem(str(path), "<file>", "a rig config file (TOML)", problem))
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(ConfigProblem(str(path), "<file>", "a readable rig config file",
                                        f"cannot be read ({exc.strerror})")) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(ConfigProblem(str(path), "<file>", "UTF-8 text",
                                        f"byte 0x{raw[exc.start]:02x} at offset {exc.start}")) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(ConfigProblem(str(path), "<syntax>", "valid TOML", str(exc))) from None
    except RecursionError:
        raise ConfigError(ConfigProblem(str(path), "<syntax>", f"tables and arrays nested at most {MAX_NESTING} deep",
                                        "nesting deeper than the TOML parser follows")) from None
    if not data:
        raise ConfigError(ConfigProblem(str(path), "<file>", "a rig config ([plant], [scenario], [controller], ...)",
                                        "a file without a single key"))
    check_nesting(data, str(path))
    return data


def check_nesting(data: dict, file: str) -> None:
    """``ConfigError`` naming the first key nested deeper than ``MAX_NESTING`` (walked without
    recursion: copying or checking a deeper structure would exhaust Python's stack)."""
    stack: list[tuple[str, Any, int]] = [("", data, 0)]
    while stack:
        key, node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise ConfigError(ConfigProblem(file, key or "<file>",
                                            f"tables and arrays nested at most {MAX_NESTING} deep", "deeper nesting"))
        if isinstance(node, dict):
            stack.extend((f"{key}.{k}" if key else str(k), v, depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((f"{key}[{i}]", v, depth + 1) for i, v in enumerate(node))


def load_rig(
    path: str | Path,
    overrides: list[str] | None = None,
    *,
    check_external: bool = True,
    build_fmu: bool = True,
) -> LoadedRig:
    """Load, override and check a rig config. Raises ``ConfigError`` listing every problem.

    ``check_external`` runs the cross-checks against FMU, DBC, law and trajectories; the
    controller runtime uses ``build_fmu=False`` (it never needs the plant).
    """
    problem = path_problem(path)
    if problem:
        raise ConfigError(ConfigProblem(str(path), "<file>", "a rig config file (TOML)", problem))
    path = Path(path).resolve()
    raw = apply_overrides(read_toml(path), overrides or [])
    check_nesting(raw, str(path))
    problems = Problems(str(path))
    config: RigConfig = load_dataclass(RigConfig, raw, "", problems)
    from hil.config.controllers import normalize as normalize_controllers

    normalize_controllers(config, raw, problems, derived=config.bus.dbc in ("", DERIVED_DBC))
    if config.sensor_model.seed is None:  # the top-level seed drives the sensor model unless it names its own
        config.sensor_model.seed = config.seed
    clock = parse_clock_mode(config.clock.mode)
    if clock is None:
        problems.add("clock.mode", "'realtime', 'lockstep' or 'scaled:F' with F > 0", repr(config.clock.mode))
        clock = ClockMode("lockstep")
    dbc_path = None
    if config.bus.dbc in ("", DERIVED_DBC):
        if "frames" in raw:
            problems.add("frames", "no [frames] table: the derived layout names its frames (bus.dbc = 'auto'); "
                         "name a DBC file in bus.dbc to choose its messages", "a [frames] table")
    else:
        problem = path_problem(path.parent / config.bus.dbc)
        if problem:
            problems.add("bus.dbc", "the path of a DBC file", problem)
        else:
            dbc_path = (path.parent / config.bus.dbc).resolve()
    loaded = LoadedRig(config, path, clock, dbc_path)
    from hil.config.checks import check_rig

    check_rig(loaded, problems, external=check_external, build_fmu=build_fmu)
    if problems:
        raise ConfigError(list(problems))
    return loaded


def to_plain(obj: Any) -> Any:
    """Dataclasses -> plain dicts (for writing the resolved config)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [to_plain(v) for v in obj]
    return obj
