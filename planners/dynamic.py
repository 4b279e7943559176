"""Shared machinery of the dynamic designs (section 4.2): the nominal model (5) as a discrete
linear model at the current state, its nonlinear simulation, inverse dynamics and drive checks.

The designs run GPC (``controllers.gpc``) on the nominal model ``y'' = f(y, y') + g(y) F``,
re-linearized at every design step by the difference linearization (7)-(9)
(``controllers.linearization``) and discretized exactly (zero-order hold). The designed forces F
are then applied to the *nonlinear* nominal model (RK4), and the resulting motion is the designed
trajectory. Model, linearization and simulation evaluate the model through ``model_terms``: on
Sliding Star (``RobotModel``) the compiled closed form when it is built (``RobotModel.kernel``),
else the Python one, the same values to rounding, on plain floats; on any other nominal model
with k platform coordinates and nu drives (``sliding_star.model.mjcf_model.GenericModel``, whose
``point_terms`` is None) the one-pass ``evaluate`` (f at every velocity the linearization needs,
g, the drive Jacobian J and F_g at one y), on arrays: inputs F (k,), drive inputs (nu,) by (6),
limits ``model.force_limit``.
"""

from __future__ import annotations

import math

import numpy as np

from sliding_star.controllers.gpc import zoh_discretize
from sliding_star.controllers.linearization import DEFAULT_EPSILON, difference_linearization
from sliding_star.planners.trajectory import Trajectory
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.model.closed_form import PointTerms, RobotModel

#: The nominal models the designs run on: Sliding Star's closed form or any robot's generic model.
NominalModel = RobotModel | GenericModel

#: Output matrix C of (10): the outputs are the platform positions y (Sliding Star: y = (x, z)).
C_OUT = np.hstack([np.eye(2), np.zeros((2, 2))])


def output_matrix(k: int) -> np.ndarray:
    """C = [I_k 0] (k, 2k) of (10): the outputs are the k platform coordinates y."""
    return np.hstack([np.eye(k), np.zeros((k, k))])


class NumpyTerms:
    """The same interface as ``PointTerms`` (``g``, ``f``, ``distribute``) on the numpy model,
    where the compiled kernels are not built: the same numbers to rounding.

    Attributes
    ----------
    g : (float, float, float)
        g(y) = (R^T M R)^-1 entries (11, 12, 22) [1/kg], eq. (5).
    """

    __slots__ = ("g", "_model", "_y")

    def __init__(self, model: RobotModel, y: np.ndarray) -> None:
        self._model, self._y = model, np.asarray(y, dtype=float)
        _f, g = model.dynamics(self._y, np.zeros(2))  # eq. (5); raises WorkspaceError out of reach
        self.g = (float(g[0, 0]), float(g[0, 1]), float(g[1, 1]))

    def f(self, v0: float, v1: float) -> tuple[float, float]:
        """f(y, y') of (5) at y' = (v0, v1) [m/s^2]."""
        f, _g = self._model.dynamics(self._y, np.array([v0, v1]))
        return float(f[0]), float(f[1])

    def distribute(self, f0: float, f1: float) -> tuple[float, float, float]:
        """Minimum-norm drive forces (3 floats) [N] for the resultant F [N], eq. (6)."""
        u = self._model.distribute(self._y, np.array([f0, f1]))
        return float(u[0]), float(u[1]), float(u[2])


def linearization_velocities(yd: np.ndarray, eps: float = DEFAULT_EPSILON) -> np.ndarray:
    """The velocities (m, k) at which ``difference_linearization`` evaluates f at the state
    (y, y'): y' itself, then y' with its components zeroed one by one (8) (and the probe eps
    for a zero component), f(y, 0) = 0 left out. Evaluated in one pass beforehand."""
    v = np.array(yd, dtype=float)
    out = [v.copy()]
    for i in range(v.size):
        if abs(v[i]) < eps:
            probe = v.copy()
            probe[i] = eps
            out.append(probe)
        v[i] = 0.0
        if np.any(v):
            out.append(v.copy())
    return np.array(out)


class GenericTerms:
    """The terms of a nominal model with k outputs and nu drives at one position y, from one
    ``model.evaluate(y, velocities)`` pass (``sliding_star.model.mjcf_model.PointEvaluation``).

    Attributes
    ----------
    y : ndarray, shape (k,)
        Platform coordinates [m, rad].
    s : ndarray, shape (nv,)
        Joint coordinates of y (the start of the next loop closure nearby).
    g : ndarray, shape (k, k)
        g(y) = (R^T M R)^-1, eq. (5).
    """

    __slots__ = ("y", "s", "g", "_model", "_eval", "_f")

    def __init__(self, model: GenericModel, y: np.ndarray, velocities: np.ndarray, guess: np.ndarray | None = None) -> None:
        self._model, self.y = model, np.asarray(y, dtype=float)
        vel = np.atleast_2d(np.asarray(velocities, dtype=float))
        self._eval = model.evaluate(self.y, vel, guess)
        self.s, self.g = self._eval.s, self._eval.g
        self._f = {tuple(v.tolist()): f for v, f in zip(vel, self._eval.f)}

    def f(self, v: np.ndarray) -> np.ndarray:
        """f(y, y') of (5) (k,) at the velocity v (k,) [m/s^2, rad/s^2]."""
        key = tuple(np.asarray(v, dtype=float).tolist())
        if key not in self._f:
            self._f[key] = self._model.evaluate(self.y, np.array([key]), self.s).f[0]
        return self._f[key]

    def acceleration(self, v: np.ndarray, force: np.ndarray) -> np.ndarray:
        """y'' = f(y, y') + g(y) F of (5) (k,) under the resultant F (k,)."""
        return self.f(v) + self.g @ force

    def distribute(self, force: np.ndarray) -> np.ndarray:
        """Minimum-norm drive inputs u (nu,) [N or N m] for the resultant F (k,), eq. (6):
        u = J (J^T J)^-1 (F - F_g), gravity compensation included."""
        jac = self._eval.drive_jacobian
        return jac @ np.linalg.solve(jac.T @ jac, np.asarray(force, dtype=float) - self._eval.gravity_force)

    def inverse_dynamics(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The resultant F (k,) giving y'' = a at y' = v, from (5): F = R^T M R (y'' - f)."""
        return self._eval.reduced_mass @ (np.asarray(a, dtype=float) - self.f(v))


#: The model terms at one position: compiled (``PointTerms``), on the numpy model, or generic.
ModelTerms = PointTerms | NumpyTerms | GenericTerms


def model_terms(model: NominalModel, y: np.ndarray, yd: np.ndarray | None = None,
                guess: np.ndarray | None = None) -> ModelTerms:
    """The model terms at the platform position y, on the compiled model when it is built.

    For a generic model (not ``RobotModel``) the terms come from one ``evaluate`` pass at the
    velocities the linearization at (y, yd) needs (``linearization_velocities``; f(y, 0) only
    without yd), the loop closure started at ``guess`` (joint coordinates) if given.

    Raises
    ------
    WorkspaceError
        If an arm cannot reach y (Sliding Star; a generic model raises NumericalError where its
        loops do not close).
    """
    if not isinstance(model, RobotModel):
        k = model.n_outputs
        vel = linearization_velocities(yd) if yd is not None else np.zeros((1, k))
        return GenericTerms(model, y, vel, guess)
    terms = model.point_terms(y)  # None without kernels or out of reach: the numpy model raises then
    return terms if terms is not None else NumpyTerms(model, y)


def linear_model(model: NominalModel, y: np.ndarray, yd: np.ndarray, ts: float,
                 terms: ModelTerms | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A, B) of model (10) at the state X = [y, y'] (2k,) with input F (k,).

    ``X' = A_c(X) X + B_c F`` with A_c from the difference linearization (9) and
    ``B_c = [0; g(y)]`` (5), discretized by zero-order hold over Ts. ``terms`` is
    ``model_terms(model, y, yd)`` if the caller has it.
    """
    t = terms if terms is not None else model_terms(model, y, yd)
    if isinstance(t, GenericTerms):
        k = t.g.shape[0]
        lin = difference_linearization(lambda _y, v: t.f(v), y, yd, f_x=t.f(yd))  # eqs. (7)-(9)
        return zoh_discretize(lin.a_c, np.vstack([np.zeros((k, k)), t.g]), ts)
    lin = difference_linearization(lambda _y, v: np.array(t.f(v[0], v[1])), y, yd)  # eqs. (7)-(9)
    g11, g12, g22 = t.g
    b_c = np.array([[0.0, 0.0], [0.0, 0.0], [g11, g12], [g12, g22]])
    return zoh_discretize(lin.a_c, b_c, ts)


def _acceleration(t: ModelTerms, vx: float, vz: float, f0: float, f1: float) -> tuple[float, float]:
    """y'' = f(y, y') + g(y) F of model (5) at the position of ``t`` [m/s^2]."""
    a0, a1 = t.f(vx, vz)
    g11, g12, g22 = t.g
    return a0 + (g11 * f0 + g12 * f1), a1 + (g12 * f0 + g22 * f1)


def rk4_step(model: RobotModel, state: tuple[float, float, float, float], force: tuple[float, float], h: float,
             terms: ModelTerms | None = None) -> tuple[float, float, float, float]:
    """One classical Runge-Kutta step of model (5) under a constant F, on plain floats.

    Parameters
    ----------
    state : (x, z, vx, vz)
        Position [m] and velocity [m/s] at the start of the step.
    force : (F_x, F_z)
        Resultant force [N], held over the step.
    h : float
        Step [s].
    terms : ModelTerms, optional
        ``model_terms`` at the start position, if the caller has it.
    """
    x, z, vx, vz = state
    f0, f1 = force
    t1 = terms if terms is not None else model_terms(model, (x, z))
    a1 = _acceleration(t1, vx, vz, f0, f1)
    hh = 0.5 * h
    x2, z2, vx2, vz2 = x + hh * vx, z + hh * vz, vx + hh * a1[0], vz + hh * a1[1]
    a2 = _acceleration(model_terms(model, (x2, z2)), vx2, vz2, f0, f1)
    x3, z3, vx3, vz3 = x + hh * vx2, z + hh * vz2, vx + hh * a2[0], vz + hh * a2[1]
    a3 = _acceleration(model_terms(model, (x3, z3)), vx3, vz3, f0, f1)
    x4, z4, vx4, vz4 = x + h * vx3, z + h * vz3, vx + h * a3[0], vz + h * a3[1]
    a4 = _acceleration(model_terms(model, (x4, z4)), vx4, vz4, f0, f1)
    s = h / 6.0
    return (
        x + s * (vx + 2 * vx2 + 2 * vx3 + vx4),
        z + s * (vz + 2 * vz2 + 2 * vz3 + vz4),
        vx + s * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0]),
        vz + s * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1]),
    )


def simulate(model: NominalModel, y0: np.ndarray, yd0: np.ndarray, forces: np.ndarray, ts: float,
             substeps: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nonlinear nominal model (5) under forces held over each period (RK4, ``substeps`` per Ts).

    Runs on the compiled model evaluation (``model_terms``) with plain floats on Sliding Star,
    on ``GenericTerms`` with arrays on other robots.

    Parameters
    ----------
    forces : ndarray, shape (n, k)
        F(0) ... F(n-1) [N, N m], F(k) held over [k Ts, (k+1) Ts).

    Returns
    -------
    y, yd : ndarray, shape (n + 1, k)
        Positions [m, rad] and velocities [m/s, rad/s] at the samples 0 ... n.
    ydd : ndarray, shape (n + 1, k)
        Accelerations at the samples (right-sided: under F(k); the last under F = 0).

    Raises
    ------
    NumericalError
        A non-finite state.
    WorkspaceError
        A state out of reach of an arm.
    """
    if not isinstance(model, RobotModel):
        return _simulate_generic(model, y0, yd0, forces, ts, substeps)[:3]
    n = forces.shape[0]
    xs = np.empty((n + 1, 4))
    acc = np.empty((n + 1, 2))
    state = (float(y0[0]), float(y0[1]), float(yd0[0]), float(yd0[1]))
    xs[0] = state
    h = ts / substeps
    for k, (f0, f1) in enumerate(forces.tolist()):
        terms = model_terms(model, state[:2])
        acc[k] = _acceleration(terms, state[2], state[3], f0, f1)
        for _ in range(substeps):
            state = rk4_step(model, state, (f0, f1), h, terms)
            terms = None
        if not all(map(math.isfinite, state)):
            raise NumericalError(f"design simulation became non-finite at step {k}")
        xs[k + 1] = state
    acc[n] = _acceleration(model_terms(model, state[:2]), state[2], state[3], 0.0, 0.0)
    return xs[:, :2], xs[:, 2:], acc


def _rk4_generic(model: GenericModel, y: np.ndarray, yd: np.ndarray, force: np.ndarray, h: float,
                 terms: GenericTerms | None = None, guess: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step of model (5) under a constant F (k,) on a generic model.

    ``terms`` are those at (y, y') if the caller has them, else they are evaluated with the loop
    closure started at ``guess``. Returns the new y, y' and the joint coordinates at the start
    (they start the loop closures of the stages and of the next step)."""
    t1 = terms if terms is not None else GenericTerms(model, y, yd[None, :], guess)
    a1 = t1.acceleration(yd, force)
    hh = 0.5 * h
    y2, v2 = y + hh * yd, yd + hh * a1
    a2 = GenericTerms(model, y2, v2[None, :], t1.s).acceleration(v2, force)
    y3, v3 = y + hh * v2, yd + hh * a2
    a3 = GenericTerms(model, y3, v3[None, :], t1.s).acceleration(v3, force)
    y4, v4 = y + h * v3, yd + h * a3
    a4 = GenericTerms(model, y4, v4[None, :], t1.s).acceleration(v4, force)
    y_new = y + h / 6.0 * (yd + 2.0 * v2 + 2.0 * v3 + v4)
    yd_new = yd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    if not (np.all(np.isfinite(y_new)) and np.all(np.isfinite(yd_new))):
        raise NumericalError("design simulation became non-finite")
    return y_new, yd_new, t1.s


def _simulate_generic(model: GenericModel, y0: np.ndarray, yd0: np.ndarray, forces: np.ndarray, ts: float,
                      substeps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``simulate`` on a generic model: arrays (n + 1, k) of y, y', y'', and the drive inputs
    (n + 1, nu) of (6) at the samples (under F(k); the last under F = 0)."""
    n, k = forces.shape
    ys, yds, acc = np.empty((n + 1, k)), np.empty((n + 1, k)), np.empty((n + 1, k))
    drive = np.empty((n + 1, model.n_drives))
    y, yd = np.array(y0, dtype=float), np.array(yd0, dtype=float)
    ys[0], yds[0] = y, yd
    h = ts / substeps
    guess = None
    for j, fj in enumerate(forces):
        terms: GenericTerms | None = GenericTerms(model, y, yd[None, :], guess)
        acc[j], drive[j] = terms.acceleration(yd, fj), terms.distribute(fj)  # eqs. (5), (6)
        for _ in range(substeps):
            y, yd, guess = _rk4_generic(model, y, yd, fj, h, terms, guess)
            terms = None
        ys[j + 1], yds[j + 1] = y, yd
    last = GenericTerms(model, y, yd[None, :], guess)
    acc[n], drive[n] = last.acceleration(yd, np.zeros(k)), last.distribute(np.zeros(k))
    return ys, yds, acc, drive


def design_step(model: NominalModel, y: np.ndarray, yd: np.ndarray, force: np.ndarray, ts: float, substeps: int,
                terms: ModelTerms | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The state (y, y') one design period later under the held force F (``substeps`` RK4 steps).

    ``terms`` is ``model_terms(model, y, yd)`` if the caller has it.
    """
    if not isinstance(model, RobotModel):
        y1, yd1 = np.asarray(y, dtype=float), np.asarray(yd, dtype=float)
        t = terms if isinstance(terms, GenericTerms) else None
        guess = None
        for _ in range(substeps):
            y1, yd1, guess = _rk4_generic(model, y1, yd1, np.asarray(force, dtype=float), ts / substeps, t, guess)
            t = None
        return y1, yd1
    state = (float(y[0]), float(y[1]), float(yd[0]), float(yd[1]))
    f = (float(force[0]), float(force[1]))
    h = ts / substeps
    for _ in range(substeps):
        state = rk4_step(model, state, f, h, terms)
        terms = None
    if not all(map(math.isfinite, state)):
        raise NumericalError("design simulation became non-finite")
    return np.array(state[:2]), np.array(state[2:])


def resample_design(model: NominalModel, y0: np.ndarray, forces: np.ndarray, ts_design: float, ts: float,
                    meta: dict) -> Trajectory:
    """The designed motion at the output period Ts: the nominal model under the designed forces.

    The forces, held over each design period, are held over the finer output samples (Ts divides
    the design period), so the resampled motion is the designed one, not an interpolation. The
    trajectory is in the model's platform coordinates (``Trajectory.from_platform``: phi as psi).
    """
    m = int(round(ts_design / ts))
    fine = np.repeat(forces, m, axis=0)
    k = forces.shape[1]
    force = np.vstack([fine, np.zeros((1, k))])
    if isinstance(model, RobotModel):
        y, yd, ydd = simulate(model, y0, np.zeros(k), fine, ts)
        drive = np.array([model_terms(model, yk).distribute(fk[0], fk[1]) for yk, fk in zip(y, force.tolist())])  # eq. (6)
    else:
        y, yd, ydd, drive = _simulate_generic(model, y0, np.zeros(k), fine, ts, 1)  # drives by (6) on the way
    t = np.arange(y.shape[0]) * ts
    return Trajectory.from_platform(t, model.output_names, y, yd, ydd, force=force, drive_force=drive, meta=meta)


def inverse_dynamics(model: NominalModel, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Resultant F (n, k) [N, N m] and drive inputs u (n, nu) [N or N m] realising a trajectory.

    From (5), ``F = g(y)^-1 (y'' - f(y, y'))``, and (6), ``u = distribute(y, F)``, in the model's
    platform coordinates (``Trajectory.platform(model.output_names)``).
    """
    if traj.dim != 2:
        raise ParameterError("inverse dynamics needs a 2-D trajectory in platform coordinates (x, z)")
    pos, vel, acc = traj.platform(model.output_names)
    F = np.empty((len(traj), model.n_outputs))
    u = np.empty((len(traj), model.n_drives))
    if not isinstance(model, RobotModel):
        guess = None
        for k in range(len(traj)):
            t = GenericTerms(model, pos[k], vel[k:k + 1], guess)
            F[k] = t.inverse_dynamics(vel[k], acc[k])  # eq. (5) solved for F
            u[k] = t.distribute(F[k])  # eq. (6)
            guess = t.s
        return F, u
    for k in range(len(traj)):
        y, yd, ydd = pos[k], vel[k], acc[k]
        f, g = model.dynamics(y, yd)
        F[k] = np.linalg.solve(g, ydd - f)  # eq. (5) solved for F
        u[k] = model.distribute(y, F[k])  # eq. (6)
    return F, u


def check_drive_limits(model: NominalModel, drive_force: np.ndarray, what: str) -> None:
    """Raise ``ParameterError`` if any drive input exceeds ``model.force_limit`` (names the worst)."""
    lim = np.asarray(model.force_limit, dtype=float)
    ratio = np.abs(drive_force) / lim[None, :]
    k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, i] > 1.0:
        unit = model.drive_units[i]
        raise ParameterError(
            f"{what}: drive{i + 1} would need {drive_force[k, i]:.1f} {unit} at sample {k}, beyond its limit "
            f"+-{lim[i]:.0f} {unit}"
        )


def check_design_period(ts_design: float, ts: float) -> int:
    """Validate the design and output periods; the design period must be a multiple of Ts."""
    for name, v in (("ts", ts), ("ts_design", ts_design)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (math.isfinite(v) and v > 0):
            raise ParameterError(f"{name} must be a number of seconds in (0, inf), got {v!r}")
    m = round(ts_design / ts)
    if m < 1 or abs(m * ts - ts_design) > 1e-9 * ts_design:
        raise ParameterError(f"ts_design = {ts_design} s must be a whole multiple of ts = {ts} s")
    return int(m)


def check_point(model: NominalModel, p: object, what: str) -> np.ndarray:
    """A finite point in the model's platform coordinates inside the workspace, or
    ``WorkspaceError``/``ParameterError``."""
    names, units = ", ".join(model.output_names), model.output_units
    unit = units[0] if len(set(units)) == 1 else "(" + ", ".join(units) + ")"
    try:
        arr = np.array(p, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a point ({names}) in {unit}, got {p!r}") from None
    if arr.shape != (model.n_outputs,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{what} must be a finite point ({names}) in {unit}, got {p!r}")
    model.check_workspace(arr, what)
    return arr
