"""Two ``hil run`` processes on one fixed channel: the second hears the first one's frames
(frames only a rig sends) before it announces itself and refuses to start, naming the frame
and the channel; the first is not disturbed and completes."""

from __future__ import annotations

import json
import subprocess
import sys
import uuid
from pathlib import Path

from tests.conftest import wait_until_controller_running


def _hil_run(config: Path, channel: str, out: Path, duration_s: float, clock: str,
             *sets: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "hil", "run", str(config), "--clock", clock, "--out", str(out),
         "--set", f"scenario.duration_s={duration_s}", "--set", "telemetry.enabled=false",
         "--set", f"bus.channel='{channel}'", *(a for s in sets for a in ("--set", s))],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_a_second_rig_on_the_same_channel_refuses_to_start(rig_config_dir: Path, tmp_path: Path) -> None:
    channel = f"twin-{uuid.uuid4().hex[:8]}"
    # the first rig runs in real time: it is still on the bus however fast lockstep would be here
    # (a watchdog a loaded machine cannot trip: the second rig's start-up shares the CPUs, and a
    # host stall of 50-80 ms was seen here; this test is about the bus, not the watchdog)
    first = _hil_run(rig_config_dir / "s001_pid.toml", channel, tmp_path / "first", 8.0, "realtime",
                     "watchdog.timeout_periods=2000")
    second = None
    try:
        wait_until_controller_running(tmp_path / "first")
        second = _hil_run(rig_config_dir / "s001_pid.toml", channel, tmp_path / "second", 1.0, "lockstep")
        out2, _ = second.communicate(timeout=120)
        out1, _ = first.communicate(timeout=120)
    finally:
        for proc in (first, second):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
    assert second.returncode != 0, out2
    assert "BusConflictError" in out2 and f"channel {channel}" in out2 and "second rig" in out2, out2
    assert "RIG_SENSORS" in out2 or "RIG_SETPOINTS" in out2, out2
    assert first.returncode == 0 and "run completed" in out1, out1
    (summary,) = (tmp_path / "first").glob("*/summary.json")
    bus = json.loads(summary.read_text())["bus"]
    assert not any(bus["rejected"].values()), bus["rejected"]  # the second rig sent nothing
