"""The dual active-set QP (``controllers.qp``, compiled as ``sliding_star.controllers._qp``) against peer QP solvers.

``python -m benchmarks.bench_qp`` builds the real saturation problems of the bounded GPC: the
full-action GPC with ``design="drives"`` (N = N_u = 20, 60 unknowns; and N = 40) at a state of
the paper's experiment captured as ``benchmarks/run.py`` does, total drive forces within
+-150 N, the reference as it is (no bound active) and shifted by 5 mm (about 10 bounds active).
On the identical QPs it times, in interleaved rounds (best of the rounds, BLAS on one thread):

* ours in C from the stacked system (geqrf + back substitution + the QP), and from the factor R
  the unbounded solve already has (the QP's own share);
* the unbounded solve alone (geqrf + back substitution of the same stacked system, in C);
* DAQP (``daqp.solve``: H = S^T S and f = -S^T r already formed, scaled to max |H| = 1),
  quadprog and proxsuite (if installed) on the same H and f;
* the Python reference;
* the public bounded solver ``gpc.solve_criterion_bounded`` from F and G (the stacked system formed
  and solved in C, ``backend="auto"``) and its Python reference;
* the whole compiled GPC step (``sliding_star.controllers._kernels.GPC``, bounds inside, as the controller
  runs it: model, Riccati moves, box check, and if a bound is violated the stacked system and
  the QP warm-started from its previous call's active set) and the unbounded compiled step on
  the same state and window: the step against DAQP's bare solve, and the no-bound overhead.

Every answer is checked against ours (relative difference of the minimisers). Then a bounded
closed loop (a 5 mm step of the reference) solves each step cold and warm-started from the
previous step's active set: iterations and time of both. Prints tables; ``--json`` writes them.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads BLAS

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Callable

if __package__ in (None, ""):  # python benchmarks/bench_qp.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import daqp
import numpy as np
import quadprog
from threadpoolctl import threadpool_limits

from sliding_star import controllers
from benchmarks.run import FORCE_BOUND, SCENARIO, capture_state, machine, table
from sliding_star.controllers import gpc, qp
from sliding_star.controllers.gravity import gravity_compensation
from sliding_star.scenarios import closed_loop, config, runner
from sliding_star.controllers import _qp
from sliding_star.plant.plant import Plant

#: C of the model (10): the platform position from the state [y, y'].
C_OUT = np.hstack([np.eye(2), np.zeros((2, 2))])

try:
    import proxsuite
except ImportError:  # optional peer
    proxsuite = None

SHIFT = 0.005  # reference shift of the saturating case [m]
#: The public bounded solver's row of ``peers`` (F, G in: the stacked system formed and solved in C).
PUBLIC_SOLVER = "gpc.solve_criterion_bounded (C), F and G in"


def saturation_problem(prep: runner.Prepared, state: tuple, n: int, shift: float) -> dict[str, Any]:
    """The stacked system (19) and box of the bounded full-action GPC (drives) at a captured state."""
    inc, meas, window = state
    y = np.asarray(meas.y, dtype=float)
    ctrl = controllers.make("gpc", n=n, n_u=n, design="drives", qu=3e-6)  # the problems of benchmarks/README
    ctrl.reset(prep.nominal, inc._ts)
    hist = [y, *inc._y_hist]
    yd = inc._velocity(hist, 0)
    a, b, _ = ctrl._discrete_model(y, yd)
    f, g = gpc.prediction_matrices(a, b, C_OUT, n)
    x = np.concatenate([y, yd])
    u_g = gravity_compensation(prep.nominal, y)  # distribute(y, 0), eq. (6)
    w = np.asarray(window.position, dtype=float)[:n]
    w = np.vstack([w, np.repeat(w[-1:], n - w.shape[0], axis=0)]) + np.array([0.0, shift])
    s, r = gpc._stacked_system(f, g, x, w.reshape(-1), ctrl._qy, ctrl._qu, n, 2, 3, 0, n)
    criterion = (f, g, x, w, ctrl._qy_c, ctrl._qu_c, 0, n, -FORCE_BOUND - u_g, FORCE_BOUND - u_g)
    steps = {}  # the whole compiled GPC step on the same state and window, bounded and not
    for label, bounds in (("bounded", True), ("unbounded", False)):
        g_ctrl = controllers.make("gpc", n=n, n_u=n, design="drives", bounds=bounds, backend="compiled",
                                  qu=3e-6)  # the same weights as the QP above
        g_ctrl.reset(prep.nominal, inc._ts)
        steps[label] = (g_ctrl._kernel, (y, hist[1], hist[2] if len(hist) > 2 else hist[1], np.ascontiguousarray(w), None))
    return {"s": s, "r": r, "lb": np.tile(-FORCE_BOUND - u_g, n), "ub": np.tile(FORCE_BOUND - u_g, n), "steps": steps,
            "criterion": criterion}


def best_per_call(fns: dict[str, tuple[Callable[[], Any], int]], rounds: int) -> dict[str, float]:
    """Interleaved rounds: each round times a batch of every function; the best batch [us/call]."""
    best = {name: np.inf for name in fns}
    for _ in range(rounds):
        for name, (fn, number) in fns.items():
            fn()
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / number * 1e6)
    return best


def peers(prob: dict[str, Any], rounds: int) -> dict[str, Any]:
    """All solvers on one problem: answers against ours, best-of-rounds times."""
    s, r, lb, ub = prob["s"], prob["r"], prob["lb"], prob["ub"]
    nv = s.shape[1]
    x, active, upper, _, iters, status = _qp.solve_least_squares(s, r, lb, ub)
    if status != 0:
        raise RuntimeError(f"ours ended with status {status}")
    aug = np.linalg.qr(s, mode="r")
    sign = np.sign(np.diag(aug))
    rr = aug * sign[:, None]  # R with a positive diagonal (the QP does not mind the signs)
    v0 = _qp.lstsq(s, r)
    scale = 1.0 / np.abs(s.T @ s).max()  # the same minimiser; the peers' tolerances are absolute
    h, f = (s.T @ s) * scale, -(s.T @ r) * scale
    empty = np.zeros((0, nv))
    c_qp, b_qp = np.vstack([np.eye(nv), -np.eye(nv)]).T, np.concatenate([lb, -ub])
    solve_py = qp.solve_least_squares_qp
    cons = qp.Constraints.make(nv, lb, ub)
    # name: (function returning the minimiser, calls per batch); the unbounded solve is timed only.
    fns: dict[str, tuple[Callable[[], Any], int]] = {
        "ours (C), from S": (lambda: _qp.solve_least_squares(s, r, lb, ub)[0], 200),
        "ours (C), from R and v0": (lambda: _qp.solve_triangular(rr, v0, lb, ub)[0], 200),
        "unbounded solve (C geqrf + trtrs)": (lambda: _qp.lstsq(s, r), 200),
        "DAQP, H and f given": (lambda: daqp.solve(h, f, empty, ub, lb)[0], 200),
        "quadprog, H and f given": (lambda: quadprog.solve_qp(h, -f, c_qp, b_qp)[0], 100),
        "ours, Python reference": (lambda: solve_py(s, r, cons, backend="reference").x, 10),
        PUBLIC_SOLVER: (lambda: gpc.solve_criterion_bounded(*prob["criterion"])[:nv], 200),
        "gpc.solve_criterion_bounded, Python reference": (
            lambda: gpc.solve_criterion_bounded(*prob["criterion"], backend="reference")[:nv], 10),
    }
    for label, (kernel, step_args) in prob["steps"].items():  # answer: the first move (and the rest, if bounded)
        fns[f"{label} GPC step (compiled, whole step)"] = (lambda kernel=kernel, a=step_args: kernel.step(*a), 200)
    if proxsuite is not None:
        fns["proxsuite, H and f given"] = (
            lambda: proxsuite.proxqp.dense.solve(h, f, None, None, None, None, None, l_box=lb, u_box=ub,
                                                 eps_abs=1e-12, eps_rel=0.0, max_iter=10000).x, 50)
    answers = {name: fn() for name, (fn, _) in fns.items() if "unbounded" not in name and "step" not in name}
    bounded_step = prob["steps"]["bounded"][0].step(*prob["steps"]["bounded"][1])
    answers["bounded GPC step (compiled, whole step)"] = np.concatenate([bounded_step[1], x[3:]])  # first move
    times = best_per_call(fns, rounds)
    norm = max(float(np.abs(x).max()), 1.0)
    diffs = {name: float(np.abs(v - x).max() / norm) for name, v in answers.items()}
    return {"active": int(active.size), "iterations": iters, "times_us": times, "rel_diff": diffs,
            "shape": list(s.shape)}


class _WarmStartProbe:
    """The bounded GPC step of ``warm_start_loop`` as a controller of the runner's loop: at step
    k0 + k it builds the saturation problem from the measurement, solves it cold, warm and
    shifted-warm (checked equal), times the three and logs a row; it applies the cold answer
    with the gravity compensation."""

    horizon = 1  # the window is its own (the reference shifted by SHIFT, ``gpc_window``)

    def __init__(self, prep: runner.Prepared, k0: int, n: int) -> None:
        self.prep, self.k0, self.n, self.ts = prep, k0, n, prep.scenario.timing["ts"]
        self.ctrl = controllers.make("gpc", n=n, n_u=n, design="drives", qu=3e-6)  # the problems of benchmarks/README
        self.ctrl.reset(prep.nominal, self.ts)
        self.y_prev, self.warm = None, (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool))
        self.rows: list[dict[str, Any]] = []

    def reset(self, model: Any, ts: float) -> None:
        """Made ready in ``__init__``."""

    def control(self, step: int, meas: Any, window: Any) -> np.ndarray:
        k, n, ctrl, ts, warm = self.k0 + step, self.n, self.ctrl, self.ts, self.warm
        y = np.asarray(meas.y, dtype=float)
        yd = np.zeros(2) if self.y_prev is None else (y - self.y_prev) / ts
        self.y_prev = y
        a, b, (jac, f_g) = ctrl._discrete_model(y, yd)
        f, g = gpc.prediction_matrices(a, b, C_OUT, n)
        w = gpc_window(self.prep, k, n) + np.array([0.0, SHIFT])
        s, r = gpc._stacked_system(f, g, np.concatenate([y, yd]), w.reshape(-1), ctrl._qy, ctrl._qu, n, 2, 3, 0, n)
        u_g = jac @ np.linalg.solve(jac.T @ jac, -f_g)  # gravity compensation, eq. (6) with F = 0
        lb, ub = np.tile(-FORCE_BOUND - u_g, n), np.tile(FORCE_BOUND - u_g, n)
        shifted = qp.shifted_active_set(warm[0], warm[1], 3, 3 * n)
        fns = {"cold": lambda: _qp.solve_least_squares(s, r, lb, ub),
               "warm": lambda: _qp.solve_least_squares(s, r, lb, ub, active=warm[0], upper=warm[1]),
               "shifted": lambda: _qp.solve_least_squares(s, r, lb, ub, active=shifted[0], upper=shifted[1])}
        out = {name: fn() for name, fn in fns.items()}
        cold = out["cold"]
        for name, res in out.items():
            if res[5] != 0 or np.abs(res[0] - cold[0]).max() > 1e-9 * max(np.abs(cold[0]).max(), 1.0):
                raise RuntimeError(f"step {k}: the {name} solve failed or differs from the cold one")
        t = best_per_call({name: (fn, 20) for name, fn in fns.items()}, 3)
        row = {"k": k, "active": int(cold[1].size)}
        for name in fns:
            row[f"iter_{name}"], row[f"us_{name}"] = out[name][4], t[name]
        self.rows.append(row)
        self.warm = (cold[1], cold[2])
        return u_g + cold[0][:3]


def warm_start_loop(prep: runner.Prepared, k0: int, steps: int, n: int = 20) -> dict[str, Any]:
    """A bounded GPC loop (ours, drives design) from step k0 with the reference shifted by SHIFT:
    each step solved cold, warm from the previous step's active set, and warm from that set
    shifted one step on (``qp.shifted_active_set``); iterations and best-of-3 times. The
    runner's loop (``scenarios.closed_loop``) closes it."""
    plant = Plant(prep.plant_model, ts=prep.scenario.timing["ts"], sensor_geometry=prep.nominal.geometry)
    probe = _WarmStartProbe(prep, k0, n)
    plant.reset(prep.trajectory.position[k0])
    log = closed_loop.close_loop(plant, probe, prep.reference, steps,
                                 closed_loop.LoopOptions(label="warm-start probe", diagnostics=False))
    if log.status != "ok":
        raise RuntimeError(log.status)
    rows = probe.rows
    sat = [row for row in rows if row["active"] > 0]
    summary = {key: float(np.mean([row[key] for row in sat])) for key in (sat[0] if sat else {}) if key != "k"}
    return {"steps": rows, "saturated_steps": len(sat), "mean_over_saturated": summary}


def gpc_window(prep: runner.Prepared, k: int, n: int) -> np.ndarray:
    """w(k+1) ... w(k+N) (N, 2), the last sample held."""
    w = np.asarray(prep.trajectory.window(k, n).position, dtype=float)[:n]
    return np.vstack([w, np.repeat(w[-1:], n - w.shape[0], axis=0)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench_qp", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=None, help="write the results to this file")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved timing rounds, the best kept (default 7)")
    ap.add_argument("--loop-steps", type=int, default=120, help="steps of the warm-start loop (default 120)")
    args = ap.parse_args(argv)
    with threadpool_limits(limits=1):
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    info = machine()
    load = info.get("load_average_at_start")
    print(f"machine: {info['cpu']}, {info['cores_logical']} logical cores; load average at start {load}")
    if load and load[0] > 0.5:
        print("WARNING: other processes share the CPU: timings are disturbed (best of interleaved rounds kept)")
    scn = config.load(SCENARIO)
    prep = runner.prepare(scn)
    k_state = min(600, prep.steps - 45)
    inc, _, plant, k = capture_state(prep, k_state, 20)
    state = (inc, plant.measure(), prep.trajectory.window(k, 40))
    report: dict[str, Any] = {"machine": info, "state_step": k, "problems": {}}
    for n in (20, 40):
        for case, shift in (("no bound active", 0.0), (f"reference + {SHIFT * 1e3:g} mm", SHIFT)):
            res = peers(saturation_problem(prep, state, n, shift), args.rounds)
            report["problems"][f"N={n}, {case}"] = res
            t = res["times_us"]
            rows = [[name, us, res["rel_diff"].get(name, "-"), us / t["DAQP, H and f given"]] for name, us in t.items()]
            print(table(f"N = N_u = {n}, {case}: stacked {res['shape']}, {res['active']} bounds active, "
                        f"{res['iterations']} iterations", ["solver", "best [us]", "rel. diff to ours", "time / DAQP"],
                        rows))
            print(f"  ours from S / unbounded solve: {t['ours (C), from S'] / t['unbounded solve (C geqrf + trtrs)']:.2f}")
    loop = warm_start_loop(prep, k, args.loop_steps)
    report["warm_start"] = loop
    m = loop["mean_over_saturated"]
    print(table(f"Warm start: bounded loop N = 20, reference + {SHIFT * 1e3:g} mm, {args.loop_steps} steps, "
                f"{loop['saturated_steps']} with bounds active (means over those)",
                ["start", "active", "iterations", "time [us]"],
                [[label, m["active"], m[f"iter_{key}"], m[f"us_{key}"]] for key, label in
                 (("cold", "cold"), ("warm", "previous step's active set"),
                  ("shifted", "previous step's set, shifted one step"))]))
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1, default=float))
        print(f"written {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
