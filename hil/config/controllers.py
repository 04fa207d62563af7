"""One controller or several: ``[controller]`` or ``[controllers.<name>]``, seen as one list.

``[controller]`` is the single-controller form; its frames are ``[frames] commands`` and
``[frames] status``. ``[controllers.<name>]`` tables name several controllers (one per joint,
or a planner and a drive controller), each its own process or ECU with its own command frames
and its own status frame; the sensor and setpoint frames are the rig's and every controller
reads them. The rig supervises each controller, keeps a watchdog per controller, and in lockstep
waits for the commands of all of them (docs/protocol.md, "Several controllers").

All controllers of a rig run at one period and one counter mode: the rig exchanges frames once
per period and a lockstep step ends when every controller answered it.

:func:`normalize` checks the tables and fills ``config.controller`` with what the controllers
share (period, counter mode, READY timeout, their names), so the code that only needs those
reads one place; :func:`controller_specs` gives the list, and :func:`select` the view of one
controller that its own process (``hil controller run --controller NAME``) works with.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from hil.config.schema import ControllerConfig, RigConfig
from hil.config.strict import Problems

#: a controller's table name becomes part of its frames' names (``JOINT1_COMMAND``): a C identifier
TABLE_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,31}$")
#: status frames a derived layout has IDs for (0x210..0x21F)
MAX_CONTROLLERS = 16


@dataclass(frozen=True)
class ControllerSpec:
    """One controller of a rig: its config, its frames and how messages name it."""

    #: the ``<name>`` of ``[controllers.<name>]``; "" for the single ``[controller]``
    table: str
    config: ControllerConfig
    #: the DBC messages it sends
    command_frames: tuple[str, ...]
    status_frame: str

    @property
    def key(self) -> str:
        """Its config key: ``controller`` or ``controllers.<name>``."""
        return f"controllers.{self.table}" if self.table else "controller"

    @property
    def name(self) -> str:
        """How summary, errors and recording name it: ``name``, else the table name, else the law."""
        return self.config.name or self.table or self.config.display_name

    @property
    def frame_prefix(self) -> str:
        """The derived layout's message name prefix of its frames (``CTRL`` for the single one)."""
        return self.table.upper() if self.table else "CTRL"


def controller_specs(c: RigConfig) -> list[ControllerSpec]:
    """The rig's controllers in config order (one for ``[controller]``)."""
    if not c.controllers:
        return [ControllerSpec("", c.controller, tuple(c.frames.commands), c.frames.status)]
    return [ControllerSpec(table, cc, tuple(cc.command_frames), cc.status_frame)
            for table, cc in c.controllers.items()]


def normalize(c: RigConfig, raw: dict, p: Problems, *, derived: bool) -> None:
    """Check ``[controller]`` / ``[controllers.<name>]`` and, for several, fill ``c.controller``
    with what they share and ``[frames] commands/status`` with their frames. ``derived``: the
    rig derives its layout (the frames are named later, by the layout)."""
    has_single, has_several = "controller" in raw, bool(c.controllers)
    if not has_single and not has_several:
        if "controllers" not in raw:
            p.add("controller", "a [controller] table (or [controllers.<name>] tables for several)",
                  "nothing (the table is missing)")
        else:
            p.add("controllers", "[controllers.<name>] tables, one per controller", "an empty table")
        return
    if has_single and has_several:
        p.add("controllers", "either [controller] (one controller) or [controllers.<name>] (several), not both",
              "both tables")
        c.controllers = {}  # the rest is checked as the one [controller]: no problems that follow from this one
        return
    if has_single:
        for key in ("command_frames", "status_frame"):
            if getattr(c.controller, key):
                p.add(f"controller.{key}", "nothing: [frames] commands and status name the one controller's frames "
                      f"({key} is for [controllers.<name>])", repr(getattr(c.controller, key)))
        return
    _check_several(c, raw, p, derived=derived)


def _check_several(c: RigConfig, raw: dict, p: Problems, *, derived: bool) -> None:
    specs = controller_specs(c)
    if len(specs) > MAX_CONTROLLERS:
        p.add("controllers", f"at most {MAX_CONTROLLERS} controllers", f"{len(specs)} tables")
    first = specs[0]
    for s in specs:
        if not TABLE_RE.match(s.table):
            p.add(s.key, "a controller name of letters, digits and '_' that starts with a letter (at most 32): "
                  "its frames are named after it", repr(s.table))
        if s.config.period_s != first.config.period_s:
            p.add(f"{s.key}.period_s", f"the period of every controller of the rig ({first.key}.period_s = "
                  f"{first.config.period_s:g} s): the rig exchanges frames once per period", f"{s.config.period_s:g} s")
        if s.config.counter != first.config.counter:
            p.add(f"{s.key}.counter", f"the counter mode of every controller ({first.key}.counter = "
                  f"{first.config.counter!r})", repr(s.config.counter))
    frames_raw = raw.get("frames", {})
    for key in ("commands", "status"):
        if isinstance(frames_raw, dict) and key in frames_raw:
            p.add(f"frames.{key}", f"nothing with [controllers.<name>]: each controller names its own "
                  f"({'command_frames' if key == 'commands' else 'status_frame'})", repr(frames_raw[key]))
    names = [s.name for s in specs]
    for j, s in enumerate(specs):
        if s.name in names[:j]:
            p.add(f"{s.key}.name", "a name no other controller has (errors and the summary name controllers by it)",
                  repr(s.name))
    if not derived:
        _check_frames(specs, p)
    c.controller = ControllerConfig(
        law="", period_s=first.config.period_s, counter=first.config.counter,
        launch="external" if all(s.config.launch == "external" for s in specs) else "child",
        ready_timeout_s=max(s.config.ready_timeout_s for s in specs), name=", ".join(names))
    if not derived:
        c.frames.commands = [f for s in specs for f in s.command_frames]
        c.frames.status = first.status_frame


def _check_frames(specs: list[ControllerSpec], p: Problems) -> None:
    """With a DBC file: each controller names its frames, and no frame has two writers."""
    writer: dict[str, str] = {}
    for s in specs:
        if not s.command_frames:
            p.add(f"{s.key}.command_frames", "the DBC messages this controller sends its commands in",
                  "nothing (the key is missing)")
        if not s.status_frame:
            p.add(f"{s.key}.status_frame", "the DBC message this controller sends its status in",
                  "nothing (the key is missing)")
        own = [(f"{s.key}.command_frames", f) for f in s.command_frames]
        own += [(f"{s.key}.status_frame", s.status_frame)] if s.status_frame else []
        for key, frame in own:
            if frame in writer:
                p.add(key, f"frames no other controller sends (two writers on one ID): {frame} is "
                      f"{writer[frame]}'s", repr(frame))
            else:
                writer[frame] = s.key


def select(c: RigConfig, table: str) -> None:
    """Make ``c`` the view of controller ``table`` (its own process): ``[controller]`` is its
    table, ``[frames] commands/status`` its frames. ``KeyError`` if there is no such table;
    a rig with one controller is its own view (``table`` "")."""
    if not table:
        if c.controllers:
            raise KeyError("")
        return
    cc = c.controllers[table]
    if not cc.name:
        cc.name = table
    c.controller = cc
    c.frames.commands = list(cc.command_frames)
    c.frames.status = cc.status_frame
    c.controllers = {}


def describe_controllers(c: RigConfig) -> str:
    """``law pid``, ``external controller ecu`` or ``controllers joint1 (law pid), joint2 (external)``."""
    specs = controller_specs(c)

    def one(s: ControllerSpec) -> str:
        return f"law {s.config.law}" if s.config.launch == "child" else "external"

    if len(specs) == 1:
        s = specs[0]
        return one(s) if s.config.launch == "child" else f"external controller {s.name}"
    return "controllers " + ", ".join(f"{s.name} ({one(s)})" for s in specs)
