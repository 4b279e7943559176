"""Shared machinery of the dynamic designs (section 4.2): the nominal model (5) as a discrete
linear model at the current state, its nonlinear simulation, inverse dynamics and drive checks.

The designs run GPC (``controllers.gpc``) on the nominal model ``y'' = f(y, y') + g(y) F``,
re-linearized at every design step by the difference linearization (7)-(9)
(``controllers.linearization``) and discretized exactly (zero-order hold). The designed forces F
are then applied to the *nonlinear* nominal model (RK4), and the resulting motion is the designed
trajectory.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.gpc import zoh_discretize
from controllers.linearization import difference_linearization
from planners.trajectory import Trajectory
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model import RobotModel

#: Output matrix C of (10): the outputs are the platform positions y.
C_OUT = np.hstack([np.eye(2), np.zeros((2, 2))])


def linear_model(model: RobotModel, y: np.ndarray, yd: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A, B) of model (10) at the state X = [y, y'] with input F.

    ``X' = A_c(X) X + B_c F`` with A_c from the difference linearization (9) and
    ``B_c = [0; g(y)]`` (5), discretized by zero-order hold over Ts.
    """
    lin = difference_linearization(lambda a, b: model.dynamics(a, b)[0], y, yd)  # eqs. (7)-(9)
    g = model.dynamics(y, np.zeros(2))[1]
    b_c = np.vstack([np.zeros((2, 2)), g])
    return zoh_discretize(lin.a_c, b_c, ts)


def _rhs(model: RobotModel, x: np.ndarray, force: np.ndarray) -> np.ndarray:
    f, g = model.dynamics(x[:2], x[2:])  # eq. (5)
    return np.concatenate([x[2:], f + g @ force])


def simulate(model: RobotModel, y0: np.ndarray, yd0: np.ndarray, forces: np.ndarray, ts: float,
             substeps: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nonlinear nominal model (5) under forces held over each period (RK4, ``substeps`` per Ts).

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
    """
    n = forces.shape[0]
    x = np.concatenate([np.asarray(y0, float), np.asarray(yd0, float)])
    xs = np.empty((n + 1, 4))
    acc = np.empty((n + 1, 2))
    xs[0] = x
    h = ts / substeps
    for k in range(n):
        fk = forces[k]
        acc[k] = _rhs(model, x, fk)[2:]
        for _ in range(substeps):
            k1 = _rhs(model, x, fk)
            k2 = _rhs(model, x + 0.5 * h * k1, fk)
            k3 = _rhs(model, x + 0.5 * h * k2, fk)
            k4 = _rhs(model, x + h * k3, fk)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            raise NumericalError(f"design simulation became non-finite at step {k}")
        xs[k + 1] = x
    acc[n] = _rhs(model, x, np.zeros(2))[2:]
    return xs[:, :2], xs[:, 2:], acc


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
    drive = np.array([model.distribute(yk, fk) for yk, fk in zip(y, force)])  # eq. (6)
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
