"""Several controllers on one rig (``[controllers.<name>]``): each its own process with its own
command and status frames, supervised each, a watchdog each, and a lockstep step that waits for
all of them. The reference is the same rig with one controller: paper 001's independent-joint
PID on the vertical two-link arm (s001_pid.toml), split into one PID process per joint
(arm2_pid_per_joint.toml)."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import cantools
import numpy as np
import pytest

from hil.config.load import load_rig
from hil.errors import ConfigError
from hil.rig.run import run_rig
from hil.rig.trace import read_trace

#: the columns the plant, the controllers and the metrics give (timing columns differ run to run)
SIGNAL_PREFIXES = ("y.", "meas.", "ref.", "cmd.", "u.", "e.")
LOCKSTEP = ["clock.mode='lockstep'", "telemetry.enabled=false"]


def _run(rig_config_dir, tmp_path, name, *overrides):
    rig = load_rig(rig_config_dir / name, [*LOCKSTEP, *overrides])
    return rig, run_rig(rig, out_dir=str(tmp_path / name.removesuffix(".toml")), progress=False)


def test_one_pid_process_per_joint_reproduces_the_two_joint_pid(rig_config_dir, tmp_path):
    """Paper 001's PID is independent per joint, so two single-joint processes must give the
    two-joint process's run step for step: every plant, sensor, command and error value equal
    to the bit, over the first set-point step of link 1 (t = 1 s) and its overshoot."""
    duration = "scenario.duration_s=3.0"
    _, one = _run(rig_config_dir, tmp_path, "s001_pid.toml", duration)
    rig, two = _run(rig_config_dir, tmp_path, "arm2_pid_per_joint.toml", duration)
    assert one.exit_reason == two.exit_reason == "completed", two.summary.get("message")
    a, b = read_trace(one.run_dir / "trace.parquet"), read_trace(two.run_dir / "trace.parquet")
    columns = [c for c in b if c.startswith(SIGNAL_PREFIXES)]
    assert {"cmd.tau1", "cmd.tau2", "u.tau1", "e.theta2"} <= set(columns)
    for col in columns:
        np.testing.assert_array_equal(b[col], a[col], err_msg=col)
    assert two.summary["metrics"] == one.summary["metrics"]
    # the overshoot of link 1 is there to be reproduced (paper 001, PID: 7.1 % at the 1 s step)
    target = np.deg2rad(45.0)
    assert (b["y.theta1"].max() - target) / target > 0.03

    # two processes, each with its own frames, each answering every controller step
    s = two.summary
    steps = s["timing"]["controller_steps"]
    assert [c["name"] for c in s["controllers"]] == ["joint1", "joint2"]
    for c in s["controllers"]:
        assert c["stats"]["updates"] == steps, c
        assert (two.run_dir / f"controller.{c['table']}.log").read_text().count("running") == 1
    assert s["bus"]["commands_missing"] == 0 and s["bus"]["commands_late"] == 0
    assert s["bus"]["frames_rx"] >= 2 * steps  # two command frames a step (and the status frames)

    # the run's DBC read by cantools: each controller sends its own command and status frame
    db = cantools.database.load_file(two.run_dir / "rig.dbc")
    for joint, tau in (("JOINT1", "tau1"), ("JOINT2", "tau2")):
        cmd = db.get_message_by_name(f"{joint}_COMMAND")
        assert cmd.senders == [joint] and [sig.name for sig in cmd.signals][2:] == [tau]
        assert db.get_message_by_name(f"{joint}_STATUS").senders == [joint]
    bus = json.loads((two.run_dir / "bus.json").read_text())
    assert [(c["name"], c["command_frames"], c["status_frame"]) for c in bus["controllers"]] == [
        ("joint1", ["JOINT1_COMMAND"], "JOINT1_STATUS"), ("joint2", ["JOINT2_COMMAND"], "JOINT2_STATUS")]


def test_a_paused_controller_trips_its_own_watchdog(rig_config_dir, tmp_path):
    """Realtime, joint 2's process stopped (SIGSTOP) at 0.5 s: its watchdog trips and names it,
    joint 1's (fed all along) does not, the plant goes to its safe state, and the folder is whole."""
    rig, result = _run(rig_config_dir, tmp_path, "arm2_pid_per_joint.toml", "clock.mode='realtime'",
                       "scenario.duration_s=3.0", "watchdog.timeout_periods=200",
                       "faults=[{name='stop2', kind='controller.pause', controller='joint2', start_s=0.5}]")
    assert result.exit_reason == "watchdog", result.summary.get("message")
    message = result.summary["message"]
    assert "no fresh command from controller 'joint2'" in message and "joint1" not in message, message
    tr = read_trace(result.run_dir / "trace.parquet")
    trip = result.summary["watchdog"]["step"]
    assert 0.6 < trip * rig.config.plant.step_s < 1.5  # 200 ms of silence after 0.5 s, at real speed
    last = tr["step"] == trip
    assert tr["u.tau1"][last][0] == 0.0 and tr["u.tau2"][last][0] == 0.0  # the safe state: zero torque
    assert len(tr["step"]) == result.summary["timing"]["steps"]


def test_a_killed_controller_of_several_is_named(rig_config_dir, tmp_path):
    """Lockstep, joint 2's process (not the first, which a fault without ``controller`` takes)
    killed at 0.3 s: the run ends controller_failed naming it."""
    _, result = _run(rig_config_dir, tmp_path, "arm2_pid_per_joint.toml", "scenario.duration_s=2.0",
                     "faults=[{name='kill2', kind='controller.kill', controller='joint2', start_s=0.3}]")
    assert result.exit_reason == "controller_failed"
    message = result.summary["message"]
    assert "controller 'joint2'" in message and "SIGKILL" in message and "joint1" not in message, message


def test_several_controllers_on_a_dbc_of_ones_own(rig_config_dir, tmp_path):
    """With a DBC file (not the derived layout) each table names its frames; the run closes the
    loop with both, and two tables naming one frame are refused before anything runs."""
    derived = load_rig(rig_config_dir / "arm2_pid_per_joint.toml")
    dbc = tmp_path / "own.dbc"
    dbc.write_text(derived.layout_dbc)
    own = [f"bus.dbc='{dbc}'", "controllers.joint1.command_frames=['JOINT1_COMMAND']",
           "controllers.joint1.status_frame='JOINT1_STATUS'", "controllers.joint2.status_frame='JOINT2_STATUS'"]
    rig, result = _run(rig_config_dir, tmp_path, "arm2_pid_per_joint.toml", "scenario.duration_s=0.5", *own,
                       "controllers.joint2.command_frames=['JOINT2_COMMAND']")
    assert rig.dbc_path == dbc and result.exit_reason == "completed", result.summary.get("message")
    steps = result.summary["timing"]["controller_steps"]
    assert [c["stats"]["updates"] for c in result.summary["controllers"]] == [steps, steps]
    assert result.summary["bus"]["commands_missing"] == 0
    with pytest.raises(ConfigError, match="controllers.joint2.command_frames: expected frames no other controller "
                                          "sends \\(two writers on one ID\\): JOINT1_COMMAND is controllers.joint1's"):
        load_rig(rig_config_dir / "arm2_pid_per_joint.toml",
                 [*own, "controllers.joint2.command_frames=['JOINT1_COMMAND']"])


def test_a_controller_that_never_gets_ready_is_named_among_several(rig_config_dir, tmp_path):
    """joint2 is external and nobody starts it: the READY timeout (the longest of the controllers')
    names it and says joint1 was ready."""
    _, result = _run(rig_config_dir, tmp_path, "arm2_pid_per_joint.toml", "controllers.joint2.launch='external'",
                     "controllers.joint1.ready_timeout_s=4.0", "controllers.joint2.ready_timeout_s=4.0")
    assert result.exit_reason == "controller_failed"
    message = result.summary["message"]
    assert "controller 'joint2' sent no READY status frame within 4.0 s" in message, message
    assert "ready: joint1" in message, message


def test_config_problems_of_several_controllers_name_the_table(rig_config_dir):
    path = rig_config_dir / "arm2_pid_per_joint.toml"
    with pytest.raises(ConfigError) as err:
        load_rig(path, ["controllers.joint2.period_s=0.002",
                        "faults=[{name='p', kind='controller.pause', controller='joint3'}]"])
    text = str(err.value)
    assert "controllers.joint2.period_s: expected the period of every controller" in text, text
    assert "faults.p.controller: expected one of the rig's controllers (joint1, joint2), got 'joint3'" in text, text
    # two controllers commanding one plant input: two writers, refused before anything runs
    with pytest.raises(ConfigError, match="controllers.joint1 and controllers.joint2 both command 'tau1'"):
        load_rig(path, ["controllers.joint2.params.commands=['tau1']"])
    with pytest.raises(ConfigError, match="either \\[controller\\] .* or \\[controllers.<name>\\]"):
        load_rig(path, ["controller.law='pid'"])


def test_two_writers_on_one_command_frame_stop_the_run_naming_the_frame(rig_config_dir, tmp_path):
    """Two external controllers (examples/external_python, python-can + cantools only) on the same
    IDs, with other gains: both answer every step, under one counter with other values. The rig
    stops within a few steps, names the frame and the cause, and keeps the folder."""
    example = rig_config_dir.parent / "examples" / "external_python" / "pid_controller.py"
    rig = load_rig(rig_config_dir / "s001_pid.toml",
                   [*LOCKSTEP, "controller.launch='external'", "controller.name='ecu'", "bus.session=false",
                    "scenario.duration_s=5.0", "controller.ready_timeout_s=60"])
    box: dict = {}
    runner = threading.Thread(target=lambda: box.setdefault("r", run_rig(rig, out_dir=str(tmp_path), progress=False)))
    runner.start()
    procs = []
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob("*/bus.json")) and time.monotonic() < deadline:
            time.sleep(0.05)
        bus_json = next(tmp_path.glob("*/bus.json"))
        procs = [subprocess.Popen([sys.executable, str(example), "--bus-json", str(bus_json), "--kp", kp],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for kp in ("50,30", "40,30")]
        runner.join(120)
    finally:
        for p in procs:
            p.kill()
            p.wait()
    result = box["r"]
    assert result.exit_reason == "controller_failed", result.summary.get("message")
    message = result.summary["message"]
    assert "two writers on frame 0x2" in message and "CTRL_" in message, message
    assert result.summary["timing"]["steps"] < 5000
    assert (result.run_dir / "trace.parquet").exists()
