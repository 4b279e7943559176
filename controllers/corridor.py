"""On-line range-space control: incremental GPC that keeps its predicted outputs inside a corridor.

The range-space design of the paper (section 4.2.2, (27)-(28)) plans a trajectory through a
corridor r_a <= y <= r_b off-line; the paper's conclusion names range-space predictive control
achieved on-line as the interesting next step. This controller does it in the loop: at every
sampling instant k the corridor over the horizon comes with the reference window
(``ReferenceWindow.lower``, ``upper``) and the bounds on the predicted outputs enter the
optimisation of (17)-(19) as linear inequalities,

    min  sum_j ||qy (ŷ(k+j) - w(k+j))||^2 + sum_j ||qu Δu(k+j-1)||^2                (17)-(19)
    s.t. r_a(k+j) + margin <= ŷ(k+j) <= r_b(k+j) - margin,       j = 1 ... N         (outputs)
         -u_max <= drive forces at k+j <= u_max,                 j = 0 ... N-1       (drives)

with w the corridor's centre and Ŷ = F X̃ + G ΔU the predictions (11)-(12) of the incremental
model (14): the integrator of (13)-(16) carries a constant unknown force (a push on the
platform, friction, a payload) into the prediction through the measured motion, so the bounds
hold on the plant and not only on the model. The designed input u is accumulated,
u(k+j) = u(k-1) + Δu(k) + ... + Δu(k+j) (16), so the drive limits are rows of the same
inequality system:

* ``design="drives"`` (default): u are the nu drive inputs beyond the gravity compensation
  u_g = distribute(y, 0) (input matrix ``[0; g J^T]``, the remark under (19)); the drive forces
  are u_g + u, and a saturated drive's share moves onto the others through an internal force
  (on a redundant robot, nu > k).
  Before each step u(k-1) is re-projected on range(J(y(k))) (increments designed at earlier y
  would sum to an internal force); a saturated step designs its internal force in its increment.
* ``design="force"``: u is the resultant F, the drive forces ``P (F - F_g)`` with
  ``P = J (J^T J)^-1`` at the current y (the distribution (6)).

The QP is solved by the dual active-set method of ``controllers.qp`` on the square-root form
(19): when no bound is active it costs one unbounded solve.

If no input keeps the prediction inside (a push stronger than the drives, or one seen too late
to brake within the limits over the horizon), the output bounds of the first steps are released
in turn (from step N/4, N/2, then none) and the step is counted in ``released``. With
``keep_corridor=False`` the same controller tracks the centre (the same criterion, model and
drive limits, without the output bounds): the baseline of the comparison.

It runs on any robot through the model protocol (``sliding_star.model.protocol.Model``): k
platform outputs y (x, z; x, z, phi; x, y, z; or a user's file's), nu drives of either kind
(forces [N] or torques [N m]). The corridor bounds the outputs the reference's corridor gives
(x and z, ``Trajectory.corridor``); an output it does not bound (y, phi: bounds -inf, inf) has no
inequality and is tracked to the window's centre by the criterion only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sliding_star.controllers import gpc
from sliding_star.controllers.api import ReferenceWindow, check_ts, window_positions
from sliding_star.controllers.linearization import DEFAULT_EPSILON, difference_linearization
from sliding_star.controllers.qp import Constraints, QPStatus, output_constraints, solve_least_squares_qp
from sliding_star.controllers.registry import register
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement

__all__ = ["CorridorConfig", "CorridorGPC"]

DESIGNS = ("drives", "force")

#: Default square-root penalization of the force increments [1/N]: a soft tuning (the stiff
#: ``gpc-incremental`` default is 3e-5), so that the corridor, not the centre line, is what holds.
CORRIDOR_QU = 1.5e-3
#: Default tightening of the bounds [m]: the model does not know a push's onset, and the first
#: saturated steps after it overshoot a bound by about 12 um without it (``corridor_control``).
CORRIDOR_MARGIN = 1e-4


@dataclass(frozen=True)
class CorridorConfig:
    """Parameters of the corridor controller.

    Attributes
    ----------
    n : int
        Prediction (= control) horizon N >= 1 [samples].
    qy : float
        Square-root penalization of the distance to the corridor's centre [1/m, 1/rad], > 0.
    qu : float
        Square-root penalization of the input increments [1/N, 1/(N m)], > 0.
    margin : float
        The bounds are tightened by this on each side [m, rad as the output], >= 0.
    keep_corridor : bool
        Bound the predicted outputs (default True); False: track the centre only.
    force_limits : bool
        Bound the drive forces inside the optimisation (default True).
    design : {"drives", "force"}
        Design the nu drive inputs beyond the gravity compensation directly (default: a
        saturated drive's share can move onto the others through an internal force), or the
        resultant F distributed by (6).
    eps : float
        Replacement of zero velocity components in the difference linearization [m/s], > 0.
    """

    n: int = 20
    qy: float = 1.0
    qu: float = CORRIDOR_QU
    margin: float = CORRIDOR_MARGIN
    keep_corridor: bool = True
    force_limits: bool = True
    design: str = "drives"
    eps: float = DEFAULT_EPSILON

    def __post_init__(self) -> None:
        gpc.validate_horizons(self.n, 0, None)
        for name, strict in (("qy", True), ("qu", True), ("margin", False), ("eps", True)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v) or \
                    (v <= 0 if strict else v < 0):
                raise ParameterError(f"corridor GPC {name} must be a number in {'(0' if strict else '[0'}, inf), got {v!r}")
        for name in ("keep_corridor", "force_limits"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"corridor GPC {name} must be true or false, got {getattr(self, name)!r}")
        if self.design not in DESIGNS:
            raise ParameterError(f"corridor GPC design must be one of {DESIGNS}, got {self.design!r}")


class CorridorGPC:
    """Incremental GPC with the corridor and the drive limits as inequalities (module docstring).

    Attributes
    ----------
    released : int
        Steps of the last run at which the output bounds of the first steps had to be released.
    active : int
        Steps at which an inequality was active.
    """

    def __init__(self, config: CorridorConfig | None = None) -> None:
        self.config = config if config is not None else CorridorConfig()
        self.horizon = self.config.n
        self._model: Model | None = None
        self.released = 0
        self.active = 0

    def reset(self, model: Model, ts: float) -> None:
        """Prepare a run with the nominal model and the sampling period Ts [s].

        Any robot of the model protocol: k = ``model.n_outputs`` outputs, nu = ``model.n_drives``
        drives (nu >= k).
        """
        self._model = model
        self._ts = check_ts(ts)
        self._k = int(model.n_outputs)
        self._limit = np.asarray(model.force_limit, dtype=float)
        self._y_hist: list[np.ndarray] = []
        self._nu = int(model.n_drives) if self.config.design == "drives" else self._k
        # u(k-1) of (16): the drive inputs beyond gravity compensation, or F (F = 0 holds the platform at rest).
        self._action = np.zeros(self._nu)
        self.released = 0
        self.active = 0

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive inputs u(k) (nu,) [N, N m] from the measurement at step k and the window (with its corridor)."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        y, dof = np.asarray(measurement.y, dtype=float), self._k
        if y.shape != (dof,) or not np.all(np.isfinite(y)):
            raise NumericalError(f"corridor GPC: measured platform position must be {dof} finite numbers, got {y!r} "
                                 f"at step {k}")
        n = self.config.n
        w = window_positions(reference, n, dof)
        bounds = self._bounds(reference, n) if self.config.keep_corridor else None
        hist = [y, *self._y_hist]
        self._y_hist = hist[:2]
        v_k = (hist[0] - hist[1]) / self._ts if len(hist) > 1 else np.zeros(dof)
        v_prev = (hist[1] - hist[2]) / self._ts if len(hist) > 2 else np.zeros(dof)
        a_t, b_t, jac, f_g = self._incremental_model(y, v_k)
        x = np.concatenate([y, v_k, (v_k - v_prev) / self._ts])  # extended state (15)
        if self.config.design == "drives":
            # Increments designed at earlier y sum to an internal force as J turns: keep only the part
            # of u(k-1) in range(J(y)) (a saturated step designs its internal force in its increment).
            self._action = jac @ np.linalg.solve(jac.T @ jac, jac.T @ self._action)
        c = np.hstack([np.eye(dof), np.zeros((dof, 2 * dof))])
        f, g = gpc.prediction_matrices(a_t, b_t, c, n)  # eqs. (11)-(12)
        dv = self._solve(f, g, x, w, bounds, jac, f_g)
        self._action = self._action + dv[: self._nu]  # u(k) = u(k-1) + Δu(k), eq. (16)
        if self.config.design == "force":
            u = jac @ np.linalg.solve(jac.T @ jac, self._action - f_g)  # eq. (6)
        else:
            u = jac @ np.linalg.solve(jac.T @ jac, -f_g) + self._action  # u_g, eq. (6) with F = 0, plus u
        if not np.all(np.isfinite(u)):
            raise NumericalError(f"corridor GPC: non-finite drive forces at step {k} (t = {measurement.t:.4f} s)")
        return u

    def _bounds(self, reference: ReferenceWindow, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The corridor over the horizon (N, k) each, tightened by the margin (-inf, inf where unbounded)."""
        if reference.lower is None or reference.upper is None:
            raise ParameterError("corridor GPC needs a reference with a corridor (lower and upper bounds); "
                                 "use a [reference] planner that gives one, e.g. planner = \"corridor\"")
        lo = window_positions(ReferenceWindow(reference.lower, reference.lower, reference.lower), n, self._k)
        hi = window_positions(ReferenceWindow(reference.upper, reference.upper, reference.upper), n, self._k)
        m = self.config.margin
        if np.any(hi - lo < 2.0 * m):
            raise ParameterError(f"corridor GPC margin {m:g}: the corridor is narrower than 2 margin "
                                 f"({float(np.min(hi - lo)):.4g} m) somewhere in the horizon")
        return lo + m, hi - m

    def _incremental_model(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, ...]:
        """Ã (3k, 3k), B̃ (3k, nu) of (14) from the ZOH model (10) of the linearized (5), and J, F_g at y."""
        model, ts, dof = self._model, self._ts, self._k
        f_x, g_y = model.dynamics(y, yd)  # eq. (5)
        lin = difference_linearization(lambda p, v: model.dynamics(p, v)[0], y, yd, f_x=f_x,
                                       eps=self.config.eps)  # (7)-(9)
        jac = model.drive_jacobian(y)
        b_c = np.zeros((2 * dof, self._nu))
        b_c[dof:] = g_y if self.config.design == "force" else g_y @ jac.T  # input F (5), or drives: F = J^T u (4)
        a, b = gpc.zoh_discretize(lin.a_c, b_c, ts)  # (9) -> (10)
        a_t = np.zeros((3 * dof, 3 * dof))  # eq. (14)
        a_t[:dof, :dof] = np.eye(dof)
        a_t[:dof, dof:] = a[:dof] * ts
        a_t[dof:, dof:] = a
        b_t = np.vstack([b[:dof], b / ts])
        return a_t, b_t, jac, model.gravity_force(y)

    def _drive_rows(self, jac: np.ndarray, f_g: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows D, bounds lo, hi of ``-u_max <= u(k+j) <= u_max``, j = 0 ... N-1: ``u = P (F - F_g)``
        (P = J (J^T J)^-1, eq. (6)) or ``u = u_g + action`` (drive design)."""
        p = jac @ np.linalg.inv(jac.T @ jac)
        cumulative = np.tril(np.ones((n, n)))  # u(k+j) - u(k-1) = sum_{i <= j} Δu(k+i), eq. (16)
        if self.config.design == "force":
            d = np.kron(cumulative, p)
            offset = np.tile(p @ (self._action - f_g), n)
        else:
            d = np.kron(cumulative, np.eye(self._nu))
            offset = np.tile(self._action - p @ f_g, n)
        lim = np.tile(self._limit, n)
        return d, -lim - offset, lim - offset

    def _solve(self, f: np.ndarray, g: np.ndarray, x: np.ndarray, w: np.ndarray,
               bounds: tuple[np.ndarray, np.ndarray] | None, jac: np.ndarray, f_g: np.ndarray) -> np.ndarray:
        """The increments Δu (N nu,) of the criterion (19) subject to the corridor and the drive limits."""
        cfg = self.config
        n, nu = cfg.n, self._nu
        stacked = np.vstack([cfg.qy * g, cfg.qu * np.eye(nu * n)])  # [Qy G; Qu], eq. (19)
        rhs = np.concatenate([cfg.qy * (w.reshape(-1) - f @ x), np.zeros(nu * n)])  # [Qy (w - F x); 0]
        rows = [self._drive_rows(jac, f_g, n)] if cfg.force_limits else []
        if bounds is None:
            return self._qp(stacked, rhs, rows)
        d_y, lo_y, hi_y = output_constraints(f, g, x, n, nu, 0.0, 0.0)  # ŷ = F x + G Δu, eq. (12)
        lo_y, hi_y = lo_y + bounds[0].reshape(-1), hi_y + bounds[1].reshape(-1)
        bounded = np.isfinite(lo_y) | np.isfinite(hi_y)  # outputs the corridor bounds (x, z; not y, phi)
        for first in (0, n // 4, n // 2):  # release the first steps' output bounds if infeasible
            keep = bounded.copy()
            keep[: self._k * first] = False
            out = (d_y[keep], lo_y[keep], hi_y[keep])
            res = self._qp(stacked, rhs, rows + [out], accept_infeasible=True)
            if res is not None:
                self.released += first > 0
                return res
        self.released += 1
        return self._qp(stacked, rhs, rows)

    def _qp(self, stacked: np.ndarray, rhs: np.ndarray, rows: list, accept_infeasible: bool = False) -> np.ndarray | None:
        """``min ||stacked v - rhs||`` subject to the stacked rows; None if infeasible (when accepted)."""
        if not rows:
            res = solve_least_squares_qp(stacked, rhs, Constraints.make(stacked.shape[1]))
        else:
            d = np.vstack([r[0] for r in rows])
            cons = Constraints.make(stacked.shape[1], d=d, lo=np.concatenate([r[1] for r in rows]),
                                    hi=np.concatenate([r[2] for r in rows]))
            res = solve_least_squares_qp(stacked, rhs, cons)
        if res.status == QPStatus.INFEASIBLE and accept_infeasible:
            return None
        if res.status != QPStatus.OPTIMAL:
            raise NumericalError(f"corridor GPC: the QP ended with status {res.status.name}")
        self.active += bool(res.active.size)
        return res.x


@register("gpc-corridor")
def make_gpc_corridor(
    n: int = 20,
    qy: float = 1.0,
    qu: float = CORRIDOR_QU,
    margin: float = CORRIDOR_MARGIN,
    keep_corridor: bool = True,
    force_limits: bool = True,
    design: str = "drives",
    eps: float = DEFAULT_EPSILON,
) -> CorridorGPC:
    """On-line range-space control (incremental GPC inside a corridor); parameters as in ``CorridorConfig``."""
    return CorridorGPC(CorridorConfig(n=n, qy=qy, qu=qu, margin=margin, keep_corridor=keep_corridor,
                                      force_limits=force_limits, design=design, eps=eps))
