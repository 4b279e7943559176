"""Criterion (17)-(19) on the incremental robot model: square-root Riccati recursion vs stacked QR.

    python benchmarks/bench_riccati.py [--rounds R] [--repeats K] [--nu 2|3] [--json PATH]

The problem is the incremental GPC's (``controllers.gpc_incremental``): model (14) (nx = 6,
ny = 2, nu = 2: the resultant force designed, or with ``--nu 3`` the three drive forces,
``design="drives"``; qy = 1 and the registered controller's default qu on the increments)
linearized and sampled (Ts = 2 ms) at one moving state of the robot, for N = N_u = 10, 20, 40,
80, 160 (N_o = 0). Per horizon, timed in C around the call alone (``sliding_star.controllers._riccati``):

* ``riccati``: ``ric_solve`` for the first move, stages by the header's own Householder loop;
* ``riccati-lapack``: the same with LAPACK dgeqrf for the stages (why the loop is the default);
* ``stacked-qr``: the bare LAPACK dgeqrf of the stacked system ``[S | r]`` of (19),
  (N ny + N_u nu) x (N_u nu + 1), the factorisation of the GPC's stacked criterion.

and through Python: ``_riccati.solve`` (argument checks included) against
``gpc.solve_criterion`` from the prediction matrices F, G (the stacked system built, one QR,
one triangular solve). BLAS is pinned
to one thread, the kinds and horizons alternate in ``--rounds`` interleaved rounds of
``--repeats`` calls each, and the fastest round's median counts. It prints the fitted exponent
p of time ~ N^p (least squares on log-log) of each, and the targets: the Riccati solve at
N = 160 at most ~8 x its N = 20 time (linear cost: 8 by construction; the check allows 5 % of
timing noise, 8.4), and at N = 20 not slower than the bare stacked QR. Every
first move is checked against the stacked QR's (relative difference printed).
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/bench_riccati.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star import controllers  # noqa: E402
from sliding_star.controllers import gpc  # noqa: E402
from sliding_star.controllers.linearization import difference_linearization  # noqa: E402
from sliding_star.controllers import _riccati  # noqa: E402
from sliding_star.model.closed_form import RobotModel  # noqa: E402

HORIZONS = (10, 20, 40, 80, 160)
TS = 2e-3  # sampling period [s], the paper's experiment
C_KINDS = ("riccati", "riccati-lapack", "stacked-qr")
PY_KINDS = ("riccati (Python call)", "gpc.solve_criterion")
QU = controllers.make("gpc-incremental").config.qu  # the incremental GPC's default qu [1/N]


def robot_incremental_model(nu: int = 2, ts: float = TS) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Model (14) (Ã, B̃, C̃) and its state X̃ at a moving state of the robot.

    y = (0.03, -0.02) m, y' = (0.1, -0.05) m/s: linearization (7)-(9), ZOH (10), then (14);
    inputs: the resultant F (nu = 2) or the drive forces beyond gravity compensation (nu = 3).
    """
    model = RobotModel.from_mjcf()
    y, yd = np.array([0.03, -0.02]), np.array([0.1, -0.05])
    f_x, g_y = model.dynamics(y, yd)  # eq. (5)
    lin = difference_linearization(lambda p, v: model.dynamics(p, v)[0], y, yd, f_x=f_x)  # (7)-(9)
    b_c = np.zeros((4, nu))
    b_c[2:] = g_y if nu == 2 else g_y @ model.drive_jacobian(y).T  # F, or drive forces: F = J^T u, (4)-(5)
    a, b = gpc.zoh_discretize(lin.a_c, b_c, ts)  # eq. (10)
    a_t = np.zeros((6, 6))  # eq. (14)
    a_t[:2, :2] = np.eye(2)
    a_t[:2, 2:] = a[:2] * ts
    a_t[2:, 2:] = a
    b_t = np.vstack([b[:2], b / ts])
    c_t = np.hstack([np.eye(2), np.zeros((2, 4))])
    x_t = np.concatenate([y, yd, [0.4, -0.2]])  # [y, ~y', ~y''] (15)
    return a_t, b_t, c_t, x_t


class Problem:
    """One horizon: the Riccati arguments, the prediction matrices and the stacked system."""

    def __init__(self, model: tuple, n: int) -> None:
        a, b, c, x = model
        self.n, nu = n, b.shape[1]
        self.w = x[:2] + np.outer(np.arange(1, n + 1) * TS, [0.1, -0.05])  # the reference ahead [m]
        self.args = (a, b, c, x, self.w, 1.0, QU, 0, n)
        self.f, self.g = gpc.prediction_matrices(a, b, c, n)  # (11)-(12)
        # [Qy G, Qy (w - F x); Qu, 0] of (19) with qy = 1, N_o = 0, N_u = N.
        stacked = np.vstack([self.g, QU * np.eye(n * nu)])
        rhs = np.concatenate([self.w.reshape(-1) - self.f @ x, np.zeros(n * nu)])
        self.aug = np.asfortranarray(np.column_stack([stacked, rhs]))
        self.nu = nu

    def c_times(self, kind: str, repeats: int) -> np.ndarray:
        if kind == "stacked-qr":
            return _riccati.time_geqrf(self.aug, repeats)
        qr = "lapack" if kind == "riccati-lapack" else "householder"
        return _riccati.time_solve(*self.args, first_only=True, qr=qr, repeats=repeats)

    def py_times(self, kind: str, repeats: int) -> np.ndarray:
        out = np.empty(repeats)
        for i in range(repeats):
            t0 = time.perf_counter()
            if kind == PY_KINDS[0]:
                _riccati.solve(*self.args, first_only=True)
            else:
                gpc.solve_criterion(self.f, self.g, self.args[3], self.w, 1.0, QU, 0, self.n)
            out[i] = time.perf_counter() - t0
        return out

    def check(self) -> float:
        """Relative difference of the first moves (Riccati in C vs the stacked QR of (19))."""
        u = _riccati.solve(*self.args, first_only=True)
        v = gpc.solve_criterion(self.f, self.g, self.args[3], self.w, 1.0, QU, 0, self.n)[: self.nu]
        return float(np.linalg.norm(u - v) / np.linalg.norm(v))


def exponent(ns, ts) -> float:
    """p of t ~ N^p, least squares on log t = p log N + c."""
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def measure(problems: dict, rounds: int, repeats: int) -> dict:
    """Fastest round's median per (kind, N) [s], kinds and horizons interleaved in every round."""
    best: dict[tuple[str, int], float] = {}
    for _ in range(rounds):
        for n, p in problems.items():
            for kind in C_KINDS + PY_KINDS:
                t = p.c_times(kind, repeats) if kind in C_KINDS else p.py_times(kind, repeats)
                med = float(np.median(t))
                best[(kind, n)] = min(best.get((kind, n), np.inf), med)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7)")
    parser.add_argument("--repeats", type=int, default=200, help="calls per kind and round (default 200)")
    parser.add_argument("--nu", type=int, choices=(2, 3), default=2, help="inputs: 2 resultant, 3 drives")
    parser.add_argument("--json", type=Path, help="also write the numbers as JSON")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average {load:.2f}"
          + ("  (loaded: timings disturbed)" if load > 0.5 else ""))
    model = robot_incremental_model(args.nu)
    problems = {n: Problem(model, n) for n in HORIZONS}
    with threadpool_limits(1):
        for p in problems.values():  # warm up (code, caches) before timing
            for kind in C_KINDS + PY_KINDS:
                p.c_times(kind, 5) if kind in C_KINDS else p.py_times(kind, 5)
        best = measure(problems, max(1, args.rounds), max(1, args.repeats))
    kinds = C_KINDS + PY_KINDS
    header = ["N = N_u", "stacked"] + [f"{k} [us]" for k in kinds] + ["stacked-qr / riccati", "|du| / |u|"]
    rows = []
    for n, p in problems.items():
        t = {k: best[(k, n)] * 1e6 for k in kinds}
        rows.append([str(n), f"{p.aug.shape[0]} x {p.aug.shape[1]}"] + [f"{t[k]:.2f}" for k in kinds]
                    + [f"{t['stacked-qr'] / t['riccati']:.2f}", f"{p.check():.1e}"])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print(f"Criterion (17)-(19), incremental model (14) nx = 6, ny = 2, nu = {args.nu}; fastest round's median per call")
    print("  ".join(h.rjust(wd) for h, wd in zip(header, widths)))
    for r in rows:
        print("  ".join(c.rjust(wd) for c, wd in zip(r, widths)))
    ns = np.array(HORIZONS, dtype=float)
    fits = {k: exponent(ns, [best[(k, n)] for n in HORIZONS]) for k in kinds}
    print("fitted exponent p (time ~ N^p): " + ", ".join(f"{k} {v:.2f}" for k, v in fits.items()))
    growth = best[("riccati", 160)] / best[("riccati", 20)]
    vs_qr = best[("riccati", 20)] / best[("stacked-qr", 20)]
    targets = {  # a cost linear in N is 8x by construction: "at most ~8x" allows 5 % of timing noise
        "riccati N=160 / N=20 <= ~8 (8.4)": (growth, growth <= 8.0 * 1.05),
        "riccati / bare stacked QR at N=20 <= 1": (vs_qr, vs_qr <= 1.0),
    }
    for name, (value, met) in targets.items():
        print(f"target {name}: {value:.2f} {'met' if met else 'MISSED'}")
    if args.json:
        args.json.write_text(json.dumps({
            "load_average": load, "horizons": HORIZONS, "nu": args.nu,
            "median_us": {k: [best[(k, n)] * 1e6 for n in HORIZONS] for k in kinds},
            "exponents": fits, "targets": {k: {"value": v, "met": m} for k, (v, m) in targets.items()},
            "first_move_rel_diff": {n: p.check() for n, p in problems.items()},
        }, indent=2))
    return 0 if all(m for _, m in targets.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
