"""Shared machinery of the dynamic designs (section 4.2): the nominal model (5) as a discrete
linear model at the current state, its nonlinear simulation, inverse dynamics and drive checks.

The designs run GPC (``controllers.gpc``) on the nominal model ``y'' = f(y, y') + g(y) F``,
re-linearized at every design step by the difference linearization (7)-(9)
(``controllers.linearization``) and discretized exactly (zero-order hold). The designed forces F
are then applied to the *nonlinear* nominal model (RK4), and the resulting motion is the designed
trajectory. Model, linearization and simulation evaluate the model at each position through
its ``Model.at`` (``sliding_star.model.protocol.ModelPoint``): on Sliding Star the compiled
closed form on plain floats where it is built, on any other robot with k platform coordinates
and nu drives one MuJoCo pass for every velocity the step needs, the loop closure started from
the point before (its assembly mode). Inputs F (k,), drive inputs (nu,) by (6), limits
``model.force_limit``.
"""

from __future__ import annotations

import math

import numpy as np

from sliding_star.controllers.gpc import zoh_discretize
from sliding_star.controllers.linearization import DEFAULT_EPSILON, difference_linearization
from sliding_star.planners.trajectory import Trajectory
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model, ModelPoint

#: Output matrix C of (10): the outputs are the platform positions y (Sliding Star: y = (x, z)).
C_OUT = np.hstack([np.eye(2), np.zeros((2, 2))])


def output_matrix(k: int) -> np.ndarray:
    """C = [I_k 0] (k, 2k) of (10): the outputs are the k platform coordinates y."""
    return np.hstack([np.eye(k), np.zeros((k, k))])


def linearization_velocities(yd: np.ndarray, eps: float = DEFAULT_EPSILON) -> list[list[float]]:
    """The velocities (m lists of k floats) at which ``difference_linearization`` evaluates f at
    the state (y, y'): y' itself, then y' with its components zeroed one by one (8) (and the
    probe eps for a zero component), f(y, 0) = 0 left out. Evaluated in one pass beforehand."""
    v = np.asarray(yd, dtype=float).tolist()
    out = [list(v)]
    for i in range(len(v)):
        if abs(v[i]) < eps:
            probe = list(v)
            probe[i] = eps
            out.append(probe)
        v[i] = 0.0
        if any(v):
            out.append(list(v))
    return out


def model_terms(model: Model, y: np.ndarray, yd: np.ndarray | None = None,
                near: ModelPoint | None = None) -> ModelPoint:
    """The model at the platform position y (``model.at``), evaluated for the linearization at
    (y, yd): f at the velocities it needs (``linearization_velocities``; y' = 0 without yd),
    the loop closure started from the point ``near`` if given.

    Raises
    ------
    WorkspaceError
        If y is out of reach (a generic model raises NumericalError where its loops do not close).
    """
    return model.at(y, linearization_velocities(yd) if yd is not None else None, near)


def linear_model(model: Model, y: np.ndarray, yd: np.ndarray, ts: float,
                 terms: ModelPoint | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A, B) of model (10) at the state X = [y, y'] (2k,) with input F (k,).

    ``X' = A_c(X) X + B_c F`` with A_c from the difference linearization (9) and
    ``B_c = [0; g(y)]`` (5), discretized by zero-order hold over Ts. ``terms`` is
    ``model_terms(model, y, yd)`` if the caller has it.
    """
    t = terms if terms is not None else model_terms(model, y, yd)
    lin = difference_linearization(lambda _y, v: t.drift(v), y, yd)  # eqs. (7)-(9)
    g = t.g
    k = g.shape[0]
    b_c = np.zeros((2 * k, k))
    b_c[k:] = g  # eq. (5)
    return zoh_discretize(lin.a_c, b_c, ts)


def rk4_step(model: Model, state: list[float], force: list[float], h: float, start: ModelPoint | None = None,
             near: ModelPoint | None = None) -> tuple[list[float], ModelPoint]:
    """One classical Runge-Kutta step of model (5) under a constant F, on plain floats.

    Parameters
    ----------
    state : list of 2k float
        [y, y'] at the start of the step: position [m, rad], velocity [m/s, rad/s].
    force : list of k float
        Resultant F [N, N m], held over the step.
    h : float
        Step [s].
    start : ModelPoint, optional
        ``model.at(y, [y'])`` if the caller has it.
    near : ModelPoint, optional
        Without ``start``: a point nearby whose loop closure starts the one at y.

    Returns
    -------
    state : list of 2k float
        [y, y'] one step later.
    start : ModelPoint
        The model at the start of the step (its loop closure starts the stages' and the next
        step's).

    Raises
    ------
    NumericalError
        A non-finite state.
    """
    k = len(state) // 2
    yd = state[k:]
    t1 = start if start is not None else model.at(state[:k], [yd], near)
    d1 = yd + list(t1.force_acceleration(yd, force))  # [y', y''] at the start
    hh = 0.5 * h
    x2 = [p + hh * d for p, d in zip(state, d1)]
    v2 = x2[k:]
    d2 = v2 + list(model.at(x2[:k], [v2], t1).force_acceleration(v2, force))
    x3 = [p + hh * d for p, d in zip(state, d2)]
    v3 = x3[k:]
    d3 = v3 + list(model.at(x3[:k], [v3], t1).force_acceleration(v3, force))
    x4 = [p + h * d for p, d in zip(state, d3)]
    v4 = x4[k:]
    d4 = v4 + list(model.at(x4[:k], [v4], t1).force_acceleration(v4, force))
    s = h / 6.0
    new = [p + s * (a + 2.0 * b + 2.0 * c + d) for p, a, b, c, d in zip(state, d1, d2, d3, d4)]
    if not all(map(math.isfinite, new)):
        raise NumericalError("design simulation became non-finite")
    return new, t1


def simulate(model: Model, y0: np.ndarray, yd0: np.ndarray, forces: np.ndarray, ts: float,
             substeps: int = 1, drives: bool = False) -> tuple[np.ndarray, ...]:
    """Nonlinear nominal model (5) under forces held over each period (RK4, ``substeps`` per Ts).

    Parameters
    ----------
    forces : ndarray, shape (n, k)
        F(0) ... F(n-1) [N, N m], F(k) held over [k Ts, (k+1) Ts).
    drives : bool
        Also return the drive inputs of (6) at the samples.

    Returns
    -------
    y, yd : ndarray, shape (n + 1, k)
        Positions [m, rad] and velocities [m/s, rad/s] at the samples 0 ... n.
    ydd : ndarray, shape (n + 1, k)
        Accelerations at the samples (right-sided: under F(k); the last under F = 0).
    u : ndarray, shape (n + 1, nu)
        With ``drives``: the drive inputs distribute(y, F) of (6) at the samples (the last
        under F = 0).

    Raises
    ------
    NumericalError
        A non-finite state.
    WorkspaceError
        A state out of reach of an arm.
    """
    n, k = forces.shape
    xs, acc = np.empty((n + 1, 2 * k)), np.empty((n + 1, k))
    drive = np.empty((n + 1, model.n_drives)) if drives else None
    state = np.asarray(y0, dtype=float).tolist() + np.asarray(yd0, dtype=float).tolist()
    xs[0] = state
    h = ts / substeps
    point = None
    for j, fj in enumerate(forces.tolist()):
        yd = state[k:]
        start = point = model.at(state[:k], [yd], point)
        acc[j] = point.force_acceleration(yd, fj)  # eq. (5)
        if drive is not None:
            drive[j] = point.distribute(fj)  # eq. (6)
        for _ in range(substeps):
            state, point = rk4_step(model, state, fj, h, start, point)
            start = None
        xs[j + 1] = state
    yd, zero = state[k:], [0.0] * k
    last = model.at(state[:k], [yd], point)
    acc[n] = last.force_acceleration(yd, zero)
    if drive is None:
        return xs[:, :k], xs[:, k:], acc
    drive[n] = last.distribute(zero)
    return xs[:, :k], xs[:, k:], acc, drive


def design_step(model: Model, y: np.ndarray, yd: np.ndarray, force: np.ndarray, ts: float, substeps: int,
                terms: ModelPoint | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The state (y, y') one design period later under the held force F (``substeps`` RK4 steps).

    ``terms`` is ``model_terms(model, y, yd)`` if the caller has it.
    """
    k = len(y)
    state = np.asarray(y, dtype=float).tolist() + np.asarray(yd, dtype=float).tolist()
    f = np.asarray(force, dtype=float).tolist()
    start, near = terms, None
    for _ in range(substeps):
        state, near = rk4_step(model, state, f, ts / substeps, start, near)
        start = None
    return np.array(state[:k]), np.array(state[k:])


def resample_design(model: Model, y0: np.ndarray, forces: np.ndarray, ts_design: float, ts: float,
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
    y, yd, ydd, drive = simulate(model, y0, np.zeros(k), fine, ts, drives=True)  # drives by (6) on the way
    t = np.arange(y.shape[0]) * ts
    return Trajectory.from_platform(t, model.output_names, y, yd, ydd, force=force, drive_force=drive, meta=meta)


def inverse_dynamics(model: Model, traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Resultant F (n, k) [N, N m] and drive inputs u (n, nu) [N or N m] realising a trajectory.

    From (5), ``F = g(y)^-1 (y'' - f(y, y'))``, and (6), ``u = distribute(y, F)``, in the model's
    platform coordinates (``Trajectory.platform(model.output_names)``).
    """
    pos, vel, acc = traj.platform(model.output_names)  # a 2-D (x, z) or, in space, a 3-D trajectory
    F = np.empty((len(traj), model.n_outputs))
    u = np.empty((len(traj), model.n_drives))
    point = None
    for k in range(len(traj)):
        point = model.at(pos[k], vel[k:k + 1], point)
        F[k] = point.inverse_dynamics(vel[k], acc[k])  # eq. (5) solved for F
        u[k] = point.distribute(F[k])  # eq. (6)
    return F, u


def check_drive_limits(model: Model, drive_force: np.ndarray, what: str) -> None:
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


def check_point(model: Model, p: object, what: str) -> np.ndarray:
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
