"""The solver sections of ``python -m benchmarks``: horizon growth, bounded GPC, planners, saturation.

Run after the sections of ``benchmarks/run.py`` (same process, BLAS on one thread), into the same
report:

* horizon table: the whole compiled incremental GPC step (``sliding_star.controllers._kernels.GPC``: model,
  linearization, ZOH, Riccati recursion of (17)-(19), distribution) at N = N_u = 10 ... 160 at
  one state of the paper's experiment, its first move against the reference route's (stacked QR
  of (19)), the fitted exponent p of time ~ N^p (N = 20 ... 160), and the bare Riccati solve
  (``sliding_star.controllers._riccati``, timed in C) and the bare stacked QR of (19) on the same problem:
  the step's share that is not the criterion, and what the QR it replaced would cost;
* bounded GPC against DAQP, quadprog and proxsuite on the identical QPs (``bench_qp``: drive
  design, N = N_u = 20 and 40, +-150 N, the reference as it is and shifted by 5 mm): the whole
  compiled bounded step against DAQP's bare solve (H and f given), and against the unbounded
  compiled step (the cost of the box check when no bound is active);
* the public bounded solver (``gpc.solve_criterion_bounded``, compiled) against DAQP on the same
  problems;
* the planners' design time against the duration of the motion (``bench_planners``);
* the ``saturation`` scenario's closed loops: bounded GPC (bounds inside) against the same GPC
  whose forces the drives clip: real-time factors and their ratio;
* every robot of the family in closed loop with incremental GPC at N = 20 and psd-ff
  (``bench_robots``): the steps against Sliding Star's and each other, the loop against the
  plant alone, the generic-model evaluation.

Every target is a ratio of two numbers of this run; absolute times are printed, never a target.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sliding_star import controllers
from benchmarks import bench_planners, bench_qp, bench_robots
from benchmarks.run import capture_state, main as run_main, table
from sliding_star.controllers import gpc
from sliding_star.controllers.api import window_positions
from sliding_star.scenarios import config, runner
from sliding_star.controllers import _riccati
HORIZONS = (10, 20, 40, 80, 160)
ROUNDS = 7
TARGETS = {
    "step_N160_over_N20": ("<=", 8.0),
    "bounded_step_over_daqp_N20": ("<=", 1.5),
    "bounded_step_over_daqp_N40": ("<=", 2.0),
    "no_bound_step_over_unbounded_step": ("<=", 1.2),
    "saturation_rtf_bounded_over_clipped": (">=", 0.6),
    "bounded_solver_over_daqp_N20": ("<=", 1.5),
    "bounded_solver_over_daqp_N40": ("<=", 1.5),
    "curve_based_4.8s_over_1.2s": ("<=", bench_planners.RATIO_TARGET),
    "robot_step_over_sliding_star": ("<=", bench_robots.STEP_RATIO_GOAL),
    "robot_psd_ff_over_gpc": ("<=", bench_robots.FEEDFORWARD_GOAL),
    "robot_loop_over_plant": (">=", bench_robots.LOOP_OVER_PLANT_GOAL),
    "robot_plant_over_physics": ("<=", bench_robots.PLANT_OVER_PHYSICS_GOAL),
}


def _best_us(fns: dict[str, Any], number: int, rounds: int = ROUNDS) -> dict[str, float]:
    """Interleaved rounds of ``number`` calls of every function; the best round [us/call]."""
    best = {name: np.inf for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            n = number(name) if callable(number) else number
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / n * 1e6)
    return best


def horizon_section(prep: runner.Prepared, report: dict[str, Any]) -> dict[str, float]:
    """The compiled incremental GPC step for N = N_u = 10 ... 160 at one state."""
    ctrl20, _, plant, k = capture_state(prep, min(600, prep.steps - 170))
    meas = plant.measure()
    y = np.asarray(meas.y, dtype=float)
    p, pp = ctrl20._y_hist[0], ctrl20._y_hist[1]
    rows, out, fns, bare = [], {}, {}, {}
    for n in HORIZONS:
        # The backward-difference state on both: the kernel is handed the encoder history itself.
        ctrl = controllers.make("gpc-incremental", n=n, backend="compiled", velocity="difference")
        ref = controllers.make("gpc-incremental", n=n, backend="reference", velocity="difference")
        ctrl.reset(prep.nominal, ctrl20._ts)
        ref.reset(prep.nominal, ctrl20._ts)
        w = np.ascontiguousarray(window_positions(prep.trajectory.window(k, n), n))
        step = ctrl._kernel.step(y, p, pp, w, np.zeros(2))[1]
        ref._y_hist = [p, pp]
        ref.control(k, meas, prep.trajectory.window(k, n))
        diff = float(np.abs(step - ref.delay.latest).max() / np.abs(ref.delay.latest).max())
        action = np.zeros(2)
        fns[n] = lambda kern=ctrl._kernel, w=w, a=action: kern.step(y, p, pp, w, a)
        a, b, _ = ref._discrete_model(y, ref._velocity([y, p, pp], 0))
        a_t, b_t = ref._extended(a, b)
        x = np.concatenate([y, (y - p) / ref._ts, ((y - p) - (p - pp)) / ref._ts ** 2])
        c = np.hstack([np.eye(2), np.zeros((2, 4))])
        args = (a_t, b_t, c, x, w, 1.0, ref.config.qu, 0, n)
        f, g = gpc.prediction_matrices(a_t, b_t, c, n)
        s, r = gpc._stacked_system(f, g, x, w.reshape(-1), ref._qy, ref._qu, n, 2, 2, 0, n)
        aug = np.asfortranarray(np.column_stack([s, r]))
        bare[n] = (float(np.min([np.median(_riccati.time_solve(*args, first_only=True, repeats=200)) for _ in range(3)])) * 1e6,
                   float(np.min([np.median(_riccati.time_geqrf(aug, max(5, 2000 // n))) for _ in range(3)])) * 1e6)
        out[n] = {"first_move_rel_diff_to_reference": diff}
    best = _best_us(fns, lambda n: max(20, 4000 // n))
    for n in HORIZONS:
        out[n].update(step_us=best[n], bare_riccati_us=bare[n][0], bare_stacked_qr_us=bare[n][1])
        rows.append([f"N = N_u = {n}", best[n], bare[n][0], bare[n][1], best[n] / best[20], out[n]["first_move_rel_diff_to_reference"]])
    ns = np.array(HORIZONS[1:], dtype=float)
    expo = float(np.polyfit(np.log(ns), np.log([best[int(n)] for n in ns]), 1)[0])
    print(table(f"Compiled incremental GPC step by horizon (step {k} of the experiment); exponent p = {expo:.2f} "
                "(time ~ N^p, N = 20 ... 160)",
                ["horizons", "step [us]", "bare Riccati [us]", "bare stacked QR [us]", "step / step(N=20)",
                 "rel. diff to reference"], rows))
    report["horizons"] = {"by_n": out, "exponent": expo}
    return {"step_N160_over_N20": best[160] / best[20]}


def bounded_section(prep: runner.Prepared, report: dict[str, Any]) -> dict[str, float]:
    """The bounded GPC step and its QP against DAQP, quadprog, proxsuite (``bench_qp``)."""
    inc, _, plant, k = capture_state(prep, min(600, prep.steps - 45))
    state = (inc, plant.measure(), prep.trajectory.window(k, 40))
    ratios, rows, out = {}, [], {}
    for n in (20, 40):
        for case, shift in (("no bound active", 0.0), ("reference + 5 mm", bench_qp.SHIFT)):
            res = bench_qp.peers(bench_qp.saturation_problem(prep, state, n, shift), 3)
            t = res["times_us"]
            out[f"N={n}, {case}"] = res
            daqp_us = t["DAQP, H and f given"]
            for name, us in t.items():
                rows.append([f"N = {n}, {case} ({res['active']} active)", name, us, res["rel_diff"].get(name, "-"), us / daqp_us])
            if shift:
                ratios[f"bounded_step_over_daqp_N{n}"] = t["bounded GPC step (compiled, whole step)"] / daqp_us
                ratios[f"bounded_solver_over_daqp_N{n}"] = t[bench_qp.PUBLIC_SOLVER] / daqp_us
            elif n == 20:
                ratios["no_bound_step_over_unbounded_step"] = (t["bounded GPC step (compiled, whole step)"]
                                                               / t["unbounded GPC step (compiled, whole step)"])
    print(table("Bounded GPC (drives within +-150 N) and peer QP solvers on the identical problems",
                ["problem", "solver", "best [us]", "rel. diff to ours", "time / DAQP"], rows))
    report["bounded_peers"] = out
    return ratios


def planner_section(report: dict[str, Any]) -> dict[str, float]:
    """Design time of the planners against the duration of the motion (``bench_planners``)."""
    res = bench_planners.measure(2)
    print(table("Planners: design time against the duration of the motion (best of 2 rounds)",
                ["case", "motion [s]", "design [s]", "design / motion"],
                [[label, r["duration_s"], r["design_s"], r["design_s"] / r["duration_s"]] for label, r in res.items()]))
    report["planners"] = res
    t48, t12 = res["curve-based T=4.8s"]["design_s"], res["curve-based T=1.2s"]["design_s"]
    return {"curve_based_4.8s_over_1.2s": t48 / t12}


def saturation_section(report: dict[str, Any]) -> dict[str, float]:
    """The shipped ``saturation`` scenario: bounded against clipped GPC, real-time factors (best of 5,
    interleaved)."""
    scn = config.load("saturation")
    prep = runner.prepare(scn)
    best: dict[str, float] = {}
    for _ in range(5):
        for entry in prep.controllers:
            run = runner.run_controller(prep, entry)
            best[entry["label"]] = max(best.get(entry["label"], 0.0), run.t[-1] / run.wall_time)
    print(table("Saturation scenario: closed-loop real-time factor (best of 5 interleaved runs)", ["controller", "RTF"],
                [[label, rtf] for label, rtf in best.items()]))
    report["saturation_rtf"] = best
    return {"saturation_rtf_bounded_over_clipped": best["gpc-bounded"] / best["gpc-clipped"]}


def robot_section(report: dict[str, Any]) -> dict[str, float]:
    """Every robot of the family in closed loop (``bench_robots``): the worst robot of each ratio."""
    res = bench_robots.measure(3)
    print(table("Robots of the family: incremental GPC at N = 20 and psd-ff on each default scenario, the plant "
                "alone (fastest of 3 interleaved rounds)", bench_robots.HEADER, bench_robots.rows(res)))
    report["robots"] = res
    goals = bench_robots.targets(res)
    return {"robot_step_over_sliding_star": goals["step_over_sliding_star"]["value"],
            "robot_psd_ff_over_gpc": goals["psd_ff_over_gpc"]["value"],
            "robot_loop_over_plant": goals["loop_over_plant"]["value"],
            "robot_plant_over_physics": goals["plant_over_physics"]["value"]}


def solver_sections(prep: runner.Prepared, report: dict[str, Any]) -> None:
    """All sections above, then their targets as ratios measured in this run."""
    ratios = horizon_section(prep, report)
    ratios.update(bounded_section(prep, report))
    ratios.update(planner_section(report))
    ratios.update(saturation_section(report))
    ratios.update(robot_section(report))
    rows, targets = [], {}
    for name, (op, goal) in TARGETS.items():
        value = ratios[name]
        met = bool({"<=": value <= goal, "<": value < goal, ">=": value >= goal}[op])
        targets[name] = {"value": value, "target": f"{op} {goal}", "met": met}
        rows.append([name, value, f"{op} {goal}", "met" if met else "MISSED"])
    report["solver_targets"] = targets
    print(table("Solver targets (ratios measured in this run)", ["target", "measured", "goal", ""], rows))


def main(argv: list[str] | None = None) -> int:
    """``python -m benchmarks``: run.py's sections, then these."""
    return run_main(argv, more=solver_sections)
