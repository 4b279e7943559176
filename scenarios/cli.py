"""The ``sliding-star`` command: run, sweep, list, plan and replay scenarios.

Exit status: 0 success; 1 a run stopped on a numerical failure (outputs kept); 2 bad input
(one line on stderr naming the file and key; nothing written).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

from scenarios import catalogue, config, metrics, planning, runner, sweep
from scenarios.schema import ScenarioError
from sliding_star import compiled
from sliding_star.errors import SlidingStarError

EXIT_OK, EXIT_FAILED_RUN, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 too; keep it to one line
        self.exit(EXIT_BAD_INPUT, f"sliding-star: {message}\n")


class ProgressBar:
    """A one-line progress bar on stderr, only when stderr is a terminal."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self._last = ""

    def __call__(self, label: str, k: int, n: int) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * k / n)
        line = f"\r{label:>18} [{'#' * filled}{'.' * (width - filled)}] {100 * k / n:5.1f}%"
        if line != self._last:
            sys.stderr.write(line)
            sys.stderr.flush()
            self._last = line
        if k == n:
            sys.stderr.write("\n")

    def close(self) -> None:
        if self.enabled and self._last and not self._last.endswith("100.0%"):
            sys.stderr.write("\n")


def _say(quiet: bool, *lines: str) -> None:
    if not quiet:
        print(*lines, sep="\n")


def cmd_run(args: argparse.Namespace) -> int:
    scn = config.load(args.scenario)
    only = [c.strip() for c in ",".join(args.controller).split(",") if c.strip()] if args.controller else None
    prep = runner.prepare(scn, only=only, duration=args.duration, seed=args.seed)
    out = Path(args.out) if args.out else runner.default_run_dir(scn)
    if out.exists() and any(out.iterdir()):  # before the run, not after it
        raise ScenarioError(f"{out}: folder exists and is not empty; choose another --out")
    _say(args.quiet, f"scenario {scn.name}: {len(prep.controllers)} controller(s), "
         f"{prep.steps} steps of {scn.timing['ts'] * 1e3:g} ms ({prep.steps * scn.timing['ts']:.2f} s simulated)")
    if compiled.status_line():
        print(f"sliding-star: {compiled.status_line()}", file=sys.stderr)
    bar = ProgressBar(not args.quiet)
    t0 = time.perf_counter()
    result = runner.execute(prep, progress=bar)
    bar.close()
    loop_s = time.perf_counter() - t0
    cost = runner.write_outputs(prep, result, out)
    if not args.quiet:
        print()
        print(metrics.table(result.metrics))
        print()
        share = cost.get("record_s", 0.0) / loop_s if loop_s > 0 else 0.0
        print(f"closed loops {loop_s:.2f} s wall; recording {cost.get('record_s', 0.0):.2f} s "
              f"({100 * share:.1f}% of the loops); figure {cost.get('figure_s', 0.0):.2f} s")
        print(f"run folder: {out}")
        for name in ("run.rrd", "figure.png", "metrics.json", "scenario.toml"):
            if (out / name).exists():
                print(f"  {name}")
        if (out / "run.rrd").exists():
            print(f"replay: sliding-star replay {out}   (or --web without a display)")
    bad = runner.failed(result)
    for line in bad:
        print(f"sliding-star: {line}", file=sys.stderr)
    return EXIT_FAILED_RUN if bad else EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    spec = sweep.SweepSpec(scenario=args.scenario, axes=tuple(sweep.parse_param(p) for p in args.param or []),
                           seeds=args.seeds, duration=args.duration)
    engine = sweep.EngineConfig(engine=args.engine, workers=args.workers, address=args.address)
    engine.check()
    grid = sweep.expand(spec)
    out = Path(args.out) if args.out else sweep.default_out_dir(grid)
    if out.exists() and any(out.iterdir()):
        raise ScenarioError(f"{out}: sweep folder exists and is not empty; choose another --out")
    where = f"{engine.engine}" + (f" at {engine.address}" if engine.address else "")
    _say(args.quiet, f"sweep {grid.base.name}: {len(grid.runs)} runs ({grid.shape}), engine {where}")
    bar = ProgressBar(not args.quiet)
    result = sweep.run(grid, engine, out=out, record=args.record,
                       progress=lambda k, n: bar(f"run {k}/{n}", k, n))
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


def cmd_plan(args: argparse.Namespace) -> int:
    scn = config.load(args.scenario)
    out = planning.plan(scn, Path(args.out) if args.out else None)
    _say(args.quiet, f"planned reference of {scn.name}: {out.summary}", f"written to {out.folder}:",
         *[f"  {p.name}" for p in out.files])
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    path = Path(args.run)
    rrd = path / "run.rrd" if path.is_dir() else path
    if not rrd.is_file():
        raise ScenarioError(f"{path}: no recording found (expected a run folder with run.rrd, or an .rrd file)")
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    cmd = [exe, str(rrd)] + (["--serve-web"] if args.web else [])
    if args.dry_run:
        print(" ".join(cmd))
        return EXIT_OK
    return subprocess.call(cmd)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sliding-star", description="Sliding Star testbed: run, compare and replay "
                     "predictive control of a redundantly actuated parallel robot.")
    parser.add_argument("--version", action="version", version=catalogue.version_text(),
                        help="print the versions of sliding-star, MuJoCo and Rerun and whether the compiled kernels are on")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="run a scenario, print the comparison table, write a run folder")
    p.add_argument("scenario", nargs="?", default="paper_experiment",
                   help="a shipped scenario name or a path to a .toml file (default: paper_experiment)")
    p.add_argument("--controller", action="append", metavar="LABEL",
                   help="run only these controllers (label or name; repeat or comma-separate)")
    p.add_argument("--out", metavar="DIR", help="run folder (default: <output.dir>/<scenario>-<time>)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sweep", help="run a grid of variations of a scenario on a process pool or a Ray cluster",
                       description="Run a grid of variations of one scenario (the Cartesian product of the "
                       "--param axes, times the seeds) and write sweep.csv, timing.csv and sweep.json. "
                       "See docs/sweeps.md.")
    p.add_argument("scenario", nargs="?", default="paper_experiment",
                   help="a shipped scenario name or a path to a .toml file (default: paper_experiment)")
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
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("list", help="list the shipped scenarios")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("controllers", help="list every controller a scenario can name, with its source and parameters",
                       description="List every controller a scenario file can name: built-in, registered, and "
                       "installed plug-ins (entry points of the group sliding_star.controllers), each with its "
                       "source and parameters (defaults; type, unit and range as documented).")
    p.add_argument("scenario", nargs="?", help="also list the 'module:factory' controllers this scenario names")
    p.add_argument("--format", choices=("text", "json"), default="text", help="text (default) or json")
    p.set_defaults(func=cmd_controllers)

    p = sub.add_parser("plan", help="design a scenario's reference only: save it (CSV, NPZ) and record it")
    p.add_argument("scenario", nargs="?", default="paper_experiment")
    p.add_argument("--out", metavar="DIR", help="output folder (default: <output.dir>/<scenario>-plan-<time>)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("replay", help="open a run's recording in the Rerun viewer")
    p.add_argument("run", help="a run folder (or an .rrd file)")
    p.add_argument("--web", action="store_true", help="serve the web viewer instead (no display needed)")
    p.add_argument("--dry-run", action="store_true", help="print the viewer command instead of running it")
    p.set_defaults(func=cmd_replay)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sliding-star`` console script."""
    args = build_parser().parse_args(argv)
    if getattr(args, "duration", None) is not None and not (args.duration > 0 and args.duration < 1e5):
        print(f"sliding-star: --duration must be a positive number of seconds, got {args.duration}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except SlidingStarError as exc:
        print(f"sliding-star: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("sliding-star: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
