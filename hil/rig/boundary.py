"""The rig's side of the boundary to a controller it does not start: what it announces before
the loop (``RUN_DIR/bus.json`` and a line on stdout), what it says when the controller's frames
arrive but are refused (within a second, by name, instead of the READY timeout), and the
end-of-run frame it sends last (docs/protocol.md, "Start of a run", "End of a run").
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from hil.bus.e2e import E2EChecker, E2EStatus
from hil.bus.frameset import PROTOCOL_VERSION, FrameSet, RoleFrames
from hil.bus.layout import END_REASONS
from hil.config.controllers import controller_specs

__all__ = ["BUS_JSON_NAME", "DIAGNOSE_AFTER_S", "STOP_REPEATS", "RejectionWatch", "send_end_of_run", "write_bus_json"]

#: the run folder file that tells an external controller where and how to talk to the rig
BUS_JSON_NAME = "bus.json"
#: refused frames from the controller for this long, and no READY: the rig stops and says why
DIAGNOSE_AFTER_S = 1.0
#: the end-of-run frame is sent this often (a receiver that drops one still sees the end)
STOP_REPEATS = 3
STOP_GAP_S = 0.01

#: per rejection kind: what it means and the docs/protocol.md section that says how it is right
_KINDS = {
    E2EStatus.BAD_CRC: ("bad CRC", "crc"),
    E2EStatus.WRONG_LENGTH: ("wrong length", "frame-layout"),
    E2EStatus.WRONG_FORMAT: ("wrong ID format or FD flag", "frame-identity"),
    E2EStatus.BAD_MAC: ("bad MAC", "mac"),
    E2EStatus.UNKNOWN_ID: ("IDs the rig does not know", "frames-and-roles"),
    E2EStatus.REPEATED_COUNTER: ("repeated counter", "counter"),
    E2EStatus.COUNTER_JUMP: ("counter jump", "counter"),
    E2EStatus.OLD_COUNTER: ("counter behind", "counter"),
    E2EStatus.REMOTE_FRAME: ("remote (RTR) frames", "frame-identity"),
}


def write_bus_json(run_dir: Path, rig, channel: str, frames: RoleFrames, *, dbc: Path,
                   key_file: Path | None) -> Path:
    """``RUN_DIR/bus.json``: interface, channel, the run's DBC, E2E mode, frame names per role and
    the controller's period and counter mode — all an external controller needs besides the DBC.
    Written whole (a reader never sees half a file)."""
    c = rig.config
    data = {
        "protocol": PROTOCOL_VERSION,
        "interface": c.bus.interface,
        "channel": channel,
        "bitrate": c.bus.bitrate,
        "data_bitrate": c.bus.data_bitrate,
        "fd": c.bus.fd,
        "options": dict(c.bus.options),
        "dbc": str(dbc),
        "e2e": c.bus.e2e,
        "session": c.bus.session,
        "key_file": str(key_file) if key_file is not None else None,
        "clock": c.clock.mode,
        "controller": {"name": c.controller.display_name, "launch": c.controller.launch,
                       "period_s": c.controller.period_s, "counter": c.controller.counter,
                       "ready_timeout_s": c.controller.ready_timeout_s},
        "frames": {
            "start": frames.start.codecs[0].name if frames.start is not None else None,
            "stop": frames.stop.codecs[0].name if frames.stop is not None else None,
            "sensors": [codec.name for codec in frames.sensors.codecs],
            "setpoints": [codec.name for codec in frames.setpoints.codecs],
            "commands": [codec.name for codec in frames.commands.codecs],
            "status": frames.status.codecs[0].name,
        },
    }
    if c.controllers:  # several: which frames are whose (an external one sends only its own)
        data["controllers"] = [{"name": s.name, "table": s.table, "launch": s.config.launch, "law": s.config.law,
                                "command_frames": list(s.command_frames), "status_frame": s.status_frame}
                               for s in controller_specs(c)]
    path = run_dir / BUS_JSON_NAME
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def announce_line(rig, channel: str, run_dir: Path, dbc: Path) -> str:
    """The stdout line that tells the user where their controller finds the rig."""
    c = rig.config
    external = [s.name for s in controller_specs(c) if s.config.launch == "external"]
    who = "controller" + ("s " if len(external) > 1 else " ") + ", ".join(repr(n) for n in external)
    return (f"hil run: waiting for {who} on {c.bus.interface} channel "
            f"{channel!r}: frames {dbc}, bus {run_dir / BUS_JSON_NAME} "
            f"(READY within {c.controller.ready_timeout_s:g} s)")


def send_end_of_run(bus, stop: FrameSet | None, exit_reason: str) -> int:
    """Send the end-of-run frame ``STOP_REPEATS`` times (counter 0, 1, 2); never waits for the bus.
    Returns the frames sent (0 without a stop frame in the DBC)."""
    if stop is None:
        return 0
    values = stop.values
    values[0] = float(END_REASONS.index(exit_reason)) if exit_reason in END_REASONS else END_REASONS.index("error")
    for n in range(STOP_REPEATS):
        if n:
            time.sleep(STOP_GAP_S)
        stop.send(bus, n, values, 0.0)
    return STOP_REPEATS


class RejectionWatch:
    """Watches the rig's checker while it waits for READY: frames of the controller that keep
    being refused (or status frames of another protocol version) for ``DIAGNOSE_AFTER_S``
    become an error naming count, reason, frame, expected and got, and the docs section.

    ``unknown_ids``: count frames with IDs the rig does not know as the controller's (a private
    channel such as hil_loopback's, where nobody else sends); on a shared bus they are other
    nodes' traffic."""

    def __init__(self, checker: E2EChecker, *, unknown_ids: bool):
        self.checker = checker
        #: a CRC failure may be a controller that ignores the run's session
        self.session = bool(checker.profile.session)
        self.kinds = [k for k in _KINDS if unknown_ids or k != E2EStatus.UNKNOWN_ID]
        self.first_seen: float | None = None
        self.protocol_refused = 0
        self.protocol_got = -1

    def refused(self) -> int:
        counts = self.checker.kind_counts
        return sum(counts[k] for k in self.kinds) + self.protocol_refused

    def due(self, now: float) -> bool:
        """True once refused frames have been arriving for ``DIAGNOSE_AFTER_S``."""
        if self.first_seen is None:
            if self.refused():
                self.first_seen = now
            return False
        return now - self.first_seen >= DIAGNOSE_AFTER_S

    def describe(self) -> str:
        """``1873 frames from the controller rejected: bad CRC (expected 0x3A1F for frame 0x201
        seq 4, got 0x0000); see docs/protocol.md#crc``; "" if none were."""
        counts = self.checker.kind_counts
        parts, sections = [], []
        for kind in self.kinds:
            n = counts[kind]
            if not n:
                continue
            what, section = _KINDS[kind]
            first, _, _ = self.checker.events(kind)
            parts.append(f"{n} {what} ({_detail(kind, first[0])})" if first else f"{n} {what}")
            sections.append(section)
        if self.protocol_refused:
            parts.append(f"{self.protocol_refused} status frames of protocol version {self.protocol_got} "
                         f"(expected {PROTOCOL_VERSION})")
            sections.append("versioning")
        if not parts:
            return ""
        total = sum(counts[k] for k in self.kinds) + self.protocol_refused
        refs = ", ".join(f"docs/protocol.md#{s}" for s in dict.fromkeys(sections))
        hint = (" (a controller that does not use the run's session needs bus.session = false)"
                if counts[E2EStatus.BAD_CRC] and self.session else "")
        return f"{total} frames from the controller rejected: {'; '.join(parts)}; see {refs}{hint}"


def _detail(kind: int, event: dict) -> str:
    frame = event["frame_id"] + (f" ({event['frame']})" if event.get("frame") else "")
    seq = f" seq {event['counter']}" if "counter" in event else ""
    detail = event.get("detail", "")
    if kind == E2EStatus.BAD_CRC and detail.startswith("crc "):
        got, expected = detail[4:].split(", expected ")
        return f"expected {expected} for frame {frame}{seq}, got {got}"
    if kind == E2EStatus.UNKNOWN_ID:
        return f"first {frame}"
    return f"frame {frame}{seq}: {detail}" if detail else f"frame {frame}{seq}"
