"""The rig's frame layout, derived from the signals that cross, and written as a DBC by cantools.

One generator for every rig DBC: the layout a rig derives when ``bus.dbc`` is omitted or
``"auto"`` (:mod:`hil.config.derive` picks the signals), ``hil dbc RIG.toml --out FILE``, and
the shipped DBCs in ``rig_config/dbc/`` (``tools/make_dbcs.py``). The rules are documented in
docs/protocol.md, "Derived layout":

- roles and IDs: ``RIG_START`` 0x0F0, ``RIG_STOP`` 0x0F1; sensor frames 0x100 + 2 i and setpoint frames 0x101 + 2 i
  (i < 32, so the first two are the shipped 0x100 and 0x101); command frames 0x200 + i (i < 16);
  ``CTRL_STATUS`` 0x210. A role that needs several frames continues ``RIG_SENSORS``,
  ``RIG_SENSORS_2``, ``RIG_SENSORS_3``, ...
- several controllers (``[controllers.<name>]``): controller j sends ``<NAME>_COMMAND[_n]`` (the
  command IDs from 0x200 on, controller by controller) and ``<NAME>_STATUS`` at 0x210 + j;
- every frame starts with ``seq`` (uint16) and ``crc`` (uint16); the payload follows from byte 4
  in the signals' order, each signal byte-aligned and little endian;
- types (:func:`signal_of`): a Real is an IEEE float32; an Integer or Enumeration the smallest
  of int8/uint8/int16/uint16/int32/uint32/int64/uint64 that holds its range (the declared one,
  narrowed by the FMI type's), with that range as the DBC ``[min|max]`` and an Enumeration's
  items as a value table; a Boolean an uint8 in [0|1] (a byte, not a bit: the codec's fast path
  packs whole bytes);
- a frame is filled in order until the next signal does not fit: 8 bytes on a classical bus,
  64 on CAN FD, 48 with ``bus.e2e = "mac"`` (its 10-byte trailer must fit the 64); its DBC length
  is the smallest length that holds it (classical: 8; CAN FD: a valid FD length);
- each message states its E2E Data ID (``HilDataID``, the name's CRC-16 as docs/protocol.md
  says) and its frame format (``VFrameFormat``); units and descriptions go into the signals.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import cantools.database
from cantools.database.can import Bus, Database, Message, Node, Signal
from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition
from cantools.database.can.formats.dbc.dbc_specifics import DbcSpecifics
from cantools.database.conversion import BaseConversion

from hil.bus.dbc import CRC_SIGNAL, DATA_ID_ATTRIBUTE, HEADER_BYTES, SEQ_SIGNAL
from hil.bus.e2e import MAC_TRAILER, default_data_id
from hil.bus.load import FD_LENGTHS
from hil.errors import CodecError
from hil.plant.base import SignalInfo

__all__ = [
    "COMMANDS_BASE", "END_REASONS", "MAX_FRAMES", "SENSORS_BASE", "SETPOINTS_BASE", "START_ID", "STATUS_ID",
    "STOP_ID",
    "LayoutFrame", "LayoutSignal", "RigLayout", "build_database", "dbc_text", "layout_frames", "signal_of",
    "write_dbc",
]

#: the documented IDs (11-bit) of the roles; docs/protocol.md, "Derived layout"
START_ID = 0x0F0
STOP_ID = 0x0F1
SENSORS_BASE, SETPOINTS_BASE, ID_STRIDE = 0x100, 0x101, 2  # interleaved: 0x100 sensors, 0x101 setpoints, ...
COMMANDS_BASE = 0x200
STATUS_ID = 0x210
#: frames a role may take (sensors 0x100..0x13E, setpoints 0x101..0x13F, commands 0x200..0x20F)
MAX_FRAMES = {"sensors": 32, "setpoints": 32, "commands": 16}
#: the message names of the roles; further frames of a role get "_2", "_3", ...
ROLE_NAMES = {"start": "RIG_START", "stop": "RIG_STOP", "sensors": "RIG_SENSORS", "setpoints": "RIG_SETPOINTS",
              "commands": "CTRL_COMMAND", "status": "CTRL_STATUS"}
RIG_NODE, CONTROLLER_NODE = "RIG", "CTRL"
#: what the controller runtime puts into its status frame (hil.controllers.runtime)
STATUS_SIGNALS = (("state", "", "1 ready, 2 running, 3 stopping"),
                  ("updates", "", "law updates done"),
                  ("compute_us", "us", "compute time of the newest update"))
#: the protocol version signal of the status frame (uint8; hil.bus.frameset.PROTOCOL_VERSION)
PROTOCOL_SIGNAL = "protocol"
#: the end-of-run frame's ``reason``: how the run ended (the summary's exit reasons, in this order)
END_REASONS = ("completed", "watchdog", "controller_failed", "overrun", "interrupted", "error",
               "write_failed", "plant_crashed", "plant_hung", "plant_terminated")
_COMMENTS = {
    "start": "start of a run: the session value every other frame's CRC includes",
    "stop": "end of the run (sent 3 times): the controller exits or re-arms for the next start frame",
    "sensors": "plant outputs at t_k",
    "setpoints": "reference at t_k (and t_k+T for *_next)",
    "commands": "command for [t_k, t_k+T), counter k",
    "status": "controller state (1 ready, 2 running, 3 stopping), heartbeat",
}
_SEQ_COMMENT = "E2E counter (low 16 bits); see docs/protocol.md"
_CRC_COMMENT = "CRC-16/CCITT-FALSE over ID word, HilDataID, session and every other byte; see docs/protocol.md"
#: the integer widths a signal can take, smallest first: (bits, signed)
_INT_WIDTHS = ((8, False), (8, True), (16, False), (16, True), (32, False), (32, True), (64, False), (64, True))
_VFRAME_CHOICES = ["StandardCAN", "ExtendedCAN", "reserved", "J1939PG", *["reserved"] * 10,
                   "StandardCAN_FD", "ExtendedCAN_FD"]


@dataclass(frozen=True)
class LayoutSignal:
    """One payload signal: ``kind`` "float" (IEEE, 32 or 64 bits), "int" (signed) or "uint";
    ``minimum``/``maximum`` the DBC range (None: none given); ``choices`` a value table."""

    name: str
    kind: str = "float"
    bits: int = 32
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    comment: str = ""
    choices: tuple[tuple[int, str], ...] = ()

    @property
    def n_bytes(self) -> int:
        return self.bits // 8


@dataclass(frozen=True)
class LayoutFrame:
    """One rig↔controller message: the E2E header, then ``signals`` from byte 4 in order.

    ``length`` defaults to the smallest that holds the signals (classical: 8, CAN FD: a valid FD
    length). ``data_id`` defaults to the one derived from the name (docs/protocol.md, "Data ID").
    """

    name: str
    frame_id: int
    sender: str
    receivers: Sequence[str]
    signals: Sequence[LayoutSignal]
    fd: bool = True
    extended: bool = False
    length: int | None = None
    cycle_time_ms: int | None = None
    comment: str | None = field(default=None, compare=False)
    data_id: int | None = None

    def payload_bytes(self) -> int:
        return sum(s.n_bytes for s in self.signals)

    def resolved_data_id(self) -> int:
        return default_data_id(self.name) if self.data_id is None else self.data_id

    def data_length(self) -> int:
        """The DBC length in bytes (validated against the frame format)."""
        need = HEADER_BYTES + self.payload_bytes()
        what = f"frame {self.name}: {len(self.signals)} signals ({self.payload_bytes()} bytes) need {need} bytes"
        if self.length is not None:
            if self.length not in (FD_LENGTHS if self.fd else range(9)):
                raise CodecError(f"frame {self.name}: length {self.length} is not a valid "
                                 f"{'CAN FD' if self.fd else 'classical CAN'} length")
            if self.length < need:
                raise CodecError(f"{what}, length is {self.length}")
            return self.length
        limit = 64 if self.fd else 8
        if need > limit:
            raise CodecError(f"{what}, a {'CAN FD' if self.fd else 'classical'} frame carries {limit}")
        if not self.fd or need <= 8:
            return 8
        return next(n for n in FD_LENGTHS if n >= need)


@dataclass(frozen=True)
class RigLayout:
    """A derived layout: its frames, the message names per role (what ``[frames]`` would say)
    and the DBC text cantools wrote for them."""

    frames: tuple[LayoutFrame, ...]
    roles: dict[str, list[str]]
    dbc: str

    def database(self) -> Database:
        return cantools.database.load_string(self.dbc, database_format="dbc", strict=True)


# --------------------------------------------------------------------------- types


def signal_of(info: SignalInfo, comment: str | None = None) -> LayoutSignal:
    """The wire type of a plant signal (see the module docstring): float32 for a Real, the
    smallest integer that holds an Integer/Enumeration's range, uint8 for a Boolean."""
    unit = info.unit or ""
    text = info.description or "" if comment is None else comment
    if info.kind == "real":
        if info.min is not None or info.max is not None:  # informative: the rig's [limits] clamp, not the codec
            lo = "" if info.min is None else f"{info.min:g}"
            hi = "" if info.max is None else f"{info.max:g}"
            text = f"{text}; declared range {lo}..{hi}".lstrip("; ")
        return LayoutSignal(info.name, "float", 32, unit, None, None, text)
    if info.kind == "boolean":
        return LayoutSignal(info.name, "uint", 8, unit, 0, 1, text)
    if info.kind != "integer":
        raise CodecError(f"signal {info.name!r}: kind {info.kind!r} cannot cross the rig")
    if info.min is None or info.max is None:
        raise CodecError(f"signal {info.name!r}: an integer signal needs a range (its FMI type gives one)")
    lo, hi = int(info.min), int(info.max)
    for bits, signed in _INT_WIDTHS:
        low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
        if low <= lo and hi <= high:
            choices = tuple((int(v), str(n)) for n, v in info.items)
            return LayoutSignal(info.name, "int" if signed else "uint", bits, unit, lo, hi, text, choices)
    raise CodecError(f"signal {info.name!r}: range {lo}..{hi} does not fit a 64-bit integer")


# --------------------------------------------------------------------------- frames


def _capacity(fd: bool, mac: bool) -> int:
    """Payload bytes one frame carries after the 4-byte E2E header."""
    if not fd:
        if mac:
            raise CodecError(f"bus.e2e = 'mac' needs CAN FD: a classical frame has no room for the "
                             f"{MAC_TRAILER}-byte MAC trailer")
        return 8 - HEADER_BYTES
    longest = max(n for n in FD_LENGTHS if n + (MAC_TRAILER if mac else 0) <= 64)
    return longest - HEADER_BYTES


def _split(role: str, signals: Sequence[LayoutSignal], capacity: int) -> list[list[LayoutSignal]]:
    groups: list[list[LayoutSignal]] = [[]]
    used = 0
    for s in signals:
        if s.n_bytes > capacity:
            raise CodecError(f"{role} signal {s.name!r}: {s.n_bytes} bytes do not fit a frame "
                             f"({capacity} payload bytes)")
        if used + s.n_bytes > capacity:
            groups.append([])
            used = 0
        groups[-1].append(s)
        used += s.n_bytes
    return groups


def _role_frames(role: str, signals: Sequence[LayoutSignal], *, fd: bool, mac: bool, base: int, stride: int,
                 sender: str, receiver: str, cycle_time_ms: int | None, name: str | None = None,
                 first: int = 0) -> list[LayoutFrame]:
    """The frames of one role (or one controller's commands: ``name``, from ID slot ``first``)."""
    groups = _split(role, signals, _capacity(fd, mac)) if signals else []
    if first + len(groups) > MAX_FRAMES[role]:
        hint = "" if fd else " (a classical frame carries 4 payload bytes: set bus.fd = true)"
        raise CodecError(f"the {role} need {first + len(groups)} frames, the derived layout has IDs for "
                         f"{MAX_FRAMES[role]}{hint}")
    name = name or ROLE_NAMES[role]
    return [LayoutFrame(name if i == 0 else f"{name}_{i + 1}", base + stride * (first + i), sender, [receiver],
                        group, fd=fd, cycle_time_ms=cycle_time_ms, comment=_COMMENTS[role])
            for i, group in enumerate(groups)]


def layout_frames(sensors: Sequence[LayoutSignal], setpoints: Sequence[LayoutSignal],
                  commands: Sequence[LayoutSignal] | Mapping[str, Sequence[LayoutSignal]], *, fd: bool = True,
                  mac: bool = False,
                  cycle_time_ms: int | None = None) -> tuple[list[LayoutFrame], dict[str, list[str]]]:
    """The frames of a rig with these signals per role, and the message names per role
    (``start``, ``stop``, ``sensors``, ``setpoints``, ``commands``, ``status``).

    ``commands`` as a mapping: several controllers, by frame name prefix (``JOINT1``), each with
    its command frames ``<PREFIX>_COMMAND[_n]`` (IDs from 0x200 on, in order) and its status frame
    ``<PREFIX>_STATUS`` (0x210 + its position); the roles then also hold ``commands:<PREFIX>`` and
    ``status:<PREFIX>``, and ``status`` lists every status frame."""
    several = isinstance(commands, Mapping)
    by_prefix = {p: list(sig) for p, sig in commands.items()} if several else {"CTRL": list(commands)}
    if not sensors:
        raise CodecError("the derived layout needs at least one sensors signal")
    for prefix, signals in by_prefix.items():
        if not signals:
            raise CodecError("the derived layout needs at least one commands signal"
                             + (f" for controller {prefix}" if several else ""))
    if len(by_prefix) > MAX_FRAMES["commands"]:
        raise CodecError(f"{len(by_prefix)} controllers: the derived layout has status frame IDs for "
                         f"{MAX_FRAMES['commands']}")
    names: set[str] = {SEQ_SIGNAL, CRC_SIGNAL}
    all_commands = [s for signals in by_prefix.values() for s in signals]
    for role, signals in (("sensors", sensors), ("setpoints", setpoints), ("commands", all_commands)):
        for s in signals:
            if s.name in names:
                raise CodecError(f"{role} signal {s.name!r}: the name is used twice or reserved (seq, crc)")
            names.add(s.name)
    protocol = LayoutSignal(PROTOCOL_SIGNAL, "uint", 8, minimum=0, maximum=255,
                            comment="protocol version the controller speaks (docs/protocol.md, Versioning)")
    status = [LayoutSignal(n, "float", 32, unit, comment=text) for n, unit, text in STATUS_SIGNALS] + [protocol]
    if not fd:  # 4 payload bytes on a classical frame: the state and the version, one byte each
        status = [LayoutSignal("state", "uint", 8, minimum=0, maximum=3, comment=STATUS_SIGNALS[0][2]), protocol]
    start = LayoutFrame(ROLE_NAMES["start"], START_ID, RIG_NODE, [CONTROLLER_NODE],
                        [LayoutSignal("session", "uint", 32, minimum=0, maximum=0xFFFF_FFFF,
                                      comment="the run's session value")], fd=fd,
                        comment=_COMMENTS["start"])
    stop = LayoutFrame(ROLE_NAMES["stop"], STOP_ID, RIG_NODE, [CONTROLLER_NODE],
                       [LayoutSignal("reason", "uint", 8, minimum=0, maximum=len(END_REASONS) - 1,
                                     comment="how the run ended", choices=tuple(enumerate(END_REASONS)))],
                       fd=fd, comment=_COMMENTS["stop"])
    common = dict(fd=fd, mac=mac, cycle_time_ms=cycle_time_ms)
    sensor_frames = _role_frames("sensors", sensors, base=SENSORS_BASE, stride=ID_STRIDE, sender=RIG_NODE,
                                 receiver=CONTROLLER_NODE, **common)
    setpoint_frames = _role_frames("setpoints", setpoints, base=SETPOINTS_BASE, stride=ID_STRIDE,
                                   sender=RIG_NODE, receiver=CONTROLLER_NODE, **common)
    command_frames: list[LayoutFrame] = []
    status_frames: list[LayoutFrame] = []
    per_controller: dict[str, list[str]] = {}
    for j, (prefix, signals) in enumerate(by_prefix.items()):
        node = f"{prefix}" if several else CONTROLLER_NODE
        own = _role_frames("commands", signals, base=COMMANDS_BASE, stride=1, sender=node, receiver=RIG_NODE,
                           name=f"{prefix}_COMMAND", first=len(command_frames), **common)
        status_frame = LayoutFrame(f"{prefix}_STATUS", STATUS_ID + j, node, [RIG_NODE], status, fd=fd,
                                   comment=_COMMENTS["status"])
        command_frames += own
        status_frames.append(status_frame)
        per_controller[f"commands:{prefix}"] = [f.name for f in own]
        per_controller[f"status:{prefix}"] = [status_frame.name]
    if several:  # every controller reads the rig's frames
        receivers = list(by_prefix)
        start, stop = (replace(f, receivers=receivers) for f in (start, stop))
        sensor_frames, setpoint_frames = ([replace(f, receivers=receivers) for f in group]
                                          for group in (sensor_frames, setpoint_frames))
    frames = [start, stop, *sensor_frames, *setpoint_frames, *command_frames, *status_frames]
    roles = {"start": [start.name], "stop": [stop.name], "sensors": [f.name for f in sensor_frames],
             "setpoints": [f.name for f in setpoint_frames], "commands": [f.name for f in command_frames],
             "status": [f.name for f in status_frames]}
    if several:
        roles.update(per_controller)
    return frames, roles


# --------------------------------------------------------------------------- cantools


def _check_table(frames: Sequence[LayoutFrame]) -> None:
    names: set[str] = set()
    ids: set[tuple[int, bool]] = set()
    for f in frames:
        if f.name in names:
            raise CodecError(f"frame table: frame name {f.name!r} used twice")
        names.add(f.name)
        if (f.frame_id, f.extended) in ids:
            raise CodecError(f"frame table: frame {f.name}: ID 0x{f.frame_id:X} used twice")
        ids.add((f.frame_id, f.extended))
        limit = 0x1FFF_FFFF if f.extended else 0x7FF
        if not 0 <= f.frame_id <= limit:
            raise CodecError(f"frame table: frame {f.name}: ID 0x{f.frame_id:X} does not fit "
                             f"{'29' if f.extended else '11'} bits")
        if not 0 <= f.resolved_data_id() <= 0xFFFF:
            raise CodecError(f"frame table: frame {f.name}: Data ID {f.data_id} is not a uint16")
        seen = {SEQ_SIGNAL, CRC_SIGNAL}
        for s in f.signals:
            if s.name in seen:
                raise CodecError(f"frame table: frame {f.name}: signal {s.name!r} used twice or reserved")
            seen.add(s.name)
            if s.bits % 8 or not (s.kind == "float" and s.bits in (32, 64) or s.kind in ("int", "uint")
                                  and s.bits in (8, 16, 32, 64)):
                raise CodecError(f"frame table: frame {f.name}: signal {s.name}: {s.kind} of {s.bits} bits")
        f.data_length()


def _definitions() -> OrderedDict:
    defs = [
        DbcAttributeDefinition("BusType", default_value="CAN", type_name="STRING"),
        DbcAttributeDefinition("VFrameFormat", default_value="StandardCAN", kind="BO_", type_name="ENUM",
                               choices=list(_VFRAME_CHOICES)),
        DbcAttributeDefinition("GenMsgCycleTime", default_value=0, kind="BO_", type_name="INT", minimum=0,
                               maximum=65535),
        DbcAttributeDefinition(DATA_ID_ATTRIBUTE, kind="BO_", type_name="INT", minimum=0, maximum=65535),
    ]
    return OrderedDict((d.name, d) for d in defs)


def _signal(s: LayoutSignal, start_byte: int, receivers: list[str]) -> Signal:
    choices = {raw: text for raw, text in s.choices} or None
    return Signal(name=s.name, start=8 * start_byte, length=s.bits, byte_order="little_endian",
                  is_signed=s.kind in ("int", "float"),
                  conversion=BaseConversion.factory(scale=1, offset=0, choices=choices, is_float=s.kind == "float"),
                  minimum=s.minimum, maximum=s.maximum, unit=s.unit or None, comment=s.comment or None,
                  receivers=list(receivers))


def _message(f: LayoutFrame, definitions: OrderedDict) -> Message:
    receivers = list(f.receivers)
    signals = [Signal(SEQ_SIGNAL, 0, 16, "little_endian", False, minimum=0, maximum=65535, comment=_SEQ_COMMENT,
                      receivers=receivers),
               Signal(CRC_SIGNAL, 16, 16, "little_endian", False, minimum=0, maximum=65535, comment=_CRC_COMMENT,
                      receivers=receivers)]
    at = HEADER_BYTES
    for s in f.signals:
        signals.append(_signal(s, at, receivers))
        at += s.n_bytes
    attributes = OrderedDict(
        [(DATA_ID_ATTRIBUTE, DbcAttribute(f.resolved_data_id(), definitions[DATA_ID_ATTRIBUTE]))])
    return Message(frame_id=f.frame_id, name=f.name, length=f.data_length(), signals=signals, comment=f.comment,
                   senders=[f.sender], cycle_time=f.cycle_time_ms, is_extended_frame=f.extended, is_fd=f.fd,
                   dbc_specifics=DbcSpecifics(attributes=attributes), sort_signals=None)


def build_database(frames: Sequence[LayoutFrame], *, bus_comment: str | None = None) -> Database:
    """The cantools database of ``frames`` (checked: names, IDs, lengths, types)."""
    _check_table(frames)
    definitions = _definitions()
    any_fd = any(f.fd for f in frames)
    nodes: list[str] = []
    for f in frames:
        for n in (f.sender, *f.receivers):
            if n not in nodes:
                nodes.append(n)
    specifics = DbcSpecifics(
        attributes=OrderedDict([("BusType", DbcAttribute("CAN FD" if any_fd else "CAN", definitions["BusType"]))]),
        attribute_definitions=definitions)
    buses = [Bus("", comment=bus_comment.replace('"', "'"))] if bus_comment else []
    return Database(messages=[_message(f, definitions) for f in frames], nodes=[Node(n) for n in nodes],
                    buses=buses, version="", dbc_specifics=specifics, sort_signals=None)


def dbc_text(db: Database) -> str:
    """The DBC file cantools writes for ``db`` (signals in wire order)."""
    return db.as_dbc_string(sort_signals=None, sort_attribute_signals=None).replace("\r\n", "\n")


def write_dbc(path: str | os.PathLike[str], text: str) -> Path:
    """Write DBC ``text`` to ``path`` after checking that cantools reads it back."""
    try:
        cantools.database.load_string(text, database_format="dbc", strict=True)
    except cantools.database.Error as exc:  # a bug in the generator, not in the caller's table
        raise CodecError(f"{path}: generated DBC does not load: {exc}") from exc
    p = Path(path)
    p.write_text(text, encoding="utf-8")
    return p
