"""The ``sliding-star`` command: run, sweep, list, plan and replay scenarios.

Exit status: 0 success; 1 a run stopped on a numerical failure (outputs kept); 2 bad input
(one line on stderr naming the file and key; nothing written); 3 the system refused; 4 a bug;
130/143/129 SIGINT/SIGTERM/SIGHUP (see ``scenarios.boundary`` and docs/reliability.md).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import TextIO

from sliding_star.scenarios import boundary, catalogue, config, outputs, planning, report, robot_check, runner, signals, sweep
from sliding_star.scenarios import export_c
from sliding_star.scenarios.identify import command as identify_command
from sliding_star.scenarios.boundary import EXIT_BAD_INPUT, EXIT_FAILED_RUN, EXIT_OK
from sliding_star.scenarios.progress import ProgressBar
from sliding_star.scenarios.recording import viewer
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.controllers import compiled
class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:  # keep the examples' line breaks
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # argparse exits 2 too; keep it to one line
        self.exit(EXIT_BAD_INPUT, f"sliding-star: {message}\n")


#: Per subcommand: one-line help, description and examples (the epilog of its --help).
_TEXTS: dict[str, tuple[str, str, str]] = {
    "run": (
        "run a scenario, print the comparison table, write a run folder",
        "Run every controller of a scenario in closed loop on the MuJoCo plant, print the comparison "
        "table and write a new run folder: run.rrd (Rerun recording), figure.png (errors and drive "
        "currents), metrics.json (every number of the table) and scenario.toml (the scenario as it ran).",
        "examples:\n"
        "  sliding-star run                                  # the paper's experiment\n"
        "  sliding-star run offset_free --controller gpc-incremental --duration 1\n"
        "  sliding-star run antagonism --wide                # every metric\n"
        "  sliding-star run --format json --quiet | python -m json.tool\n"
        "  sliding-star run --live                           # and watch it in a Rerun viewer\n"
        "  sliding-star run --connect 9876                   # a viewer already running (rerun --serve-web)"),
    "sweep": (
        "run a grid of variations of a scenario on a process pool or a Ray cluster",
        "Run a grid of variations of one scenario (the Cartesian product of the --param axes, times the "
        "seeds) and write sweep.csv, timing.csv and sweep.json in a new sweep folder.",
        "examples:\n"
        "  sliding-star sweep offset_free --param plant.payload=0,0.5,1\n"
        "  sliding-star sweep offset_free --param controller=gpc-full,gpc-incremental --seeds 3\n"
        "  sliding-star sweep offset_free --param plant.coulomb_friction=[1,1,1],[3,3,3] --record summary"),
    "identify": (
        "identify the plant's parameters by an experiment: write identified.toml",
        "Run an identification experiment on the scenario's plant (an exciting trajectory designed for it, tracked "
        "by the scenario's first controller), estimate the [plant] parameters from the drive forces and encoder "
        "readings alone, and write a new folder: identified.toml (a scenario uses it with [model] identified = "
        "\"DIR/identified.toml\"), metrics.json, figure.png (measured against predicted drive forces on the "
        "held-out end of the experiment) and run.rrd (the experiment). docs/identification.md has the method.",
        "examples:\n"
        "  sliding-star identify offset_free --out /tmp/id       # then [model] identified = \"/tmp/id/identified.toml\"\n"
        "  sliding-star identify star4 --parameters payload,viscous_friction --controller psd+gravity\n"
        "  sliding-star identify examples/own_robot/rr3.toml --parameters payload,viscous_friction  # your own MJCF\n"
        "  sliding-star identify gravity_hold --format json --quiet | python -m json.tool"),
    "list": ("list the shipped scenarios", "List the scenarios shipped with the package, with their descriptions.",
             "example:\n  sliding-star list"),
    "plan": (
        "design a scenario's reference only: save it, draw it and record it",
        "Design the reference of a scenario without running any controller and write a new folder: "
        "trajectory.csv and trajectory.npz (a scenario runs them again with planner = \"file\"), plan.png "
        "(path, speed, acceleration and drive forces) and plan.rrd (the same in a Rerun recording).",
        "examples:\n"
        "  sliding-star plan curve_based_planning\n"
        "  sliding-star plan range_space_planning --out /tmp/plan"),
    "export-c": (
        "write a scenario's controller step as standalone C, with lockstep data",
        "Write the step of one controller of a scenario (gpc-full, gpc-incremental or psd-ff, with its bounds "
        "if set) for the scenario's robot as standalone C99 sources into a new folder: every parameter in a "
        "generated header, no allocation in the step, libm only; with lockstep.c, a harness, inputs.csv (what "
        "the controller received per step in a Python run of the scenario) and expected.csv (the drive inputs the "
        "Python controller returned). --check builds it and compares.",
        "examples:\n"
        "  sliding-star export-c paper_experiment --controller gpc-full --out /tmp/gpc\n"
        "  sliding-star export-c saturation --controller gpc-bounded --out /tmp/bounded --check\n"
        "  cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic /tmp/gpc/*.c -lm -o lockstep && ./lockstep /tmp/gpc/inputs.csv"),
    "controllers": (
        "list every controller a scenario can name, with its source and parameters",
        "List every controller a scenario file can name: built-in, registered, and installed plug-ins "
        "(entry points of the group sliding_star.controllers), each with its source and parameters "
        "(defaults; type, unit and range as documented). With a scenario, also the 'package.module:factory' "
        "controllers it names.",
        "examples:\n"
        "  sliding-star controllers\n"
        "  sliding-star controllers examples/user_pd.toml --format json"),
    "robots": (
        "list the robots a scenario can run; check your own MJCF file (robots check FILE)",
        "List the robots of the family a scenario can name with [plant] robot = \"NAME\": the number of "
        "drives, the platform's degrees of freedom (from MuJoCo's constraint Jacobian), its coordinates, the "
        "drives' unit and a description. 'robots check FILE' checks your own closed-loop MJCF file before a "
        "scenario runs it with [plant] mjcf = \"FILE\": the contract it found (drives, outputs, loop closures), "
        "its DOF nv - rank Phi_s and redundancy, the loop residual at home, a gravity-hold test, the condition "
        "number of the force distribution (6) over the reachable workspace (a PNG map, --map) and the singular "
        "poses found; each failed point says what to change in the file. Exit status 0 when the file is "
        "usable, 2 when not.",
        "examples:\n"
        "  sliding-star robots\n"
        "  sliding-star robots --format json\n"
        "  sliding-star robots check examples/own_robot/rr3.xml --output-site tool --outputs x,z\n"
        "  sliding-star robots check mine.xml --map mine.png --format json"),
    "replay": (
        "open a run's recording in the Rerun viewer",
        "Open the recording of a run folder (or an .rrd file) in the native Rerun viewer, or serve the "
        "web viewer with --web where there is no display.",
        "examples:\n"
        "  sliding-star replay runs/paper_experiment-20261212-095400\n"
        "  sliding-star replay runs/paper_experiment-20261212-095400 --web   # then open the printed address"),
}


def _texts(name: str) -> dict[str, str]:
    help_, description, epilog = _TEXTS[name]
    return {"help": help_, "description": textwrap.fill(description, 79), "epilog": epilog}


def _say(quiet: bool, *lines: str, file=None) -> None:
    if not quiet:
        print(*lines, sep="\n", file=file)


def _live_url(args: argparse.Namespace) -> str | None:
    """The viewer a run streams to: ``--connect ADDR``, a spawned one with ``--live``, or none."""
    if args.connect is not None:
        return viewer.viewer_url(args.connect)
    return viewer.spawn_viewer() if args.live else None


def _out(args: argparse.Namespace, scenario: Path, what: str) -> Path | None:
    """``--out`` as a Path (None: a default folder), refused when it is empty, the working folder,
    the scenario file's folder, one of their parents, the home folder or the root."""
    return None if args.out is None else outputs.check_out(args.out, scenario, what)


def _plugin_output() -> contextlib.AbstractContextManager:
    """While scenario files are read and controllers are made and run: what they print goes to
    stderr, so that stdout holds the command's result alone (``--format json``)."""
    return contextlib.redirect_stdout(sys.stderr)


def cmd_run(args: argparse.Namespace) -> int:
    stdout = sys.stdout
    with _plugin_output():
        scn = config.load(args.scenario)
        live = _live_url(args)
        only = [c.strip() for c in ",".join(args.controller).split(",") if c.strip()] if args.controller else None
        out = _out(args, scn.path, "run folder")
        prep = runner.prepare(scn, only=only, duration=args.duration, seed=args.seed)
    with outputs.claim(out, parent=Path(scn.output["dir"]), stem=scn.name, force=args.force, what="run folder",
                       scenario=scn.path) as claim:  # before the run, not after it
        return _run_into(args, scn, prep, claim, live, stdout)


def _run_into(args: argparse.Namespace, scn: config.Scenario, prep: runner.Prepared, claim: outputs.Claim,
              live: str | None, stdout: TextIO) -> int:
    """Run a prepared scenario, write it into the claimed folder and print the table on ``stdout``."""
    out = claim.path
    claim.require_space(runner.output_bytes(prep))
    # The table goes to stdout with the messages; JSON and CSV alone on stdout, messages on stderr.
    info = stdout if args.format == "table" else sys.stderr
    _say(args.quiet, f"scenario {scn.name}: {len(prep.controllers)} controller(s), "
         f"{prep.steps} steps of {scn.timing['ts'] * 1e3:g} ms ({prep.steps * scn.timing['ts']:.2f} s simulated)",
         runner.model_line(scn, [c["label"] for c in prep.controllers]), file=info)
    if compiled.status_line():
        print(f"sliding-star: {compiled.status_line()}", file=sys.stderr)
    bar = ProgressBar(not args.quiet)
    t0 = time.perf_counter()
    with _plugin_output():
        result = runner.execute(prep, progress=bar)
        bar.close()
        loop_s = time.perf_counter() - t0
        cost = runner.write_files(prep, result, claim.staging, live)
    claim.commit()
    if args.format == "json":
        stdout.write((out / "metrics.json").read_text(encoding="utf-8"))  # the file, byte for byte
    elif args.format == "csv":
        stdout.write(report.csv_text(result.metrics))
    if not args.quiet:
        if args.format == "table":
            print("\n" + report.table(result.metrics, wide=args.wide) + "\n", file=stdout)
        share = cost.get("record_s", 0.0) / loop_s if loop_s > 0 else 0.0
        _say(False, f"closed loops {loop_s:.2f} s wall; recording {cost.get('record_s', 0.0):.2f} s "
             f"({100 * share:.1f}% of the loops); figure {cost.get('figure_s', 0.0):.2f} s", f"run folder: {out}",
             *[f"  {name}" for name in ("run.rrd", "figure.png", "metrics.json", "scenario.toml")
               if (out / name).exists()], file=info)
        if (out / "run.rrd").exists():
            _say(False, f"replay: sliding-star replay {out}   (or --web without a display)", file=info)
    bad = runner.failed(result)
    for line in bad:
        print(f"sliding-star: {line}", file=sys.stderr)
    return EXIT_FAILED_RUN if bad else EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    spec = sweep.SweepSpec(scenario=args.scenario, axes=tuple(sweep.parse_param(p) for p in args.param or []),
                           seeds=args.seeds, duration=args.duration)
    engine = sweep.EngineConfig(engine=args.engine, workers=args.workers, address=args.address)
    engine.check()
    with _plugin_output():  # the runs print in their workers, to stderr too (sweep.execute_run)
        grid = sweep.expand(spec)
    where = f"{engine.engine}" + (f" at {engine.address}" if engine.address else "")
    _say(args.quiet, f"sweep {grid.base.name}: {len(grid.runs)} runs ({grid.shape}), engine {where}")
    bar = ProgressBar(not args.quiet, unit="run")
    result = sweep.run(grid, engine, out=_out(args, grid.base.path, "sweep folder"), record=args.record,
                       progress=lambda k, n: bar("sweep", k, n), force=args.force, default_out=args.out is None)
    out = result.out
    bar.close()
    if not args.quiet:
        print()
        print(sweep.summary_table(result))
        print()
        rate = len(grid.runs) / result.wall_s if result.wall_s > 0 else float("nan")
        print(f"{len(grid.runs)} runs in {result.wall_s:.2f} s wall on {result.workers} worker(s) "
              f"({rate:.2f} runs/s)")
        print(f"sweep folder: {out}")
        for name in ("sweep.csv", "timing.csv", "sweep.json", "summary.rrd", "runs"):
            if (out / name).exists():
                print(f"  {name}" + ("/" if name == "runs" else ""))
        if (out / "summary.rrd").exists():
            print(f"replay: sliding-star replay {out / 'summary.rrd'}")
    bad = result.failed()
    for line in bad:
        print(f"sliding-star: {line}", file=sys.stderr)
    return EXIT_FAILED_RUN if bad else EXIT_OK


def cmd_identify(args: argparse.Namespace) -> int:
    stdout = sys.stdout
    with _plugin_output():
        scn = config.load(args.scenario)
        keys = identify_command.parse_keys(scn, args.parameters)
        out = _out(args, scn.path, "identification folder")
        identify_command.run(scn, out, keys=keys, controller=args.controller, duration=args.duration, seed=args.seed,
                             quiet=args.quiet, force=args.force, fmt=args.format, stdout=stdout)
    return EXIT_OK


def cmd_list(args: argparse.Namespace) -> int:
    names = config.shipped_names()
    width = max(len(n) for n in names)
    for name in names:
        scn = config.load(name)
        print(f"{name.ljust(width)}  {scn.description}")
    return EXIT_OK


def cmd_controllers(args: argparse.Namespace) -> int:
    scn = config.load(args.scenario) if args.scenario else None
    print(catalogue.controllers_json(scn) if args.format == "json" else catalogue.controllers_text(scn))
    return EXIT_OK


def cmd_robots(args: argparse.Namespace) -> int:
    if not args.what:
        print(catalogue.robots_json() if args.format == "json" else catalogue.robots_text())
        return EXIT_OK
    if args.what[0] != "check" or len(args.what) != 2:
        raise ScenarioError(f"robots {' '.join(args.what)}: expected 'robots' or 'robots check FILE'")
    outputs = None if args.outputs is None else [o.strip() for o in args.outputs.split(",") if o.strip()]
    file = Path(args.what[1])
    map_path = Path(args.map) if args.map else Path(f"{file.stem}_conditioning.png")
    report = robot_check.check_file(file, args.output_site, outputs, map_path)
    print(json.dumps(report.as_dict(), indent=2) if args.format == "json" else robot_check.report_text(report))
    return EXIT_OK if report.usable else EXIT_BAD_INPUT


def cmd_plan(args: argparse.Namespace) -> int:
    scn = config.load(args.scenario)
    out = planning.plan(scn, _out(args, scn.path, "plan folder"), force=args.force)
    _say(args.quiet, f"planned reference of {scn.name}: {out.summary}", f"written to {out.folder}:",
         *[f"  {p.name}" for p in out.files])
    return EXIT_OK


def cmd_export_c(args: argparse.Namespace) -> int:
    with _plugin_output():
        scn = config.load(args.scenario)
        out = _out(args, scn.path, "export folder")
        done = export_c.export(scn, args.controller, out, force=args.force, steps=args.steps)
    checked = export_c.check(done.folder, repeats=args.repeats) if args.check else None
    summary = {"folder": str(done.folder), "controller": done.controller, "label": done.label, "steps": done.steps,
               "status": done.status, "files": done.files}
    if checked is not None:
        summary.update(deviation=checked.deviation, c_step_us=checked.step_us)
    if args.format == "json":
        print(json.dumps(summary, indent=2))
    else:
        lines = [f"exported {done.label} ({done.controller}) of {scn.name}: {done.steps} steps of lockstep data",
                 f"folder: {done.folder}", *[f"  {name}" for name in done.files]]
        if checked is not None:
            timing = f"; {checked.step_us:.2f} us per C step" if checked.step_us is not None else ""
            lines.append(f"check: built, C against Python {checked.deviation:.3g} of the largest input{timing}")
        _say(args.quiet, *lines)
    if done.status != "ok":
        print(f"sliding-star: {done.label}: the Python run {done.status}; the lockstep data stop there", file=sys.stderr)
        return EXIT_FAILED_RUN
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    path = Path(args.run)
    rrd = path / "run.rrd" if path.is_dir() else path
    if not rrd.is_file():
        raise ScenarioError(f"{path}: no recording found (expected a run folder with run.rrd, or an .rrd file)")
    if not args.web and (args.bind is not None or args.port is not None):
        raise ScenarioError(f"{'--bind' if args.bind is not None else '--port'}: only with --web")
    if args.web:
        web = viewer.web_viewer(rrd, viewer.DEFAULT_BIND if args.bind is None else args.bind, args.port)
        cmd = web.command
    else:
        cmd = [viewer.rerun_executable(), str(rrd)]
    if args.dry_run:
        print(" ".join(cmd))
        return EXIT_OK
    if not args.web and not viewer.display_available():
        raise ScenarioError(f"no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset): "
                            f"use sliding-star replay {args.run} --web")
    if args.web:
        print(f"web viewer of {rrd} (Ctrl-C ends it); open:", web.url, sep="\n", flush=True)
    code = _viewer(cmd, quiet=args.web)
    if code != EXIT_OK:  # the port taken meanwhile, or the viewer failed: the system refused
        raise outputs.OutputError(f"{cmd[0]}: the viewer ended with status {code}")
    return EXIT_OK


def _viewer(cmd: list[str], quiet: bool = False) -> int:
    """Run the viewer in a process group of its own, tied to this process: on SIGINT, SIGTERM or
    any error here the whole group ends (its web server's ports are freed). ``quiet``: Rerun's
    information lines are left out (its warnings and errors still show)."""
    env = {**os.environ, "RUST_LOG": "warn"} if quiet else None
    proc = subprocess.Popen(cmd, start_new_session=True, preexec_fn=signals.die_with_parent, env=env)
    try:
        return proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(3.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def _add_identify(sub: argparse._SubParsersAction, scenario_help: str, quiet_help: str) -> None:
    """The ``identify`` subcommand's options (those of ``run`` where they mean the same)."""
    p = sub.add_parser("identify", **_texts("identify"))
    p.add_argument("scenario", nargs="?", default="paper_experiment", help=scenario_help)
    p.add_argument("--out", metavar="DIR", help="identification folder (default: <output.dir>/<scenario>-identify-<time>)")
    p.add_argument("--parameters", metavar="KEYS", help="the [plant] keys to estimate, comma-separated (default: "
                   "payload, carriage_mass_scale or arm_mass_scale, viscous_friction, coulomb_friction, arm_length_delta)")
    p.add_argument("--controller", metavar="NAME", help="the tracking controller: a label of the scenario or a "
                   "registered name (default: the scenario's first)")
    p.add_argument("--duration", type=float, metavar="S", help="length of the experiment [s] (default 6)")
    p.add_argument("--seed", type=int, help="random seed of the plant (default: the scenario's)")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="table (default); json: metrics.json on stdout (messages then go to stderr)")
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    p.add_argument("--force", action="store_true", help="replace a folder --out that holds files")
    p.set_defaults(func=cmd_identify)


def _add_export_c(sub: argparse._SubParsersAction, scenario_help: str, quiet_help: str) -> None:
    """The ``export-c`` subcommand's parser."""
    p = sub.add_parser("export-c", **_texts("export-c"))
    p.add_argument("scenario", nargs="?", default="paper_experiment", help=scenario_help)
    p.add_argument("--controller", required=True, metavar="NAME",
                   help="the controller to export: a label or name of the scenario's, or gpc-full, gpc-incremental, "
                   "psd-ff with their defaults")
    p.add_argument("--out", metavar="DIR", help="export folder (default: <output.dir>/<scenario>-<label>-c-<time>)")
    p.add_argument("--steps", type=int, metavar="K", help="steps of lockstep data (default: the scenario's run, at "
                   f"least {export_c.MIN_STEPS})")
    p.add_argument("--check", action="store_true", help="build the folder with cc and compare the C step's forces "
                   "with expected.csv")
    p.add_argument("--repeats", type=int, default=0, metavar="R", help="with --check: time the C step over R passes")
    p.add_argument("--format", choices=("text", "json"), default="text", help="text (default) or json: a summary "
                   "on stdout")
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    p.add_argument("--force", action="store_true", help="replace a folder --out that holds files")
    p.set_defaults(func=cmd_export_c)


def _add_sweep(sub: argparse._SubParsersAction, scenario_help: str, quiet_help: str) -> None:
    """The ``sweep`` subcommand's options."""
    p = sub.add_parser("sweep", **_texts("sweep"))
    p.add_argument("scenario", nargs="?", default="paper_experiment", help=scenario_help)
    p.add_argument("--param", action="append", metavar="KEY=VALUES",
                   help="an axis of the grid (repeat): TABLE.KEY=V1,V2,... (TABLE: plant, timing, reference, "
                   "disturbance, ...), controllers.LABEL.PARAM=..., or controller=LABEL1,LABEL2; each value a TOML "
                   "literal, commas inside [lists] do not separate: plant.coulomb_friction=[1,1,1],[3,3,3]")
    p.add_argument("--seeds", type=int, metavar="K", help="run seeds 0..K-1 at every point (default: the scenario's seed)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: every core)")
    p.add_argument("--engine", choices=("pool", "ray"), default="pool",
                   help="pool: a local process pool (default); ray: a Ray cluster (optional extra 'ray')")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: start a local instance)")
    p.add_argument("--out", metavar="DIR", help="sweep folder (default: <output.dir>/<scenario>-sweep-<time>)")
    p.add_argument("--record", choices=("none", "each", "summary"), default="none",
                   help="none (default); each: a run folder with run.rrd per run; summary: summary.rrd, "
                   "the metrics over the run index")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time of every run [s]")
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    p.add_argument("--force", action="store_true", help="replace a sweep folder --out that holds files")
    p.set_defaults(func=cmd_sweep)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sliding-star", description="Sliding Star testbed: run, compare and replay predictive "
                     "control\nof a redundantly actuated parallel robot.",
                     epilog="Run 'sliding-star COMMAND --help' for a command's options and examples.")
    parser.add_argument("--version", action="version", version=catalogue.version_text(),
                        help="print the versions of sliding-star, MuJoCo and Rerun and whether the compiled kernels are on")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    scenario_help = "a shipped scenario name or a path to a .toml file (default: paper_experiment)"
    quiet_help = "print no messages and no progress bar (errors still go to stderr)"

    p = sub.add_parser("run", **_texts("run"))
    p.add_argument("scenario", nargs="?", default="paper_experiment", help=scenario_help)
    p.add_argument("--controller", action="append", metavar="LABEL",
                   help="run only these controllers (label or name; repeat or comma-separate)")
    p.add_argument("--out", metavar="DIR", help="run folder (default: <output.dir>/<scenario>-<time>)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--format", choices=report.FORMATS, default="table",
                   help="table (default); json: metrics.json on stdout; csv: one row per controller on stdout "
                   "(messages then go to stderr)")
    p.add_argument("--wide", action="store_true", help="the table with every metric (wider than 100 columns)")
    viewer_group = p.add_mutually_exclusive_group()
    viewer_group.add_argument("--live", action="store_true", help="also stream the recording to a spawned Rerun viewer")
    viewer_group.add_argument("--connect", metavar="ADDR", help="also stream the recording to a running Rerun viewer "
                              "or server: a port (rerun+http://127.0.0.1:PORT/proxy) or a rerun+http:// URL")
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    p.add_argument("--force", action="store_true", help="replace a run folder --out that holds files")
    p.set_defaults(func=cmd_run)

    _add_sweep(sub, scenario_help, quiet_help)

    _add_identify(sub, scenario_help, quiet_help)
    _add_export_c(sub, scenario_help, quiet_help)

    p = sub.add_parser("list", **_texts("list"))
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("controllers", **_texts("controllers"))
    p.add_argument("scenario", nargs="?", help="also list the 'module:factory' controllers this scenario names")
    p.add_argument("--format", choices=("text", "json"), default="text", help="text (default) or json")
    p.set_defaults(func=cmd_controllers)

    p = sub.add_parser("robots", **_texts("robots"))
    p.add_argument("what", nargs="*", metavar="check FILE", help="check your own MJCF file")
    p.add_argument("--output-site", metavar="SITE", help="check FILE: the site whose coordinates are the outputs")
    p.add_argument("--outputs", metavar="NAMES", help="check FILE: the outputs, comma separated (x,y,z,phi)")
    p.add_argument("--map", metavar="PNG", help="check FILE: where the condition number map goes "
                   "(default: FILE's stem + _conditioning.png in the working directory)")
    p.add_argument("--format", choices=("text", "json"), default="text", help="text (default) or json")
    p.set_defaults(func=cmd_robots)

    p = sub.add_parser("plan", **_texts("plan"))
    p.add_argument("scenario", nargs="?", default="paper_experiment", help=scenario_help)
    p.add_argument("--out", metavar="DIR", help="output folder (default: <output.dir>/<scenario>-plan-<time>)")
    p.add_argument("--quiet", action="store_true", help=quiet_help)
    p.add_argument("--force", action="store_true", help="replace a folder --out that holds files")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("replay", **_texts("replay"))
    p.add_argument("run", help="a run folder (or an .rrd file)")
    p.add_argument("--web", action="store_true", help="serve the web viewer instead (no display needed); "
                   "prints the address to open")
    p.add_argument("--bind", metavar="ADDR", help="--web: IP address to listen on (default 127.0.0.1: this machine "
                   "only; 0.0.0.0 for every network interface)")
    p.add_argument("--port", type=int, metavar="N", help="--web: HTTP port of the web viewer (default 9090; 0: a "
                   "free one); its gRPC server takes a free port of the same address")
    p.add_argument("--dry-run", action="store_true", help="print the viewer command instead of running it")
    p.set_defaults(func=cmd_replay)
    return parser


class _ClosedStdout(io.TextIOBase):
    """Standard output of a process started with it closed (``>&-``): every write fails with the
    OS error (status 3, one line), as a closed pipe does."""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        raise OSError(errno.EBADF, "standard output is closed (>&-): nothing can be printed")


def _check_stdout() -> None:
    """A closed standard output: /dev/null on file descriptor 1 (so that no file opened later
    takes it, nor the children's stdout) and :class:`_ClosedStdout` as ``sys.stdout``."""
    if sys.stdout is not None:
        return
    with contextlib.suppress(OSError):
        fd = os.open(os.devnull, os.O_WRONLY)
        if fd != 1:
            os.dup2(fd, 1)
            os.close(fd)
    sys.stdout = _ClosedStdout()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sliding-star`` console script."""
    _check_stdout()
    boundary.tolerant_streams()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # a bare call: the usage and the commands
        parser.print_help()
        return EXIT_OK
    with signals.handled():  # SIGINT, SIGTERM and SIGHUP alike; every error class to its exit status
        return boundary.guarded(args.func, args)


if __name__ == "__main__":
    sys.exit(main())
