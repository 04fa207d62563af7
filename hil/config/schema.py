"""The typed rig schema: one dataclass per TOML table of a rig config.

Units are in the key names (``step_s``, ``period_s``, ``bitrate``). Every table is loaded
strictly by ``hil.config.strict``: unknown keys and wrong types are errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

ScalarParam = float | int | bool | str


@dataclass
class PlantConfig:
    """``[plant]``: what the rig steps, and at which step."""

    kind: Literal["fmu", "system", "modbus", "cia402"] = "fmu"
    #: built-in FMU name (``hil fmu build`` knows them) or a path to a .fmu, relative to the config
    fmu: str = ""
    step_s: float = 0.001
    #: plant inputs the controller commands or the scenario drives
    inputs: list[str] = field(default_factory=list)
    #: plant outputs the rig reads every step (sent as sensor signals, traced)
    outputs: list[str] = field(default_factory=list)
    #: further plant outputs the rig reads and traces but does not send to the controller
    observe: list[str] = field(default_factory=list)
    parameters: dict[str, ScalarParam] = field(default_factory=dict)
    #: inputs applied in the safe state (default: 0 for every input)
    safe_inputs: dict[str, float] = field(default_factory=dict)
    #: how to run an FMU that offers both: co-simulation, model exchange (fixed-step RK4) or auto
    interface: Literal["auto", "cs", "me"] = "auto"
    #: which build of a built-in FMU (default 2); for a .fmu path, the version the file must declare
    fmi_version: Literal[2, 3] | None = None
    #: wall time one plant call (e.g. fmi2DoStep) may take, also in lockstep, before ``hil run``
    #: ends the run as ``plant_hung``
    step_timeout_s: float = 5.0
    #: kind = "system": an SSP file (.ssp or .ssd) relative to the config describing the FMUs and
    #: their connections, and/or the free table ``[plant.system]`` (hil.cosim.config checks both)
    ssp: str = ""
    system: dict[str, Any] = field(default_factory=dict)
    #: the drive tables of the other kinds, validated by their adapters
    modbus: dict[str, Any] = field(default_factory=dict)
    cia402: dict[str, Any] = field(default_factory=dict)


@dataclass
class ScenarioConfig:
    """``[scenario]``: duration, references (by tracked signal) and disturbances (by plant input)."""

    duration_s: float
    #: ``[scenario.reference.<signal>]`` tables: ``kind`` + the trajectory's parameters
    reference: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: ``[scenario.disturbance.<plant input>]`` tables, evaluated by the rig each plant step
    disturbance: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass
class BusConfig:
    """``[bus]``: the python-can bus; ``interface`` picks socketcan, pcan, kvaser, ..."""

    interface: str = "hil_loopback"
    #: "auto" makes a channel unique to the run (loopback only)
    channel: str = "auto"
    bitrate: int = 1_000_000
    data_bitrate: int = 5_000_000
    fd: bool = True
    #: DBC file of the rig's frames, relative to the config file; "" or "auto": the rig derives
    #: the frames from the plant, the law and the scenario (docs/protocol.md, "Derived layout")
    dbc: str = "auto"
    #: extra keyword arguments for ``can.Bus`` (e.g. ``app_name`` for vector)
    options: dict[str, Any] = field(default_factory=dict)
    #: E2E protection (docs/protocol.md): "crc" (CRC with Data ID and session) or "mac" (also a
    #: truncated HMAC-SHA256 with a per-run key; CAN FD only)
    e2e: Literal["crc", "mac"] = "crc"
    #: a per-run session value in every CRC, announced in the start frame; false for a
    #: fixed-firmware ECU that cannot read it
    session: bool = True


@dataclass
class FramesConfig:
    """``[frames]``: which DBC messages play which role (derived with the layout when
    ``bus.dbc`` is "auto")."""

    sensors: list[str] = field(default_factory=lambda: ["RIG_SENSORS"])
    setpoints: list[str] = field(default_factory=lambda: ["RIG_SETPOINTS"])
    commands: list[str] = field(default_factory=lambda: ["CTRL_COMMAND"])
    status: str = "CTRL_STATUS"
    #: the rig's start frame (announces the session); needed when bus.session is true
    start: str = "RIG_START"
    #: the rig's end-of-run frame (a controller exits or re-arms on it); none if the DBC has none
    stop: str = "RIG_STOP"


@dataclass
class ControllerConfig:
    """``[controller]``: the controller under test, run as its own process: a law ``hil run``
    starts (``launch = "child"``), or an external process or ECU on the bus (docs/protocol.md)."""

    #: the built-in or plugin law; needed with launch = "child", optional with "external" (the
    #: law the external controller mirrors: its setpoints go into the derived layout)
    law: str = ""
    period_s: float = 0.001
    params: dict[str, Any] = field(default_factory=dict)
    #: "child": hil run starts ``hil controller run`` itself; "external": it is already on the bus
    launch: Literal["child", "external"] = "child"
    ready_timeout_s: float = 30.0
    #: how summary, recording and report name the controller (default: the law; "external")
    name: str = ""
    #: derived layout, external controller without a law: the setpoint signals it reads
    #: (default: ``<x>_ref`` of every scenario.reference.<x>) and the plant inputs it commands
    #: (default: every plant input the scenario does not drive)
    setpoints: list[str] = field(default_factory=list)
    commands: list[str] = field(default_factory=list)
    #: what the command frames' counter is: "echo" (the k of the sensor frames they answer;
    #: every clock mode) or "free" (ECU mode, realtime/scaled only: the ECU's own free-running
    #: counter; the rig applies the newest valid command and measures its age)
    counter: Literal["echo", "free"] = "echo"
    #: ``[controllers.<name>]`` only: the DBC messages this controller sends (a derived layout
    #: names them ``<NAME>_COMMAND``, ``<NAME>_COMMAND_2``, ... and ``<NAME>_STATUS``); the single
    #: ``[controller]`` names its frames in ``[frames]``
    command_frames: list[str] = field(default_factory=list)
    status_frame: str = ""

    @property
    def display_name(self) -> str:
        """The controller's name in summary, trace metadata, recording and report."""
        return self.name or self.law or "external"


@dataclass
class RealtimeConfig:
    """``[clock.realtime]``: real-time settings of the loop and controller processes
    (``hil.realtime``; README "Real-time settings"). The defaults need no privileges."""

    #: scheduling policy of the loop thread and the controller while a paced loop runs
    #: ("fifo" / "rr" need CAP_SYS_NICE or RLIMIT_RTPRIO; lockstep always stays "other")
    policy: Literal["other", "fifo", "rr"] = "other"
    #: real-time priority of the loop (1..98); the controller's (default: the same)
    priority: int = 50
    controller_priority: int | None = None
    #: lock all memory of the loop and controller processes (CAP_IPC_LOCK or RLIMIT_MEMLOCK)
    mlockall: bool = False
    #: gc.freeze() before the loop and no garbage collection while it runs
    gc_freeze: bool = True
    #: paced clocks: sleep to this long before each deadline, spin only the rest (bounded)
    spin_us: float = 100.0
    #: paced clocks with policy fifo / rr: a SCHED_IDLE process spins on the loop's and the
    #: controller's CPUs while the loop runs, so they never go idle (a wake-up from idle is slow:
    #: hil.keep_awake); those CPUs show 100 % busy during the run (not with placement "inherit",
    #: nor in a cgroup with a CPU quota)
    keep_awake: bool = False
    #: timer slack of the loop thread (Linux default 50 us for SCHED_OTHER)
    timer_slack_us: float = 1.0
    #: the loop process's GIL switch interval while the loop runs (Python's default 5000 us
    #: lets the trace writer thread hold the loop up to 5 ms past a deadline); 0: unchanged
    switch_interval_us: float = 200.0
    #: where the processes run: "pair" (loop and controller on one CPU, loggers on the others),
    #: "apart" (loop and controller on two CPUs) or "inherit" (as started)
    lockstep_placement: Literal["pair", "apart", "inherit"] = "pair"
    realtime_placement: Literal["pair", "apart", "inherit"] = "pair"
    #: absolute CPU numbers that override the placement for one role
    loop_cpus: list[int] = field(default_factory=list)
    controller_cpus: list[int] = field(default_factory=list)
    logger_cpus: list[int] = field(default_factory=list)


@dataclass
class ClockConfig:
    """``[clock]``: ``realtime``, ``scaled:F`` (F x wall speed) or ``lockstep``."""

    mode: str = "realtime"
    #: lockstep: how long to wait for the command frames of one step before the watchdog trips
    command_timeout_s: float = 2.0
    #: realtime: fraction of the plant step the loop waits for the command of the current tick
    command_window: float = 0.8
    #: realtime: where that window starts. "start": when the step really started, so a step that
    #: starts late (counted in lateness and overruns) still gives the controller its whole window;
    #: "deadline": at the step's deadline, so a late start leaves the controller that much less
    command_window_from: Literal["start", "deadline"] = "start"
    #: realtime: what to do when a step starts later than one plant step after its deadline
    overrun: Literal["continue", "skip", "stop"] = "continue"
    overrun_limit: int = 100
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)


@dataclass
class SensorSignalConfig:
    """``[sensor_model.signals.<output>]``: what the sensor does to a plant output."""

    noise_std: float = 0.0
    quantum: float = 0.0
    offset: float = 0.0


@dataclass
class SensorModelConfig:
    """``[sensor_model]``: noise and quantisation between plant and sensor frames."""

    #: the noise generator's seed; when left out it is the rig's top-level ``seed`` (set by
    #: ``load_rig``), so one ``seed`` drives every random source of a run
    seed: int | None = None
    signals: dict[str, SensorSignalConfig] = field(default_factory=dict)


@dataclass
class WatchdogConfig:
    """``[watchdog]``: what happens when command frames stop."""

    timeout_periods: int = 5
    #: "zero": safe inputs (zero torque); "hold": keep the last command
    action: Literal["zero", "hold"] = "zero"
    fail_run: bool = True


@dataclass
class LimitConfig:
    """``[limits.<plant input>]``: commands outside [min, max] are clamped and counted."""

    min: float
    max: float


@dataclass
class OutputsConfig:
    """``[outputs]``: where the run folder goes and what it holds."""

    dir: str = "runs"
    #: what the trace becomes at the end of the run, besides trace.parquet (always written):
    #: "parquet", "csv" (+ trace.units.csv), "mf4" (ASAM MDF 4), or a list, e.g. ["parquet", "mf4"]
    trace: str | list[str] = "parquet"
    #: bus log file name in the run folder (".blf", ".asc", ".log", ".csv", ".mf4" with the DBC
    #: embedded); empty: no bus log
    bus_log: str = ""


@dataclass
class TelemetryConfig:
    """``[telemetry]``: live Rerun streaming (a .rrd is always written when enabled)."""

    enabled: bool = True
    viewer: str = "none"


#: every fault kind of the catalogue, ``<family>.<kind>`` (README "Fault injection")
FAULT_KINDS = (
    "sensor.offset", "sensor.gain", "sensor.drift", "sensor.stuck", "sensor.noise", "sensor.dropout",
    "sensor.quantise", "sensor.spike",
    "actuator.stuck", "actuator.gain", "actuator.offset", "actuator.deadzone", "actuator.saturation",
    "actuator.delay",
    "bus.drop", "bus.delay", "bus.duplicate", "bus.reorder", "bus.corrupt_crc", "bus.corrupt_payload",
    "bus.freeze_counter", "bus.replay_counter", "bus.babble", "bus.bus_off",
    "controller.pause", "controller.kill", "controller.cpu_hog",
    "plant.parameter", "plant.link_outage",
)  # fmt: skip


@dataclass
class FaultConfig:
    """``[[faults]]``: one fault of the catalogue: what (``kind``), on what (the target key of
    its family), when (the trigger keys) and how much (the parameters its kind takes; a key
    the kind does not take is an error). ``hil.rig.faults.catalogue`` lists, per kind, the
    target, the required and the optional parameters."""

    #: names the fault: trace column ``fault.<name>``, events, ``hil fault RUN_DIR NAME on|off``
    name: str
    #: ``<family>.<kind>``, one of :data:`FAULT_KINDS`
    kind: str
    # -- target (the key of the kind's family)
    #: sensor.*: a sensor signal (a plant output the sensor frames carry); actuator.*: a commanded plant input
    signal: str = ""
    #: bus.*: one of the rig's frames, by DBC message name ...
    frame: str = ""
    #: ... or every frame of a role: "sensors", "setpoints", "commands", "status"
    role: str = ""
    #: bus.babble: the 11-bit ID the babbling node floods (default 0x000, the highest priority)
    frame_id: int | None = None
    #: plant.parameter: a tunable parameter of the FMU
    parameter: str = ""
    #: controller.*: which of several controllers (``[controllers.<name>]``; default the first)
    controller: str = ""
    # -- trigger
    #: "auto": the keys below switch it; "manual": off until switched by hand (``hil fault``); any
    #: fault can be switched by hand during a run
    trigger: Literal["auto", "manual"] = "auto"
    #: first plant step it may be on (simulated time or step; default 0)
    start_s: float | None = None
    start_step: int | None = None
    #: how long it stays on (default: to the end of the run, or while ``when`` holds)
    duration_s: float | None = None
    duration_steps: int | None = None
    #: intermittent: on for ``duty`` of every ``period_s``, from its start
    period_s: float | None = None
    duty: float | None = None
    #: a condition on trace columns, e.g. "y.theta1 > 0.5 and t_s < 3" (comparisons of a column with
    #: a number, ``abs(column)``, joined by and / or, parentheses). Without a duration the fault is on
    #: while it holds; with one, the first time it holds starts the fault for that duration.
    when: str = ""
    # -- parameters (which ones a kind takes: hil.rig.faults.catalogue)
    value: float | None = None
    gain: float | None = None
    #: sensor.drift: signal units per second of simulated time
    rate: float | None = None
    std: float | None = None
    quantum: float | None = None
    #: actuator.deadzone: |u| below this is 0
    band: float | None = None
    min: float | None = None
    max: float | None = None
    #: actuator.delay: plant steps
    steps: int | None = None
    #: bus.delay, bus.replay_counter: controller periods
    periods: int | None = None
    #: bus.drop: every n-th frame
    every: int | None = None
    probability: float | None = None
    #: bus.corrupt_payload: bits flipped per frame
    bits: int | None = None
    #: bus.babble: frames per second of simulated time
    rate_hz: float | None = None
    #: bus.corrupt_payload: recompute the CRC (and MAC) after flipping, so only the receiver's
    #: plausibility checks can catch it (the E2E check cannot)
    keep_crc: bool = False


@dataclass
class CheckConfig:
    """``[[checks]]``: one pass / fail criterion, judged after the run from its trace and summary
    by ``hil.rig.verdict`` (never in the loop). Each kind takes some of these keys and refuses
    the others; times are simulated time (the trace's ``t_s``)."""

    kind: Literal["bound", "settling", "recovery", "safe_state", "no_rejected_applied", "commands", "lateness",
                  "exit_reason"]
    #: shown in the verdict, the summary line and JUnit; default: made from the kind and its keys
    name: str = ""
    #: a trace column, e.g. "e.theta1", "y.theta1", "u.tau1" (bound, settling, recovery)
    signal: str | None = None
    #: bound: which statistic of the signal over [t0_s, t1_s)
    stat: Literal["max_abs", "rms", "mean", "max", "min", "iae"] | None = None
    t0_s: float | None = None
    #: the end of the window (bound, settling, recovery); default: the end of the trace
    t1_s: float | None = None
    #: bound: the statistic must be <= max and/or >= min (the signal's unit)
    max: float | None = None
    min: float | None = None
    #: settling: the time of the step it settles after
    at_s: float | None = None
    #: recovery: from the end of this fault (a [[faults]] name) or from this time
    after_fault: str | None = None
    after_s: float | None = None
    #: settling, recovery: |signal| < band from at most within_s after the anchor to t1_s
    band: float | None = None
    #: settling, recovery, safe_state: the bound on the measured time
    within_s: float | None = None
    #: safe_state: measured from this fault's start (default: from the last fresh command)
    since_fault: str | None = None
    #: no_rejected_applied: at least this many command frames must have been rejected (default 1)
    min_rejected: int | None = None
    #: commands: (late + missing commands) / controller steps must be <= this
    max_fraction: float | None = None
    #: lateness (realtime only; skipped in lockstep): this percentile of the step lateness ...
    percentile: Literal["p50", "p99", "max"] | None = None
    #: ... must be <= this
    max_us: float | None = None
    #: exit_reason: the run must end with this reason (or one of these)
    expect_exit: str | list[str] | None = None


@dataclass
class RigConfig:
    """A whole rig: plant, scenario, bus, controller, clock and safety."""

    plant: PlantConfig
    scenario: ScenarioConfig
    #: the one controller; with ``[controllers.<name>]`` instead, what they share (period, counter
    #: mode, name list), filled in by ``hil.config.controllers.normalize``
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    #: several controllers, each its own process with its own command and status frames
    controllers: dict[str, ControllerConfig] = field(default_factory=dict)
    name: str = ""
    description: str = ""
    #: drives every random source of a run (sensor noise, fault randomness); an explicit
    #: ``sensor_model.seed`` overrides it for the sensor model. Campaigns set it per case.
    seed: int = 0
    bus: BusConfig = field(default_factory=BusConfig)
    frames: FramesConfig = field(default_factory=FramesConfig)
    clock: ClockConfig = field(default_factory=ClockConfig)
    sensor_model: SensorModelConfig = field(default_factory=SensorModelConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    limits: dict[str, LimitConfig] = field(default_factory=dict)
    outputs: OutputsConfig = field(default_factory=OutputsConfig)
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    #: ``[[faults]]``: faults injected during the run (hil.rig.faults)
    faults: list[FaultConfig] = field(default_factory=list)
    #: ``[[checks]]``: judged after the run into ``summary.json`` ``verdict`` (none: verdict "none")
    checks: list[CheckConfig] = field(default_factory=list)
    #: the verdict ``hil test`` expects of this config: "pass", or "fail" (a test that documents a
    #: failure passes when the checks fail); ``hil run`` reports the verdict as it is
    expect: Literal["pass", "fail"] = "pass"
    #: with expect = "fail": the names of the checks that must fail (default: any may)
    expect_failing: list[str] = field(default_factory=list)
