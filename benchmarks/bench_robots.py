"""Every robot of the family in closed loop: incremental GPC at N = 20 against Sliding Star's, and
against the plant alone.

    python -m benchmarks.bench_robots [--rounds R] [--json PATH] [--mjcf FILE]

Per robot (``sliding_star.robots.registry``), its default scenario (``Robot.default_scenario``;
Sliding Star: ``paper_experiment``), as the runner runs it (plant, sensors,
controller, logging; recording and figure off): ``gpc-incremental`` at N = 20 (its median
control step, the loop's time per step, the real-time factor, the tracking errors) and
``psd-ff`` on the same scenario (its median step); beside them, on the same robot, the plant
stepped alone under gravity-holding drive inputs (the floor of any closed loop), one
``GenericModel.evaluate`` with k + 1 velocities while y moves (the model call of a generic GPC
step) and the bare Riccati solve of a criterion of the robot's size (3k states, k inputs: what
no implementation of the step can go below; its ratio to Sliding Star's explains the step's). ``--mjcf FILE`` adds a robot of the user's: a scenario around the file built by the
scenario loader (``[plant] mjcf = FILE``, the test trajectory, the same two controllers), so
it runs whatever MJCF a scenario's ``[plant] mjcf`` accepts. The rounds are interleaved over
the robots and the fastest of each number kept, so that the ratios compare numbers taken
minutes apart only if the machine was as calm then. BLAS is pinned to one thread.

Targets, each a ratio of two numbers of this run (absolute times are printed, never a target):
every robot's GPC step at most ``STEP_RATIO_GOAL`` times Sliding Star's at the same horizon;
psd-ff's step no slower than the GPC's on the same robot; the GPC loop at least
``LOOP_OVER_PLANT_GOAL`` as fast as the plant alone; the plant period at most
``PLANT_OVER_PHYSICS_GOAL`` times the MuJoCo physics it runs (its n_sub ``mj_step`` calls). Part of ``python -m benchmarks``.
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

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star.controllers.compiled import riccati_kernel  # noqa: E402
from sliding_star.controllers.gravity import gravity_compensation  # noqa: E402
from sliding_star.errors import SlidingStarError  # noqa: E402
from sliding_star.model.mjcf_model import GenericModel  # noqa: E402
from sliding_star.robots import registry as family  # noqa: E402
from sliding_star.scenarios import config, metrics as metrics_mod, robot as robot_mod, runner  # noqa: E402

#: The robot every other one is measured against.
YARDSTICK = "sliding_star"
CONTROLLER = {"name": "gpc-incremental", "label": "gpc-incremental", "params": {"n": 20, "n_u": 20}}
FEEDFORWARD = {"name": "psd-ff", "label": "psd-ff", "params": {}}
#: Goals (ratios of this run): GPC step / Sliding Star's, psd-ff step / GPC step, plant step / loop step.
STEP_RATIO_GOAL = 2.5
FEEDFORWARD_GOAL = 1.0
LOOP_OVER_PLANT_GOAL = 0.4
#: Goal: the plant period over the n_sub ``mj_step`` calls it runs.
PLANT_OVER_PHYSICS_GOAL = 1.1


def _best_us(fn, number: int, rounds: int) -> float:
    """The fastest of ``rounds`` batches of ``number`` calls [us per call]."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number * 1e6)
    return float(best)


def user_scenario(mjcf: Path) -> config.Scenario:
    """A scenario around a user's MJCF, through the scenario loader (``[plant] mjcf``): the test
    trajectory, incremental GPC and psd-ff (a one-line ScenarioError where the loader refuses it)."""
    raw = {"scenario": {"description": f"bench_robots on {mjcf.name}"},
           "plant": {"mjcf": str(mjcf.resolve())}, "reference": {"planner": "test_trajectory"},
           "controllers": [{"name": CONTROLLER["name"]}, {"name": FEEDFORWARD["name"]}]}
    return config.from_raw(raw, mjcf.resolve().with_suffix(".toml"))


def prepared(scenarios: dict[str, config.Scenario | str]) -> dict[str, runner.Prepared]:
    """Each robot's scenario made ready to run (the two controllers built on demand)."""
    out = {}
    for name, scn in scenarios.items():
        scn = config.load(scn) if isinstance(scn, str) else scn
        scn.output["record"] = scn.output["figure"] = False
        out[name] = runner.prepare(scn, only=[scn.controllers[0]["label"]])
    return out


def model_and_plant(prep: runner.Prepared, number: int = 300) -> dict[str, Any]:
    """One generic-model evaluation of the plant's MJCF (y moving 0.1 mm per call, k + 1
    velocities), the plant period under gravity-holding inputs and the physics it runs (its n_sub
    ``mj_step`` calls on a copy of its data at the same state, in batches alternating with the
    plant's) [us], the fastest batch of each."""
    gm = GenericModel(prep.plant_model, prep.scenario.name)
    k = gm.n_outputs
    path = [np.full(k, 1e-4 * i) for i in range(100)]
    velocities = np.vstack([np.full(k, 0.1), np.tril(np.full((k, k), 0.1), -1)])
    count = iter(range(10**9))
    evaluate = _best_us(lambda: gm.evaluate(path[next(count) % 100], velocities), number, 1)
    plant = runner.new_plant(prep)
    y0 = prep.reference[0][0]
    plant.reset(y0)
    hold = gravity_compensation(prep.nominal, y0)
    m, d, n_sub = plant.model, mujoco.MjData(plant.model), plant.n_sub
    d.qpos[:], d.ctrl[:] = plant.data.qpos, plant.step(hold)

    def physics() -> None:
        for _ in range(n_sub):
            mujoco.mj_step(m, d)

    step = physics_us = np.inf
    for _ in range(3):
        step = min(step, _best_us(lambda: plant.step(hold), number // 3, 1))
        physics_us = min(physics_us, _best_us(physics, number // 3, 1))
    return {"evaluate_us": evaluate, "plant_step_us": step, "physics_us": physics_us,
            "plant_measure_us": _best_us(plant.measure, number, 1)}


def bare_riccati_us(k: int, n: int = 20) -> float:
    """The bare Riccati solve of an incremental GPC criterion (14) of k outputs and k designed
    inputs at N = N_u = n (the robot's size: 3k states), timed in C around the call [us, median
    of 200]; NaN where the solver is not built. A model of the robot's structure (A of (14) with
    the blocks of a sampled double integrator): the cost depends on the sizes only."""
    if riccati_kernel is None:
        return float("nan")
    rng, ts, nx = np.random.default_rng(k), 0.002, 3 * k
    a = np.eye(nx)
    a[:k, k:2 * k] = ts * np.eye(k)
    a[:, 2 * k:] = np.vstack([ts * ts * np.eye(k), ts * np.eye(k), np.eye(k)]) + rng.normal(0.0, 1e-4, (nx, k))
    b = rng.normal(0.0, 1e-5, (nx, k))
    c = np.hstack([np.eye(k), np.zeros((k, nx - k))])
    args = (a, b, c, rng.normal(size=nx), rng.normal(size=(n, k)), np.ones(k), np.full(k, 7e-7), 0, n)
    return float(np.median(riccati_kernel.time_solve(*args, first_only=True, repeats=200)) * 1e6)


def closed_loop(prep: runner.Prepared, entry: dict) -> dict[str, Any]:
    """One run of a controller on the robot's scenario: its median step, the loop per step, the
    real-time factor and the tracking errors."""
    run = runner.run_controller(prep, entry)
    ts = prep.scenario.timing["ts"]
    m = metrics_mod.compute(run, ts)
    out = {"status": run.status, "steps": int(run.t.size), "rtf": (run.t[-1] + ts) / run.wall_time,
           "controller_median_us": float(np.median(run.controller_time) * 1e6),
           "loop_per_step_us": run.wall_time / run.t.size * 1e6, "rms_error_mm": m["rms_error_mm"]}
    for key in ("rms_error_phi_mrad", "internal_force_rms_N", "internal_torque_rms_Nm"):
        if key in m:
            out[key] = m[key]
    return out


def measure(rounds: int = 3, mjcf: Path | None = None) -> dict[str, dict[str, Any]]:
    """Every robot (and the user's MJCF): the GPC loop, psd-ff's step, the model and the plant,
    in interleaved rounds, the fastest of each kept; then the ratios."""
    scenarios: dict[str, Any] = {name: family.info(name).default_scenario for name in family.names()}
    if mjcf is not None:
        scenarios[f"{mjcf.name} (--mjcf)"] = user_scenario(mjcf)
    preps = prepared(scenarios)
    best: dict[str, dict[str, Any]] = {name: {} for name in preps}
    with threadpool_limits(limits=1):
        for _ in range(rounds):
            for name, prep in preps.items():
                gpc, ff = closed_loop(prep, CONTROLLER), closed_loop(prep, FEEDFORWARD)
                parts = model_and_plant(prep)
                row = best[name]
                if "loop_per_step_us" not in row or gpc["loop_per_step_us"] < row["loop_per_step_us"]:
                    row.update(gpc)
                row["psd_ff_median_us"] = min(row.get("psd_ff_median_us", np.inf), ff["controller_median_us"])
                row["psd_ff_rms_error_mm"] = ff["rms_error_mm"]
                parts["riccati_us"] = bare_riccati_us(int(prep.nominal.n_outputs))
                for key, value in parts.items():
                    row[key] = min(row.get(key, np.inf), value)
    yard, yard_riccati = best[YARDSTICK]["controller_median_us"], best[YARDSTICK]["riccati_us"]
    for name, row in best.items():
        nominal = preps[name].nominal
        row.update(scenario=preps[name].scenario.name, drives=int(nominal.n_drives), dof=int(nominal.n_outputs),
                   step_over_sliding_star=row["controller_median_us"] / yard,
                   riccati_over_sliding_star=row["riccati_us"] / yard_riccati,
                   psd_ff_over_gpc=row["psd_ff_median_us"] / row["controller_median_us"],
                   loop_over_plant=row["plant_step_us"] / row["loop_per_step_us"],
                   plant_over_physics=row["plant_step_us"] / row["physics_us"])
    return best


def targets(results: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The goals as ratios of this run, over the robots: the worst of each, met or not."""
    worst = {"step_over_sliding_star": (max(r["step_over_sliding_star"] for r in results.values()), "<=", STEP_RATIO_GOAL),
             "psd_ff_over_gpc": (max(r["psd_ff_over_gpc"] for r in results.values()), "<=", FEEDFORWARD_GOAL),
             "loop_over_plant": (min(r["loop_over_plant"] for r in results.values()), ">=", LOOP_OVER_PLANT_GOAL),
             "plant_over_physics": (max(r["plant_over_physics"] for r in results.values()), "<=", PLANT_OVER_PHYSICS_GOAL)}
    return {name: {"value": v, "target": f"{op} {goal}", "met": bool(v <= goal if op == "<=" else v >= goal)}
            for name, (v, op, goal) in worst.items()}


def rows(results: dict[str, dict[str, Any]]) -> list[list[Any]]:
    """Table rows (``HEADER``)."""
    return [[name, r["drives"], r["dof"], r["controller_median_us"], r["step_over_sliding_star"], r["riccati_us"],
             r["riccati_over_sliding_star"], r["psd_ff_median_us"],
             r["psd_ff_over_gpc"], r["plant_step_us"], r["physics_us"], r["plant_over_physics"], r["loop_per_step_us"],
             r["loop_over_plant"], r["rtf"],
             r["evaluate_us"], r["rms_error_mm"], r.get("rms_error_phi_mrad", float("nan"))] for name, r in results.items()]


HEADER = ["robot", "drives", "DOF", "GPC step [us]", "/ Sliding Star", "its Riccati [us]", "/ Sliding Star's",
          "psd-ff [us]", "psd-ff / GPC",
          "plant step [us]", "mj_step x n_sub", "plant / physics", "loop/step [us]", "plant / loop", "RTF",
          "evaluate [us]", "RMS [mm]", "phi RMS [mrad]"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="write the results to this file")
    parser.add_argument("--mjcf", type=Path, default=None, help="also a robot of this MJCF (as a scenario's [plant] mjcf)")
    args = parser.parse_args(argv)
    try:
        results = measure(max(1, args.rounds), args.mjcf)
    except SlidingStarError as exc:  # the loader's one-line refusal of a user's MJCF
        print(f"bench_robots: {exc}", file=sys.stderr)
        return 2
    print("  ".join(f"{h:>15s}" for h in HEADER))
    for row in rows(results):
        print("  ".join(f"{v:>15.4g}" if isinstance(v, float) else f"{v!s:>15s}" for v in row))
    goals = targets(results)
    for name, t in goals.items():
        print(f"target {name} {t['target']}: {t['value']:.3g} {'met' if t['met'] else 'MISSED'}")
    if args.json is not None:
        args.json.write_text(json.dumps({"robots": results, "targets": goals}, indent=2, default=float))
    return 0 if all(t["met"] for t in goals.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
