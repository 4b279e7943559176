"""Every robot of the family in closed loop: real-time factor of incremental GPC at N = 20.

    python -m benchmarks.bench_robots [--rounds R] [--json PATH]

Per robot (``sliding_star.robots.registry``), its default scenario (``Robot.default_scenario``;
Sliding Star: ``paper_experiment``) with ``gpc-incremental`` at N = 20, as the runner
runs it (plant, sensors, controller, logging; recording and figure off): the simulated time over
the wall time of the fastest of ``--rounds`` runs, the controller's median step, the tracking
errors and the internal force of the run. Beside it, on the same robot: the plant stepped alone
under gravity-holding drive inputs (the floor of any closed loop) and one ``GenericModel.evaluate``
with k + 1 velocities while y moves (the model call of a generic GPC step). BLAS is pinned to one
thread. Part of ``python -m benchmarks`` (target: every robot at >= 5x real time).
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/bench_robots.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star.scenarios import config, metrics as metrics_mod, runner  # noqa: E402
from sliding_star.robots import registry as family  # noqa: E402
from sliding_star.model.mjcf_model import GenericModel  # noqa: E402

CONTROLLER = "gpc-incremental"
#: Goal: every robot's closed loop at least this many times faster than real time.
RTF_GOAL = 5.0


def _best_us(fn, number: int, rounds: int) -> float:
    """The fastest of ``rounds`` batches of ``number`` calls [us per call]."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number * 1e6)
    return float(best)


def model_and_plant(name: str, rounds: int) -> dict[str, float]:
    """One generic-model evaluation (y moving 0.1 mm per call, k + 1 velocities) and one plant
    period under gravity-holding inputs [us]."""
    loaded = family.load(name)
    gm = GenericModel(loaded.plant_model, name)  # the generic model of every robot, Sliding Star's too
    k = gm.n_outputs
    path = [np.full(k, 1e-4 * i) for i in range(100)]
    velocities = np.vstack([np.full(k, 0.1), np.tril(np.full((k, k), 0.1), -1)])
    count = iter(range(10**9))
    evaluate = _best_us(lambda: gm.evaluate(path[next(count) % 100], velocities), 300, rounds)
    plant = family.make_plant(loaded, sensor_model=loaded.nominal)
    y0 = np.zeros(k)
    plant.reset(y0)
    hold = loaded.nominal.distribute(y0, np.zeros(k))
    step = _best_us(lambda: plant.step(hold), 300, rounds)
    measure = _best_us(plant.measure, 300, rounds)
    return {"evaluate_us": evaluate, "plant_step_us": step, "plant_measure_us": measure}


def closed_loop(name: str, rounds: int) -> dict[str, Any]:
    """The robot's default scenario with incremental GPC (N = 20): the fastest of ``rounds`` runs."""
    scn = config.load(family.info(name).default_scenario)
    prep = runner.prepare(scn, only=[CONTROLLER])
    entry = prep.controllers[0]
    runs = [runner.run_controller(prep, entry) for _ in range(rounds)]
    run = min(runs, key=lambda r: r.wall_time)
    m = metrics_mod.compute(run, scn.timing["ts"])
    sim = run.t[-1] + scn.timing["ts"]
    out = {"scenario": scn.name, "status": run.status, "steps": int(run.t.size), "rtf": sim / run.wall_time,
           "controller_median_us": float(np.median(run.controller_time) * 1e6),
           "loop_per_step_us": run.wall_time / run.t.size * 1e6, "rms_error_mm": m["rms_error_mm"]}
    for key in ("rms_error_phi_mrad", "internal_force_rms_N", "internal_torque_rms_Nm"):
        if key in m:
            out[key] = m[key]
    return out


def measure(rounds: int = 3) -> dict[str, dict[str, Any]]:
    """Every robot: its closed loop and its model and plant costs."""
    results = {}
    with threadpool_limits(limits=1):
        for name in family.names():
            info = family.info(name)
            row = {"drives": info.drives, "dof": info.dof}
            row.update(closed_loop(name, rounds))
            row.update(model_and_plant(name, 5))
            results[name] = row
    return results


def rows(results: dict[str, dict[str, Any]]) -> list[list[Any]]:
    """Table rows: robot, drives, DOF, RTF, controller median, evaluate, plant step, RMS error."""
    return [[name, r["drives"], r["dof"], r["rtf"], r["controller_median_us"], r["evaluate_us"], r["plant_step_us"],
             r["rms_error_mm"], r.get("rms_error_phi_mrad", float("nan"))] for name, r in results.items()]


HEADER = ["robot", "drives", "DOF", "RTF", "ctrl med [us]", "evaluate [us]", "plant step [us]", "RMS [mm]",
          "phi RMS [mrad]"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="write the results to this file")
    args = parser.parse_args(argv)
    results = measure(args.rounds)
    print("  ".join(f"{h:>15s}" for h in HEADER))
    for row in rows(results):
        print("  ".join(f"{v:>15.4g}" if isinstance(v, float) else f"{v!s:>15s}" for v in row))
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return 0 if all(r["rtf"] >= RTF_GOAL for r in results.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
