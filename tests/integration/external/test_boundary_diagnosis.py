"""Diagnosis at the boundary: a controller whose frames arrive but are refused (bad CRC, wrong
length, a 29-bit ID, another protocol version, IDs the rig does not know) is named with count,
reason, frame, expected and got, and the docs/protocol.md section — within about a second, not
at the READY timeout; the run folder is kept. The misbehaving controller is a thread with its
own python-can bus that builds its frames with ``tests/bus_wire.py`` (docs/protocol.md alone)."""

from __future__ import annotations

import struct
import threading
import uuid
from pathlib import Path

import can
import cantools
import pytest

from hil.config.load import load_rig
from hil.rig.run import run_rig
from tests import bus_wire

READY_TIMEOUT_S = 20.0


class Misbehaving(threading.Thread):
    """Takes the session from the rig's start frame, then sends status frames (READY) spoilt as
    ``mode`` says every 5 ms; "commands": correct READY frames but commands with a zero CRC."""

    def __init__(self, channel: str, dbc: Path, mode: str):
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="hil_loopback", channel=channel, fd=True)
        self.db = cantools.database.load_file(dbc)
        self.mode = mode
        self.halt = threading.Event()

    def status(self, seq: int, session: int) -> can.Message:
        msg = self.db.get_message_by_name("CTRL_STATUS")
        protocol = 2 if self.mode == "protocol" else 1
        state = 0.0 if self.mode == "not_ready" else 1.0
        payload = struct.pack("<fffB", state, 0.0, 0.0, protocol).ljust(msg.length - 4, b"\0")
        data = bytearray(bus_wire.frame(msg, seq, payload, session=session))
        frame_id, extended = 0x210, False
        if self.mode == "bad_crc":
            data[2:4] = b"\0\0"
        elif self.mode == "wrong_length":  # a status frame of the layout before the protocol version
            data = bytearray(data[:16])
            data[2:4] = struct.pack("<H", bus_wire.crc(0x210, bus_wire.data_id(msg), session, data))
        elif self.mode == "extended":
            extended = True
        elif self.mode == "unknown_id":
            frame_id = 0x310
        elif self.mode == "rig_id":  # its status frame on the ID of the rig's sensor frames
            frame_id = 0x100
        return can.Message(arbitration_id=frame_id, is_extended_id=extended, is_fd=True, data=data)

    def command(self, seq: int, session: int) -> can.Message:
        msg = self.db.get_message_by_name("CTRL_COMMAND")
        data = bytearray(bus_wire.frame(msg, seq, struct.pack("<ff", 0.0, 0.0), session=session))
        data[2:4] = b"\0\0"
        return can.Message(arbitration_id=0x200, is_extended_id=False, is_fd=True, data=data)

    def run(self) -> None:
        session, seq = None, 0
        while not self.halt.is_set():
            msg = self.bus.recv(0.005)
            if msg is not None and msg.arbitration_id == 0x0F0 and session is None:
                session = bus_wire.session_of_start_frame(msg.data)
            if msg is not None and msg.arbitration_id == 0x100 and self.mode == "commands":
                self.bus.send(self.command(msg.data[0] | msg.data[1] << 8, session), timeout=0)
            if session is not None and (msg is None or msg.arbitration_id == 0x0F0):
                self.bus.send(self.status(seq, session), timeout=0)
                seq += 1

    def stop(self) -> None:
        self.halt.set()
        self.join(5)
        self.bus.shutdown()


def run_against(rig_config_dir: Path, tmp_path: Path, mode: str, *extra: str):
    channel = f"diag-{uuid.uuid4().hex[:8]}"
    rig = load_rig(rig_config_dir / "s001_pid.toml", [
        "clock.mode='lockstep'", "scenario.duration_s=0.5", "telemetry.enabled=false", f"bus.channel='{channel}'",
        "controller.launch='external'", "controller.name='ecu_under_test'",
        f"controller.ready_timeout_s={READY_TIMEOUT_S}", *extra])
    peer = Misbehaving(channel, rig_config_dir / "dbc" / "arm2_vertical.dbc", mode)
    peer.start()
    try:
        return run_rig(rig, out_dir=str(tmp_path), progress=False)
    finally:
        peer.stop()


@pytest.mark.parametrize("mode, expected", [
    ("bad_crc", ["bad CRC (expected 0x", "for frame 0x210 (CTRL_STATUS) seq ", ", got 0x0000)",
                 "docs/protocol.md#crc"]),
    ("wrong_length", ["wrong length (frame 0x210 (CTRL_STATUS): 16 bytes, expected 20)",
                      "docs/protocol.md#frame-layout"]),
    ("extended", ["wrong ID format or FD flag (frame 0x00000210 (CTRL_STATUS): 29-bit ID, the frame has a "
                  "11-bit ID)", "docs/protocol.md#frame-identity"]),
    ("protocol", ["status frames of protocol version 2 (expected 1)", "docs/protocol.md#versioning"]),
    ("unknown_id", ["IDs the rig does not know (first 0x310)", "docs/protocol.md#frames-and-roles"]),
])
def test_refused_frames_from_the_controller_are_named_before_the_ready_timeout(
        rig_config_dir: Path, tmp_path: Path, mode: str, expected: list[str]) -> None:
    result = run_against(rig_config_dir, tmp_path, mode)
    message = result.summary["message"]
    assert result.exit_reason == "controller_failed", message
    assert "controller 'ecu_under_test' is not heard on hil_loopback channel" in message, message
    assert " frames from the controller rejected: " in message, message
    for text in expected:
        assert text in message, message
    assert "no READY status frame" not in message, message  # said by name, not by the timeout
    assert result.summary["wall_time_s"] < READY_TIMEOUT_S, message
    assert (result.run_dir / "summary.json").is_file() and (result.run_dir / "bus.json").is_file()


def test_a_controller_on_the_rigs_ids_is_named(rig_config_dir: Path, tmp_path: Path) -> None:
    """A controller that sends on an ID the rig sends itself (0x100, RIG_SENSORS) collides with the
    rig: the run stops at its first such frame, naming frame and controller, the folder kept."""
    result = run_against(rig_config_dir, tmp_path, "rig_id")
    message = result.summary["message"]
    assert result.exit_reason == "error", message
    assert "frame 0x100 (RIG_SENSORS) arrived from another sender" in message, message
    assert "or controller 'ecu_under_test' sends on the rig's IDs" in message, message
    assert result.summary["wall_time_s"] < READY_TIMEOUT_S, message
    assert (result.run_dir / "summary.json").is_file() and (result.run_dir / "bus.json").is_file()


def test_refused_commands_after_ready_are_named_when_the_lockstep_watchdog_trips(
        rig_config_dir: Path, tmp_path: Path) -> None:
    result = run_against(rig_config_dir, tmp_path, "commands", "clock.command_timeout_s=0.5")
    assert result.exit_reason == "watchdog"
    message = result.summary["message"]
    assert "no command frames for step 0 within 0.500 s (lockstep)" in message, message
    assert "bad CRC (expected 0x" in message and "for frame 0x200 (CTRL_COMMAND) seq 0, got 0x0000" in message
    assert "docs/protocol.md#crc" in message


def test_a_controller_whose_status_never_says_ready_is_named_at_the_ready_timeout(
        rig_config_dir: Path, tmp_path: Path) -> None:
    result = run_against(rig_config_dir, tmp_path, "not_ready", "controller.ready_timeout_s=1.5")
    assert result.exit_reason == "controller_failed"
    message = result.summary["message"]
    assert "controller 'ecu_under_test' sent no READY status frame within 1.5 s" in message, message
    assert "status frames were valid but said state 0, never READY (1)" in message, message
    assert "docs/protocol.md#ready-and-heartbeat" in message
