"""The frame layout a rig derives when ``bus.dbc`` is omitted or ``"auto"``: which signals cross
in which role, with their types and units, handed to :mod:`hil.bus.layout`.

- sensors: ``plant.outputs`` in their order (``plant.observe`` is traced, never sent);
- setpoints: what the law reads (``law.setpoint_names``; an external controller without a law:
  ``controller.setpoints``), then ``<x>_ref`` of every other ``scenario.reference.<x>``;
- commands: ``controller.commands`` if given, else what the law writes (``law.command_names``);
  for ``launch = "external"`` every plant input the scenario does not drive (the external
  controller commands them all); several controllers: each one's, in its own frames;
- the status and start frames as docs/protocol.md says.

Types and units come from the plant: an FMU's model description through
:func:`hil.fmu.exchange.signal_info` (the same ``SignalInfo`` ``FmuPlant.signal_info`` gives the
trace); a drive's signals are float32 without unit. A setpoint's unit is its base's, per time
derivative (``theta1_ref_d``: rad/s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from hil.bus.layout import LayoutSignal, RigLayout, build_database, dbc_text, layout_frames, signal_of
from hil.errors import CodecError
from hil.plant.base import SignalInfo
from hil.scenario.reference import derivative_unit, parse_reference_name

if TYPE_CHECKING:
    from hil.config.load import LoadedRig

_ORDER_TEXT = {0: "", 1: "first derivative of ", 2: "second derivative of ", 3: "third derivative of ",
               4: "fourth derivative of "}


def setpoint_signals(names: Sequence[str], unit_of: Callable[[str], str]) -> list[LayoutSignal]:
    """float32 setpoint signals named ``<x>_ref[_d|_dd|_d3|_d4][_next]``, in the unit of ``x``
    (``unit_of``) per derivative; a name outside that convention gets no unit."""
    out = []
    for name in names:
        ref = parse_reference_name(name)
        if ref is None:
            out.append(LayoutSignal(name))
            continue
        ahead = ", one controller period ahead" if ref.ahead_periods else ""
        out.append(LayoutSignal(name, unit=derivative_unit(unit_of(ref.base), ref.order),
                                comment=f"{_ORDER_TEXT.get(ref.order, '')}the reference of {ref.base}{ahead}"))
    return out


def plant_signals(rig: LoadedRig) -> dict[str, SignalInfo]:
    """The ``SignalInfo`` of every configured plant input, output and observed output, read
    without loading the plant. ``CodecError`` names the FMU and a variable that cannot cross."""
    c = rig.config.plant
    roles = [("input", n) for n in c.inputs] + [("output", n) for n in [*c.outputs, *c.observe]]
    if c.kind != "fmu":
        return {n: SignalInfo(n, role) for role, n in roles}
    from hil.fmu.exchange import signal_info
    from hil.fmu.info import crossing_problem, describe
    from hil.fmu.loader import resolve_fmu

    path = rig.fmu_path or resolve_fmu(c.fmu, base_dir=rig.base_dir, fmi_version=c.fmi_version)
    desc = describe(path)
    file = Path(path).name
    out: dict[str, SignalInfo] = {}
    for role, name in roles:
        var = desc.variable(name)
        if var is None:
            raise CodecError(f"{role} {name!r} is not a variable of {file}")
        problem = crossing_problem(var, file, role)
        if problem:
            raise CodecError(problem)
        out[name] = signal_info(var, role, desc.fmi_major)
    return out


def derive_layout(rig: LoadedRig, law=None) -> RigLayout:
    """The derived frame layout of ``rig`` (see the module docstring); ``law`` is the configured
    law object if the caller has one (one controller). ``CodecError`` says why it cannot be
    derived. Several controllers (``[controllers.<name>]``) each get their own command and
    status frames; the setpoints are what any of their laws reads."""
    from hil.config.controllers import controller_specs

    c = rig.config
    specs = controller_specs(c)
    laws = [law if len(specs) == 1 and law is not None else _law_of(s.config) for s in specs]
    infos = plant_signals(rig)
    sensors = [signal_of(infos[n]) for n in c.plant.outputs]
    refs: list[str] = []
    for spec, spec_law in zip(specs, laws, strict=True):
        refs += [r for r in (spec_law.setpoint_names if spec_law is not None else spec.config.setpoints)
                 if r not in refs]
    refs += [f"{base}_ref" for base in c.scenario.reference if f"{base}_ref" not in refs]
    setpoints = setpoint_signals(refs, lambda base: (infos[base].unit or "") if base in infos else "")
    several = len(specs) > 1
    commands = {spec.frame_prefix: _command_signals(rig, spec, spec_law, infos, several=several)
                for spec, spec_law in zip(specs, laws, strict=True)}
    writer: dict[str, str] = {}
    for spec in specs:
        for sig in commands[spec.frame_prefix]:
            if sig.name in writer:
                raise CodecError(f"{writer[sig.name]} and {spec.key} both command {sig.name!r}: one plant input "
                                 "has one controller (two writers would fight over it)")
            writer[sig.name] = spec.key
    period_ms = c.controller.period_s * 1e3
    cycle_ms = round(period_ms) if abs(period_ms - round(period_ms)) < 1e-9 and 1 <= period_ms <= 65535 else None
    frames, roles = layout_frames(sensors, setpoints, commands if several else commands["CTRL"],
                                  fd=c.bus.fd, mac=c.bus.e2e == "mac", cycle_time_ms=cycle_ms)
    source = Path(str(rig.fmu_path or c.plant.fmu)).name if c.plant.kind == "fmu" else f"the {c.plant.kind} drive"
    cc = c.controller
    if several:
        who = f"controllers {', '.join(s.name for s in specs)}"
    else:
        who = f"law {cc.law}" if cc.law else f"external controller {cc.display_name}"
    comment = f"hil rig frames of {c.name or rig.path.stem}, derived from {source} and {who}"
    return RigLayout(tuple(frames), roles, dbc_text(build_database(frames, bus_comment=comment)))


def _law_of(cc):
    """The law object of a controller config (None: an external controller without a law)."""
    if not cc.law:
        return None
    from hil.controllers.registry import LAWS

    return LAWS.load(cc.law)(cc.params, cc.period_s)


def _command_signals(rig: LoadedRig, spec, law, infos: dict[str, SignalInfo], *, several: bool) -> list[LayoutSignal]:
    """What one controller commands: ``commands`` if given, else its law's. The rig's one
    external controller commands every plant input the scenario does not drive; one of several
    commands its law's (or, without a law, must say which)."""
    c, cc = rig.config, spec.config
    if cc.commands:
        names = list(cc.commands)
    elif law is not None and (cc.launch == "child" or several):
        names = list(law.command_names)
    elif several:
        raise CodecError(f"controller {spec.name!r}: an external controller without a law names the plant inputs "
                         f"it commands ({spec.key}.commands)")
    else:
        names = [n for n in c.plant.inputs if n not in c.scenario.disturbance]
    out = []
    for name in names:
        info = infos.get(name)
        if info is None or info.role != "input":
            raise CodecError(f"controller {spec.name!r} writes {name!r}, which is not a plant input "
                             f"(plant.inputs: {', '.join(c.plant.inputs)})")
        out.append(signal_of(info))
    return out
