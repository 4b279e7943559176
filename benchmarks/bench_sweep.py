"""Sweep throughput: the same 24-run sweep on a process pool of 1 worker and of 2 workers.

    python benchmarks/bench_sweep.py [--duration S] [--repeat R] [--json PATH] [--check]

The sweep is the paper's experiment (``paper_experiment``: the 4 s test trajectory) with
``plant.payload`` at 4 values × ``controller`` = gpc-full, gpc-incremental, psd+gravity ×
2 seeds = 24 runs, each the whole scenario or ``--duration`` simulated seconds. The two
configurations alternate ``--repeat`` times and the best wall time of each counts (end to end:
starting the workers, every run, collecting the results). BLAS is pinned to one thread in this
process and in every worker (the sweep's own ``BLAS_ENV``); the script checks that the workers
see it and that both tables are identical, and reports how much CPU other processes took
meanwhile (``other load``: a machine shared with another benchmark halves the 2-worker
throughput). Target: 2 workers ≥ 1.7× the throughput of 1.
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy  # noqa: E402
import scipy  # noqa: E402

from sliding_star.scenarios import sweep  # noqa: E402

TARGET = 1.7
SCENARIO = "paper_experiment"
PARAMS = ("plant.payload=0,0.5,1.0,1.5", "controller=gpc-full,gpc-incremental,psd+gravity")
SEEDS = 2


@dataclass(frozen=True)
class Measurement:
    """One engine configuration: the best of its repeats."""

    workers: int
    runs: int
    wall_s: float
    runs_per_s: float
    run_s_median: float
    busy_share: float  # sum of run times / (workers × wall): how busy the workers were
    other_load: float  # CPU time of other processes on the machine / (cores × wall): a disturbed measurement


def _cpu_busy_s() -> float:
    """Non-idle CPU time of the whole machine so far [s] (Linux ``/proc/stat``; 0 elsewhere)."""
    try:
        fields = [float(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    except (OSError, ValueError, IndexError):
        return 0.0
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)  # idle + iowait
    return (sum(fields[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def _own_cpu_s() -> float:
    """CPU time of this process and its reaped children (the pool's workers) [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _machine() -> dict[str, str]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": str(sweep.default_workers()), "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "mujoco": mujoco.__version__,
            "platform": platform.platform()}


def measure(workers: int, duration: float | None) -> tuple[Measurement, str]:
    """Run the sweep once on ``workers`` workers: the measurement and the table (CSV text)."""
    spec = sweep.SweepSpec(SCENARIO, tuple(sweep.parse_param(p) for p in PARAMS), seeds=SEEDS, duration=duration)
    grid = sweep.expand(spec)
    busy0, own0, t0 = _cpu_busy_s(), _own_cpu_s(), time.perf_counter()
    result = sweep.run(grid, sweep.EngineConfig(workers=workers))
    wall = time.perf_counter() - t0
    other = max(0.0, (_cpu_busy_s() - busy0) - (_own_cpu_s() - own0)) / (sweep.default_workers() * wall)
    run_s = [o.wall_s for o in result.outcomes]
    m = Measurement(workers, len(run_s), wall, len(run_s) / wall, statistics.median(run_s),
                    sum(run_s) / (workers * wall), other)
    return m, sweep.csv_text(result.rows())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds per run (default: the scenario's own, 4.01 s)")
    parser.add_argument("--repeat", type=int, default=2, help="repeats per configuration; the best counts (default 2)")
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--check", action="store_true", help=f"exit 1 if the ratio is below {TARGET}")
    args = parser.parse_args(argv)

    machine = _machine()
    probe = sweep.probe_workers(sweep.EngineConfig(workers=2), tasks=2)
    blas = sorted({n for p in probe for n in p["blas"].values()}) or ["(threadpoolctl not installed)"]
    env_ok = all(p["env"] == dict(sweep.BLAS_ENV) for p in probe)
    per_run = f"{args.duration:g} s" if args.duration else "the scenario's own duration"
    print(f"sweep throughput: {SCENARIO}, " + " × ".join(PARAMS) + f" × {SEEDS} seeds, {per_run} simulated per run")
    print(f"machine: {machine['cpu']}, {machine['cores']} cores; Python {machine['python']}, numpy "
          f"{machine['numpy']}, scipy {machine['scipy']}, mujoco {machine['mujoco']}")
    print(f"workers: BLAS threads {blas}, {', '.join(f'{k}={v}' for k, v in sweep.BLAS_ENV.items())}"
          + ("" if env_ok else "  (NOT set in every worker)"))
    print()
    results: dict[int, Measurement] = {}
    tables: dict[int, str] = {}
    ratios = []
    for _ in range(args.repeat):  # alternate, so that both see the same machine
        this = {}
        for workers in (1, 2):
            m, tables[workers] = measure(workers, args.duration)
            this[workers] = m
            if workers not in results or m.wall_s < results[workers].wall_s:
                results[workers] = m
        ratios.append(this[2].runs_per_s / this[1].runs_per_s)
    print(f"{'workers':>7}  {'runs':>4}  {'wall [s]':>8}  {'runs/s':>7}  {'run median [s]':>14}  {'busy':>5}"
          f"  {'other load':>10}")
    for m in results.values():
        print(f"{m.workers:>7}  {m.runs:>4}  {m.wall_s:>8.2f}  {m.runs_per_s:>7.3f}  {m.run_s_median:>14.3f}  "
              f"{100 * m.busy_share:>4.0f}%  {100 * m.other_load:>9.0f}%")
    if any(m.other_load > 0.1 for m in results.values()):
        print("warning: other processes used more than 10% of the CPUs during a measurement; "
              "the ratio is not the sweep's own")
    ratio = results[2].runs_per_s / results[1].runs_per_s
    same = tables[1] == tables[2]
    print()
    print(f"throughput 2 workers / 1 worker (best of {args.repeat} each): {ratio:.2f}×  "
          f"(target ≥ {TARGET}×: {'met' if ratio >= TARGET else 'MISSED'})")
    if args.repeat > 1:
        print("ratio of each repeat: " + ", ".join(f"{r:.2f}×" for r in ratios))
    print(f"tables identical: {'yes' if same else 'NO'}")
    if args.json:
        payload = {"machine": machine, "blas_threads": blas, "duration_s": args.duration, "params": PARAMS,
                   "seeds": SEEDS, "scenario": SCENARIO, "results": [asdict(m) for m in results.values()], "ratio": ratio, "ratios": ratios,
                   "target": TARGET, "tables_identical": same}
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
    if not same:
        return 1
    return 1 if args.check and ratio < TARGET else 0


if __name__ == "__main__":
    sys.exit(main())
