"""A run recorded with python-can's own ``can.logger`` and replayed with ``can.player`` into
a later run changes nothing in it: the controller's replayed frames fail their CRC (the
session of the earlier run is in it), and a replay that also carries the rig's own frames is
a foreign sender that stops the rig before any replayed frame is applied.

The recorded run is made recognisable: its PID saturates at +-0.123 N m, so its commands
are exactly +-0.123 (float32) while the later run's never are."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from hil.config.load import load_rig
from hil.rig.run import run_rig
from hil.rig.trace import read_trace
from tests.conftest import wait_until_controller_running

MARK = 0.123
CONTROLLER_IDS = {0x200, 0x210}  # CTRL_COMMAND, CTRL_STATUS


def _lockstep(rig_config_dir: Path, channel: str, duration_s: float, *extra: str):
    return load_rig(rig_config_dir / "s001_pid.toml", [
        "clock.mode='lockstep'", f"scenario.duration_s={duration_s}", "telemetry.enabled=false",
        f"bus.channel='{channel}'", *extra])


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """Run 1, recorded by ``python -m can.logger`` on its channel."""
    rig_config_dir = Path(__file__).resolve().parents[3] / "rig_config"
    tmp = tmp_path_factory.mktemp("recorded")
    channel = f"rec-{uuid.uuid4().hex[:8]}"
    log = tmp / "run1.log"
    logger = subprocess.Popen(
        [sys.executable, "-m", "can.logger", "-i", "hil_loopback", "-c", channel, "-f", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert logger.stdout is not None and "Connected to" in logger.stdout.readline()
        rig = _lockstep(rig_config_dir, channel, 1.0, f"controller.params.limit=[{MARK}, {MARK}]")
        result = run_rig(rig, out_dir=str(tmp), progress=False)
        assert result.exit_reason == "completed", result.summary["message"]
        time.sleep(1.2)  # the logger's recv(1) loop writes what it holds
        logger.send_signal(signal.SIGINT)
        logger.communicate(timeout=30)
    finally:
        if logger.poll() is None:
            logger.kill()
            logger.wait()
    with can.LogReader(log) as reader:
        frames = list(reader)
    commands = [m for m in frames if m.arbitration_id == 0x200]
    assert len(commands) > 500, "the recording holds the run's commands"
    assert sum(abs(np.frombuffer(bytes(m.data[4:8]), "<f4")[0]) == np.float32(MARK) for m in commands) > 100
    return log


def _replay_into_a_run(rig_config_dir: Path, tmp: Path, log: Path):
    channel = f"rep-{uuid.uuid4().hex[:8]}"
    # long enough that the player (a new Python process, ~1 s to start) is done while the run
    # still goes: lockstep time is the chain's speed, 8 s were ~0.9 s of wall time at ~9000
    # steps/s; a replay of the rig's frames ends the run at once anyway
    rig = _lockstep(rig_config_dir, channel, 40.0)
    played: list[subprocess.CompletedProcess] = []

    def play() -> None:
        wait_until_controller_running(tmp)
        played.append(subprocess.run(
            [sys.executable, "-m", "can.player", "-i", "hil_loopback", "-c", channel, "--ignore-timestamps",
             str(log)], capture_output=True, timeout=120))

    player = threading.Thread(target=play, daemon=True)
    player.start()
    result = run_rig(rig, out_dir=str(tmp), progress=False)
    player.join(120)
    assert played and played[0].returncode == 0, played
    trace = read_trace(result.run_dir / "trace.parquet")
    replayed_applied = int(np.sum(np.abs(trace["cmd.tau1"]) == np.float32(MARK)))
    return result, replayed_applied


def test_replayed_controller_frames_of_an_earlier_run_are_rejected(rig_config_dir: Path, tmp_path: Path,
                                                                     recording: Path) -> None:
    controller_only = tmp_path / "controller_frames.log"
    with can.LogReader(recording) as reader, can.Logger(controller_only) as writer:
        n = 0
        for m in reader:
            if m.arbitration_id in CONTROLLER_IDS and not m.is_extended_id:
                writer(m)
                n += 1
    result, replayed_applied = _replay_into_a_run(rig_config_dir, tmp_path, controller_only)
    assert result.exit_reason == "completed", result.summary["message"]
    assert replayed_applied == 0
    bus = result.summary["bus"]
    # can.player's send waits for every receiver: all n replayed frames reached the rig, and
    # every one was rejected — by its CRC (another session), or, in the rare case of a 16-bit
    # CRC collision, by its counter
    replayed_rejected = sum(sum(counts.values()) for fid, counts in bus["rejected_per_frame"].items()
                            if fid in ("0x200", "0x210"))
    assert bus["rejected"]["bad_crc"] >= n - 5 and replayed_rejected == n, (n, bus["rejected_per_frame"])
    assert bus["commands_missing"] == 0 and result.summary["watchdog"]["trips"] == 0


def test_a_replay_carrying_the_rig_frames_stops_the_run_before_anything_is_applied(
        rig_config_dir: Path, tmp_path: Path, recording: Path) -> None:
    result, replayed_applied = _replay_into_a_run(rig_config_dir, tmp_path, recording)
    assert result.exit_reason == "error"
    assert "BusConflictError" in result.summary["message"] and "second rig (or a replay" in result.summary["message"]
    assert result.summary["bus"]["rejected"]["foreign_sender"] == 1
    assert replayed_applied == 0
