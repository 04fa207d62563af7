"""The external controller of ``examples/external_python`` (python-can + cantools, nothing of
hil) against a real rig: started first on a fixed channel, or second from the line ``hil run``
prints and the run's ``bus.json``; in lockstep it gives the built-in pid's run to float32
precision (with ``bus.e2e = "mac"`` too, where a wrong key is refused by name), in realtime it
closes the loop in both counter modes (the ECU mode too), and it ends with the rig's end-of-run
frame."""

from __future__ import annotations

import json
import re
import secrets
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from hil.config.load import load_rig
from hil.rig.run import run_rig
from tests.integration.external.conftest import COMMON, REPO

EXAMPLE = REPO / "examples" / "external_python" / "pid_controller.py"

#: realtime on a shared machine: a stall of tens of ms is not what these tests are about
REALTIME = ["clock.mode='realtime'", "watchdog.timeout_periods=2000"]


def start_example(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(EXAMPLE), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def finish(proc: subprocess.Popen, timeout_s: float = 20) -> str:
    """The example's output once it ended by itself (the end-of-run frame); killed otherwise."""
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"the example did not end with the run:\n{out}")
    return out


def test_the_python_example_started_first_gives_the_builtin_pid_run_in_lockstep(
        rig_config_dir: Path, tmp_path: Path, builtin_pid: dict) -> None:
    channel = f"ext-{uuid.uuid4().hex[:8]}"
    proc = start_example("--interface", "hil_loopback", "--channel", channel,
                         "--dbc", str(rig_config_dir / "dbc" / "arm2_vertical.dbc"))
    rig = load_rig(rig_config_dir / "s001_pid.toml", [
        *COMMON, "clock.mode='lockstep'", f"bus.channel='{channel}'", "controller.launch='external'",
        "controller.name='my_pid'"])
    try:
        result = run_rig(rig, out_dir=str(tmp_path), progress=False)
    finally:
        out = finish(proc)
    assert result.exit_reason == "completed", result.summary.get("message")
    assert "run ended (stopped), 1500 updates" in out, out  # it ended on RIG_STOP, by itself
    assert proc.returncode == 0
    # named as what it is, in the summary and the trace's metadata
    assert result.summary["controller"] == {"name": "my_pid", "law": "pid", "launch": "external",
                                            "counter": "echo", "period_s": 0.001}
    trace = pq.read_table(result.run_dir / "trace.parquet")
    assert json.loads(trace.schema.metadata[b"hil.run"])["controller"] == "my_pid"
    # the same run as the built-in law's, to float32 precision (the commands are float32 on the wire)
    ref = builtin_pid["trace"]
    for column in ("cmd.tau1", "cmd.tau2", "y.theta1", "y.theta2"):
        np.testing.assert_allclose(trace[column].to_numpy(), ref[column].to_numpy(), rtol=1e-6, atol=1e-6,
                                   err_msg=column)
    for name, m in builtin_pid["summary"]["metrics"].items():
        got = result.summary["metrics"][name]
        for key in ("max_abs", "rms", "iae"):
            assert got[key] == pytest.approx(m[key], rel=1e-6), (name, key)


def _hil_run_with_example(rig_config_dir: Path, tmp_path: Path, overrides: list[str],
                          example_args: tuple[str, ...] = (), clock: list[str] = REALTIME,
                          ends_with_the_run: bool = True) -> tuple[dict, str, str]:
    """``hil run`` (realtime unless ``clock`` says otherwise) with an external controller; the
    example started second from the line hil run prints (stopped with SIGTERM after the run
    unless it ``ends_with_the_run``). Returns the summary, hil run's and the example's output."""
    argv = [sys.executable, "-m", "hil", "run", str(rig_config_dir / "s001_pid.toml"), "--out", str(tmp_path),
            "--quiet", "--set", "controller.launch='external'",
            *sum((["--set", o] for o in [*COMMON, *clock, *overrides]), [])]
    rig = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, example = [], None
    try:
        for line in rig.stdout:
            lines.append(line)
            found = re.search(r"waiting for controller .* bus (\S+/bus\.json)", line)
            if found:
                bus_json = Path(found.group(1))
                assert bus_json.is_file()  # written before the line
                example = start_example("--bus-json", str(bus_json), *example_args)
                break
        lines.extend(rig.stdout)
        rig.wait(timeout=60)
    finally:
        if rig.poll() is None:
            rig.kill()
        if example is not None and not ends_with_the_run:
            example.terminate()
        out = finish(example) if example is not None else ""
    text = "".join(lines)
    assert example is not None, text
    (summary,) = tmp_path.glob("*/summary.json")
    return json.loads(summary.read_text()), text, out


def test_a_lawless_external_controller_started_second_closes_the_loop_in_realtime(
        rig_config_dir: Path, tmp_path: Path, builtin_pid: dict) -> None:
    """No law in the config: the derived layout carries every reference's ``<x>_ref`` and every
    plant input; the controller finds the run from hil run's stdout line and bus.json."""
    summary, text, out = _hil_run_with_example(rig_config_dir, tmp_path, [
        "bus.dbc='auto'", "controller.law=''", "controller.params={}", "controller.name='ecu_python'"])
    assert summary["exit_reason"] == "completed", text + out
    assert summary["controller"]["name"] == "ecu_python" and summary["controller"]["law"] == ""
    assert "external controller ecu_python" in text
    (run_dir,) = tmp_path.glob("*/")
    bus = json.loads((run_dir / "bus.json").read_text())
    assert bus["dbc"] == str(run_dir / "rig.dbc") and bus["frames"]["stop"] == "RIG_STOP"
    assert summary["bus"]["commands_on_time"] > 0.5 * summary["timing"]["controller_steps"]
    # the loop closes as with the built-in law (realtime: the same law, not the same samples; a
    # loaded machine loses commands, an open loop would be off by orders of magnitude)
    for name, m in builtin_pid["summary"]["metrics"].items():
        assert 0.5 * m["max_abs"] < summary["metrics"][name]["max_abs"] < 3.0 * m["max_abs"], name


def test_the_python_example_in_ecu_mode_runs_on_its_own_counter_and_the_rig_measures_the_command_age(
        rig_config_dir: Path, tmp_path: Path, builtin_pid: dict) -> None:
    summary, text, out = _hil_run_with_example(rig_config_dir, tmp_path, ["controller.counter='free'"])
    assert summary["exit_reason"] == "completed", text + out
    assert summary["controller"]["counter"] == "free"
    assert "counter free" in out, out  # the example took the mode from bus.json
    timing = summary["timing"]
    assert timing["command_age_us"]["max"] > 0
    assert summary["bus"]["rejected"].get("counter_jump", 0) == 0
    for name, m in builtin_pid["summary"]["metrics"].items():  # closed as the built-in law closes it
        assert 0.5 * m["max_abs"] < summary["metrics"][name]["max_abs"] < 3.0 * m["max_abs"], name


def test_the_python_example_with_a_mac_gives_the_builtin_pid_run_in_lockstep_and_a_wrong_key_is_refused(
        rig_config_dir: Path, tmp_path: Path, builtin_pid: dict) -> None:
    """``bus.e2e = "mac"`` (CAN FD): the example takes the key from bus.json's ``key_file`` and
    closes the loop as the built-in law does; with another key its frames are refused by name."""
    summary, text, out = _hil_run_with_example(rig_config_dir, tmp_path / "mac", ["bus.e2e='mac'"],
                                               clock=["clock.mode='lockstep'"])
    assert summary["exit_reason"] == "completed", text + out
    assert "e2e mac" in out and "run ended (stopped), 1500 updates" in out, out
    assert not any(summary["bus"]["rejected"].values()), summary["bus"]["rejected"]
    (run_dir,) = (tmp_path / "mac").glob("*/")
    trace = pq.read_table(run_dir / "trace.parquet")
    ref = builtin_pid["trace"]
    for column in ("cmd.tau1", "cmd.tau2", "y.theta1", "y.theta2"):
        np.testing.assert_allclose(trace[column].to_numpy(), ref[column].to_numpy(), rtol=1e-6, atol=1e-6,
                                   err_msg=column)
    for name, m in builtin_pid["summary"]["metrics"].items():
        for key in ("max_abs", "rms", "iae"):
            assert summary["metrics"][name][key] == pytest.approx(m[key], rel=1e-6), (name, key)
    # the other side: a key that is not the run's (without a session the example sends READY at
    # once; with one it would refuse the start frame's MAC and send nothing)
    wrong = tmp_path / "other.key"
    wrong.write_text(secrets.token_hex(32) + "\n")
    summary, text, out = _hil_run_with_example(
        rig_config_dir, tmp_path / "wrong", ["bus.e2e='mac'", "bus.session=false", "controller.ready_timeout_s=20"],
        example_args=("--key-file", str(wrong)), clock=["clock.mode='lockstep'"], ends_with_the_run=False)
    message = summary["message"]
    assert summary["exit_reason"] == "controller_failed", message
    assert " frames from the controller rejected: " in message, message
    assert " bad MAC (frame 0x210 (CTRL_STATUS) seq " in message and "docs/protocol.md#mac" in message, message
    assert summary["wall_time_s"] < 10, message  # named by the boundary diagnosis, not the READY timeout
