"""The benchmark: controllers, closed loops, physics, model, recording and peer solvers.

``python -m benchmarks`` (or ``python benchmarks/run.py``) runs everything in one process with
BLAS pinned to one thread, prints a table per section, the targets as ratios measured in this
run (with a profile of where the time goes for every target missed) and writes all of it as
JSON (``--json``, default ``runs/benchmarks-<date>-<time>.json``). See benchmarks/README.md.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads BLAS (when run as a script)

import argparse
import cProfile
import io
import json
import math
import platform
import pstats
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np
import scipy
import scipy.linalg as sla
from scipy import sparse
from scipy.optimize import lsq_linear
from threadpoolctl import threadpool_info, threadpool_limits

try:  # the peers need the bench extra (pip install -e '.[bench]')
    import osqp
except ImportError:
    osqp = None

from sliding_star import controllers
from sliding_star.controllers import gpc, qp
from sliding_star.controllers.api import ReferenceWindow, window_positions
from sliding_star.controllers.gravity import gravity_compensation
from sliding_star.scenarios import closed_loop, config, metrics as metrics_mod, recording, runner
from sliding_star.scenarios.runlog import RunResult
from sliding_star.controllers import _riccati, compiled
from sliding_star.model import kinematics as kin
from sliding_star.plant.plant import Plant

SCENARIO = "paper_experiment"  # Ts = 2 ms, dt = 0.5 ms, figure-eight at up to 0.6 m/s
FORCE_BOUND = 150.0  # drive-force bounds of the bounded case [N]
TARGETS = {
    "step_over_solve": 1.5,  # incremental GPC step at N = N_u = 20 <= 1.5 x its bare Riccati solve
    "rest_over_solve": 0.5,  # everything but the criterion's solve <= 0.5 x the solve
    "osqp_over_step": 2.0,  # OSQP solve >= 2 x the GPC step
    "gpc_recording_over_plant": 0.35,  # closed loop with its recording >= 35 % as fast as the plant alone
    "gpc_loop_over_plant": 0.4,  # closed loop >= 40 % as fast as the plant alone
    "psd_loop_over_plant": 0.8,  # PSD loop >= 80 % as fast as the plant alone
}

_geqrf = sla.lapack.get_lapack_funcs("geqrf", dtype=np.float64)
#: Interleaved rounds of (GPC step, bare criterion solve) timings at one state; the calmest of each is kept.
ROUNDS_STEP = 7


def per_call(fn: Callable[[], Any], number: int, repeat: int = 7) -> dict[str, float]:
    """Median and p99 over ``repeat`` batches of ``number`` calls, in microseconds per call."""
    fn()
    batches = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        batches.append((time.perf_counter() - t0) / number * 1e6)
    return {"median_us": float(np.median(batches)), "min_us": float(np.min(batches))}


def samples(fn: Callable[[], Any], count: int, setup: Callable[[], Any] | None = None) -> np.ndarray:
    """Single-call wall times [us] of ``fn`` (``setup`` before each, untimed)."""
    out = np.empty(count)
    clock = time.perf_counter
    for i in range(count):
        if setup is not None:
            setup()
        t0 = clock()
        fn()
        out[i] = (clock() - t0) * 1e6
    return out


class quiet_stdout:
    """Silence C-level writes to stdout (OSQP prints its polishing notes even when not verbose)."""

    def __enter__(self) -> "quiet_stdout":
        sys.stdout.flush()
        self._saved = os.dup(1)
        self._null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(self._null, 1)
        return self

    def __exit__(self, *exc: object) -> None:
        sys.stdout.flush()
        os.dup2(self._saved, 1)
        os.close(self._saved)
        os.close(self._null)


def stats(us: np.ndarray) -> dict[str, float]:
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)), "count": int(us.size)}


def machine() -> dict[str, Any]:
    """CPU, cores, versions and the BLAS in use."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    osqp_version = getattr(osqp, "__version__", "?") if osqp is not None else None
    blas = [{k: info.get(k) for k in ("internal_api", "version", "num_threads", "threading_layer", "architecture")}
            for info in threadpool_info() if info.get("user_api") == "blas"]
    return {
        "cpu": cpu, "cores_logical": os.cpu_count(),
        "cores_usable": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "platform": platform.platform(), "python": platform.python_version(), "numpy": np.__version__,
        "scipy": scipy.__version__, "mujoco": mujoco.__version__, "osqp": osqp_version, "blas": blas,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "compiled_kernels": compiled.kernels is not None,
    }


def table(title: str, header: list[str], rows: list[list[Any]]) -> str:
    cells = [[str(c) if not isinstance(c, float) else f"{c:.4g}" for c in r] for r in rows]
    width = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(header)]
    line = "  ".join(h.ljust(w) for h, w in zip(header, width))
    out = [f"\n{title}", line, "-" * len(line)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, width)) for r in cells]
    return "\n".join(out)


# ------------------------------------------------------------------------------ closed loops
def controller_configs() -> list[tuple[str, str, dict]]:
    """(label, registry name, params): every controller and horizon of the benchmark."""
    out = []
    for name in ("gpc", "gpc-incremental"):
        for n in (10, 20, 40):
            out.append((f"{name} N={n} Nu={n}", name, {"n": n, "n_u": n}))
        for n_u in (5, 10):
            out.append((f"{name} N=20 Nu={n_u}", name, {"n": 20, "n_u": n_u}))
    out.append(("psd+gravity", "psd+gravity", {}))
    return out


def closed_loops(prep: runner.Prepared, tmp: Path, repeats: int) -> list[dict[str, Any]]:
    """Each configuration in the runner's loop (the fastest of ``repeats`` runs: the others were
    disturbed by something else on the machine); the recording of that run timed separately."""
    rows = []
    sim = prep.steps * prep.scenario.timing["ts"]
    for label, name, params in controller_configs():
        entry = {"name": name, "label": label, "params": params}
        run = min((runner.run_controller(prep, entry) for _ in range(repeats)), key=lambda r: r.wall_time)
        ts = prep.scenario.timing["ts"]
        result = RunResult(scenario=prep.scenario.name, seed=prep.seed, ts=ts, geometry=prep.nominal.geometry,
                           reference_t=prep.trajectory.t.copy(),
                           reference_position=prep.trajectory.position[:, :2].copy(), runs=[run])
        result.metrics = {label: metrics_mod.compute(run, ts)}
        rec = np.inf
        for i in range(repeats):
            t0 = time.perf_counter()
            recording.write_recording(result, tmp / f"{len(rows)}-{i}.rrd", include_timing=True)
            rec = min(rec, time.perf_counter() - t0)
        ctime = run.controller_time * 1e6
        rows.append({
            "label": label, "name": name, "params": params, "status": run.status, "steps": int(run.t.size),
            "controller": stats(ctime), "loop_wall_s": run.wall_time,
            "loop_per_step_us": run.wall_time / run.t.size * 1e6,
            "rtf_recording_off": sim / run.wall_time, "rtf_recording_on": sim / (run.wall_time + rec),
            "recording_per_step_us": rec / run.t.size * 1e6,
            "rms_error_mm": result.metrics[label]["rms_error_mm"],
        })
    return rows


def plant_alone(prep: runner.Prepared, steps: int, repeats: int) -> dict[str, Any]:
    """The plant stepped alone with gravity-holding forces (the floor of any closed loop)."""
    ts = prep.scenario.timing["ts"]
    plant = Plant(prep.plant_model, ts=ts, sensor_model=prep.nominal, true_model=prep.true_model)
    y0 = prep.trajectory.position[0]
    u_g = gravity_compensation(prep.nominal, y0)
    best = None
    for _ in range(repeats):  # the least disturbed of the repeats, as for the loops
        plant.reset(y0)
        us = samples(lambda: plant.step(u_g), steps)
        if best is None or np.median(us) < np.median(best):
            best = us
    us = best
    zero = None
    for _ in range(repeats):  # zero forces too (the platform falls onto a drive limit)
        plant.reset(y0)
        z_us = samples(lambda: plant.step(np.zeros(3)), steps)
        if zero is None or np.median(z_us) < np.median(zero):
            zero = z_us
    m, d = plant.model, plant.data
    phys = per_call(lambda: mujoco.mj_step(m, d), 2000)
    kin_us = per_call(lambda: mujoco.mj_kinematics(m, d), 5000)
    meas = per_call(plant.measure, 2000)
    return {"step_per_period": stats(us), "step_per_period_zero_forces": stats(zero), "substeps": plant.n_sub,
            "mj_step": phys, "mj_kinematics": kin_us,
            "measure": meas, "rtf": ts / (np.median(us) * 1e-6)}


def target_loops(prep: runner.Prepared, tmp: Path, rounds: int) -> dict[str, Any]:
    """The loops of the loop targets, interleaved: each round steps the plant alone, then closes
    the loop with psd+gravity and with gpc-incremental (N = N_u = 20; its recording written and
    timed). The fastest of the rounds is kept for each, so that a ratio compares numbers taken
    minutes apart only if the machine was as calm then."""
    ts = prep.scenario.timing["ts"]
    sim = prep.steps * ts
    best: dict[str, float] = {"plant": np.inf, "psd": np.inf, "gpc": np.inf, "recording": np.inf}
    per_round = []
    for i in range(rounds):
        plant = plant_alone(prep, prep.steps, 1)["step_per_period"]["median_us"]
        psd = runner.run_controller(prep, {"name": "psd+gravity", "label": "psd+gravity", "params": {}})
        gi = runner.run_controller(prep, {"name": "gpc-incremental", "label": "gpc-incremental",
                                          "params": {"n": 20, "n_u": 20}})
        result = RunResult(scenario=prep.scenario.name, seed=prep.seed, ts=ts, geometry=prep.nominal.geometry,
                           reference_t=prep.trajectory.t.copy(),
                           reference_position=prep.trajectory.position[:, :2].copy(), runs=[gi])
        result.metrics = {gi.label: metrics_mod.compute(gi, ts)}
        t0 = time.perf_counter()
        recording.write_recording(result, tmp / f"target-{i}.rrd", include_timing=True)
        rec = (time.perf_counter() - t0) / gi.t.size * 1e6
        row = {"plant_us": plant, "psd_us": psd.wall_time / psd.t.size * 1e6, "gpc_us": gi.wall_time / gi.t.size * 1e6,
               "recording_us": rec}
        per_round.append(row)
        best = {"plant": min(best["plant"], row["plant_us"]), "psd": min(best["psd"], row["psd_us"]),
                "gpc": min(best["gpc"], row["gpc_us"]), "recording": min(best["recording"], rec)}
    return {"rounds": per_round, "best_us": best,
            "rtf_gpc_recording": ts * 1e6 / (best["gpc"] + best["recording"]),  # printed, not a target
            "gpc_recording_over_plant": best["plant"] / (best["gpc"] + best["recording"]),
            "gpc_loop_over_plant": best["plant"] / best["gpc"], "psd_loop_over_plant": best["plant"] / best["psd"],
            "simulated_s": sim}


# ----------------------------------------------------------------------- one state, solvers
def capture_state(prep: runner.Prepared, k_stop: int, n_u: int = 20) -> tuple[Any, Any, Any, int]:
    """Run incremental GPC (N = 20) compiled, with its reference twin on the same measurements,
    to step k_stop; return both controllers, the plant and k_stop."""
    ts = prep.scenario.timing["ts"]
    plant = Plant(prep.plant_model, ts=ts, sensor_model=prep.nominal, true_model=prep.true_model)
    ctrl = controllers.make("gpc-incremental", n=20, n_u=n_u)
    ref = controllers.make("gpc-incremental", n=20, n_u=n_u, backend="reference")
    ctrl.reset(prep.nominal, ts)
    ref.reset(prep.nominal, ts)
    plant.reset(prep.trajectory.position[0])
    twin = closed_loop.LoopOptions(label="gpc-incremental", observer=lambda k, meas, window, u: ref.control(k, meas, window),
                                   log=False, diagnostics=False)
    log = closed_loop.close_loop(plant, ctrl, prep.reference, k_stop, twin)  # the runner's loop, the twin observing
    if log.status != "ok":
        raise RuntimeError(f"capturing the state at step {k_stop}: {log.status}")
    return ctrl, ref, plant, k_stop


def _restorer(ctrl) -> Callable[[], None]:
    """A function putting the controller's step memory back to what it is now."""
    state = (list(ctrl._y_hist), ctrl._action.copy())

    def restore() -> None:
        ctrl._y_hist, ctrl._action = list(state[0]), state[1].copy()

    return restore


def reference_parts(ref, meas, window) -> tuple[dict[str, Any], np.ndarray, np.ndarray, tuple]:
    """The reference step by parts at one state; its stacked system [S, r] of (19); the Riccati arguments."""
    y = np.asarray(meas.y, dtype=float)
    hist = [y, *ref._y_hist]
    v_k, v_km1 = ref._velocity(hist, 0), ref._velocity(hist, 1)
    model, cfg = ref._model, ref.config
    a, b, _ = ref._discrete_model(y, v_k)
    a_t, b_t = ref._extended(a, b)
    c = np.hstack([np.eye(2), np.zeros((2, 4))])
    f, g = gpc.prediction_matrices(a_t, b_t, c, 20)
    x = np.concatenate([y, v_k, (v_k - v_km1) / ref._ts])
    w = gpc_window(window, 20)
    args = (f, g, x, w, ref._qy, ref._qu, 20, 2, 2, cfg.n_o, cfg.n_u_eff)
    stacked, rhs = gpc._stacked_system(*args)
    parts = {
        "model (dynamics, J, F_g)": per_call(
            lambda: (model.dynamics(y, v_k), model.drive_jacobian(y), model.gravity_force(y)), 300),
        "linearization (7)-(9) + ZOH (10) by expm": per_call(lambda: ref._discrete_model(y, v_k), 200),
        "prediction matrices (11)-(12), (14)": per_call(lambda: gpc.prediction_matrices(a_t, b_t, c, 20), 300),
        "stacked system (19)": per_call(lambda: gpc._stacked_system(*args), 1000),
        "QR solve of the stacked system": per_call(lambda: gpc._solve_full_rank(stacked, rhs), 1000),
    }
    ric_args = (a_t, b_t, c, x, w.reshape(20, 2), 1.0, cfg.qu, cfg.n_o, cfg.n_u_eff)
    return parts, stacked, rhs, ric_args


def gpc_components(ctrl, ref, meas, window, k: int) -> dict[str, Any]:
    """The incremental GPC step at one state, compiled and reference (by parts); its stacked system."""
    restore, restore_ref = _restorer(ctrl), _restorer(ref)
    ref_step = stats(samples(lambda: ref.control(k, meas, window), 300, restore_ref))
    restore_ref()
    parts, stacked, rhs, ric_args = reference_parts(ref, meas, window)
    aug = np.asfortranarray(np.column_stack([stacked, rhs]))
    qr_scipy = stats(samples(lambda: _geqrf(aug), 3000))
    # The step and the bare solve of its criterion (ric_solve on the same model (14), state and window,
    # timed in C around the call alone), interleaved in rounds, the calmest of each kept (no kernel: the QR).
    kernel = ctrl._kernel
    qr_how = "Riccati ric_solve timed in C" if kernel is not None else "scipy.linalg.lapack.dgeqrf (kernels not built)"
    step = qr = None
    for _ in range(ROUNDS_STEP):
        s_r = stats(samples(lambda: ctrl.control(k, meas, window), 1000, restore))
        q_r = (stats(_riccati.time_solve(*ric_args, first_only=True, repeats=1000) * 1e6) if kernel is not None
               else stats(samples(lambda: _geqrf(aug), 1000)))
        step = s_r if step is None or s_r["median_us"] < step["median_us"] else step
        qr = q_r if qr is None or q_r["median_us"] < qr["median_us"] else qr
    restore()
    v_ours = gpc._solve_full_rank(stacked, rhs)
    v_lstsq = np.linalg.lstsq(stacked, rhs, rcond=None)[0]
    return {"step": step, "reference_step": ref_step, "qr": qr, "qr_how": qr_how,
            "qr_scipy_wrapper": qr_scipy, "parts": parts, "stacked_shape": list(stacked.shape),
            "stacked": stacked, "rhs": rhs, "solution": v_ours,
            "check_vs_lstsq": float(np.abs(v_ours - v_lstsq).max() / np.abs(v_lstsq).max())}


def gpc_window(window: ReferenceWindow, n: int) -> np.ndarray:
    """w(k+1) ... w(k+N) flat (2N,)."""
    return window_positions(window, n).reshape(-1)


def osqp_solve(p_dense: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[Any, np.ndarray]:
    """An OSQP solver set up for min 1/2 v'Pv + q'v, lower <= v <= upper (objective scaled).

    Raises ImportError without the ``bench`` extra (the peers are then skipped)."""
    if osqp is None:
        raise ImportError("osqp is not installed")

    scale = 1.0 / np.abs(p_dense).max()  # the same minimiser; OSQP's tolerances are absolute
    solver = osqp.OSQP()
    p_upper = sparse.triu(sparse.csc_matrix(p_dense * scale), format="csc")
    solver.setup(P=p_upper, q=q * scale,
                 A=sparse.identity(q.size, format="csc"), l=lower, u=upper, eps_abs=1e-12, eps_rel=1e-12,
                 eps_prim_inf=1e-14, eps_dual_inf=1e-14, max_iter=200000, polishing=True, warm_starting=False,
                 verbose=False)
    res = solver.solve()
    solver.p_data, solver.q_scaled = p_upper.data.copy(), q * scale  # for update(): the data of one step
    return solver, res.x


def peers(comp: dict[str, Any], step_us: float, bounded: dict[str, Any]) -> dict[str, Any]:
    """OSQP on the same condensed QP (unbounded); lsq_linear, OSQP and ours on the bounded one."""
    s, r = comp["stacked"], comp["rhs"]
    p = s.T @ s
    q = -s.T @ r
    inf = np.full(q.size, np.inf)
    out: dict[str, Any] = {}
    try:
        solver, x = osqp_solve(p, q, -inf, inf)
        t = stats(samples(solver.solve, 300))
        err = float(np.abs(x - comp["solution"]).max() / np.abs(comp["solution"]).max())
        # In the loop the QP changes every step (new linearization): OSQP then has to take the new
        # P and q (and refactor its KKT matrix) before it solves; the ratio target counts the solve only.
        t_upd = stats(samples(lambda: (solver.update(Px=solver.p_data, q=solver.q_scaled), solver.solve()), 300))
        out["osqp_unbounded"] = {"solve": t, "update_and_solve": t_upd, "rel_diff": err, "agrees_1e-6": err <= 1e-6,
                                 "ratio_osqp_over_gpc_step": t["median_us"] / step_us,
                                 "ratio_osqp_update_solve_over_gpc_step": t_upd["median_us"] / step_us,
                                 "ratio_osqp_over_qr_solve": t["median_us"] / comp["parts"]["QR solve of the stacked system"]["median_us"]}
    except ImportError:
        out["osqp_unbounded"] = {"skipped": "osqp not installed (pip install -e '.[bench]')"}
    # Bounded: drive forces designed directly, total force u_g + ũ within +-FORCE_BOUND.
    for case, prob in bounded.items():
        a, b, lo, hi = prob["stacked"], prob["rhs"], prob["lower"], prob["upper"]
        ours_x = qp.bounded_least_squares(a, b, lo, hi)
        ours = stats(samples(lambda: qp.bounded_least_squares(a, b, lo, hi), 200))
        whole = stats(samples(lambda: gpc.solve_criterion_bounded(*prob["criterion_args"]), 200))
        row = {"ours_bvls": ours, "ours_solve_criterion_bounded": whole, "active_bounds": prob["active"](ours_x)}
        for method in ("bvls", "trf"):
            ref = lsq_linear(a, b, bounds=(lo, hi), method=method, tol=1e-14, lsmr_tol=None, max_iter=10000)
            t = stats(samples(lambda: lsq_linear(a, b, bounds=(lo, hi), method=method, tol=1e-14, lsmr_tol=None,
                                                 max_iter=10000), 100))
            err = float(np.abs(ours_x - ref.x).max() / max(np.abs(ref.x).max(), 1.0))
            row[f"lsq_linear_{method}"] = {"solve": t, "rel_diff": err, "agrees_1e-6": err <= 1e-6,
                                           "ratio_over_ours": t["median_us"] / ours["median_us"]}
        try:
            solver, x = osqp_solve(a.T @ a, -a.T @ b, lo, hi)
            t = stats(samples(solver.solve, 200))
            err = float(np.abs(ours_x - x).max() / max(np.abs(x).max(), 1.0))
            row["osqp"] = {"solve": t, "rel_diff": err, "agrees_1e-6": err <= 1e-6,
                           "ratio_over_ours": t["median_us"] / ours["median_us"]}
        except ImportError:
            row["osqp"] = {"skipped": "osqp not installed"}
        out[f"bounded_{case}"] = row
    return out


def bounded_problems(ctrl_state, prep: runner.Prepared) -> dict[str, Any]:
    """The full-action GPC with design='drives' (N = N_u = 20) at the captured state."""
    inc, meas, window = ctrl_state
    y = np.asarray(meas.y, dtype=float)
    model = prep.nominal
    g = controllers.make("gpc", n=20, n_u=20, design="drives")
    g.reset(model, inc._ts)
    yd = inc._velocity([y, *inc._y_hist], 0)
    a, b, (jac, f_g) = g._discrete_model(y, yd)
    f, gm = gpc.prediction_matrices(a, b, np.hstack([np.eye(2), np.zeros((2, 2))]), 20)
    x = np.concatenate([y, yd])
    u_g = gravity_compensation(model, y)
    lo, hi = -FORCE_BOUND - u_g, FORCE_BOUND - u_g
    out = {}
    for case, shift in (("tracking", 0.0), ("step_5mm", 0.005)):
        w = gpc_window(window, 20).reshape(20, 2) + np.array([0.0, shift])
        stacked, rhs = gpc._stacked_system(f, gm, x, w.reshape(-1), g._qy, g._qu, 20, 2, 3, 0, 20)
        lo_v, hi_v = np.tile(lo, 20), np.tile(hi, 20)
        out[case] = {
            "stacked": stacked, "rhs": rhs, "lower": lo_v, "upper": hi_v,
            "criterion_args": (f, gm, x, w, 1.0, g.config.qu, 0, 20, lo, hi),
            "active": lambda v, lo_v=lo_v, hi_v=hi_v: int(np.sum((v <= lo_v + 1e-9) | (v >= hi_v - 1e-9))),
        }
    return out


def round_trips(prep: runner.Prepared) -> dict[str, Any]:
    """MuJoCo round trips against closed form: loop violation, forward kinematics, the model."""
    ts = prep.scenario.timing["ts"]
    plant = Plant(prep.plant_model, ts=ts, sensor_model=prep.nominal, true_model=prep.true_model)
    plant.reset((0.03, -0.02))
    m, d = plant.model, plant.data
    geom = plant.geometry
    legs = [(geom.p0[i].tolist(), geom.e[i].tolist(), float(geom.length[i]), float(geom.phi_offset[i]),
             int(geom.qadr_drive[i]), int(geom.qadr_arm[i])) for i in range(3)]
    px_i, pz_i = (int(i) for i in geom.qadr_platform)
    offx, offz = geom.platform_offset.tolist()

    def closed_form_violation() -> float:  # tips from qpos: p0 + q e + L u(phi)
        qpos = d.qpos.tolist()
        x, z = qpos[px_i] + offx, qpos[pz_i] + offz
        worst = 0.0
        for p0, e, length, off, iq, ia in legs:
            phi = qpos[ia] + off
            dx = p0[0] + qpos[iq] * e[0] + length * math.cos(phi) - x
            dz = p0[1] + qpos[iq] * e[1] + length * math.sin(phi) - z
            worst = max(worst, dx * dx + dz * dz)
        return math.sqrt(worst)

    mujoco.mj_kinematics(m, d)
    check = abs(closed_form_violation() - plant.loop_violation())
    q = d.qpos[geom.qadr_drive].copy()
    fk = kin.ForwardKinematics(prep.nominal.geometry)
    nominal_model = mujoco.MjModel.from_xml_path(str(runner._mjcf_path(prep.scenario)))
    nd = mujoco.MjData(nominal_model)
    s = prep.nominal.joint_coordinates(np.array([0.03, -0.02]))
    mfull = np.zeros((nominal_model.nv, nominal_model.nv))

    def mujoco_model():  # M and bias forces of the cut tree through MuJoCo (before any reduction)
        nd.qpos[:] = s
        mujoco.mj_forward(nominal_model, nd)
        mujoco.mj_fullM(nominal_model, nd, mfull)
        return nd.qfrc_bias

    y = np.array([0.03, -0.02])
    return {
        "loop_violation": {
            "mj_kinematics + one float read of the sites (used)": per_call(
                lambda: (mujoco.mj_kinematics(m, d), plant.loop_violation()), 5000),
            "closed form from qpos": per_call(closed_form_violation, 5000),
            "closed_form_minus_mujoco_m": check,
        },
        "forward_kinematics": {
            "numpy Gauss-Newton (reference)": per_call(lambda: kin.forward_kinematics(prep.nominal.geometry, q), 2000),
            "the same compiled (used; the reference if not built)": per_call(lambda: fk(q), 5000),
        },
        "model": {
            "reference: reduced_mass, dynamics, gravity_force, drive_jacobian": per_call(
                lambda: (prep.nominal.reduced_mass(y), prep.nominal.dynamics(y, np.ones(2)),
                         prep.nominal.gravity_force(y), prep.nominal.drive_jacobian(y)), 1000),
            **({"one-pass closed form compiled, all terms as tuples (inside the GPC kernel)": per_call(
                lambda: prep.nominal.kernel.evaluate(0.03, -0.02), 5000)} if prep.nominal.kernel is not None else {}),
            "MuJoCo round trip mj_forward + mj_fullM (M, bias; no reduction)": per_call(mujoco_model, 2000),
        },
    }


def profile_loop(prep: runner.Prepared, name: str, params: dict, top: int = 14) -> str:
    """cProfile of one closed loop (the runner's), top functions by own time."""
    entry = {"name": name, "label": name, "params": params}
    pr = cProfile.Profile()
    pr.enable()
    runner.run_controller(prep, entry)
    pr.disable()
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(top)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    start = next((i for i, ln in enumerate(lines) if "ncalls" in ln), 0)
    return "\n".join(lines[start:])


# ------------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None, more: Callable[[runner.Prepared, dict], None] | None = None) -> int:
    """Run the sections (and ``more(prep, report)`` after them, into the same report)."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=None, help="output file (default runs/benchmarks-<date>-<time>.json)")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds per closed loop (default: the whole scenario, 4.01 s)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per closed loop, the fastest kept (default 3)")
    ap.add_argument("--rounds", type=int, default=7,
                    help="interleaved rounds of the loop targets (plant alone, PSD, GPC), the fastest kept (default 7)")
    args = ap.parse_args(argv)
    with threadpool_limits(limits=1):
        return _main(args, more)


def print_header(info: dict[str, Any]) -> None:
    """The machine, the versions and a warning if the machine is loaded."""
    print(f"machine: {info['cpu']}, {info['cores_logical']} logical cores ({info['cores_usable']} usable); {info['platform']}")
    print(f"python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, mujoco {info['mujoco']}, osqp {info['osqp']}")
    print("compiled kernels: " + ("sliding_star.controllers._kernels" if compiled.kernels is not None else f"NOT BUILT: {compiled.missing}"))
    load = info["load_average_at_start"]
    if load and load[0] > 0.5:
        print(f"WARNING: load average {load[0]:.2f} at start: other processes share the CPU, timings are disturbed")
    print("BLAS: " + "; ".join(f"{b['internal_api']} {b['version']} ({b['num_threads']} thread(s), {b['architecture']})" for b in info["blas"]))


def loop_section(prep: runner.Prepared, args: argparse.Namespace, report: dict[str, Any]) -> dict[str, Any]:
    """Closed loops, loop targets and the plant alone: measured, printed, stored in ``report``."""
    with tempfile.TemporaryDirectory() as tmp:
        loops = closed_loops(prep, Path(tmp), max(1, args.repeats))
    alone = plant_alone(prep, prep.steps, max(1, args.repeats))
    with tempfile.TemporaryDirectory() as tmp:
        tl = target_loops(prep, Path(tmp), max(1, args.rounds))
    report.update(closed_loops=loops, plant_alone=alone, target_loops=tl)
    plant_us = alone["step_per_period"]["median_us"]
    b = tl["best_us"]
    print(table("Closed loops (runner loop; controller time from the loop's own clock)",
                ["controller", "ctrl med [us]", "ctrl p99 [us]", "loop/step [us]", "RTF rec off", "RTF rec on",
                 "rec/step [us]", "loop/plant", "RMS [mm]"],
                [[r["label"], r["controller"]["median_us"], r["controller"]["p99_us"], r["loop_per_step_us"],
                  r["rtf_recording_off"], r["rtf_recording_on"], r["recording_per_step_us"],
                  plant_us / r["loop_per_step_us"], r["rms_error_mm"]] for r in loops]))
    print(table(f"Loop targets: {len(tl['rounds'])} interleaved rounds, the fastest of each kept "
                "(per step, us)", ["round", "plant alone", "psd+gravity loop", "gpc-incremental N=20 loop", "its recording"],
                [[str(i + 1), r["plant_us"], r["psd_us"], r["gpc_us"], r["recording_us"]] for i, r in enumerate(tl["rounds"])]
                + [["fastest", b["plant"], b["psd"], b["gpc"], b["recording"]]]))
    print(table("Plant alone (gravity-holding forces)", ["what", "median [us]", "note"], [
        ["Plant.step (one Ts)", plant_us, f"{alone['substeps']} substeps; RTF {alone['rtf']:.1f}"],
        ["Plant.step, zero forces", alone["step_per_period_zero_forces"]["median_us"],
         "the platform falls onto a drive limit; the targets use the gravity-holding row"],
        ["mj_step", alone["mj_step"]["median_us"], "one physics step (RK4)"],
        ["mj_kinematics", alone["mj_kinematics"]["median_us"], "per physics step, for the loop closure"],
        ["Plant.measure", alone["measure"]["median_us"], "encoders + forward kinematics"],
    ]))
    return tl


def step_section(prep: runner.Prepared, report: dict[str, Any]) -> tuple[Any, Any, Any, dict[str, Any], int]:
    """The GPC step at one state by control horizon: measured, printed, stored in ``report``."""
    k_state = min(600, prep.steps - 25)
    by_nu = {}
    for n_u in (20, 10, 5):
        ctrl_nu, ref_nu, plant_nu, k = capture_state(prep, k_state, n_u)
        meas, window = plant_nu.measure(), prep.trajectory.window(k, 20)
        by_nu[n_u] = (ctrl_nu, meas, window, gpc_components(ctrl_nu, ref_nu, meas, window, k))
    inc, meas, window, comp = by_nu[20]
    report["gpc_incremental_N20"] = {kk: v for kk, v in comp.items() if kk not in ("stacked", "rhs", "solution")}
    print(table(f"Incremental GPC step at N = N_u = 20, one state (step {k}); stacked system {comp['stacked_shape']}",
                ["part", "median [us]"],
                [[f"whole control() step, backend {inc.backend!r}", comp["step"]["median_us"]],
                 ["whole step, backend 'reference'", comp["reference_step"]["median_us"]],
                 [f"bare criterion solve: {comp['qr_how']}", comp["qr"]["median_us"]],
                 ["bare QR through scipy.linalg.lapack.dgeqrf", comp["qr_scipy_wrapper"]["median_us"]]]
                + [[f"reference: {name}", v["median_us"]] for name, v in comp["parts"].items()]))
    print(f"  reference QR solve vs numpy lstsq on the same stacked system: {comp['check_vs_lstsq']:.1e} relative")
    rows = []
    report["gpc_incremental_by_nu"] = {}
    for n_u, (_, _, _, c) in by_nu.items():
        r = {"step_us": c["step"]["median_us"], "step_p99_us": c["step"]["p99_us"], "qr_us": c["qr"]["median_us"],
             "step_over_solve": c["step"]["median_us"] / c["qr"]["median_us"], "stacked_shape": c["stacked_shape"]}
        report["gpc_incremental_by_nu"][n_u] = r
        rows.append([f"N = 20, N_u = {n_u}", str(c["stacked_shape"]), r["step_us"], r["step_p99_us"], r["qr_us"],
                     r["step_over_solve"]])
    print(table("Incremental GPC step against the bare Riccati solve of its own criterion, by control horizon",
                ["horizons", "stacked (19)", "step med [us]", "step p99 [us]", "bare solve [us]", "step / solve"], rows))
    return inc, meas, window, comp, k


def peer_section(prep: runner.Prepared, state: tuple, comp: dict[str, Any], report: dict[str, Any]) -> dict[str, Any]:
    """OSQP and lsq_linear on the identical problems: measured, printed, stored in ``report``."""
    bounded = bounded_problems(state, prep)
    with quiet_stdout():
        peer = peers(comp, comp["step"]["median_us"], bounded)
    report["peers"] = peer
    rows = []
    o = peer["osqp_unbounded"]
    if "solve" in o:
        rows.append(["unbounded", "OSQP solve (polished)", o["solve"]["median_us"], o["rel_diff"], o["ratio_osqp_over_gpc_step"]])
        rows.append(["unbounded", "OSQP update(P, q) + solve, as in a loop", o["update_and_solve"]["median_us"], o["rel_diff"],
                     o["ratio_osqp_update_solve_over_gpc_step"]])
    for case in ("tracking", "step_5mm"):
        b = peer[f"bounded_{case}"]
        rows.append([f"bounded {case} ({b['active_bounds']} active)", "ours (dual active set on the QR)", b["ours_bvls"]["median_us"], 0.0, 1.0])
        rows.append([f"bounded {case}", "ours: solve_criterion_bounded (F, G in)", b["ours_solve_criterion_bounded"]["median_us"], 0.0,
                     b["ours_solve_criterion_bounded"]["median_us"] / b["ours_bvls"]["median_us"]])
        for key in ("lsq_linear_bvls", "lsq_linear_trf", "osqp"):
            if "solve" in b[key]:
                rows.append([f"bounded {case}", key, b[key]["solve"]["median_us"], b[key]["rel_diff"], b[key]["ratio_over_ours"]])
    print(table("Peers on the identical problem (same state, same stacked system)",
                ["problem", "solver", "median [us]", "rel. diff to ours", "time ratio (peer / ours)"], rows))
    trips = round_trips(prep)
    report["round_trips"] = trips
    print(table("MuJoCo round trips vs closed form", ["quantity", "route", "median [us]"],
                [[q, route, v["median_us"]] for q, d in trips.items() for route, v in d.items() if isinstance(v, dict)]))
    return peer


def target_section(comp: dict[str, Any], peer: dict[str, Any], tl: dict[str, Any], report: dict[str, Any]) -> dict:
    """The targets as ratios of this run's numbers: printed, stored in ``report``."""
    qr_us = comp["qr"]["median_us"]
    step_us = comp["step"]["median_us"]
    ratios = {
        "step_over_solve": (step_us / qr_us, "<="),
        "rest_over_solve": ((step_us - qr_us) / qr_us, "<="),
        "osqp_over_step": (peer["osqp_unbounded"].get("ratio_osqp_over_gpc_step", float("nan")), ">="),
        "gpc_recording_over_plant": (tl["gpc_recording_over_plant"], ">="),
        "gpc_loop_over_plant": (tl["gpc_loop_over_plant"], ">="),
        "psd_loop_over_plant": (tl["psd_loop_over_plant"], ">="),
    }
    targets = {}
    rows = []
    for name, (value, op) in ratios.items():
        goal = TARGETS[name]
        met = bool(value <= goal) if op == "<=" else bool(value >= goal)
        targets[name] = {"value": value, "target": f"{op} {goal}", "met": met}
        rows.append([name, value, f"{op} {goal}", "met" if met else "MISSED"])
    report["targets"] = targets
    print(table("Targets (ratios measured in this run)", ["target", "measured", "goal", ""], rows))
    return targets


def profile_section(prep: runner.Prepared, targets: dict, step: tuple, report: dict[str, Any]) -> None:
    """For every target missed, where the time goes (the step by parts, cProfiles)."""
    inc, meas, window, comp, k = step
    profiles = {}
    if not (targets["step_over_solve"]["met"] and targets["rest_over_solve"]["met"]):
        lines = [f"  {name:58s} {v['median_us']:8.2f} us" for name, v in comp["parts"].items()]
        profiles["gpc_step"] = "\n".join(lines)
        print(f"\nProfile, incremental GPC step, backend {inc.backend!r}: bare solve {comp['qr']['median_us']:.1f} us, "
              f"step {comp['step']['median_us']:.1f} us; the reference step by parts:\n" + profiles["gpc_step"])
        buf = io.StringIO()
        restore = _restorer(inc)
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(2000):
            restore()
            inc.control(k, meas, window)
        pr.disable()
        pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
        txt = "\n".join(ln for ln in buf.getvalue().splitlines()[4:] if ln.strip())
        profiles["gpc_step_cprofile"] = txt
        print(txt)
    for key, name, params in (("gpc_loop_over_plant", "gpc-incremental", {"n": 20}), ("gpc_recording_over_plant",
                              "gpc-incremental", {"n": 20}), ("psd_loop_over_plant", "psd+gravity", {})):
        if not targets[key]["met"] and f"loop_{name}" not in profiles:
            profiles[f"loop_{name}"] = profile_loop(prep, name, params)
            print(f"\nProfile, closed loop {name} (runner loop, own time):\n" + profiles[f"loop_{name}"])
    report["profiles"] = profiles


def _main(args: argparse.Namespace, more: Callable[[runner.Prepared, dict], None] | None) -> int:
    info = machine()
    print_header(info)
    scn = config.load(SCENARIO)
    prep = runner.prepare(scn, duration=args.duration)
    ts = scn.timing["ts"]
    print(f"scenario {SCENARIO}: {prep.steps} steps of Ts = {ts * 1e3:g} ms, physics dt = {scn.timing['dt'] * 1e3:g} ms")
    report: dict[str, Any] = {"machine": info, "scenario": SCENARIO, "steps": prep.steps, "ts": ts, "dt": scn.timing["dt"]}
    tl = loop_section(prep, args, report)
    step = step_section(prep, report)
    inc, meas, window, comp, _ = step
    peer = peer_section(prep, (inc, meas, window), comp, report)
    targets = target_section(comp, peer, tl, report)
    profile_section(prep, targets, step, report)
    if more is not None:
        more(prep, report)
    out = args.json
    if out is None:
        out = Path("runs") / f"benchmarks-{time.strftime('%Y%m%d-%H%M%S')}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)) + "\n")
    print(f"\nwritten: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
