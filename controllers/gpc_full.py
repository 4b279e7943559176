"""GPC generating full control actions (registry name ``"gpc"``).

At every sampling instant k:

1. the state X(k) = [y(k), y'(k)] is formed from the measured platform position and the
   backward difference y'(k) = (y(k) - y(k-1)) / Ts (zero at the first step: runs start at rest);
2. the nominal model (5) ``y'' = f(y, y') + g(y) F`` is linearized by differences (7)-(9) into
   ``X' = A_c(X) X + B_c F``, ``B_c = [0; g(y)]``;
3. it is discretized exactly (zero-order hold) into (10);
4. the equations of predictions (11)-(12) and the criterion (17)-(19) give the resultant
   F(k) on the platform (a total force incl. gravity: F = 0 holds the platform at rest);
5. the drive forces follow from the minimum-norm distribution (6), ``u = model.distribute(y, F)``.

With ``design="drives"`` the three drive forces are designed directly instead (the remark
under (19)): the input matrix becomes ``B_c = [0; g J^T]`` (rank 2 with 3 inputs) acting on the
drive forces beyond the gravity compensation ``u_g = distribute(y, 0)``; the orthogonal-triangular
solution returns the minimum-norm (hence internal-force-free) forces, ``u = u_g + ũ``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers import gpc
from controllers.base import ReferenceWindow, register
from controllers.linearization import DEFAULT_EPSILON, difference_linearization
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model import RobotModel
from sliding_star.plant import Measurement

__all__ = ["GPCConfig", "FullActionGPC", "check_ts", "window_positions"]

DESIGNS = ("force", "drives")


def check_ts(ts: float) -> float:
    """Validate a sampling period Ts [s] (finite, > 0) and return it as float."""
    if isinstance(ts, bool) or not isinstance(ts, (int, float, np.floating)) or not (np.isfinite(ts) and ts > 0):
        raise ParameterError(f"sampling period Ts must be a number of seconds in (0, inf), got {ts!r}")
    return float(ts)


def window_positions(reference: ReferenceWindow, n: int) -> np.ndarray:
    """w(k+1) ... w(k+N) (N, 2) from a window, holding the last sample if the window is shorter."""
    w = np.asarray(reference.position, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 1:
        raise ParameterError(f"reference window positions must have shape (N, 2), got {w.shape}")
    if w.shape[0] >= n:
        return w[:n]
    return np.vstack([w, np.repeat(w[-1:], n - w.shape[0], axis=0)])


@dataclass(frozen=True)
class GPCConfig:
    """Parameters of both GPC controllers.

    Attributes
    ----------
    n : int
        Prediction horizon N >= 1 [samples].
    n_o : int
        Initial insensitivity N_o in [0, N-1].
    n_u : int or None
        Control horizon N_u in [1, N]; None means N.
    qy : float
        Output penalization Q̄_y (square-root weight) [1/m], >= 0.
    qu : float
        Input penalization Q̄_u (square-root weight) on F [1/N] (full actions) or on the
        increments of F (incremental), >= 0. Defaults: 3e-6 (full actions; 3e-7 already
        limit-cycles on the ideal plant), 3e-5 for the incremental GPC (1e-6 diverges).
    design : {"force", "drives"}
        Design the resultant F (2) and distribute it by (6), or the three drive forces directly.
    eps : float
        Replacement of zero velocity components in the difference linearization [m/s], > 0.
    """

    n: int = 20
    n_o: int = 0
    n_u: int | None = None
    qy: float = 1.0
    qu: float = 3e-6
    design: str = "force"
    eps: float = DEFAULT_EPSILON
    n_u_eff: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        n, n_o, n_u = gpc.validate_horizons(self.n, self.n_o, self.n_u)
        object.__setattr__(self, "n_u_eff", n_u)
        for name in ("qy", "qu"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"penalization {name} must be a number in [0, inf), got {v!r}")
        if self.qy == 0:
            raise ParameterError("penalization qy must be in (0, inf) for a controller (0 ignores the reference)")
        if self.design not in DESIGNS:
            raise ParameterError(f"design must be one of {DESIGNS}, got {self.design!r}")
        if not (isinstance(self.eps, (int, float)) and np.isfinite(self.eps) and self.eps > 0):
            raise ParameterError(f"eps must be a number in (0, inf) m/s, got {self.eps!r}")


class FullActionGPC:
    """Full-action GPC on model (10) from (5), linearized and discretized at every step.

    Parameters
    ----------
    config : GPCConfig
    """

    def __init__(self, config: GPCConfig | None = None) -> None:
        self.config = config if config is not None else GPCConfig()
        self.horizon = self.config.n
        self._model: RobotModel | None = None
        self._ts = 0.0

    # ----------------------------------------------------------------------------- protocol
    def reset(self, model: RobotModel, ts: float) -> None:
        """Prepare a run with the nominal model and the sampling period Ts [s]."""
        self._model = model
        self._ts = check_ts(ts)
        cfg = self.config
        self._nu = 2 if cfg.design == "force" else 3
        n, n_u = cfg.n, cfg.n_u_eff
        self._qy = np.full(n * 2, float(cfg.qy))
        self._qu = np.full(n_u * self._nu, float(cfg.qu))
        self._y_hist: list[np.ndarray] = []  # y(k-1), y(k-2) for backward differences
        self._reset_memory()

    def _reset_memory(self) -> None:
        """Hook for subclasses (incremental GPC keeps the previous control action)."""

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive forces u(k) (3,) [N] from the measurement at step k and w(k+1 ... k+N)."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        y = np.asarray(measurement.y, dtype=float)
        if y.shape != (2,) or not np.all(np.isfinite(y)):
            raise NumericalError(f"GPC: measured platform position must be 2 finite numbers, got {y!r} at step {k}")
        w = window_positions(reference, self.config.n)
        u = self._control(y, w)
        self._y_hist = [y, *self._y_hist[:1]]
        if not np.all(np.isfinite(u)):
            raise NumericalError(f"GPC: non-finite drive forces at step {k} (t = {measurement.t:.4f} s)")
        return u

    # ----------------------------------------------------------------------------- internals
    def _velocity(self, y: np.ndarray, back: int = 0) -> np.ndarray:
        """Backward-difference velocity at k - back [m/s] (zero before enough samples)."""
        hist = [y, *self._y_hist]
        if len(hist) < back + 2:
            return np.zeros(2)
        return (hist[back] - hist[back + 1]) / self._ts

    def _discrete_model(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Exact ZOH discretization (A (4,4), B (4,nu)) of the linearized (5) at X = [y, yd].

        Also returns what ``_to_drives`` needs at this y: (J (3,2), F_g (2,)).
        """
        model = self._model
        f_x, g_y = model.dynamics(y, yd)  # eq. (5)
        lin = difference_linearization(self._f, y, yd, f_x=f_x, eps=self.config.eps)  # (7)-(9)
        jac = model.drive_jacobian(y)  # J = dq/dy, R^T T = J^T
        f_g = model.gravity_force(y)  # F_g, eq. (4)
        b_c = np.zeros((4, self._nu))
        if self.config.design == "force":
            b_c[2:] = g_y  # input F, eq. (5)
        else:
            b_c[2:] = g_y @ jac.T  # drive forces beyond gravity compensation: F = J^T u, eq. (4)
        a, b = gpc.zoh_discretize(lin.a_c, b_c, self._ts)  # (9) -> (10)
        return a, b, (jac, f_g)

    def _f(self, y: np.ndarray, yd: np.ndarray) -> np.ndarray:
        return self._model.dynamics(y, yd)[0]

    def _solve(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """First move of the criterion (17)-(19) on (A, B, C) from state x."""
        cfg = self.config
        f, g = gpc.prediction_matrices(a, b, c, cfg.n)  # eqs. (11)-(12)
        v = gpc._solve(f, g, x, w.reshape(-1), self._qy, self._qu, cfg.n, 2, self._nu, cfg.n_o, cfg.n_u_eff)
        return v[: self._nu]

    def _to_drives(self, designed: np.ndarray, terms: tuple) -> np.ndarray:
        """Drive forces (3,) [N]: distribution (6) of F, or gravity compensation + designed u."""
        jac, f_g = terms
        if self.config.design == "force":
            return jac @ np.linalg.solve(jac.T @ jac, designed - f_g)  # eq. (6)
        return jac @ np.linalg.solve(jac.T @ jac, -f_g) + designed  # eq. (6) with F = 0, plus ũ

    _C = np.hstack([np.eye(2), np.zeros((2, 2))])

    def _control(self, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        yd = self._velocity(y)
        a, b, terms = self._discrete_model(y, yd)
        x = np.concatenate([y, yd])
        designed = self._solve(a, b, self._C, x, w)
        return self._to_drives(designed, terms)


@register("gpc")
def make_gpc(
    n: int = 20,
    n_o: int = 0,
    n_u: int | None = None,
    qy: float = 1.0,
    qu: float = 3e-6,
    design: str = "force",
    eps: float = DEFAULT_EPSILON,
) -> FullActionGPC:
    """Full-action GPC; parameters as in ``GPCConfig``."""
    return FullActionGPC(GPCConfig(n=n, n_o=n_o, n_u=n_u, qy=qy, qu=qu, design=design, eps=eps))
