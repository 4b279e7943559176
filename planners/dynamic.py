"""Shared machinery of the dynamic designs (section 4.2): the nominal model (5) as a discrete
linear model at the current state, its nonlinear simulation, inverse dynamics and drive checks.

The designs run GPC (``controllers.gpc``) on the nominal model ``y'' = f(y, y') + g(y) F``,
re-linearized at every design step by the difference linearization (7)-(9)
(``controllers.linearization``) and discretized exactly (zero-order hold). The designed forces F
are then applied to the *nonlinear* nominal model (RK4), and the resulting motion is the designed
trajectory. Model, linearization and simulation evaluate the model through ``model_terms``: the
compiled closed form when it is built (``RobotModel.kernel``), else the
Python one, the same values to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.gpc import zoh_discretize
from controllers.linearization import difference_linearization
from planners.trajectory import Trajectory
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model import PointTerms, RobotModel

#: Output matrix C of (10): the outputs are the platform positions y.
C_OUT = np.hstack([np.eye(2), np.zeros((2, 2))])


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


#: The model terms at one position: compiled (``PointTerms``) or on the numpy model.
ModelTerms = PointTerms | NumpyTerms


def model_terms(model: RobotModel, y: np.ndarray) -> ModelTerms:
    """The model terms at the platform position y, on the compiled model when it is built.

    Raises
    ------
    WorkspaceError
        If an arm cannot reach y.
    """
    terms = model.point_terms(y)  # None without kernels or out of reach: the numpy model raises then
    return terms if terms is not None else NumpyTerms(model, y)


def linear_model(model: RobotModel, y: np.ndarray, yd: np.ndarray, ts: float,
                 terms: ModelTerms | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A, B) of model (10) at the state X = [y, y'] with input F.

    ``X' = A_c(X) X + B_c F`` with A_c from the difference linearization (9) and
    ``B_c = [0; g(y)]`` (5), discretized by zero-order hold over Ts. ``terms`` is
    ``model_terms(model, y)`` if the caller has it.
    """
    t = terms if terms is not None else model_terms(model, y)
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


def simulate(model: RobotModel, y0: np.ndarray, yd0: np.ndarray, forces: np.ndarray, ts: float,
             substeps: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nonlinear nominal model (5) under forces held over each period (RK4, ``substeps`` per Ts).

    Runs on the compiled model evaluation (``model_terms``) with plain floats.

    Parameters
    ----------
    forces : ndarray, shape (n, 2)
        F(0) ... F(n-1) [N], F(k) held over [k Ts, (k+1) Ts).

    Returns
    -------
    y, yd : ndarray, shape (n + 1, 2)
        Positions [m] and velocities [m/s] at the samples 0 ... n.
    ydd : ndarray, shape (n + 1, 2)
        Accelerations at the samples (right-sided: under F(k); the last under F = 0) [m/s^2].

    Raises
    ------
    NumericalError
        A non-finite state.
    WorkspaceError
        A state out of reach of an arm.
    """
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


def design_step(model: RobotModel, y: np.ndarray, yd: np.ndarray, force: np.ndarray, ts: float, substeps: int,
                terms: ModelTerms | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The state (y, y') one design period later under the held force F (``substeps`` RK4 steps).

    ``terms`` is ``model_terms(model, y)`` if the caller has it.
    """
    state = (float(y[0]), float(y[1]), float(yd[0]), float(yd[1]))
    f = (float(force[0]), float(force[1]))
    h = ts / substeps
    for _ in range(substeps):
        state = rk4_step(model, state, f, h, terms)
        terms = None
    if not all(map(math.isfinite, state)):
        raise NumericalError("design simulation became non-finite")
    return np.array(state[:2]), np.array(state[2:])


def resample_design(model: RobotModel, y0: np.ndarray, forces: np.ndarray, ts_design: float, ts: float,
                    meta: dict) -> Trajectory:
    """The designed motion at the output period Ts: the nominal model under the designed forces.

    The forces, held over each design period, are held over the finer output samples (Ts divides
    the design period), so the resampled motion is the designed one, not an interpolation.
    """
    m = int(round(ts_design / ts))
    fine = np.repeat(forces, m, axis=0)
    y, yd, ydd = simulate(model, y0, np.zeros(2), fine, ts)
    force = np.vstack([fine, np.zeros((1, 2))])
    drive = np.array([model_terms(model, yk).distribute(fk[0], fk[1]) for yk, fk in zip(y, force.tolist())])  # eq. (6)
    t = np.arange(y.shape[0]) * ts
    return Trajectory(t=t, position=y, velocity=yd, acceleration=ydd, force=force, drive_force=drive, meta=meta)


def inverse_dynamics(model: RobotModel, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Resultant F (n, 2) [N] and drive forces u (n, 3) [N] realising a 2-D trajectory.

    From (5), ``F = g(y)^-1 (y'' - f(y, y'))``, and (6), ``u = distribute(y, F)``.
    """
    if traj.dim != 2:
        raise ParameterError("inverse dynamics needs a 2-D trajectory in platform coordinates (x, z)")
    F = np.empty((len(traj), 2))
    u = np.empty((len(traj), 3))
    for k in range(len(traj)):
        y, yd, ydd = traj.position[k], traj.velocity[k], traj.acceleration[k]
        f, g = model.dynamics(y, yd)
        F[k] = np.linalg.solve(g, ydd - f)  # eq. (5) solved for F
        u[k] = model.distribute(y, F[k])  # eq. (6)
    return F, u


def check_drive_limits(model: RobotModel, drive_force: np.ndarray, what: str) -> None:
    """Raise ``ParameterError`` if any drive force exceeds the drive limits (names the worst)."""
    lim = model.geometry.force_limit
    ratio = np.abs(drive_force) / lim[None, :]
    k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    if ratio[k, i] > 1.0:
        raise ParameterError(
            f"{what}: drive{i + 1} would need {drive_force[k, i]:.1f} N at sample {k}, beyond its limit "
            f"+-{lim[i]:.0f} N"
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


def check_point(model: RobotModel, p: object, what: str) -> np.ndarray:
    """A finite 2-D point inside the workspace, or ``WorkspaceError``/``ParameterError``."""
    try:
        arr = np.array(p, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a point (x, z) in m, got {p!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{what} must be a finite point (x, z) in m, got {p!r}")
    model.check_workspace(arr, what)
    return arr
