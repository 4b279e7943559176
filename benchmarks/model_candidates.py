"""Candidates for computing the model of any closed-loop MJCF, side by side, per robot.

    python -m benchmarks.model_candidates [--rounds R] [--repeats K] [--json PATH]

The model of a generic robot per controller step: the loops closed at the measured y (R from
the null space of Phi_s (2)), R^T M R and the terms (3)-(5), F_g (4), R^T T for (6), the
velocity terms at the k + 1 velocities of the difference linearization, and the sensor's
platform position from the drives (the loops closed with the drives held). Timed per robot
(``sliding_star.robots.registry``), y moving 0.1 mm per call as under a controller:

- ``compiled``: ``sliding_star.model._mjcf_kernels`` (MuJoCo's C functions called from C, the
  whole evaluation in one call), through ``GenericModel`` (what the controllers call);
- ``reference``: ``GenericModel``'s Python path (MuJoCo's Python bindings, numpy, LAPACK);
- ``lean numpy``: the same sequence restructured in numpy with the fewest calls (no warm-start
  list, no error handling beyond NaN: a floor for any Python path, ``LeanModel``);
- ``casadi call``: the call of a CasADi function from Python, on Sliding Star's closed form
  (``sliding_star.model.casadi_model``: no loop closure at all), against the compiled closed form
  of the same robot: the cost of the route before any generic kinematics is written;
- where the time of a generic robot's closed-loop step goes with the model in (``step_parts``);
- ``pinocchio``: if ``pinocchio`` (``pip install pin``) is importable, what its MJCF parser makes
  of each robot and its Python calls' cost (benchmarks/README.md has the results).

Each call is timed as the fastest of ``--rounds`` interleaved rounds of ``--repeats`` calls in
CPU time of this process (``time.process_time``: the development machine is shared, and
other processes' bursts would otherwise dominate), BLAS pinned to one thread.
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

if __package__ in (None, ""):  # python benchmarks/model_candidates.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.linalg import lapack  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star import mjcf  # noqa: E402
from sliding_star.builders import generators as robots  # noqa: E402
from sliding_star.model.closed_form import RobotModel  # noqa: E402
from sliding_star.model.mjcf_model import GenericModel  # noqa: E402
from sliding_star.model.terms import cross3, small_inverse  # noqa: E402
from sliding_star.controllers import generic_step  # noqa: E402
from sliding_star.plant.plant import Plant  # noqa: E402
from sliding_star.robots import registry as family  # noqa: E402
from sliding_star.scenarios import config, runner  # noqa: E402

try:
    from sliding_star.model.casadi_model import CasadiModel
except ImportError:  # the casadi extra is not installed
    CasadiModel = None
try:
    import pinocchio
except ImportError:  # not a dependency: pip install pin to measure it
    pinocchio = None

#: Platform step per call of the moving cases [m, rad].
STEP = 1e-4
#: The default scenario of each generic robot (``benchmarks.bench_robots``).
SCENARIOS = {"star4": "star4", "rotary_platform": "rotary_platform"}


class LeanModel:
    """Candidate (d): the per-step model calls of a generic robot restructured in numpy with the
    fewest MuJoCo and numpy calls (LAPACK called directly; loops closed by <connect> between sites, square systems,
    no velocity-dependent passive forces: the family's robots). One warm start (the last point),
    no checks: a floor for any Python path, not a product."""

    def __init__(self, gm: GenericModel) -> None:
        m = gm.model
        self.m, self.d, self.gm = m, mujoco.MjData(m), gm
        nv, rows = m.nv, gm._rows
        self.plat, self.other, self.drive = gm.platform_index, gm._other_index, gm.drive_index
        self.rows, self.flat_o = rows, rows[:, None] * nv + self.other[None, :]
        self.flat_y = rows[:, None] * nv + self.plat[None, :]
        bodies, self.sites, _ = gm._points
        self.roots = m.body_rootid[bodies]
        self.motion = (6 * bodies[:, None] + np.arange(6)[None, :]).ravel()  # rows of cacc, cvel
        self.diff = gm._transport.difference  # (3 P, m): the two points of each loop apart
        self.gear = m.actuator_gear[:, 0].copy()
        self.last: tuple | None = None  # (y, s, R) of the last point
        self.point: tuple | None = None

    def _close(self, y: np.ndarray) -> np.ndarray:
        m, d = self.m, self.d
        s = m.qpos0.copy() if self.last is None else self.last[1] + self.last[2] @ (y - self.last[0])
        s[self.plat] = y
        for _ in range(50):
            d.qpos[:] = s
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_makeConstraint(m, d)
            res = d.efc_pos.take(self.rows)
            if np.abs(res).max() <= 1e-13:
                return s
            s[self.other] -= lapack.dgesv(d.efc_J.take(self.flat_o), res)[2]
        raise RuntimeError("no closure")

    def _terms(self, y: np.ndarray) -> tuple:
        """The velocity-free terms at y: s, R, inverse, rest bias, levers, rdot map, R^T M R, F_g, J."""
        if self.point is not None and np.array_equal(self.point[0], y):
            return self.point
        m, d = self.m, self.d
        s = self._close(y)
        inverse = small_inverse(d.efc_J.take(self.flat_o), "Phi_o")
        r = np.zeros((m.nv, y.size))
        r[self.plat] = np.eye(y.size)
        r[self.other] = -(inverse @ d.efc_J.take(self.flat_y))
        mujoco.mj_makeM(m, d)
        full_m = np.empty((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full_m)
        d.qvel[:] = 0.0
        mujoco.mj_fwdVelocity(m, d)
        rest, g_r = d.qfrc_bias.copy(), d.qfrc_passive - d.qfrc_bias
        lever = d.site_xpos[self.sites] - d.subtree_com[self.roots]
        mr = full_m @ r
        self.last = (y.copy(), s, r)
        self.point = (y.copy(), s, r, rest, lever, inverse.T @ mr[self.other], r.T @ mr, r.T @ g_r,
                      r[self.drive] * self.gear[:, None])
        return self.point

    def _h(self, p: tuple, sd: np.ndarray) -> np.ndarray:
        """h (n, k) of (5) for joint velocities sd (n, nv)."""
        m, d = self.m, self.d
        n = sd.shape[0]
        forces, motion = np.empty((n, m.nv)), np.empty((n, 2, self.motion.size))
        d.qacc[:] = 0.0
        for j in range(n):
            d.qvel[:] = sd[j]
            mujoco.mj_comVel(m, d)
            mujoco.mj_rne(m, d, 0, forces[j])
            mujoco.mj_rnePostConstraint(m, d)
            motion[j, 0], motion[j, 1] = d.cacc.take(self.motion), d.cvel.take(self.motion)
        six = motion.reshape(n, 2, -1, 6)
        lever = p[4][None]
        w = six[:, 1, :, :3]
        v = six[:, 1, :, 3:] + cross3(w, lever)
        a = six[:, 0, :, 3:] + cross3(six[:, 0, :, :3], lever) + cross3(w, v)
        return (p[3] - forces) @ p[2] + (a.reshape(n, -1) @ self.diff) @ p[5]

    def evaluate(self, y: np.ndarray, velocities: np.ndarray) -> tuple:
        p = self._terms(y)
        g = small_inverse(p[6], "reduced mass")
        return p[1], p[6], g, p[8], p[7], self._h(p, velocities @ p[2].T) @ g.T

    def acceleration(self, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> np.ndarray:
        p = self._terms(y)
        return lapack.dgesv(p[6], self._h(p, (p[2] @ yd)[None])[0] + p[7] + p[8].T @ u)[2]


def model_calls(name: str) -> dict:
    """The timed calls of one robot's model, as argument-free functions, per candidate."""
    model = robots.build_model(name)
    compiled, reference = GenericModel(model, name), GenericModel(model, name)
    reference._compiled = None
    lean = LeanModel(GenericModel(model, name))
    k = compiled.n_outputs
    y0 = np.full(k, 0.01)
    velocities = np.vstack([np.full(k, 0.1), np.tril(np.full((k, k), 0.1), -1)])
    u = reference.distribute(y0, np.full(k, 5.0))
    path = [y0 + STEP * np.sin(2 * np.pi * i / 200) * np.arange(1, k + 1) for i in range(200)]
    drives = [reference.joint_coordinates(y) for y in path]
    count = iter(range(10**12))
    guess = {"compiled": None, "reference": None}
    sensed = {"compiled": drives[0], "reference": drives[0]}

    def step(gm: GenericModel, label: str) -> None:
        """One controller step's model calls: the sensor, the velocity estimate, the GPC's evaluate."""
        i = next(count) % 200
        sensed[label] = gm.forward_configuration(drives[i][gm.drive_index], sensed[label])
        gm.acceleration(path[i], velocities[0], u)
        guess[label] = gm.evaluate(path[i], velocities, guess[label]).s

    def lean_step() -> None:
        i = next(count) % 200
        lean.acceleration(path[i], velocities[0], u)
        lean.evaluate(path[i], velocities)

    calls = {}
    for label, gm in (("compiled", compiled), ("reference", reference)):
        calls[f"{label}: evaluate, {k + 1} vel. (y moving)"] = (lambda g: lambda: g.evaluate(
            path[next(count) % 200], velocities))(gm)
        calls[f"{label}: evaluate, {k + 1} vel. (same y)"] = (lambda g: lambda: g.evaluate(y0, velocities))(gm)
        calls[f"{label}: acceleration (y moving)"] = (lambda g: lambda: g.acceleration(
            path[next(count) % 200], velocities[0], u))(gm)
        calls[f"{label}: forward kinematics (drives moving)"] = (lambda g, lab: lambda: sensed.__setitem__(
            lab, g.forward_configuration(drives[next(count) % 200][g.drive_index], sensed[lab])))(gm, label)
        calls[f"{label}: per GPC step (sensor + estimate + evaluate)"] = (lambda g, lab: lambda: step(g, lab))(gm, label)
    calls[f"lean numpy: evaluate, {k + 1} vel. (y moving)"] = lambda: lean.evaluate(path[next(count) % 200], velocities)
    calls["lean numpy: per GPC step (estimate + evaluate)"] = lean_step
    return calls


def casadi_calls() -> dict:
    """The call of CasADi functions from Python (Sliding Star's closed form) against the compiled closed form."""
    model = RobotModel.from_mjcf()
    y, yd, u = np.array([0.01, 0.02]), np.array([0.1, -0.05]), np.array([1.0, 2.0, 3.0])
    calls = {"compiled closed form: Model.evaluate (Sliding Star)": lambda: model.kernel.evaluate(0.01, 0.02)}
    if CasadiModel is not None:
        cm = CasadiModel(model)
        calls["casadi: reduced(y, yd) (Sliding Star closed form)"] = lambda: cm.reduced(y, yd)
        calls["casadi: acceleration(y, yd, u) (Sliding Star closed form)"] = lambda: cm.acceleration(y, yd, u)
    return calls


def pinocchio_probe() -> dict:
    """What Pinocchio's MJCF parser makes of each robot's file (joints of the model it returns)."""
    if pinocchio is None:
        return {}
    folder = Path(mjcf.__file__).parent / "robots"
    out = {}
    for name in family.names():
        m = pinocchio.buildModelFromMJCF(str(folder / f"{name}.xml"))
        out[name] = {"nq": int(m.nq), "joints": [str(m.names[i]) for i in range(1, m.njoints)],
                     "mujoco nq": int(mujoco.MjModel.from_xml_path(str(folder / f"{name}.xml")).nq)}
    return out


def step_parts(name: str) -> dict[str, float]:
    """Where the time of a generic robot's closed-loop step goes: the robot's scenario with
    gpc-incremental at N = 20 through the runner, the median time [us] of each part per step
    (the parts wrapped in timers for this run: the controller's model calls, its pieces in
    ``controllers.generic_step``, the plant), and the loop's time per step."""
    scn = config.load(SCENARIOS[name])
    prep = runner.prepare(scn, only=["gpc-incremental"])
    entry = prep.controllers[0]
    ctrl = prep.built[entry["label"]]
    times: dict[str, list[float]] = {}

    def timed(label: str, fn):
        def call(*args, **kwargs):
            start = time.perf_counter()
            out = fn(*args, **kwargs)
            times.setdefault(label, []).append(time.perf_counter() - start)
            return out
        return call

    parts = ((ctrl, "control", "GPC control() (whole step)"),
             (ctrl, "_compiled_control", "  the compiled step (estimate, (7)-(19), (6): one call)"),
             (ctrl, "_virtual_history", "  velocity estimate (incl. model acceleration)"),
             (ctrl._model, "acceleration", "    model.acceleration"),
             (ctrl, "_fast_step", "  _fast_step (the step after the estimate)"),
             (ctrl._step, "velocity_matrix", "    velocity_matrix (7)-(8) incl. evaluate"),
             (ctrl._model, "evaluate", "      model.evaluate"),
             (ctrl._step, "discrete_model", "    discrete_model (10), (14)"))
    for obj, attr, label in parts:
        setattr(obj, attr, timed(label, getattr(obj, attr)))
    patched = [(generic_step, "first_move", "    first_move (17)-(19), compiled Riccati"),
               (Plant, "measure", "plant.measure (forward kinematics)"), (Plant, "step", "plant.step")]
    originals = [getattr(owner, attr) for owner, attr, _ in patched]
    try:
        for owner, attr, label in patched:
            setattr(owner, attr, timed(label, getattr(owner, attr)))
        run = runner.run_controller(prep, entry)
    finally:
        for (owner, attr, _), fn in zip(patched, originals):
            setattr(owner, attr, fn)
    order = [label for *_, label in parts + patched]
    out = {label: float(np.median(times[label]) * 1e6) for label in order if label in times}
    out["loop per step"] = run.wall_time / run.t.size * 1e6
    return out


def best_times(calls: dict, rounds: int, repeats: int) -> dict[str, float]:
    """Fastest round's CPU time per call [us] of each call, the calls interleaved round by round."""
    best = {label: np.inf for label in calls}
    for _ in range(rounds):
        for label, call in calls.items():
            start = time.process_time()
            for _ in range(repeats):
                call()
            best[label] = min(best[label], (time.process_time() - start) / repeats * 1e6)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--json", type=Path, default=None, help="write the results to this file")
    args = parser.parse_args(argv)
    results = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
               "mujoco": mujoco.__version__}
    with threadpool_limits(limits=1):
        for name in family.names():
            results[name] = best_times(model_calls(name), args.rounds, args.repeats)
        results["casadi"] = best_times(casadi_calls(), args.rounds, args.repeats)
        for name in SCENARIOS:
            results[f"{name}: closed-loop step by parts [us, median]"] = step_parts(name)
    results["pinocchio"] = pinocchio_probe()
    for name, rows in results.items():
        if isinstance(rows, dict) and rows:
            print(name)
            for label, value in rows.items():
                print(f"  {label:<58s} {value:8.1f} us" if isinstance(value, float) else f"  {label}: {value}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
