"""Config errors of ``[[faults]]``, found before the run (``hil check``, ``load_rig``).

One problem per mistake, keyed ``faults.<name>.<key>`` (``faults[i].<key>`` while the name
itself is wrong): a kind that does not exist, a target (signal, frame, role, parameter) the rig
does not have, a parameter the kind does not take or needs, a trigger that cannot happen or
does not parse, a plant parameter that is not tunable, and overlapping faults — two faults on
one target whose windows can overlap while one of them replaces the value (``catalogue``).
"""

from __future__ import annotations

import math
import re
from difflib import get_close_matches
from typing import TYPE_CHECKING

from hil.config.controllers import controller_specs
from hil.config.schema import FAULT_KINDS
from hil.config.strict import Problems, describe_value
from hil.rig.faults.catalogue import (
    BABBLE_MAX_HZ,
    BUS_ROLES,
    CATALOGUE,
    MAX_DELAY_PERIODS,
    MAX_DELAY_STEPS,
    given_parameters,
)
from hil.rig.faults.condition import ConditionError, parse_condition
from hil.rig.faults.trigger import FOREVER, Trigger

if TYPE_CHECKING:
    from hil.config.load import LoadedRig

NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")
NAME_RULE = "a name of letters, digits and '_' that starts with a letter (at most 64)"


def condition_columns(rig: LoadedRig, commands: list[str] | None, sensors: list[str] | None) -> list[str]:
    """The trace columns a ``when`` condition can read (``hil.rig.faults.schedule`` binds them)."""
    c = rig.config
    cols = ["step", "t_s"]
    cols += [f"y.{n}" for n in c.plant.outputs]
    cols += [f"u.{n}" for n in c.plant.inputs]
    cols += [f"cmd.{n}" for n in (commands or [])]
    cols += [f"meas.{n}" for n in (sensors or [])]
    for base in c.scenario.reference:
        if base in c.plant.outputs:
            cols += [f"ref.{base}", f"e.{base}"]
    return cols


def _suggest(got: str, valid: list[str]) -> str:
    close = get_close_matches(got, valid, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_faults(rig: LoadedRig, p: Problems, roles=None) -> None:
    """Every problem of ``rig.config.faults``; ``roles`` (``hil.config.checks.FrameRoles``) names
    the DBC's signals by role when the DBC could be read."""
    c = rig.config
    if not c.faults:
        return
    step_s = c.plant.step_s if c.plant.step_s > 0 else 1e-3
    n_steps = max(1, round(c.scenario.duration_s / step_s)) if c.scenario.duration_s > 0 else 1
    period_steps = max(1, round(c.controller.period_s / step_s)) if c.controller.period_s > 0 else 1
    sensors = list(roles.sensors) if roles is not None else None
    commands = list(roles.commands) if roles is not None else None
    columns = condition_columns(rig, commands, sensors)
    frames = {name: role for role in ("sensors", "setpoints", "commands") for name in getattr(c.frames, role)}
    frames[c.frames.status] = "status"
    seen: dict[str, int] = {}
    windows = []
    for i, f in enumerate(c.faults):
        key = f"faults.{f.name}" if NAME_RE.match(f.name or "") and f.name not in seen else f"faults[{i}]"
        if not NAME_RE.match(f.name or ""):
            p.add(f"{key}.name", NAME_RULE, describe_value(f.name))
        elif f.name in seen:
            p.add(f"{key}.name", f"a name no other fault has (faults[{seen[f.name]}] is {f.name!r})",
                  describe_value(f.name))
        else:
            seen[f.name] = i
        spec = CATALOGUE.get(f.kind)
        if spec is None:
            family = str(f.kind).split(".", 1)[0]
            same = [k for k in FAULT_KINDS if k.startswith(family + ".")]
            families = sorted({k.split(".", 1)[0] for k in FAULT_KINDS})
            valid = (f"a {family} fault kind ({', '.join(same)})" if same else
                     f"a fault kind <family>.<kind> (families: {', '.join(families)}; README \"Fault injection\")")
            p.add(f"{key}.kind", valid, describe_value(f.kind) + _suggest(f.kind, list(FAULT_KINDS)))
            continue
        target = _check_target(rig, p, key, f, spec, sensors, commands, frames)
        _check_parameters(p, key, f, spec)
        trigger = _check_trigger(p, key, f, columns, step_s, n_steps)
        _check_family(rig, p, key, f, spec, period_steps)
        if target is not None and trigger is not None:
            windows.append((i, key, f, spec, target, trigger))
    _check_overlaps(p, windows)


def _check_target(rig, p, key, f, spec, sensors, commands, frames) -> frozenset | None:
    """The target's identity (for the overlap check), or None after a problem."""
    c = rig.config
    given = [k for k in ("signal", "frame", "role", "parameter") if getattr(f, k)]
    if f.frame_id is not None:
        given.append("frame_id")
    allowed = {"signal": ("signal",), "frame": ("frame", "role"), "babble": ("frame_id", "frame"),
               "parameter": ("parameter",), "": ()}[spec.target]
    extra = [k for k in given if k not in allowed]
    for k in extra:
        p.add(f"{key}.{k}", f"no {k} (a {f.kind} fault takes {' or '.join(allowed) or 'no target key'})",
              describe_value(getattr(f, k)))
    if extra:
        return None
    if spec.target == "signal":
        if spec.family == "sensor":
            valid = sensors if sensors is not None else list(c.plant.outputs)
            what = "a sensor signal (a plant output the sensor frames carry"
        else:
            valid = [n for n in (commands if commands is not None else c.plant.inputs) if n in c.plant.inputs]
            what = "a commanded plant input ("
        if not f.signal:
            p.add(f"{key}.signal", f"{what}: {', '.join(valid)})", "nothing (the key is missing)")
            return None
        if f.signal not in valid:
            p.add(f"{key}.signal", f"{what}: {', '.join(valid)})", describe_value(f.signal) + _suggest(f.signal, valid))
            return None
        if spec.kind == "sensor.dropout":  # acts on the frame that carries the signal
            return frozenset({("signal", f.signal)})
        return frozenset({(spec.family, f.signal)})
    if spec.target == "frame":
        if f.frame and f.role:
            p.add(f"{key}.role", "either frame or role, not both", describe_value(f.role))
            return None
        if f.role:
            if f.role not in BUS_ROLES:
                p.add(f"{key}.role", f"a role ({', '.join(BUS_ROLES)})", describe_value(f.role) +
                      _suggest(f.role, list(BUS_ROLES)))
                return None
            return frozenset(("frame", n) for n, r in frames.items() if r == f.role)
        if not f.frame:
            p.add(f"{key}.frame", f"one of the rig's frames ({', '.join(frames)}) or a role (role = ...)",
                  "nothing (the key is missing)")
            return None
        if f.frame not in frames:
            p.add(f"{key}.frame", f"one of the rig's frames ({', '.join(frames)})",
                  describe_value(f.frame) + _suggest(f.frame, list(frames)))
            return None
        return frozenset({("frame", f.frame)})
    if spec.target == "babble":
        if f.frame and f.frame_id is not None:
            p.add(f"{key}.frame_id", "either frame or frame_id, not both", describe_value(f.frame_id))
        elif f.frame and f.frame not in frames:
            p.add(f"{key}.frame", f"one of the rig's frames ({', '.join(frames)})",
                  describe_value(f.frame) + _suggest(f.frame, list(frames)))
        elif f.frame_id is not None and not 0 <= f.frame_id <= 0x7FF:
            p.add(f"{key}.frame_id", "an 11-bit CAN ID (0 .. 0x7FF)", describe_value(f.frame_id))
        return frozenset()  # another node: it overlaps nothing of the rig's
    if spec.target == "parameter":
        return _check_parameter_target(rig, p, key, f)
    if spec.kind == "bus.bus_off":
        return frozenset(("frame", n) for n in frames)
    return frozenset({(spec.family,)})


def _check_parameter_target(rig, p, key, f) -> frozenset | None:
    c = rig.config
    if c.plant.kind != "fmu":
        p.add(f"{key}.kind", "a plant.parameter fault on an FMU plant (plant.kind = 'fmu')", repr(c.plant.kind))
        return None
    if not f.parameter:
        p.add(f"{key}.parameter", "a tunable parameter of the FMU", "nothing (the key is missing)")
        return None
    if rig.fmu_path is None:
        return frozenset({("parameter", f.parameter)})  # the FMU was not checked (or failed its own check)
    from hil.errors import FmuError
    from hil.fmu.info import describe

    try:
        desc = describe(rig.fmu_path)
    except FmuError:
        return None  # reported by the FMU check
    var = desc.variable(f.parameter)
    tunable = [v.name for v in desc.variables if v.causality == "parameter" and v.variability == "tunable"]
    file = rig.fmu_path.name
    if var is None:
        p.add(f"{key}.parameter", f"a tunable parameter of {file} ({', '.join(tunable) or 'it has none'})",
              describe_value(f.parameter) + _suggest(f.parameter, tunable))
        return None
    if var.causality != "parameter" or var.variability != "tunable":
        p.add(f"{key}.parameter", f"a tunable parameter of {file} ({', '.join(tunable) or 'it has none'}): only "
              "those can change mid-run", f"{f.parameter!r}, a {var.variability} {var.causality}")
        return None
    if var.type not in ("Real", "Float64", "Float32"):
        p.add(f"{key}.parameter", "a Real parameter", f"{f.parameter!r} of type {var.type}")
        return None
    return frozenset({("parameter", f.parameter)})


def _check_parameters(p, key, f, spec) -> None:
    takes = spec.takes()
    for k in given_parameters(f):
        if k not in takes:
            p.add(f"{key}.{k}", f"no {k} (a {f.kind} fault takes {', '.join(takes) or 'no parameters'})",
                  describe_value(getattr(f, k)))
    for k in spec.required:
        if getattr(f, k) is None:
            p.add(f"{key}.{k}", f"a value (a {f.kind} fault needs {', '.join(spec.required)})",
                  "nothing (the key is missing)")

    def bad(k: str, expected: str) -> None:
        p.add(f"{key}.{k}", expected, describe_value(getattr(f, k)))

    if f.probability is not None and not 0.0 <= f.probability <= 1.0:
        bad("probability", "a probability from 0 to 1")
    if f.std is not None and f.std < 0:
        bad("std", "a standard deviation >= 0")
    if f.quantum is not None and not f.quantum > 0:
        bad("quantum", "a quantum > 0")
    if f.band is not None and f.band < 0:
        bad("band", "a band >= 0")
    if f.min is not None and f.max is not None and not f.min < f.max:
        p.add(f"{key}.max", "min < max", f"min = {f.min}, max = {f.max}")
    if f.steps is not None and not 1 <= f.steps <= MAX_DELAY_STEPS:
        bad("steps", f"a number of plant steps from 1 to {MAX_DELAY_STEPS}")
    if f.periods is not None and not 1 <= f.periods <= MAX_DELAY_PERIODS:
        bad("periods", f"a number of controller periods from 1 to {MAX_DELAY_PERIODS}")
    if f.every is not None and f.every < 1:
        bad("every", "an integer >= 1 (drop every n-th frame)")
    if f.every is not None and f.probability is not None:
        bad("probability", "either every or probability, not both")
    if f.bits is not None and not 1 <= f.bits <= 64:
        bad("bits", "a number of bits from 1 to 64")
    if f.rate_hz is not None and not 0 < f.rate_hz <= BABBLE_MAX_HZ:
        bad("rate_hz", f"a rate from above 0 to {BABBLE_MAX_HZ:g} frames/s (a bounded flood)")


def _check_trigger(p, key, f, columns, step_s: float, n_steps: int) -> Trigger | None:
    ok = True

    def bad(k: str, expected: str, got=None) -> None:
        nonlocal ok
        ok = False
        p.add(f"{key}.{k}", expected, got if isinstance(got, str) else describe_value(getattr(f, k)))

    for a, b in (("start_s", "start_step"), ("duration_s", "duration_steps")):
        if getattr(f, a) is not None and getattr(f, b) is not None:
            bad(b, f"either {a} or {b}, not both")
    if f.trigger == "manual":
        for k in ("start_s", "start_step", "duration_s", "duration_steps", "period_s", "duty"):
            if getattr(f, k) is not None:
                bad(k, f"no {k} (trigger = 'manual': the fault is switched by hand only)")
        if f.when:
            bad("when", "no when (trigger = 'manual': the fault is switched by hand only)")
    run_s = n_steps * step_s
    for k in ("start_s", "start_step"):
        v = getattr(f, k)
        if v is not None:
            steps = v if k == "start_step" else round(v / step_s)
            if not 0 <= steps < n_steps:
                bad(k, f"a start within the run (0 .. {run_s:g} s, steps 0 .. {n_steps - 1})")
    for k in ("duration_s", "duration_steps"):
        v = getattr(f, k)
        if v is not None and not (v > 0 and (k == "duration_steps" or round(v / step_s) >= 1)):
            bad(k, f"a duration of at least one plant step ({step_s:g} s)")
    if (f.period_s is None) != (f.duty is None):
        bad("duty" if f.duty is None else "period_s", "period_s and duty together (intermittent)", "only one of them")
    if f.period_s is not None and round(f.period_s / step_s) < 1:
        bad("period_s", f"a period of at least one plant step ({step_s:g} s)")
    if f.duty is not None and not 0 < f.duty <= 1:
        bad("duty", "a fraction in (0, 1]")
    if f.when:
        try:
            parse_condition(f.when, columns)
        except ConditionError as exc:
            bad("when", "a condition like \"y.theta1 > 0.5 and t_s < 3\" on columns "
                f"({', '.join(columns[:12])}{', ...' if len(columns) > 12 else ''})", f"{f.when!r}: {exc}")
    if not ok:
        return None
    return Trigger(f, step_s, condition=(lambda i: True) if f.when else None)


def _check_controller_fault(rig, p, key, f) -> None:
    """A controller fault acts on a controller process hil starts: the one, or the one of
    several it names (``controller``, default the first started)."""
    c = rig.config
    specs = controller_specs(c)
    if f.controller and not c.controllers:
        p.add(f"{key}.controller", "no controller name: the rig has one [controller]", describe_value(f.controller))
        return
    named = [s for s in specs if s.table == f.controller] if f.controller else \
        [s for s in specs if s.config.launch == "child"][:1]
    if f.controller and not named:
        p.add(f"{key}.controller", f"one of the rig's controllers ({', '.join(s.table for s in specs)})",
              describe_value(f.controller) + _suggest(f.controller, [s.table for s in specs]))
        return
    launch = named[0].config.launch if named else "external"
    if launch != "child":
        k = named[0].key if named else "controller"
        p.add(f"{key}.kind", f"a controller fault on a controller hil starts ({k}.launch = 'child')",
              f"{f.kind!r} with {k}.launch = {launch!r}")
    elif f.kind == "controller.pause" and len(specs) > 1 and not rig.clock.paced:
        p.add(f"{key}.kind", "controller.pause with one controller in lockstep, or any number in realtime "
              "(a lockstep rig cannot tell which of several paused controllers' answers to wait for)",
              f"{f.kind!r} with {len(specs)} controllers in lockstep")


def _check_family(rig, p, key, f, spec, period_steps: int) -> None:
    c = rig.config
    if spec.family == "controller":
        _check_controller_fault(rig, p, key, f)
    elif f.controller:
        p.add(f"{key}.controller", f"no controller (a {f.kind} fault acts on no controller process)",
              describe_value(f.controller))
    if spec.kind == "plant.link_outage" and c.plant.kind not in ("modbus", "cia402"):
        p.add(f"{key}.kind", "plant.link_outage on a drive plant (plant.kind = 'modbus' or 'cia402')",
              f"plant.kind = {c.plant.kind!r}")
    if spec.kind == "bus.babble" and (f.rate_hz is None or 0 < f.rate_hz <= BABBLE_MAX_HZ):
        rate = f.rate_hz if f.rate_hz is not None else spec.optional["rate_hz"]
        from hil.rig.faults.catalogue import BABBLE_MAX_PER_PERIOD

        per_period = rate * period_steps * (c.plant.step_s or 0.0)
        if math.isfinite(per_period) and per_period > BABBLE_MAX_PER_PERIOD:
            p.add(f"{key}.rate_hz", f"at most {BABBLE_MAX_PER_PERIOD} frames per controller period "
                  f"({BABBLE_MAX_PER_PERIOD / (period_steps * c.plant.step_s):g} frames/s here)",
                  describe_value(f.rate_hz if f.rate_hz is not None else rate))


def _check_overlaps(p, windows) -> None:
    for a in range(len(windows)):
        ia, key_a, fa, sa, ta, tra = windows[a]
        for b in range(a + 1, len(windows)):
            ib, key_b, fb, sb, tb, trb = windows[b]
            if not (sa.replacing or sb.replacing) or not (ta & tb):
                continue
            (s1, e1), (s2, e2) = tra.window(), trb.window()
            if s1 < e2 and s2 < e1:
                shared = ", ".join(sorted("/".join(map(str, t[1:])) or t[0] for t in ta & tb))
                until = lambda e: "the end" if e >= FOREVER else f"step {e}"  # noqa: E731
                p.add(f"{key_b}.kind", f"no second fault on {shared} while {fa.name!r} ({fa.kind}, steps {s1} .. "
                      f"{until(e1)}) can be on: {'it replaces' if sa.replacing else f'{fb.kind} replaces'} the "
                      "value, so the two cannot both act (give them windows that do not overlap)",
                      f"{fb.kind!r} on steps {s2} .. {until(e2)}")
