"""A continuous forger on the bus — a real process sending well-formed, CRC-valid command
frames for the current and the next step, and replaying every real command — takes over a
run with bus.e2e = "crc" (the CRC detects faults, not attacks; at best the rig sees two writers
and stops), and cannot with "mac": the
run completes, no watchdog trips, no forged command is applied. The "mac" run's controller
is external and reads the run's key file, as docs/protocol.md says."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np

from hil.config.load import load_rig
from hil.rig.run import run_rig
from hil.rig.trace import read_trace

FORGER = Path(__file__).with_name("forger.py")
FORGED_TORQUE = 4.0  # inside the +-5 N m limits, a value the PID never produces exactly


def _start_forger(channel: str, dbc: Path, mode: str) -> subprocess.Popen[str]:
    forger = subprocess.Popen([sys.executable, str(FORGER), channel, str(dbc), str(FORGED_TORQUE), mode],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert forger.stdout is not None and forger.stdout.readline().strip() == "ready", forger.communicate()
    return forger


def _stop_forger(forger: subprocess.Popen[str]) -> dict:
    forger.terminate()
    out, err = forger.communicate(timeout=20)
    assert forger.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def _forged_applied(run_dir: Path) -> int:
    trace = read_trace(run_dir / "trace.parquet")
    return int(np.sum(trace["cmd.tau1"] == np.float32(FORGED_TORQUE)))


def test_with_crc_only_a_forger_takes_over_the_run(rig_config_dir: Path, tmp_path: Path) -> None:
    channel = f"forge-{uuid.uuid4().hex[:8]}"
    rig = load_rig(rig_config_dir / "s001_pid.toml", [
        "clock.mode='lockstep'", "scenario.duration_s=1.0", "telemetry.enabled=false", f"bus.channel='{channel}'",
        "clock.command_timeout_s=0.5"])
    forger = _start_forger(channel, rig.dbc_path, "crc")
    try:
        result = run_rig(rig, out_dir=str(tmp_path), progress=False)
    finally:
        sent = _stop_forger(forger)
    assert sent["forged"] > 0
    # forged commands applied, or the real ones locked out until the watchdog tripped, or (the
    # forger's frames and the controller's under one counter, with other values) the rig saw two
    # writers and stopped: in every case the CRC did not keep the forger out
    two_writers = "two writers on frame 0x200 (CTRL_COMMAND)" in result.summary["message"]
    assert _forged_applied(result.run_dir) > 0 or result.summary["watchdog"]["trips"] == 1 or two_writers, \
        result.summary


def test_with_mac_a_forger_cannot_take_over_the_run(rig_config_dir: Path, tmp_path: Path) -> None:
    channel = f"forge-{uuid.uuid4().hex[:8]}"
    overrides = ["clock.mode='lockstep'", "scenario.duration_s=1.0", "telemetry.enabled=false",
                 f"bus.channel='{channel}'", "bus.e2e='mac'", "controller.launch='external'",
                 "controller.ready_timeout_s=60"]
    rig = load_rig(rig_config_dir / "s001_pid.toml", overrides)
    forger = _start_forger(channel, rig.dbc_path, "mac")
    controller: list[subprocess.Popen[bytes]] = []

    def start_controller_with_the_key_file() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            keys = list(tmp_path.glob("*/bus.key"))
            if keys:
                run_dir = keys[0].parent
                env = {**os.environ, "HIL_BUS_KEY_FILE": str(keys[0])}
                env.pop("HIL_BUS_KEY", None)
                controller.append(subprocess.Popen(
                    [sys.executable, "-m", "hil", "controller", "run", "pid", "--rig", str(run_dir / "config.toml"),
                     "--stats", str(tmp_path / "controller_stats.json")], env=env,
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT))
                return
            time.sleep(0.02)

    launcher = threading.Thread(target=start_controller_with_the_key_file, daemon=True)
    launcher.start()
    try:
        result = run_rig(rig, out_dir=str(tmp_path), progress=False)
    finally:
        launcher.join(5)
        for proc in controller:
            proc.terminate()
            proc.communicate(timeout=20)
        sent = _stop_forger(forger)
    assert result.exit_reason == "completed", result.summary["message"]
    key_file = result.run_dir / "bus.key"
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600 and len(bytes.fromhex(key_file.read_text())) == 32
    bus = result.summary["bus"]
    assert bus["e2e"] == {"mode": "mac", "session": True}
    assert sent["forged"] > 100 and sent["replayed"] > 100, sent
    # forged and replayed frames arrived by the hundred and were rejected (the forger lags behind
    # the lockstep rig: its last frames come after the end of the run)
    rejected = bus["rejected"]
    assert sent["forged"] // 2 <= rejected["bad_mac"] <= sent["forged"], (rejected, sent)
    replays_rejected = rejected["repeated_counter"] + rejected["old_counter"]
    assert sent["replayed"] // 2 <= replays_rejected <= sent["replayed"], (rejected, sent)
    assert rejected["bad_crc"] == 0  # well-formed: only the MAC gives them away
    # exactly the real controller's 1000 commands were taken, each on time
    assert bus["commands_late"] == 0
    assert result.summary["watchdog"]["trips"] == 0
    assert bus["commands_missing"] == 0 and bus["commands_on_time"] == 1000
    assert _forged_applied(result.run_dir) == 0
