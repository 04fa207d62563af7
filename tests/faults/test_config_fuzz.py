"""Input that cannot break the rig: seeded mutations of the shipped rig configs.

Every mutated config is checked with ``hil check`` in worker processes under a memory limit
and a per-case alarm; a sample of them also goes through ``hil run`` (lockstep, 50 ms). Each
must either pass or be refused with exit status 2 and a config error of one line per problem
that names the mutated key — never a traceback, a hang or unbounded memory. What ``hil check``
accepts, ``hil run`` must run; what it refuses, ``hil run`` refuses the same way.
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from hil.config.dump import dumps
from tests.conftest import REPO, RIG_CONFIG

SEED = 14
#: mutated copies of the shipped configs, checked in-process
N_CHECKED = 240
#: mutated copies of short lockstep runs, checked and then given to `hil run`
N_RUN_CANDIDATES = 50
N_RUNS_ACCEPTED, N_RUNS_REFUSED = 8, 6
CASE_TIMEOUT_S = 20.0
RUN_TIMEOUT_S = 90.0
RUN_MEMORY_BYTES = 6 << 30

NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-300, -1e-300, -1.0, 0.0, 0, -1, 2**63 - 1, -(2**63)]
WRONG_TYPES = ["text", 1, 2.5, True, [1, "a"], {"k": 1}, [], {}]
STRINGS = ["", "\x00", "a\x00b", "\x1b[2J\x1b[31mred", "line\nbreak\r", "\u202eevil", "\x7f\x01", "../../escape",
           "/abs/name", "x" * 1_000_000, "\u00e4" * 1000, " ", "con:nul?*"]
FILE_KEYS = [("plant", "fmu"), ("bus", "dbc"), ("outputs", "dir"), ("plant", "cia402", "eds"),
             ("bus", "options", "runtime_dir"), ("outputs", "bus_log")]
PROBLEM_LINE = re.compile(r"^  (?P<file>.+?): (?P<key>.+?): expected .+, got .*$")


@dataclass
class Case:
    id: str
    kind: str
    key: str  # the dotted key the mutation touched ("<file>" for the file as a whole)
    path: str
    run: bool = False
    overrides: list[str] = field(default_factory=list)


def _leaves(data, prefix=()):
    """Every (path, value) in a TOML tree, tables and lists included."""
    for k, v in (data.items() if isinstance(data, dict) else enumerate(data)):
        path = (*prefix, k)
        yield path, v
        if isinstance(v, (dict, list)):
            yield from _leaves(v, path)


def _dotted(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _set(data, path, value) -> None:
    node = data
    for p in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(p, {})
        else:
            node = node[p]
    node[path[-1]] = value


def _delete(data, path) -> None:
    node = data
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]


def _deep_list(depth: int):
    v: object = 1
    for _ in range(depth):
        v = [v]
    return v


def _deep_table(depth: int):
    v: object = {"x": 1}
    for i in range(depth):
        v = {f"k{i}": v}
    return v


class Fuzzer:
    """Seeded mutations written as files under ``root`` (a copy of rig_config/ with its DBCs)."""

    def __init__(self, root: Path, rng: random.Random):
        self.root, self.rng = root, rng
        self.specials = self._special_files()
        self.n = 0

    def _special_files(self) -> dict[str, str]:
        d = self.root / "special"
        d.mkdir()
        (d / "folder").mkdir()
        os.mkfifo(d / "fifo")
        (d / "zero_link").symlink_to("/dev/zero")
        (d / "empty").write_bytes(b"")
        (d / "binary").write_bytes(bytes(random.Random(1).randrange(256) for _ in range(4096)))
        self._socket = socket.socket(socket.AF_UNIX)
        self._socket.bind(str(d / "sock"))
        return {"dev_zero": "/dev/zero", "dev_null": "/dev/null", "folder": str(d / "folder"),
                "fifo": str(d / "fifo"), "zero_link": str(d / "zero_link"), "empty": str(d / "empty"),
                "binary": str(d / "binary"), "socket": str(d / "sock"), "long": "a" * 10_000,
                "long_parts": "x/" * 3000 + "f", "nul": "a\x00b"}

    def close(self) -> None:
        self._socket.close()

    def _write(self, base: Path, text: str | bytes, kind: str, key: str, run: bool) -> Case:
        self.n += 1
        where = self.root / base.relative_to(RIG_CONFIG).parent
        path = where / f"fuzz{self.n:04d}-{base.name}"
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
        return Case(f"{self.n:04d}-{base.stem}-{kind}", kind, key, str(path), run)

    def mutate(self, base: Path, data: dict, run: bool) -> Case:
        rng = self.rng
        data = copy.deepcopy(data)
        kind = rng.choices(["delete", "type", "number", "string", "unknown_key", "deep", "file", "text"],
                           weights=[4, 4, 6, 3, 2, 1, 3, 2])[0]
        leaves = list(_leaves(data))
        if kind == "delete":
            path, _ = rng.choice(leaves)
            _delete(data, path)
        elif kind == "type":
            path, _ = rng.choice(leaves)
            _set(data, path, rng.choice(WRONG_TYPES))
        elif kind == "number":
            numeric = [lv for lv in leaves if isinstance(lv[1], (int, float)) and not isinstance(lv[1], bool)]
            path, _ = rng.choice(numeric or leaves)
            _set(data, path, rng.choice(NUMBERS))
        elif kind == "string":
            strings = [lv for lv in leaves if isinstance(lv[1], str)] + [((t, "name"), "") for t in ("",) if run]
            path, _ = rng.choice(strings or leaves)
            path = tuple(p for p in path if p != "")
            _set(data, path, rng.choice(STRINGS))
        elif kind == "unknown_key":
            tables = [()] + [p for p, v in leaves if isinstance(v, dict)]
            table = rng.choice(tables)
            name = rng.choice(["bogus", "a\x00b", "\u00e4\u00f6\u00fc", "line\nbreak", "x" * 5000, ""])
            path = (*table, name)
            _set(data, path, rng.choice(WRONG_TYPES + NUMBERS[:3]))
        elif kind == "deep":
            path, _ = rng.choice(leaves)
            _set(data, path, _deep_list(rng.choice([40, 200])) if rng.random() < 0.5 else _deep_table(40))
        elif kind == "file":
            path = rng.choice(FILE_KEYS)
            _set(data, path, self.specials[rng.choice(sorted(self.specials))])
        if kind != "text":
            return self._write(base, dumps(data), kind, _dotted(path), run)
        text = dumps(data).encode()
        how = rng.choice(["not_utf8", "nul_byte", "truncated", "deep_array", "deep_keys"])
        at = rng.randrange(len(text))
        if how == "not_utf8":
            text = text[:at] + b"\xff\xfe" + text[at:]
        elif how == "nul_byte":
            text = text[:at] + b"\x00" + text[at:]
        elif how == "truncated":
            text = text[:at]
        elif how == "deep_array":
            text = b"deep = " + b"[" * 5000 + b"]" * 5000 + b"\n" + text
        else:
            text = b".".join([b"k"] * 300) + b" = 1\n" + text
        return self._write(base, text, f"text-{how}", "<file>", run)

    def config_path_cases(self) -> list[Case]:
        """The config path itself is not a config file."""
        cases = []
        for name in ("folder", "fifo", "dev_zero", "zero_link", "binary", "long", "socket", "empty"):
            self.n += 1
            cases.append(Case(f"{self.n:04d}-config-path-{name}", "config_path", "<file>", self.specials[name]))
        return cases


def _bases() -> list[Path]:
    return sorted(RIG_CONFIG.glob("*.toml")) + sorted((RIG_CONFIG / "drives").glob("*.toml"))


def _short_run(data: dict) -> dict:
    data = copy.deepcopy(data)
    data.setdefault("clock", {})["mode"] = "lockstep"
    data["scenario"]["duration_s"] = 0.05
    data.setdefault("telemetry", {})["enabled"] = False
    return data


def _make_cases(root: Path) -> tuple[list[Case], Fuzzer]:
    shutil.copytree(RIG_CONFIG, root, ignore=shutil.ignore_patterns("*.toml"))
    rng = random.Random(SEED)
    fuzzer = Fuzzer(root, rng)
    bases = [(b, tomllib.loads(b.read_text())) for b in _bases()]
    cases = [fuzzer.mutate(*bases[i % len(bases)], run=False) for i in range(N_CHECKED)]
    fmu_bases = [(b, _short_run(d)) for b, d in bases if d["plant"].get("kind", "fmu") == "fmu"]
    cases += [fuzzer.mutate(*fmu_bases[i % len(fmu_bases)], run=True) for i in range(N_RUN_CANDIDATES)]
    return cases + fuzzer.config_path_cases(), fuzzer


def _check_all(cases: list[Case], tmp: Path, warm_up: list[str]) -> dict[str, dict]:
    """Two worker processes (the machine has two cores), each with half the cases."""
    procs = []
    for w in range(2):
        spec = tmp / f"cases{w}.json"
        spec.write_text(json.dumps({"timeout_s": CASE_TIMEOUT_S, "warm_up": warm_up,
                                    "cases": [vars(c) for c in cases[w::2]]}))
        procs.append((subprocess.Popen([sys.executable, "-m", "tests.faults.config_fuzz_worker", str(spec),
                                        str(tmp / f"results{w}.json")], cwd=REPO,
                                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True), w))
    results = {}
    for proc, w in procs:
        out, _ = proc.communicate(timeout=600)
        assert proc.returncode == 0, f"worker {w} failed:\n{out[-5000:]}"
        data = json.loads((tmp / f"results{w}.json").read_text())
        results.update({r["id"]: r for r in data["results"]})
    return results


def _names_the_key(problem_keys: list[str], text: str, key: str) -> bool:
    """A problem is about the mutated key: its key is the mutated key, a table around it or a
    key inside it, or its text names the key."""
    if key == "<file>":  # a file cut short may still parse: then it misses keys, and says which
        return (any(k in ("<file>", "<syntax>") or k.startswith(("<", "deep", "k.k")) for k in problem_keys)
                or "(the key is missing)" in text)
    base = re.sub(r"\[\d+\]", "", key)  # plant.inputs[1] -> plant.inputs
    for k in problem_keys:
        k = re.sub(r"\[\d+\]", "", k)
        if k == base or base.startswith(k + ".") or k.startswith(base + "."):
            return True
    return base in text or base.encode("unicode_escape").decode()[:200] in text


def _config_error_problem(case: Case, rc, stderr: str, command: str) -> str | None:
    """None if: exit status 2 and ``hil COMMAND: error: N problems`` + N one-line problems, one
    of which names the mutated key; else what is wrong."""
    if rc != 2:
        return f"{case.id}: exit status {rc}\n{stderr[-3000:]}"
    lines = stderr.rstrip("\n").split("\n")
    head = re.match(rf"^hil {command}: error: (\d+) problems? in the rig config:$", lines[0])
    if not head:
        return f"{case.id}: {lines[0]!r}"
    problems = lines[1:]
    if len(problems) != int(head.group(1)):
        return f"{case.id}: {head.group(1)} problems announced, {len(problems)} lines:\n{stderr}"
    keys = []
    for line in problems:
        m = PROBLEM_LINE.match(line)
        if not (m and line.isprintable() and len(line) < 2000):
            return f"{case.id}: not one printable problem line: {line[:300]!r}"
        keys.append(m["key"])
    if not _names_the_key(keys, stderr, case.key):
        return f"{case.id}: mutated {case.key[:200]!r}, problems:\n{stderr[:3000]}"
    return None


def _hil_run(case: Case, tmp: Path, can_dir: Path) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp / "runs" / case.id
    out.mkdir(parents=True)
    env = {**os.environ, "HIL_CAN_RUNTIME_DIR": str(can_dir / case.id[:4])}  # a private loopback per run

    def limit_memory():
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (RUN_MEMORY_BYTES, RUN_MEMORY_BYTES))

    proc = subprocess.run([sys.executable, "-m", "hil", "run", case.path, "--quiet", "--out", str(out)],
                          cwd=out, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                          preexec_fn=limit_memory)
    return proc, out


def test_mutated_configs_pass_or_fail_with_one_line_per_problem_never_a_traceback(tmp_path):
    root = tmp_path / "rig_config"
    cases, fuzzer = _make_cases(root)
    try:
        results = _check_all(cases, tmp_path, [str(b) for b in _bases()])
    finally:
        fuzzer.close()
    assert len(results) == len(cases)
    escaped = {c.id: results[c.id] for c in cases if results[c.id]["rc"] not in (0, 2)}
    assert not escaped, "\n\n".join(f"{i}: {r['rc']}\n{r.get('traceback', '')}{r['stderr'][-2000:]}"
                                    for i, r in escaped.items())
    failures = []
    for case in cases:
        r = results[case.id]
        if r["rc"] == 2:
            failures.append(_config_error_problem(case, r["rc"], r["stderr"], "check"))
        elif not r["dump_round_trips"]:
            failures.append(f"{case.id}: config.toml would not read back as loaded")
    failures = [f for f in failures if f]
    assert not failures, f"{len(failures)} of {len(cases)} cases:\n\n" + "\n\n".join(failures)
    refused = sum(results[c.id]["rc"] == 2 for c in cases)
    assert 0.3 * len(cases) < refused < 0.95 * len(cases), f"{refused} of {len(cases)} refused: a weak fuzzer"

    # hil run on a sample: what check accepted runs, what it refused is refused alike
    candidates = [c for c in cases if c.run]
    accepted = [c for c in candidates if results[c.id]["rc"] == 0][:N_RUNS_ACCEPTED]
    rejected = [c for c in candidates if results[c.id]["rc"] == 2][:N_RUNS_REFUSED]
    assert len(accepted) >= N_RUNS_ACCEPTED // 2 and len(rejected) == N_RUNS_REFUSED
    can_dir = Path(tempfile.mkdtemp(prefix="hilfz-", dir="/tmp"))  # socket paths are limited to 107 bytes
    try:
        chosen = accepted + rejected
        with ThreadPoolExecutor(2) as pool:
            runs = list(zip(chosen, pool.map(lambda c: _hil_run(c, tmp_path, can_dir), chosen), strict=True))
    finally:
        shutil.rmtree(can_dir, ignore_errors=True)
    for case, (proc, out) in runs:
        output = proc.stdout + proc.stderr
        if "Traceback" in output:
            failures.append(f"{case.id}: a traceback\n{output[-3000:]}")
        elif case in rejected:
            checked = results[case.id]["stderr"].rstrip("\n").split("\n")[1:]
            failures.append(_config_error_problem(case, proc.returncode, proc.stderr, "run"))
            if proc.stderr.rstrip("\n").split("\n")[1:] != checked:
                failures.append(f"{case.id}: hil run and hil check disagree:\n{proc.stderr}")
            if any(out.iterdir()):
                failures.append(f"{case.id}: a refused config left a run folder")
        else:
            folders = list(out.iterdir())
            if len(folders) != 1 or not (folders[0] / "summary.json").exists():
                failures.append(f"{case.id}: no run folder with a summary (exit {proc.returncode})\n{output[-3000:]}")
                continue
            summary = json.loads((folders[0] / "summary.json").read_text())
            # a valid config may still be unstable (a 9e18 rad step): then the FMU refuses the step,
            # and the run says so naming the FMU, with a complete folder
            diverged = summary["exit_reason"] in ("error", "plant_terminated") and \
                summary["message"].startswith(("FmuCallError: ", "PlantTerminated: ")) and ".fmu" in summary["message"]
            if not diverged and (summary["exit_reason"] not in ("completed", "watchdog")
                                 or summary["timing"]["steps"] == 0):
                failures.append(f"{case.id}: {summary['exit_reason']}: {summary['message']}\n{output[-3000:]}")
            tomllib.loads((folders[0] / "config.toml").read_text())  # what the controller read
    failures = [f for f in failures if f]
    assert not failures, f"{len(failures)} of {len(runs)} runs:\n\n" + "\n\n".join(failures)


@pytest.mark.parametrize(("override", "key"), [
    ("controller.period_s=nan", "controller.period_s"), ("controller.period_s=inf", "controller.period_s"),
    ("controller.period_s=1e308", "controller.period_s"), ("controller.period_s=1e-300", "controller.period_s"),
    ("plant.step_s=nan", "plant.step_s"), ("plant.step_s=1e308", "plant.step_s"),
    ("plant.step_s=1e-300", "plant.step_s"), ("scenario.duration_s=inf", "scenario.duration_s"),
    ("scenario.duration_s=1e308", "scenario.duration_s"), ("scenario.duration_s=1e-300", "scenario.duration_s"),
    ("scenario.duration_s=0.0004", "scenario.duration_s"), ("clock.command_timeout_s=nan", "clock.command_timeout_s"),
    ("clock.command_timeout_s=1e308", "clock.command_timeout_s"),
    ("clock.command_timeout_s=1e-300", "clock.command_timeout_s"),
    ("plant.fmu='/dev/zero'", "plant.fmu"), ("bus.dbc='/dev/zero'", "bus.dbc"),
    (f"plant.fmu='{'a' * 10_000}'", "plant.fmu"), (f"bus.dbc='{'d/' * 5000}x.dbc'", "bus.dbc"),
    ("name='../../escape'", "name"), ("name='/tmp/absolute'", "name"), ("name='a\\u0001b'", "name"),
    ("outputs.bus_log='../../x.blf'", "outputs.bus_log"), ("outputs.bus_log='controller.log'", "outputs.bus_log"),
    ("plant.safe_inputs.tau1=nan", "plant.safe_inputs.tau1"), ("plant.safe_inputs.tau1=9.0", "plant.safe_inputs.tau1"),
    ("sensor_model.signals.theta1.noise_std=-0.1", "sensor_model.signals.theta1.noise_std"),
    ("sensor_model.signals.theta1.quantum=-0.1", "sensor_model.signals.theta1.quantum"),
    ("bus.options.bogus=1", "bus.options.bogus"), ("bus.options.fd=false", "bus.options.fd"),
    ("bus.options.receive_own_messages='yes'", "bus.options.receive_own_messages"),
    ("telemetry.viewer='grpc://nowhere'", "telemetry.viewer"), ("clock.mode='scaled:1e-300'", "clock.mode"),
])
def test_a_known_bad_value_is_one_config_error_naming_its_key(rig_config_dir, override, key):
    """The values that broke `hil check` or `hil run` before (a traceback, a 24 GB read, a run
    folder outside the output folder, a run of 0 steps that "completed")."""
    from hil.config.load import load_rig
    from hil.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        load_rig(rig_config_dir / "s001_pid.toml", [override])
    assert [p.key for p in info.value.problems] == [key], str(info.value)
    assert all(line.isprintable() for line in str(info.value).splitlines())
