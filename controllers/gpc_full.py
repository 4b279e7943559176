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

Fast path (issue 7; ``use_fast_path``, on by default): the same steps with the model evaluated once
per step in closed form (``RobotModel.evaluate``), the difference linearization on that
evaluation (``velocity_matrix_2``), the discretization and prediction matrices in closed form
(``gpc.SecondOrderPredictor``) and the criterion on a fixed structure
(``gpc.StackedCriterion``). The straightforward route (``_control_reference``) is kept as the
reference and the fallback; both agree to rounding (``tests/test_fast_path.py``).

Drive faults (``fault_aware=True``): told by ``notify_fault(drive, kind)``, the controller
stops using the failed drive: the rows of J of failed drives are zeroed, so the distribution (6)
and the drive-force design run over the two remaining drives (``controllers.faults``; on the
fast path ``ModelTerms.restricted``).

Saturation inside the optimisation (``bounds=True``, with ``design="drives"``): the designed
forces ũ beyond the gravity compensation u_g are bounded by ``-limit - u_g <= ũ <= limit - u_g``
over the whole control horizon and the criterion (17)-(19) is solved by bounded least squares
on its square-root form (``gpc.solve_criterion_bounded``). The drive-force design is the one
where the limits are a box on the unknowns; with the F design (6) they would be a polytope in F.
Because the robot is redundant, a saturated drive's share is moved onto the others (internal
force is spent only when it helps), which clipping after the fact cannot do.
Bounds take the straightforward route (``_control_reference``).

Measurement delay (``delay``): a reading d samples old gives X(k-d), not X(k). The controller
knows the control actions it designed since, so it predicts the present state with its model
before the criterion, the standard compensation of a known dead time in predictive control:

    X̂(k) = A^d X(k-d) + sum_{j=1..d} A^(d-j) B v(k-d+j-1)                              (10)-(11)

with (A, B) the model (10) linearized at the delayed state and v the designed inputs (F, or the
drive forces beyond gravity; the increments ũ and the model (14) for the incremental GPC).
By default (``delay=None``) d is the age of each reading, from its time stamp
``Measurement.t`` against the controller's own clock (d = round(((k - k0) Ts - (t - t0)) / Ts),
k0 and t0 those of the first step after ``reset``): d = 0 on a plant without delay, which
runs exactly as before. ``delay=0`` switches the compensation off, an integer d > 0 assumes a
fixed delay (in the first d steps of a run: the number of steps so far, as a sensor that
repeats its first reading gives). With d > 0 the fast path predicts with (A, B) of (10) in
closed form (``gpc.SecondOrderPredictor.discrete``), the straightforward route with ``expm``.

With ``design="drives"`` the three drive forces are designed directly instead (the remark
under (19)): the input matrix becomes ``B_c = [0; g J^T]`` (rank 2 with 3 inputs) acting on the
drive forces beyond the gravity compensation ``u_g = distribute(y, 0)``; the orthogonal-triangular
solution returns the minimum-norm (hence internal-force-free) forces, ``u = u_g + ũ``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from controllers import gpc
from controllers.base import ReferenceWindow, register
from controllers.faults import ActiveDrives
from controllers.linearization import DEFAULT_EPSILON, difference_linearization, velocity_matrix_2
from sliding_star.compiled import kernels
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model import RobotModel
from sliding_star.plant import Measurement

__all__ = ["GPCConfig", "FullActionGPC", "check_ts", "window_positions"]

DESIGNS = ("force", "drives")
#: Largest measurement delay the GPC compensates [samples] (the sensors' documented range).
MAX_DELAY = 20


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
    fault_aware : bool
        Act on ``notify_fault``: redistribute over the remaining drives (default False: the
        controller does not know of faults).
    bounds : bool
        Bound the drive forces inside the optimisation (needs ``design="drives"``, full-action
        GPC only); default False: the drives clip whatever is asked.
    delay : int or None
        Measurement delay compensated by prediction [samples], in [0, 20]; None (default): the
        age of each reading from its time stamp; 0: no compensation.
    """

    n: int = 20
    n_o: int = 0
    n_u: int | None = None
    qy: float = 1.0
    qu: float = 3e-6
    design: str = "force"
    eps: float = DEFAULT_EPSILON
    fault_aware: bool = False
    bounds: bool = False
    delay: int | None = None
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
        for name in ("fault_aware", "bounds"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.bounds and self.design != "drives":
            raise ParameterError('bounds = true needs design = "drives" (the limits are a box on the drive forces)')
        d = self.delay
        if d is not None and (isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= MAX_DELAY):
            raise ParameterError(f"delay must be a whole number of samples in [0, {MAX_DELAY}] (or None: from the "
                                 f"time stamps), got {d!r}")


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
        #: Use the closed-form fast path (True) or the straightforward reference route (False).
        self.use_fast_path = True
        #: Run the fast path compiled (``sliding_star._kernels``) where it is built; same results.
        self.use_compiled = True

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
        self.drives = ActiveDrives(cfg.fault_aware)
        self._limit = np.asarray(model.geometry.force_limit, dtype=float)
        self._criterion = gpc.StackedCriterion(n, 2, self._nu, cfg.n_o, n_u, self._qy, self._qu)
        self._predictor = gpc.SecondOrderPredictor(n, incremental=self._incremental)
        self._designed: deque[np.ndarray] = deque(maxlen=MAX_DELAY)  # v(k-20) ... v(k-1)
        self._clock0: tuple[int, float] | None = None  # (k0, t0) of the first step
        self._age = 0
        self._reset_memory()
        # The fast path compiled (sliding_star._kernels), on the same predictor and criterion.
        self._kernel = None
        crit = self._criterion
        if model.kernel is not None and crit.full_rank and not cfg.bounds:
            common = crit._qy_common if crit._qy_common is not None else math.nan
            self._kernel = kernels.GPC(model.kernel, n, cfg.n_o, n_u, self._nu, self._incremental, self._ts,
                                       float(cfg.eps), self._predictor._coef, crit.qy, crit.qu, common)

    _incremental = False

    def _reset_memory(self) -> None:
        """Hook for subclasses (incremental GPC keeps the previous control action)."""
        self._action = None

    def notify_fault(self, drive: int, kind: str) -> None:
        """Drive ``drive`` (1..3) has failed (``kind``: ``"zero"`` or ``"stuck"``). With
        ``fault_aware`` the controller redistributes over the remaining drives from now on;
        without, it notes the fault and carries on as before."""
        self.drives.notify(drive, kind)

    def _reference_route(self) -> bool:
        """Whether an option needs the straightforward route (bounds)."""
        return self.config.bounds

    def _measurement_age(self, k: int, t: float) -> int:
        """Samples d between the reading (taken at t) and now (step k), see the module docstring.

        Raises
        ------
        NumericalError
            If the time stamps give an age outside [0, MAX_DELAY] (a clock that does not
            match the steps).
        """
        if self.config.delay is not None:  # fixed; before d steps the first reading is the oldest
            return min(self.config.delay, len(self._designed))
        if self._clock0 is None:
            self._clock0 = (int(k), float(t))
        k0, t0 = self._clock0
        lag = ((k - k0) * self._ts - (t - t0)) / self._ts
        if not (math.isfinite(lag) and -0.5 < lag < MAX_DELAY + 0.5):
            raise NumericalError(f"GPC: the measurement at step {k} is {lag:.3g} samples old by its time stamp "
                                 f"t = {t!r} s (expected 0 ... {MAX_DELAY}); pass delay = d explicitly")
        return int(round(lag))

    def _inputs_since(self) -> np.ndarray:
        """The inputs designed since a reading d = ``_age`` samples old (d, nu), oldest first;
        zeros for the steps before the first (the run started at rest)."""
        past = np.zeros((self._age, self._nu))
        since = list(self._designed)[-self._age:] if self._age else []
        if since:
            past[self._age - len(since):] = since
        return past

    def _present_state(self, a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
        """X̂(k) from the state X(k-d) of a reading d = ``_age`` samples old and the inputs
        designed since (``_inputs_since``)."""
        for v in self._inputs_since():
            x = a @ x + b @ v  # X(j+1) = A X(j) + B v(j), eq. (10), self-inserted as in (11)
        return x

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive forces u(k) (3,) [N] from the measurement at step k and w(k+1 ... k+N)."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        y = np.asarray(measurement.y, dtype=float)
        if y.shape != (2,) or not all(map(math.isfinite, y.tolist())):
            raise NumericalError(f"GPC: measured platform position must be 2 finite numbers, got {y!r} at step {k}")
        w = reference.position
        if not (type(w) is np.ndarray and w.dtype == np.float64 and w.shape == (self.horizon, 2)):
            w = window_positions(reference, self.config.n)
        self._age = age = self._measurement_age(k, float(measurement.t))
        hist = self._y_hist
        if self._kernel is not None and self.use_compiled and self.use_fast_path:
            p = hist[0] if hist else y
            past = self._inputs_since() if age else None  # a delayed reading, eqs. (10)-(11)
            mask = None if self.drives.all_active else self.drives.mask  # fault_aware, drives lost
            out = self._kernel.step(y, p, hist[1] if len(hist) > 1 else p, w, self._action, past, mask)  # or None
            if out is not None:  # None: the kernel declines, the Python code decides
                self._y_hist = [y, hist[0]] if hist else [y]
                u, designed = out
                self._designed.append(designed)
                return u
        u = self._control(y, w)
        self._y_hist = [y, hist[0]] if hist else [y]
        if not math.isfinite(sum(u.tolist())):  # NaN or inf in any component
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
        jac = self.drives.restrict(model.drive_jacobian(y))  # J = dq/dy, R^T T = J^T (active rows)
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
        if cfg.bounds and self._bounds is not None:
            lower, upper = self._bounds
            v = gpc.solve_criterion_bounded(f, g, x, w.reshape(cfg.n, 2), float(cfg.qy), float(cfg.qu), cfg.n_o,
                                            cfg.n_u_eff, lower, upper)  # (17)-(19) with bounds
            return v[: self._nu]
        v = gpc._solve(f, g, x, w.reshape(-1), self._qy, self._qu, cfg.n, 2, self._nu, cfg.n_o, cfg.n_u_eff)
        return v[: self._nu]

    def _to_drives(self, designed: np.ndarray, terms: tuple) -> np.ndarray:
        """Drive forces (3,) [N]: distribution (6) of F, or gravity compensation + designed u."""
        jac, f_g = terms
        if self.config.design == "force":
            return jac @ np.linalg.solve(jac.T @ jac, designed - f_g)  # eq. (6)
        return jac @ np.linalg.solve(jac.T @ jac, -f_g) + designed  # eq. (6) with F = 0, plus ũ

    _C = np.hstack([np.eye(2), np.zeros((2, 2))])

    _bounds: tuple[np.ndarray, np.ndarray] | None = None

    def _control(self, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        if not self.use_fast_path or self._reference_route():
            return self._control_reference(y, w)
        yd = self._velocity(y)
        v0, v1 = yd.tolist()
        fast = self._fast_prediction(y, v0, v1, (v0, v1), y.tolist())
        if fast is None:
            return self._control_reference(y, w)
        terms, free, h, h_sum = fast
        free = free.reshape(-1)  # F X(k) = y + Ts φ1 S_j y', eq. (12)
        v = self._criterion.solve(h, h_sum, free, w.reshape(-1))  # eqs. (17)-(19)
        self._designed.append(v[: self._nu].copy())
        return self._to_drives_fast(v[: self._nu], terms)

    def _control_reference(self, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The straightforward route: public model methods, expm, prediction_matrices, _solve."""
        yd = self._velocity(y)
        a, b, terms = self._discrete_model(y, yd)
        x = self._present_state(a, b, np.concatenate([y, yd]))  # X(k) (predicted if the reading is old)
        if self.config.bounds:
            jac, f_g = terms
            u_g = jac @ np.linalg.solve(jac.T @ jac, -f_g)  # gravity compensation, eq. (6) with F = 0
            self._bounds = (-self._limit - u_g, self._limit - u_g)  # box on ũ = u - u_g
        designed = self._solve(a, b, self._C, x, w)
        self._designed.append(designed)
        return self._to_drives(designed, terms)

    # ------------------------------------------------------------------------------ fast path
    def _fast_prediction(
        self, y: np.ndarray, v0: float, v1: float, d: tuple[float, float], y_f: tuple[float, float],
        d1: tuple[float, float] = (0.0, 0.0),
    ) -> tuple | None:
        """Model terms and the closed-form prediction at X = [y, y'], or None (fallback)."""
        terms = self._model.evaluate(y)  # f, g, F_g, J in one pass, eqs. (2)-(5)
        if not self.drives.all_active:  # fault_aware, drives lost: their rows of J zeroed, (4), (6)
            terms = terms.restricted(self.drives.mask)
        f_x = terms.f(v0, v1)  # eq. (5)
        a2 = velocity_matrix_2(terms.f, v0, v1, f_x, self.config.eps)  # eqs. (7)-(9)
        g11, g12, g22 = terms.g
        if self._nu == 2:
            bg = [[g11, g12], [g12, g22]]  # B_c = [0; g(y)], eq. (5)
        else:  # B_c = [0; g J^T]: drive forces beyond gravity compensation, eq. (4)
            bg = [[g11 * jx + g12 * jz for jx, jz in terms.jq], [g12 * jx + g22 * jz for jx, jz in terms.jq]]
        if self._age:  # a reading d samples old: the present state from the model (10) in closed form
            ab = self._predictor.discrete(a2, bg, self._ts)
            if ab is None:
                return None
            d, y_f, d1 = self._present_fast(*ab, d, y_f, d1)
        pred = self._predictor.markov(a2, bg, self._ts, d, y_f, d1)  # eqs. (10)-(12)
        if pred is None:
            return None
        return (terms, *pred)

    def _present_fast(self, a: np.ndarray, b: np.ndarray, d: tuple, y_f: tuple, d1: tuple) -> tuple:
        """(d, y_f, d1) of ``markov`` at the present state X̂(k) = [ŷ, ŷ'] predicted from the
        delayed X(k-d) = [y_f, d] (``_present_state``, model (10))."""
        x = self._present_state(a, b, np.array([*y_f, *d]))
        return (float(x[2]), float(x[3])), (float(x[0]), float(x[1])), d1

    def _to_drives_fast(self, designed: np.ndarray, terms) -> np.ndarray:
        """``_to_drives`` on the one-pass model terms, eq. (6)."""
        if self._nu == 2:
            return np.array(terms.distribute(float(designed[0]), float(designed[1])))  # eq. (6)
        return np.array(terms.distribute(0.0, 0.0)) + designed  # eq. (6) with F = 0, plus ũ


@register("gpc")
def make_gpc(
    n: int = 20,
    n_o: int = 0,
    n_u: int | None = None,
    qy: float = 1.0,
    qu: float = 3e-6,
    design: str = "force",
    eps: float = DEFAULT_EPSILON,
    fault_aware: bool = False,
    bounds: bool = False,
    delay: int | None = None,
) -> FullActionGPC:
    """Full-action GPC; parameters as in ``GPCConfig``."""
    return FullActionGPC(GPCConfig(n=n, n_o=n_o, n_u=n_u, qy=qy, qu=qu, design=design, eps=eps,
                                   fault_aware=fault_aware, bounds=bounds, delay=delay))
