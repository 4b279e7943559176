"""Dynamically optimal curve-based design, the paper's section 4.2.1, eqs. (25)-(26).

Only the start and the end point and the time T are given. GPC on the nominal model designs the
resultant forces F with the desired values w = the end point, and only the last k outputs
penalised (initial insensitivity N_o = N - k, k = 2 the order of the model (5) in each output),
so the criterion (25) holds the rows of G and (w - f) of the last k predicted outputs only. The
horizon shrinks, N = N_max = T/Ts, N_max - 1, ..., N_min (26), N_min > k, so the end point is
aimed at time T; the model is re-linearized by differences (7)-(9) at every step. The forces
spread the input energy over [0, T]; applied to the nonlinear model they give the trajectory.

Only those k ny rows are built, from the Markov parameters C A^m B (``planners.design_criterion``:
no full G, no N nu x N nu factorisation), so a design step costs O(N) and the whole design
about linearly more with T. The design runs at a design period ``ts_design`` (default 10 ms);
the result is the nominal model's response to the designed forces sampled at the output period
``ts`` (a divisor of ts_design).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sliding_star.planners.design_criterion import output_markov, solve_penalised
from sliding_star.planners.dynamic import (
    check_design_period,
    check_drive_limits,
    check_point,
    design_step,
    linear_model,
    model_terms,
    output_matrix,
    resample_design,
)
from sliding_star.planners.trajectory import Trajectory
from sliding_star.errors import ParameterError
from sliding_star.model.protocol import Model


@dataclass(frozen=True)
class CurveBasedConfig:
    """Configuration of the curve-based design.

    Attributes
    ----------
    t_final : float
        Time T of the motion [s], > 0.
    ts : float
        Output sampling period [s].
    ts_design : float
        Design period of the GPC [s], a whole multiple of ts.
    qy : float
        Square-root penalization of the last k outputs [1/m], > 0.
    qu : float
        Square-root penalization of F [1/N], > 0.
    k : int
        Number of penalised end outputs (N_o = N - k); the model order, 2.
    n_min : int or None
        Shortest horizon N_min > k of (26) (default k + 1).
    check_limits : bool
        Raise if the designed drive forces exceed the drive limits.
    """

    t_final: float = 1.0
    ts: float = 0.002
    ts_design: float = 0.01
    qy: float = 1e6
    qu: float = 1.0
    k: int = 2
    n_min: int | None = None
    check_limits: bool = True

    def __post_init__(self) -> None:
        check_design_period(self.ts_design, self.ts)
        for name in ("t_final", "qy", "qu"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (np.isfinite(v) and v > 0):
                raise ParameterError(f"curve-based {name} must be a number in (0, inf), got {v!r}")
        if not isinstance(self.k, (int, np.integer)) or self.k < 1:
            raise ParameterError(f"curve-based k must be an integer >= 1, got {self.k!r}")
        n_min = self.n_min if self.n_min is not None else self.k + 1
        if not isinstance(n_min, (int, np.integer)) or n_min <= self.k:
            raise ParameterError(f"curve-based n_min must be an integer > k = {self.k} (eq. (26)), got {self.n_min!r}")
        n_max = round(self.t_final / self.ts_design)
        if abs(n_max * self.ts_design - self.t_final) > 1e-9 * self.t_final:
            raise ParameterError(f"curve-based t_final = {self.t_final} s must be a whole multiple of ts_design = {self.ts_design} s")
        if n_max < n_min:
            raise ParameterError(f"curve-based t_final = {self.t_final} s is shorter than n_min = {n_min} design periods")

    @property
    def horizon_min(self) -> int:
        """N_min of (26)."""
        return int(self.n_min if self.n_min is not None else self.k + 1)


def plan_curve_based(model: Model, start: object, end: object, config: CurveBasedConfig | None = None) -> Trajectory:
    """Design a trajectory from ``start`` to ``end`` in time T by GPC, eqs. (25)-(26).

    Parameters
    ----------
    model : Model
        The nominal model (any robot with the common model interface: k platform coordinates,
        nu drives).
    start, end : array_like, shape (k,)
        Start and end platform positions [m, rad] in ``model.output_names`` order, inside the
        workspace; the motion starts at rest.
    config : CurveBasedConfig

    Returns
    -------
    Trajectory
        Samples 0 ... T/ts at ts: positions, velocities, accelerations of the nominal model under
        the designed forces, ``force`` F (held over each sample; 0 at the last) and ``drive_force``
        u = distribute(y, F) (6), in the model's platform coordinates (phi as psi). ``meta``: end
        error [m] and end speed [m/s] of (x, z) (and ``end_orientation_error`` [rad],
        ``end_rotation_rate`` [rad/s] of phi), effort sum ||F||^2 Ts [N^2 s], peak drive input
        [N or N m], the outputs and drive units.

    Raises
    ------
    WorkspaceError
        A point (start, end, or a designed sample) outside the workspace.
    ParameterError
        Invalid configuration, or a time T too short for the drive limits.
    """
    c = config if config is not None else CurveBasedConfig()
    y0 = check_point(model, start, "curve-based start")
    y_end = check_point(model, end, "curve-based end")
    n_max = int(round(c.t_final / c.ts_design))
    sub = int(round(c.ts_design / c.ts))
    ny = model.n_outputs
    c_out = output_matrix(ny)  # C = [I 0] of (10)
    y, yd = y0.copy(), np.zeros(ny)
    forces = np.empty((n_max, ny))
    w = np.tile(y_end, (c.k, 1))  # w = end point on the penalised rows, eq. (25)
    for j in range(n_max):
        n = max(n_max - j, c.horizon_min)  # eq. (26): N = N_max, N_max - 1, ..., N_min
        terms = model_terms(model, y, yd)
        a, b = linear_model(model, y, yd, c.ts_design, terms)  # (7)-(10) at the current state
        h, p = output_markov(a, b, c_out, n)  # Markov parameters C A^m B and C A^(m+1), (11)-(12)
        # Criterion (25): only the last k outputs penalised, N_o = N - k: only their rows are built.
        u = solve_penalised(h, p, np.concatenate([y, yd]), np.arange(n - c.k, n), w, c.qy, c.qu)
        forces[j] = u[:ny]
        y, yd = design_step(model, y, yd, forces[j], c.ts_design, sub, terms)
        model.check_workspace(y, f"curve-based design sample {j + 1}")
    traj = resample_design(model, y0, forces, c.ts_design, c.ts, {})
    pos, vel, _ = traj.platform(model.output_names)
    xz = [model.output_names.index(a) for a in ("x", "z")]
    meta = {
        "planner": "curve-based",
        "start": y0.tolist(),
        "end": y_end.tolist(),
        "final_time": float(traj.t[-1]),
        "end_error": float(np.linalg.norm(pos[-1, xz] - y_end[xz])),
        "end_speed": float(np.linalg.norm(vel[-1, xz])),
        "effort": float(np.sum(traj.force[:-1] ** 2) * c.ts),
        "peak_drive_force": float(np.max(np.abs(traj.drive_force))),
        "peak_acceleration": float(np.max(np.linalg.norm(traj.acceleration, axis=1))),
        "outputs": list(model.output_names),
        "drive_units": list(model.drive_units),
        "config": asdict(c),
    }
    if "phi" in model.output_names:
        i = model.output_names.index("phi")
        meta.update(end_orientation_error=float(abs(pos[-1, i] - y_end[i])), end_rotation_rate=float(abs(vel[-1, i])))
    if c.check_limits:
        check_drive_limits(model, traj.drive_force, f"curve-based design: T = {c.t_final} s is too short for the drive limits")
    return traj.with_meta(**meta)
