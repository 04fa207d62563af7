"""The ``hil`` command line: run rigs, build and inspect FMUs, run controllers, report."""

from __future__ import annotations

import argparse
import os
import sys

from hil.errors import HilError


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set clock.mode=lockstep (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil",
                                     description="hil: a hardware-in-the-loop rig for robot joint controllers")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="run a rig config: plant FMU in the loop, controller as a process")
    p.add_argument("rig", help="rig config (TOML), e.g. rig_config/s001_pid.toml, or the name of a shipped "
                               "one, e.g. s001_pid")
    _add_set(p)
    p.add_argument("--clock", help="shorthand for --set clock.mode=MODE (realtime, lockstep, scaled:F)")
    p.add_argument("--duration", type=float, help="shorthand for --set scenario.duration_s=S")
    p.add_argument("--viewer", help="none | spawn | web | grpc://HOST:PORT (default: the config's)")
    p.add_argument("--out", help="parent folder of the run folder (default: the config's outputs.dir)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--in-process", action="store_true",
                   help="run the loop in this process (no supervisor: a crashing or hanging FMU takes "
                        "`hil run` with it; for debuggers)")
    p.add_argument("--replay-faults", metavar="SUMMARY",
                   help="apply the faults switched by hand in an earlier run (its summary.json) at the same "
                        "steps: a lockstep rerun reproduces that run")

    p = sub.add_parser("fault", help="switch a fault of a running run by hand (it must be in its [[faults]])")
    p.add_argument("run_dir", help="the run folder of the running run")
    p.add_argument("name", help="the fault's name")
    p.add_argument("state", choices=("on", "off", "auto"), help="on, off, or auto (back to its trigger)")

    p = sub.add_parser("check", help="load and check a rig config without running it")
    p.add_argument("rig", help="rig config (TOML) or the name of a shipped one (prints its path)")
    _add_set(p)

    p = sub.add_parser("dbc", help="write the rig's DBC (the derived frame layout or the configured DBC), no run")
    p.add_argument("rig", help="rig config (TOML) or the name of a shipped one")
    p.add_argument("--out", required=True, metavar="FILE", help="the DBC file to write")
    _add_set(p)

    p = sub.add_parser("new", help="write a new rig config for an FMU")
    nsub = p.add_subparsers(dest="new_command", required=True)
    n = nsub.add_parser("rig", help="a commented rig config for any FMU that hil check accepts and hil run runs")
    n.add_argument("--fmu", required=True, help="path to a .fmu or a built-in FMU name")
    n.add_argument("--law", choices=("pid", "external"), default="pid",
                   help="pid: the rig starts a PID tuned on the FMU; external: your controller is on the bus")
    n.add_argument("--track", action="append", default=[], metavar="OUT=IN",
                   help="a plant output to track and the input that drives it (repeatable; default: the first "
                        "Real output by the first Real input)")
    n.add_argument("--out", required=True, metavar="FILE.toml", help="the rig config to write")
    n.add_argument("--force", action="store_true", help="replace FILE.toml if it exists")

    p = sub.add_parser("fmu", help="build and inspect FMUs")
    fsub = p.add_subparsers(dest="fmu_command", required=True)
    b = fsub.add_parser("build", help="compile the plant FMUs in fmus/ (cached by source hash)")
    b.add_argument("names", nargs="*", help="FMU names (default: all)")
    b.add_argument("--out", help="also copy the .fmu files here")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    i = fsub.add_parser("info", help="list an FMU's variables, or a system's components and connections")
    i.add_argument("fmu", help="path to a .fmu or a built-in FMU name; an .ssp/.ssd or a rig config of a system")
    i.add_argument("--fmi", type=int, choices=(2, 3), help="which build of a built-in FMU (default 2)")
    v = fsub.add_parser("validate", help="report every problem fmpy finds in an FMU")
    v.add_argument("fmu", help="path to a .fmu or a built-in FMU name")
    v.add_argument("--fmi", type=int, choices=(2, 3), help="which build of a built-in FMU (default 2)")

    p = sub.add_parser("controller", help="the controller runtime")
    csub = p.add_subparsers(dest="controller_command", required=True)
    r = csub.add_parser("run", help="run a control law as a process on the rig's bus")
    r.add_argument("law", help="law name (see `hil controller list`)")
    r.add_argument("--rig", required=True, help="rig config the bus, frames and params come from (a path or the "
                                               "name of a shipped one)")
    _add_set(r)
    r.add_argument("--stats", help="write compute-time statistics (JSON) here at exit")
    r.add_argument("--parent-pid", type=int, help="exit when this parent process is gone")
    r.add_argument("--controller", default="", metavar="NAME",
                   help="with [controllers.NAME] tables: run as controller NAME (its params and frames)")
    csub.add_parser("list", help="list the known control laws: name, where it comes from, summary")
    i = csub.add_parser("info", help="a law's parameters (name, default, unit, meaning) and signals")
    i.add_argument("law", help="law name (see `hil controller list`)")
    i.add_argument("--period", type=float, default=0.001, help="period [s] to build the law with (default 0.001)")
    n = csub.add_parser("new", help="scaffold a package with a law of your own (entry point, law, test)")
    n.add_argument("name", help="the law's name, a Python identifier, e.g. my_pd")
    n.add_argument("--out", help="folder to create (default: ./NAME)")

    p = sub.add_parser("report", help="report runs, sets of runs and campaigns: figures, metrics, published values")
    p.add_argument("paths", nargs="+", metavar="PATH", help="run folders and campaign folders (with results.parquet)")
    p.add_argument("--out", help="folder for report.html, report.md, CSVs and PNGs "
                                 "(default: a new reports/<date>-<time>/; never a run folder)")

    p = sub.add_parser("export", help="write a finished or crashed run's trace as MF4 (ASAM MDF 4), CSV or Parquet")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (its trace.arrows or trace.parquet is read)")
    p.add_argument("--to", dest="fmt", required=True, choices=("mf4", "csv", "parquet"), help="the format")
    p.add_argument("--out", metavar="FILE", help="the file (or folder) to write (default RUN_DIR/trace.<format>; "
                                                 "a file of the run folder is never replaced)")

    p = sub.add_parser("reproduce", help="regenerate a published table: a registered campaign, then hil report of it")
    p.add_argument("name", nargs="?", help="a registered campaign, e.g. table_v_003 (without a name: list them)")
    p.add_argument("--out", help="campaign folder (default runs/campaigns/<name>-<date>-<time>); the report goes "
                                 "into its report/")
    p.add_argument("--workers", type=int, help="workers of the local Dask cluster (default: one per core)")

    p = sub.add_parser("campaign", help="run a campaign: a sweep, matrix or Monte-Carlo of hil runs, on Dask")
    p.add_argument("campaign", nargs="?", help="campaign file (TOML), e.g. campaigns/s001_pid_gains.toml, or the "
                                               "name of a registered campaign, e.g. table_v_003 (see --list)")
    p.add_argument("--list", action="store_true", help="list the registered campaigns and exit")
    p.add_argument("--workers", type=int, help="workers of the local Dask cluster (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--out", help="campaign folder (default runs/campaigns/<name>-<date>-<time>)")
    p.add_argument("--resume", action="store_true",
                   help="skip the cases already done in the campaign folder (default: the newest one)")
    p.add_argument("--retries", type=int, default=2, help="re-runs of a case whose worker died (default 2)")
    p.add_argument("--timeout", type=float, metavar="S", help="wall-clock limit per case (default: timeout_s)")
    p.add_argument("--check", action="store_true", help="check every case and exit, run nothing")
    p.add_argument("--only", action="append", metavar="LABEL", default=None,
                   help="run only the cases whose label matches this shell pattern, e.g. 'DCT*T=10ms' "
                        "(repeatable; every case is still checked)")

    p = sub.add_parser("test", help="run a test suite: rig configs with faults and checks, as campaign cases; "
                                     "JUnit XML and a Markdown report")
    p.add_argument("paths", nargs="+", metavar="DIR_OR_FILE",
                   help="test cases: rig configs with [[checks]] (every *.toml of a folder, or the files named)")
    p.add_argument("--junit", metavar="FILE", help="also write the JUnit XML report here")
    p.add_argument("--workers", type=int, help="workers of the local Dask cluster (default: one per core)")
    p.add_argument("--out", help="suite folder (default runs/tests/<name>-<date>-<time>)")
    p.add_argument("--timeout", type=float, metavar="S", help="wall-clock limit per case (default 600 s)")
    _add_set(p)

    p = sub.add_parser("drive-sim", help="emulate a servo drive (Modbus TCP or RTU, CANopen CiA 402) backed by an FMU")
    p.add_argument("protocol", choices=("modbus", "cia402"))
    p.add_argument("--rig", required=True, help="rig config whose [plant.modbus] / [plant.cia402] table to serve")
    _add_set(p)

    p = sub.add_parser("view", help="open a finished run in the Rerun viewer")
    p.add_argument("run_dir")
    p.add_argument("--viewer", default="spawn", help="spawn (native) or web (127.0.0.1)")
    return parser


def _cmd_run(args: argparse.Namespace) -> int:
    from hil.config.load import load_rig
    from hil.rig.run import run_rig, summary_line
    from hil.rig.supervise import run_supervised
    from hil.shipped import resolve_rig_config

    overrides = list(args.overrides)
    if args.clock:
        overrides.append(f'clock.mode="{args.clock}"')
    if args.duration is not None:
        overrides.append(f"scenario.duration_s={args.duration}")
    rig = load_rig(resolve_rig_config(args.rig), overrides)
    c = rig.config
    from hil.config.controllers import describe_controllers

    print(f"hil run {rig.path.name}: {c.plant.fmu or c.plant.kind} step {c.plant.step_s * 1e3:g} ms, "
          f"{describe_controllers(c)} every {c.controller.period_s * 1e3:g} ms, clock {c.clock.mode}, "
          f"{c.scenario.duration_s:g} s", file=sys.stderr)
    # In a terminal the web viewer outlives the run (a short run would be over before the page
    # loaded): this process starts it and the run streams to it; never in a script, a campaign
    # or a test (no terminal there).
    viewer = args.viewer or c.telemetry.viewer
    live = None
    if viewer.strip() == "web" and c.telemetry.enabled and sys.stdin.isatty() and sys.stderr.isatty():
        from hil.telemetry.sinks import RerunViewerProcess

        live = RerunViewerProcess.start_web()
        print(f"telemetry: live web viewer at {live.web_url}", file=sys.stderr, flush=True)
        viewer = live.grpc_url
    replay = None
    if args.replay_faults:
        from hil.rig.faults.manual import replay_of

        replay = replay_of(args.replay_faults, [f.name for f in c.faults])
    try:
        run = run_rig if args.in_process else run_supervised
        result = run(rig, out_dir=args.out, viewer=viewer, progress=not args.quiet, replay_faults=replay)
        print(summary_line(result), flush=True)
        if live is not None and result.exit_reason != "interrupted":  # a Ctrl-C meant: stop
            from hil.telemetry.view import serve_finished_run

            serve_finished_run(result.run_dir, live, announce=lambda t: print(t, file=sys.stderr, flush=True))
    finally:
        if live is not None:
            live.close()
    return result.exit_code


def _cmd_fault(args: argparse.Namespace) -> int:
    from hil.rig.faults.manual import switch_fault

    print(switch_fault(args.run_dir, args.name, args.state))
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from hil.config.controllers import describe_controllers
    from hil.config.load import load_rig
    from hil.shipped import resolve_rig_config

    rig = load_rig(resolve_rig_config(args.rig), args.overrides)
    print(f"{rig.path}: ok ({rig.config.plant.fmu or rig.config.plant.kind}, {describe_controllers(rig.config)})")
    if rig.layout_dbc is not None:
        f = rig.config.frames
        print(f"  frames derived (bus.dbc = 'auto'): {len(f.sensors)} sensor, {len(f.setpoints)} setpoint, "
              f"{len(f.commands)} command frame(s); `hil dbc {args.rig} --out FILE` writes them")
    return 0


def _cmd_dbc(args: argparse.Namespace) -> int:
    from hil.config.dbc_command import dbc_command

    return dbc_command(args.rig, args.out, args.overrides)


def _cmd_new(args: argparse.Namespace) -> int:
    from hil.config.new_rig import new_rig_command

    return new_rig_command(args.fmu, args.out, law=args.law, track=args.track, force=args.force)


def _cmd_fmu(args: argparse.Namespace) -> int:
    if args.fmu_command == "build":
        from pathlib import Path

        from hil.fmu.build import build_command

        return build_command(args.names, Path(args.out) if args.out else None, fmi_version=args.fmi)
    from hil.fmu.cli import info_command, validate_command

    command = info_command if args.fmu_command == "info" else validate_command
    return command(args.fmu, fmi_version=args.fmi)


def _cmd_controller(args: argparse.Namespace) -> int:
    if args.controller_command == "list":
        from hil.controllers.info import list_laws

        rows = list_laws()
        width = max(len(r[0]) for r in rows)
        origin_width = max(len(r[1]) for r in rows)
        for name, origin, summary in rows:
            print(f"{name:<{width}}  {origin:<{origin_width}}  {summary}")
        return 0
    if args.controller_command == "info":
        from hil.controllers.info import describe_law

        print(describe_law(args.law, args.period))
        return 0
    if args.controller_command == "new":
        from pathlib import Path

        from hil.controllers.scaffold import scaffold_law

        folder = scaffold_law(args.name, Path(args.out) if args.out else Path(args.name))
        print(f"created {folder}: install it with `pip install -e {folder}`, then `hil controller info {args.name}`")
        return 0
    from hil.controllers.runtime import run_controller
    from hil.shipped import resolve_rig_config

    return run_controller(args.law, str(resolve_rig_config(args.rig)), args.overrides, args.stats, args.parent_pid,
                          controller=args.controller)


def _cmd_report(args: argparse.Namespace) -> int:
    from hil.analysis.report import report_command

    return report_command(args.paths, args.out)


def _cmd_export(args: argparse.Namespace) -> int:
    from hil.rig.export import export_command

    return export_command(args.run_dir, args.fmt, args.out)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from hil.campaign.reproduce import reproduce_command

    return reproduce_command(args.name, out=args.out, workers=args.workers)


def _cmd_campaign(args: argparse.Namespace) -> int:
    from hil.campaign.command import campaign_command
    from hil.campaign.named import list_campaigns

    if args.list:
        return list_campaigns()
    if args.campaign is None:
        print("hil campaign: error: name a campaign file or a registered campaign (--list shows them)",
              file=sys.stderr)
        return 2

    return campaign_command(args.campaign, workers=args.workers, scheduler=args.scheduler, out=args.out,
                            resume=args.resume, retries=args.retries, timeout_s=args.timeout, check_only=args.check,
                            only=args.only)


def _cmd_test(args: argparse.Namespace) -> int:
    from hil.campaign.suite import suite_command

    return suite_command(args.paths, junit=args.junit, workers=args.workers, out=args.out,
                         overrides=args.overrides, timeout_s=args.timeout)


def _cmd_drive_sim(args: argparse.Namespace) -> int:
    if args.protocol == "modbus":
        from hil.drivesim.modbus_server import drive_sim_modbus

        return drive_sim_modbus(args.rig, args.overrides)
    from hil.drivesim.cia402_node import drive_sim_cia402

    return drive_sim_cia402(args.rig, args.overrides)


def _cmd_view(args: argparse.Namespace) -> int:
    from hil.telemetry.view import view_command

    return view_command(args.run_dir, viewer=args.viewer)


COMMANDS = {"run": _cmd_run, "check": _cmd_check, "dbc": _cmd_dbc, "new": _cmd_new, "fmu": _cmd_fmu,
            "controller": _cmd_controller, "report": _cmd_report, "view": _cmd_view, "reproduce": _cmd_reproduce,
            "drive-sim": _cmd_drive_sim, "campaign": _cmd_campaign, "fault": _cmd_fault, "test": _cmd_test,
            "export": _cmd_export}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in ("run", "controller"):  # processes that start often (hil.bus.can_without_mf4)
        # before numpy loads: one OpenBLAS thread (its idle workers spin on the rig's CPUs; see
        # hil.rig.supervisor), for the loop process and the controllers it starts too
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        from hil.bus.can_without_mf4 import import_can_without_mf4

        import_can_without_mf4()
    try:
        return COMMANDS[args.command](args)
    except HilError as exc:
        print(f"hil {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `hil ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 0
