"""``[clock.realtime]``: parsing, the placement plan, and the real system calls behind each
setting, checked through the kernel's own view (os.sched_getaffinity, /proc/<pid>/status,
/proc/<pid>/sched via ``chrt -p``). No timing is asserted."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.config.load import load_rig
from hil.config.schema import RealtimeConfig
from hil.errors import ConfigError
from hil.realtime import CpuClaim, RealtimeSettings, allowed_priority, kernel_report, plan_placement

REPO = Path(__file__).resolve().parents[3]
RIG = REPO / "rig_config" / "s001_pid.toml"
ROOT = os.geteuid() == 0
TWO_CPUS = len(os.sched_getaffinity(0)) >= 2


def status_field(pid: int | str, name: str) -> str:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(name + ":"):
            return line.split(":", 1)[1].strip()
    raise AssertionError(f"no {name} in /proc/{pid}/status")


def cpu_list(text: str) -> list[int]:
    """The CPUs of a Cpus_allowed_list ("0-2,5")."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += range(int(lo), int(hi or lo) + 1)
    return out


def chrt_of(pid: int) -> str:
    return subprocess.run(["chrt", "-p", str(pid)], capture_output=True, text=True, check=True).stdout


@pytest.fixture
def sleeper():
    """A real process standing in for the controller's place on the machine (it only sleeps)."""
    proc = subprocess.Popen(["sleep", "30"])
    yield proc
    proc.kill()
    proc.wait()


def test_the_realtime_table_loads_with_its_defaults_and_overrides():
    rig = load_rig(RIG, ["clock.realtime.policy='fifo'", "clock.realtime.priority=40",
                         "clock.realtime.controller_cpus=[1]"])
    rt = rig.config.clock.realtime
    assert (rt.policy, rt.priority, rt.controller_cpus, rt.lockstep_placement) == ("fifo", 40, [1], "pair")
    assert load_rig(RIG).config.clock.realtime == RealtimeConfig()


@pytest.mark.parametrize(("override", "key"), [
    ("clock.realtime.priority=99", "clock.realtime.priority"),
    ("clock.realtime.controller_priority=0", "clock.realtime.controller_priority"),
    ("clock.realtime.spin_us=5000", "clock.realtime.spin_us"),
    ("clock.realtime.loop_cpus=[-1]", "clock.realtime.loop_cpus"),
    ("clock.realtime.policy='deadline'", "clock.realtime.policy"),
    ("clock.realtime.placement='pair'", "clock.realtime.placement"),
])
def test_a_bad_realtime_setting_is_a_config_error_naming_file_and_key(override, key):
    with pytest.raises(ConfigError) as err:
        load_rig(RIG, [override])
    text = str(err.value)
    assert key in text and "s001_pid.toml" in text


def test_lockstep_pairs_loop_and_controller_on_the_claimed_cpu_and_the_logger_elsewhere():
    place, notes = plan_placement(RealtimeConfig(), paced=False, inherited=[2, 3], claim_cpu=3)
    assert (place.name, place.loop, place.controller, place.logger) == ("pair", [3], [3], [2])
    assert notes == []


def test_apart_puts_the_controller_on_another_cpu_and_inherit_leaves_everything():
    cfg = RealtimeConfig(realtime_placement="apart", lockstep_placement="inherit")
    place, _ = plan_placement(cfg, paced=True, inherited=[0, 1], claim_cpu=0)
    assert (place.loop, place.controller) == ([0], [1])
    place, _ = plan_placement(cfg, paced=False, inherited=[0, 1], claim_cpu=None)
    assert (place.loop, place.controller, place.logger) == ([], [], [])


def test_a_cpu_that_does_not_exist_is_named_and_that_role_keeps_the_placement():
    place, notes = plan_placement(RealtimeConfig(controller_cpus=[64]), paced=True, inherited=[0, 1], claim_cpu=1)
    assert place.controller == [1]
    assert len(notes) == 1 and "controller_cpus: CPU 64 does not exist" in notes[0] and "0,1" in notes[0]


def test_everything_on_one_cpu_in_realtime_is_said_but_planned_as_asked():
    cfg = RealtimeConfig(loop_cpus=[0], controller_cpus=[0], logger_cpus=[0])
    place, notes = plan_placement(cfg, paced=True, inherited=[0, 1], claim_cpu=1)
    assert (place.loop, place.controller, place.logger) == ([0], [0], [0])
    assert any("all on CPU 0 in realtime" in n for n in notes)
    _, notes = plan_placement(cfg, paced=False, inherited=[0, 1], claim_cpu=1)
    assert notes == []  # lockstep has no deadlines to miss


def test_parallel_runs_claim_different_cpus_and_a_surplus_run_shares(tmp_path):
    first, second = CpuClaim([0, 1], tmp_path), CpuClaim([0, 1], tmp_path)
    third = CpuClaim([0, 1], tmp_path)
    try:
        assert {first.cpu, second.cpu} == {0, 1}
        assert third.shared and third.cpu in (0, 1)
        first.release()
        again = CpuClaim([0, 1], tmp_path)
        assert again.cpu == first.cpu and not again.shared
        again.release()
    finally:
        for c in (first, second, third):
            c.release()


def test_the_kernel_report_reads_rt_throttling_and_preempt_rt_from_the_kernel():
    k = kernel_report()
    runtime = int(Path("/proc/sys/kernel/sched_rt_runtime_us").read_text())
    assert k["rt_throttling"]["runtime_us"] == runtime
    assert k["rt_throttling"]["on"] == (runtime >= 0)
    rt_file = Path("/sys/kernel/realtime")
    if rt_file.exists():
        assert k["preempt_rt"] == (rt_file.read_text().strip() == "1")
    else:
        assert k["preempt_rt"] == ("PREEMPT_RT" in os.uname().version)


def test_the_priority_is_never_above_98_or_the_machine_maximum():
    assert allowed_priority(50) == (50, "")
    prio, why = allowed_priority(200)
    assert prio == min(98, os.sched_get_priority_max(os.SCHED_FIFO)) and "lowered" in why


@pytest.mark.skipif(not TWO_CPUS, reason="needs two CPUs to move between")
def test_the_loop_process_moves_onto_its_cpu_with_timer_slack_and_is_put_back(tmp_path):
    before = os.sched_getaffinity(0)
    slack_before = Path(f"/proc/{os.getpid()}/timerslack_ns").read_text()
    rt = RealtimeSettings(RealtimeConfig(loop_cpus=[max(before)]), paced=False, period_ns=1_000_000)
    try:
        rt.apply_process()
        assert os.sched_getaffinity(0) == {max(before)}
        assert status_field(os.getpid(), "Cpus_allowed_list") == str(max(before))
        assert Path(f"/proc/{os.getpid()}/timerslack_ns").read_text().strip() == "1000"
        assert rt.report()["applied"]["loop"]["cpus"] == [max(before)]
    finally:
        rt.close()
    assert os.sched_getaffinity(0) == before
    assert Path(f"/proc/{os.getpid()}/timerslack_ns").read_text() == slack_before


@pytest.mark.skipif(not ROOT, reason="mlockall of a whole test process needs CAP_IPC_LOCK")
def test_mlockall_locks_the_process_memory_and_close_unlocks_it():
    rt = RealtimeSettings(RealtimeConfig(mlockall=True, lockstep_placement="inherit"), paced=False,
                          period_ns=1_000_000)
    try:
        rt.apply_process()
        assert int(status_field(os.getpid(), "VmLck").split()[0]) > 0
        assert rt.report()["applied"]["loop"]["mlockall"] is True
    finally:
        rt.close()
    assert int(status_field(os.getpid(), "VmLck").split()[0]) == 0


@pytest.mark.skipif(not (ROOT and shutil.which("chrt")), reason="SCHED_FIFO needs CAP_SYS_NICE")
def test_a_paced_loop_puts_itself_and_the_controller_on_fifo_and_back(sleeper):
    cfg = RealtimeConfig(policy="fifo", priority=11, controller_priority=12, gc_freeze=False,
                         realtime_placement="inherit")
    rt = RealtimeSettings(cfg, paced=True, period_ns=1_000_000)
    rt.place_controller(sleeper.pid)
    try:
        rt.enter_loop()  # this test thread is at FIFO 11 until leave_loop: it only reads /proc
        loop_sched, ctl_sched = chrt_of(os.getpid()), chrt_of(sleeper.pid)
    finally:
        rt.leave_loop()
        rt.close()
    assert "SCHED_FIFO" in loop_sched and "priority: 11" in loop_sched
    assert "SCHED_FIFO" in ctl_sched and "priority: 12" in ctl_sched
    assert "SCHED_OTHER" in chrt_of(os.getpid()) and "SCHED_OTHER" in chrt_of(sleeper.pid)
    applied = rt.report()["applied"]
    assert applied["controller"]["policy"] == "fifo" and applied["controller"]["priority"] == 12
    assert rt.report()["not_applied"] == []


@pytest.mark.skipif(not (ROOT and shutil.which("chrt")), reason="needs root to set up")
def test_lockstep_never_runs_at_fifo(sleeper):
    rt = RealtimeSettings(RealtimeConfig(policy="fifo", gc_freeze=False, lockstep_placement="inherit"),
                          paced=False, period_ns=1_000_000)
    rt.place_controller(sleeper.pid)
    try:
        rt.enter_loop()
        assert "SCHED_OTHER" in chrt_of(os.getpid()) and "SCHED_OTHER" in chrt_of(sleeper.pid)
    finally:
        rt.close()
    assert "not used in lockstep" in rt.report()["applied"]["loop"]["policy_note"]


REFUSED = """
import json, os
from hil.config.schema import RealtimeConfig
from hil.realtime import RealtimeSettings
os.setgid(65534); os.setuid(65534)  # nobody: no CAP_SYS_NICE, RLIMIT_RTPRIO as set below
rt = RealtimeSettings(RealtimeConfig(policy="fifo", gc_freeze=False, realtime_placement="inherit"),
                      paced=True, period_ns=1_000_000)
rt.apply_process(); rt.enter_loop(); rt.close()
print(json.dumps(rt.report()))
"""


@pytest.mark.skipif(not ROOT, reason="drops to an unprivileged user to be refused")
def test_a_priority_the_machine_refuses_is_one_line_on_stderr_and_the_run_goes_on():
    def no_rtprio():
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))

    proc = subprocess.run([sys.executable, "-c", REFUSED], capture_output=True, text=True, timeout=60,
                          preexec_fn=no_rtprio, cwd="/", env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("hil run: real-time settings not applied")]
    assert len(lines) == 1 and "SCHED_FIFO 50 for the loop: refused" in lines[0]
    assert "not a PREEMPT_RT kernel" in lines[0] or report["kernel"]["preempt_rt"]
    assert report["applied"]["loop"]["policy"] == "other"
    assert any("refused" in n and "RLIMIT_RTPRIO = 0" in n for n in report["not_applied"])


@pytest.mark.skipif(not TWO_CPUS, reason="needs two CPUs to place apart")
def test_pair_placement_puts_the_controller_with_the_loop_and_other_children_on_the_logger_cpus(sleeper):
    other = subprocess.Popen(["sleep", "30"])  # a child that is not the controller: a logger's place
    rt = RealtimeSettings(RealtimeConfig(), paced=False, period_ns=1_000_000)
    try:
        rt.apply_process()
        rt.place_controller(sleeper.pid)
        rt.place_helpers()
        loop_cpu = rt.placement.loop
        assert len(loop_cpu) == 1 and loop_cpu[0] not in rt.placement.logger
        assert status_field(sleeper.pid, "Cpus_allowed_list") == str(loop_cpu[0])
        assert status_field(os.getpid(), "Cpus_allowed_list") == str(loop_cpu[0])
        logger = cpu_list(status_field(other.pid, "Cpus_allowed_list"))
        assert logger == rt.placement.logger == rt.report()["applied"]["logger"]["cpus"]
    finally:
        rt.close()
        other.kill()
        other.wait()


def _spinners_of(pid: int) -> list[int]:
    """The children of ``pid`` at SCHED_IDLE: the keep-awake spinners it started (by their policy,
    as the kernel has it: one on a busy CPU may not have got as far as its command line yet)."""
    out = []
    for kid in Path(f"/proc/{pid}/task/{pid}/children").read_text().split():
        try:
            if os.sched_getscheduler(int(kid)) == os.SCHED_IDLE:
                out.append(int(kid))
        except OSError:
            continue  # ended meanwhile
    return out


def _spinners_while_looping(rt: RealtimeSettings, controller: subprocess.Popen | None = None) -> list[int]:
    """The spinners this process has while ``rt``'s loop runs (``enter_loop`` to ``close``)."""
    if controller is not None:
        rt.place_controller(controller.pid)
    try:
        rt.enter_loop()
        return _spinners_of(os.getpid())
    finally:
        rt.close()


@pytest.mark.skipif(not ROOT, reason="needs SCHED_FIFO for the loop and the controller")
def test_keep_awake_spins_at_sched_idle_on_the_loop_and_controller_cpus_while_the_loop_runs(sleeper):
    cpus = sorted(os.sched_getaffinity(0))
    cfg = RealtimeConfig(keep_awake=True, policy="fifo", gc_freeze=False, realtime_placement="inherit",
                         controller_cpus=[cpus[-1]], loop_cpus=[cpus[0]])
    rt = RealtimeSettings(cfg, paced=True, period_ns=1_000_000)
    rt.apply_process()
    rt.place_controller(sleeper.pid)
    try:
        rt.enter_loop()
        spinners = _spinners_of(os.getpid())
        seen = {pid: (chrt_of(pid), status_field(pid, "Cpus_allowed_list")) for pid in spinners}
        own_sessions = [os.getsid(pid) == pid for pid in spinners]
        autogroups = [Path(f"/proc/{pid}/autogroup").read_text() for pid in spinners
                      if Path(f"/proc/{pid}/autogroup").exists()]
    finally:
        rt.close()
    assert all(own_sessions) and all(g.strip().endswith("nice 19") for g in autogroups), autogroups
    assert sorted(cpu_list(allowed)[0] for _, allowed in seen.values()) == sorted({cpus[0], cpus[-1]})
    assert all("SCHED_IDLE" in sched for sched, _ in seen.values()), seen
    assert rt.report()["applied"]["loop"]["keep_awake_cpus"] == sorted({cpus[0], cpus[-1]})
    assert rt.report()["requested"]["keep_awake"] is True
    assert _spinners_of(os.getpid()) == [] and not any(Path(f"/proc/{p}").exists() for p in spinners)


def test_keep_awake_is_not_used_in_lockstep():
    rt = RealtimeSettings(RealtimeConfig(keep_awake=True, gc_freeze=False, lockstep_placement="inherit"),
                          paced=False, period_ns=1_000_000)
    assert _spinners_while_looping(rt) == []
    assert "not used in lockstep" in rt.report()["applied"]["loop"]["keep_awake_note"]


def test_a_spinner_ends_by_itself_when_the_process_that_started_it_is_gone():
    code = ("import os; from hil.keep_awake import KeepAwake; k = KeepAwake([0]); k.start(); "
            "print(k.pids[0], flush=True); os._exit(0)")  # dies without stopping it
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    pid = int(out.stdout)
    deadline = time.monotonic() + 10
    while Path(f"/proc/{pid}").exists() and status_field(pid, "State")[0] != "Z" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not Path(f"/proc/{pid}").exists() or status_field(pid, "State")[0] == "Z"


@pytest.mark.skipif(not ROOT, reason="needs SCHED_FIFO for the loop")
def test_keep_awake_needs_cpus_of_its_own():
    rt = RealtimeSettings(RealtimeConfig(keep_awake=True, policy="fifo", gc_freeze=False,
                                         realtime_placement="inherit"), paced=True, period_ns=1_000_000)
    assert _spinners_while_looping(rt) == []  # "inherit" pins nothing: no spinner on every CPU
    assert "placement pins neither" in rt.report()["applied"]["loop"]["keep_awake_note"]


def test_keep_awake_is_not_used_without_a_real_time_policy(sleeper):
    """Under SCHED_OTHER a spinner in another session is weighed against the controller's session
    as an equal (autogroups): it could starve the controller, so there is none."""
    cfg = RealtimeConfig(keep_awake=True, gc_freeze=False, loop_cpus=[0], controller_cpus=[0])
    rt = RealtimeSettings(cfg, paced=True, period_ns=1_000_000)
    assert _spinners_while_looping(rt, sleeper) == []
    assert "needs policy fifo or rr" in rt.report()["applied"]["loop"]["keep_awake_note"]


@pytest.mark.parametrize(("cgroup", "files", "quota"), [
    ("0::/bench/run1\n", {"bench/run1/cpu.max": "max 100000", "bench/cpu.max": "200000 100000"},
     "bench/cpu.max = 200000 100000"),  # v2: a quota on a parent counts
    ("0::/bench\n", {"bench/cpu.max": "max 100000"}, None),
    ("4:cpu,cpuacct:/docker/abc\n1:memory:/x\n", {"cpu,cpuacct/docker/abc/cpu.cfs_quota_us": "150000"},
     "cpu,cpuacct/docker/abc/cpu.cfs_quota_us = 150000"),  # v1
    ("4:cpu,cpuacct:/\n", {"cpu,cpuacct/cpu.cfs_quota_us": "-1"}, None),
])
def test_a_cpu_quota_of_the_cgroup_is_found_in_v1_and_v2_layouts(tmp_path, cgroup, files, quota):
    from hil.keep_awake import cpu_quota

    (tmp_path / "cgroup").write_text(cgroup)
    root = tmp_path / "fs"
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text + "\n")
    found = cpu_quota(tmp_path / "cgroup", root)
    assert found == (None if quota is None else f"{root / quota.split(' = ')[0]} = {quota.split(' = ')[1]}")
