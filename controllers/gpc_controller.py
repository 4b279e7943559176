"""The GPC controllers: full control actions (``"gpc-full"``, alias ``"gpc"``) and increments of them (``"gpc-incremental"``).

At every sampling instant k:

1. the state X(k) = [y(k), y'(k)] is formed from the measured platform position and a velocity
   estimate (``velocity``, ``controllers.velocity``; zero at the first step: runs start at rest):
   by default ``"disturbance"``, the backward difference advanced by half a sample with the
   acceleration over the last period (the model's under the forces applied over it, corrected
   by what the encoders' second difference says it missed); ``"difference"`` is the backward
   difference y'(k) = (y(k) - y(k-1)) / Ts of (15), the velocity of half a sample ago;
2. the nominal model (5) ``y'' = f(y, y') + g(y) F`` is linearized by differences (7)-(9) into
   ``X' = A_c(X) X + B_c F``, ``B_c = [0; g(y)]``;
3. it is discretized exactly (zero-order hold) into (10);
4. the equations of predictions (11)-(12) and the criterion (17)-(19) give the resultant
   F(k) on the platform (a total force incl. gravity: F = 0 holds the platform at rest);
5. the drive forces follow from the minimum-norm distribution (6), ``u = model.distribute(y, F)``.

Incremental GPC (``GPCConfig(incremental=True)``, (13)-(16)): the integrator of (13) is put
into the model, so the controller removes steady-state errors (friction, unknown payload) by
construction. (13) is the continuous statement "u = integral of ũ"; the plant, however, holds
u constant over each period, so a literal ZOH discretization of (13) (ũ held, u ramping) would
not describe it. The exact ZOH model (10) is differenced instead, the same integrator in
discrete time: ``ΔX(k+1) = A ΔX(k) + B ũ(k)``, with the extended state (15)
X̃(k) = [y(k); ΔX(k)/Ts] = [y, v(k), (v(k) - v(k-1))/Ts] from measured positions only and

    X̃(k+1) = [[I, C A Ts], [0, A]] X̃(k) + [[C B], [B / Ts]] ũ(k),   y = [I 0] X̃      (14)

The control action is accumulated, u(k) = u(k-1) + ũ(k) (16), on the designed quantity; qu
weighs the increments.

``design="drives"`` designs the three drive forces directly (the remark under (19)): the input
matrix becomes ``B_c = [0; g J^T]`` (rank 2 with 3 inputs) acting on the drive forces beyond the
gravity compensation ``u_g = distribute(y, 0)``; the orthogonal-triangular solution returns the
minimum-norm (internal-force-free) forces, ``u = u_g + ũ``. With increments, the accumulated
forces are re-projected on range(J(y)) every step (increments designed at earlier y would
otherwise sum to a small internal force).

Drive faults (``fault_aware=True``): told by ``notify_fault(drive, kind)``, the controller
stops using the failed drive: the rows of J of failed drives are zeroed, so the distribution (6)
and the drive-force design run over the two remaining drives (``controllers.faults``).

Saturation inside the optimisation (``bounds=True``, full actions with ``design="drives"``):
the designed forces ũ are bounded by ``-limit - u_g <= ũ <= limit - u_g`` over the control
horizon and (17)-(19) is solved by bounded least squares on its square-root form
(``gpc.solve_criterion_bounded``: the dual active-set QP on the factor of (19)). Because the
robot is redundant, a saturated drive's share is moved onto the others, which clipping after
the fact cannot do.

Further inequalities inside the optimisation (full actions; the dual active-set QP of
``controllers.qp`` on the stacked system (19), compiled as for the bounds): ``increment_limit``
bounds the drive-force increments ``|u(k+j) - u(k+j-1)|`` (``design="drives"``, u(k-1) the last command,
gravity compensation held at its present value over the horizon), ``output_bounds`` the
predicted platform positions ŷ(k+1) ... ŷ(k+N) to a box.

Measurement delay (``delay``): the present state is predicted from the reading and the inputs
designed since (``controllers.delay``).

Velocity (``velocity``): the model-based estimates of ``controllers.velocity`` use the model
acceleration (4)-(5) at y(k) under the drive forces applied over the last period. Both routes
compute the backward differences of (15) from y(k), y(k-1), y(k-2); with an estimate v̂ they
are given virtual past positions whose differences are the estimate (to rounding). Full
actions: p1 = y(k) - Ts v̂(k), p2 = p1 - Ts v̂(k-1), so X(k) = [y(k), v̂(k)]. Increments: the
state (15) is [y(k), Δy(k)/Ts, Δy'(k)/Ts] with the position difference Δy(k) = y(k) - y(k-1)
measured exactly; only the velocity increment Δy'(k) over the last period is estimated
(``VelocityEstimator.increment``): p1 = y(k-1), p2 = p1 - Δy(k) + Ts Δy'(k). With
``"difference"`` Δy'(k)/Ts is the second difference of the encoders, the acceleration half a
sample late (one-step prediction error about Ts³/2 times the jerk); with ``"disturbance"`` it
is the acceleration over the last period, and at rest under constant forces it is zero
whatever the model's error, so the integrator of (13) still removes offsets.

Backends (``backend``, resolved once in ``reset``): ``"reference"`` runs the steps above as
written (public model methods, ``zoh_discretize``, ``prediction_matrices``, ``solve_criterion``'s
core); ``"compiled"`` runs the whole step, the velocity estimate included (``controllers/c/_estimate.h``,
the kernel keeping the readings, the estimate and the forces applied), in one call of
``sliding_star.controllers._kernels.GPC.control`` (the model in closed
form, criterion (17)-(19) by the square-root Riccati recursion of ``controllers.riccati``;
with bounds, the box checked on its moves first, and only if a bound is violated the stacked
system (19) with ``controllers.predictor``'s series and the dual active-set QP of
``controllers.qp`` on its factor, warm-started from the previous step's active set), the same
forces to 1e-9; ``"auto"`` (default) is compiled where the kernels are built and the
configuration allows it (every qu > 0), else the reference. A step the kernel
declines (the series radius exceeded, a possibly rank-deficient stacked system, a QP without
optimum, a point out of reach) runs on the reference.

A model without a compiled kernel (``model.kernel`` None: any other robot's generic model,
``sliding_star.model.mjcf_model.GenericModel``, k platform coordinates, nu drives): the same
equations with 2 -> k, 3 -> nu (``design = "force"`` designs the k components of F;
``"drives"`` the nu drive inputs, N or N m). The reference route is the one above;
``"compiled"`` and ``"auto"`` run the compiled generic step
(``sliding_star.controllers._generic_kernels.GenericGPC``: the estimate and the pieces of
``controllers.generic_step`` in one call on the compiled generic model's C) where it is built and
the model has its compiled form (``model.compiled``), else, and for a step it declines, the fast
generic step of ``controllers.generic_step`` in Python: the model terms from one
``model.at(y, velocities)`` per step, the closed-form ZOH discretization (10), the extension (14)
and the criterion by the compiled square-root Riccati recursion (the same forces as the
reference to 1e-9). The inequalities (``bounds``,
``increment_limit``, ``output_bounds``: a box ((lo ...), (hi ...)) over the k coordinates) run
on the reference route for a generic model (``"auto"`` resolves to it; ``"compiled"`` is refused).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sliding_star.controllers import generic_step, gpc, qp
from sliding_star.controllers.api import ReferenceWindow, check_backend, check_ts, window_positions
from sliding_star.controllers.delay import MAX_DELAY, DelayCompensation
from sliding_star.controllers.faults import ActiveDrives
from sliding_star.controllers.linearization import DEFAULT_EPSILON, difference_linearization
from sliding_star.controllers.predictor import SecondOrderPredictor
from sliding_star.controllers.reference_check import reference_check
from sliding_star.controllers.registry import register
from sliding_star.controllers.velocity import ESTIMATES, VelocityEstimator, check_velocity, model_acceleration
from sliding_star.controllers.compiled import generic_kernels, kernels
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement

__all__ = ["GPC", "GPCConfig", "FULL_ACTION_QU", "INCREMENTAL_QU"]

DESIGNS = ("force", "drives")
#: Default penalizations [1/N] of F (full actions) and of its increments (docs/controllers.md).
FULL_ACTION_QU = 3e-7
INCREMENTAL_QU = 7e-7
#: Default velocity estimates (``controllers.velocity``; measured in docs/controllers.md).
FULL_ACTION_VELOCITY = "disturbance"
INCREMENTAL_VELOCITY = "disturbance"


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
        Output penalization Q̄_y (square-root weight) [1/m], > 0.
    qu : float or None
        Input penalization Q̄_u (square-root weight) on F [1/N] (full actions) or on the
        increments of F (incremental), >= 0; None: 3e-7 (full actions), 7e-7 (incremental), with
        the default velocity estimate (the stability margins and the measurements in
        docs/controllers.md). On a platform that turns
        (x, z, phi) the orientation is weighed as the arc length at the platform's radius of
        gyration (``GPC._weights``).
    design : {"force", "drives"}
        Design the resultant F (k components) and distribute it by (6), or the nu drive forces
        directly.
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
    increment_limit : float or None
        Bound on the drive-force increments inside the optimisation,
        ``|u(k+j) - u(k+j-1)| <= increment_limit`` [N per sample] over the control horizon
        (``design="drives"``, full actions); None (default): none.
    output_bounds : ((float, float), (float, float)) or None
        Box ``((x_lo, z_lo), (x_hi, z_hi))`` [m] (on a 3-DOF platform ``((x_lo, z_lo, phi_lo),
        (x_hi, z_hi, phi_hi))`` [m, rad]) on the predicted platform positions
        ŷ(k+1) ... ŷ(k+N) inside the optimisation (full actions); None (default): none.
    incremental : bool
        Increments of the control actions, model (13)-(16) (default False: full actions).
    tail : {"hold", "zero"}
        The designed quantity (F, the drive forces, or their increments) beyond the control
        horizon N_u: held at its value at k+N_u-1, or zero (docs/controllers.md compares them).
    velocity : {"difference", "half-step", "observer", "disturbance"} or None
        Velocity estimate in the state (``controllers.velocity``); None: the default of each
        (``"disturbance"`` for both; docs/controllers.md has the measurements).
    backend : {"auto", "reference", "compiled"}
        Implementation of the step (module docstring).
    """

    n: int = 20
    n_o: int = 0
    n_u: int | None = None
    qy: float = 1.0
    qu: float | None = None
    design: str = "force"
    eps: float = DEFAULT_EPSILON
    fault_aware: bool = False
    bounds: bool = False
    delay: int | None = None
    increment_limit: float | None = None
    output_bounds: tuple | None = None
    incremental: bool = False
    tail: str = "hold"
    velocity: str | None = None
    backend: str = "auto"
    n_u_eff: int = field(init=False, repr=False, default=0)

    def __post_init__(self) -> None:
        n, n_o, n_u = gpc.validate_horizons(self.n, self.n_o, self.n_u)
        object.__setattr__(self, "n_u_eff", n_u)
        for name in ("fault_aware", "bounds", "incremental"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.qu is None:
            object.__setattr__(self, "qu", INCREMENTAL_QU if self.incremental else FULL_ACTION_QU)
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
        if self.bounds and self.design != "drives":
            raise ParameterError('bounds = true needs design = "drives" (the limits are a box on the drive forces)')
        if self.bounds and self.incremental:
            raise ParameterError("bounds = true is an option of the full-action GPC only")
        d = self.delay
        if d is not None and (isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= MAX_DELAY):
            raise ParameterError(f"delay must be a whole number of samples in [0, {MAX_DELAY}] (or None: from the "
                                 f"time stamps), got {d!r}")
        self._check_inequalities()
        gpc.check_tail(self.tail)
        check_backend(self.backend)
        if self.velocity is None:
            object.__setattr__(self, "velocity", INCREMENTAL_VELOCITY if self.incremental else FULL_ACTION_VELOCITY)
        check_velocity(self.velocity)
        if self.backend == "compiled" and self.qu == 0:
            raise ParameterError("backend 'compiled' needs qu > 0 (use 'auto' or 'reference')")

    def _check_inequalities(self) -> None:
        """increment_limit and output_bounds: values and the configurations they apply to."""
        lim = self.increment_limit
        if lim is not None:
            if isinstance(lim, bool) or not isinstance(lim, (int, float)) or not (math.isfinite(lim) and lim > 0):
                raise ParameterError(f"increment_limit must be a number in (0, inf) N, got {lim!r}")
            if self.design != "drives" or self.incremental:
                raise ParameterError('increment_limit needs design = "drives" and full actions (incremental = false)')
        if self.output_bounds is not None:
            try:
                box = np.asarray(self.output_bounds, dtype=float)
            except (TypeError, ValueError):
                box = np.zeros(0)
            if box.ndim != 2 or box.shape[0] != 2 or box.shape[1] not in (2, 3) or np.any(np.isnan(box)) \
                    or np.any(box[0] > box[1]):
                raise ParameterError("output_bounds must be ((x_lo, z_lo), (x_hi, z_hi)) in m with lo <= hi, "
                                     f"got {self.output_bounds!r}")
            if self.incremental:
                raise ParameterError("output_bounds is an option of the full-action GPC only")


class GPC:
    """GPC on model (10) from (5) (or (13)-(16) incremental), linearized and discretized every step.

    Parameters
    ----------
    config : GPCConfig
    """

    def __init__(self, config: GPCConfig | None = None) -> None:
        self.config = config if config is not None else GPCConfig()
        self.horizon = self.config.n
        self._model: Model | None = None
        self._ts = 0.0
        #: The backend in use after ``reset``: ``"reference"`` or ``"compiled"``.
        self.backend = ""

    # ----------------------------------------------------------------------------- protocol
    def reset(self, model: Model, ts: float) -> None:
        """Prepare a run with the nominal model and the sampling period Ts [s].

        Raises
        ------
        ParameterError
            A configuration the model cannot run (``output_bounds`` of another dimension than
            the platform's, inequalities with backend ``"compiled"`` on a generic model).
        """
        self._model = model
        self._ts = check_ts(ts)
        cfg = self.config
        k, n_drives = int(model.n_outputs), int(model.n_drives)
        self._k = k
        self._nu = k if cfg.design == "force" else n_drives
        self._nx = 3 * k if cfg.incremental else 2 * k
        self._qy_c, self._qu_c = self._weights(model)  # per output (k,), per designed input (nu,)
        self._qy = np.tile(self._qy_c, cfg.n)
        self._qu = np.tile(self._qu_c, cfg.n_u_eff)
        self._y_hist: list[np.ndarray] = []  # y(k-1), y(k-2) for backward differences
        self._vel = VelocityEstimator(cfg.velocity, self._ts, k)
        self._u_hist: list[list[float]] = []  # drive forces applied over the last MAX_DELAY + 1 steps, newest last
        self.drives = ActiveDrives(cfg.fault_aware, n_drives, k)
        self.delay = DelayCompensation(cfg.delay, self._ts, self._nu)
        self._limit = np.asarray(model.force_limit, dtype=float)
        self._limit_list = self._limit.tolist()
        self._reach = reference_check(model, "GPC")
        # u(k-1) of the incremental GPC (F = 0: at rest, gravity held), updated in place by the kernel.
        self._action = np.zeros(self._nu) if cfg.incremental else None
        self._inequalities = cfg.increment_limit is not None or cfg.output_bounds is not None
        self._last_u: np.ndarray | None = None  # u(k-1) [N], for increment_limit
        self._c = np.hstack([np.eye(k), np.zeros((k, self._nx - k))])  # y = C X
        if cfg.output_bounds is not None and np.shape(cfg.output_bounds)[1] != k:
            raise ParameterError(f"output_bounds must bound the {k} platform coordinates "
                                 f"({', '.join(model.output_names)}), got {cfg.output_bounds!r}")
        self._fast = self._fast_step_runs(model)
        self._kernel = self._compiled_step(model)
        self._step = generic_step.GenericStep(k, self._nu, self._ts, float(cfg.eps), cfg.incremental) \
            if self._fast else None  # the buffers of the fast generic step
        self._near = None  # the model at the last step's y (fast generic step)
        # The QP of the inequalities on the reference route: its Python reference with backend
        # "reference", else the compiled QP where built (a generic model's bounded GPC, a step the
        # kernel declined).
        self._qp_backend = "reference" if cfg.backend == "reference" else "auto"
        self.backend = "compiled" if self._kernel is not None or self._fast else "reference"

    def _weights(self, model: Model) -> tuple[np.ndarray, np.ndarray]:
        """Square-root weights per output (k,) and per designed input (nu,) from qy, qu.

        A rotation (output unit rad) is weighed as the arc length at the platform's radius of
        gyration l = sqrt(M_phiphi / M_xx) of the reduced mass (3) at home (M_xx: the mean over
        the translations): qy l on phi and, with ``design="force"``, qu / l on the moment (the
        force at l). The criterion then treats the rotation like a translation of the same
        inertia; with qy, qu as given on phi the rotation's loop is far stiffer than the
        translations' (rotary_platform: l = 0.075 m, 1/l^2 = 176) and the sampled loop
        oscillates. Translations keep qy, qu as given.
        """
        cfg = self.config
        qy, qu = np.full(self._k, float(cfg.qy)), np.full(self._nu, float(cfg.qu))
        turns = np.array([unit == "rad" for unit in model.output_units])
        if turns.any():
            diag = np.diag(model.reduced_mass(np.zeros(self._k)))
            radius = np.sqrt(diag[turns] / np.mean(diag[~turns]))  # radius of gyration [m]
            qy[turns] *= radius
            if cfg.design == "force":
                qu[turns] /= radius
        return qy, qu

    def _fast_step_runs(self, model: Model) -> bool:
        """Whether the fast generic step runs (a model without a compiled kernel, no
        inequalities, every qu > 0)."""
        cfg = self.config
        if model.kernel is not None:  # Sliding Star: its compiled step or the reference
            return False
        constrained = cfg.bounds or self._inequalities
        if cfg.backend == "compiled" and constrained:
            raise ParameterError("bounds, increment_limit and output_bounds run on the reference route for a "
                                 "generic model: use backend 'auto' or 'reference'")
        return cfg.backend != "reference" and not constrained and cfg.qu > 0

    def _compiled_step(self, model: Model):
        """The compiled step for this configuration, or None where the reference runs."""
        cfg = self.config
        if model.kernel is None:  # no compiled closed form: the compiled generic step, the fast one or the reference
            compiled = getattr(model, "compiled", None)
            if not self._fast or generic_kernels is None or compiled is None:
                return None
            return generic_kernels.GenericGPC(compiled, self._nu, cfg.incremental, cfg.design == "drives", cfg.n,
                                              cfg.n_o, cfg.n_u_eff, gpc.TAILS.index(cfg.tail), self._ts, float(cfg.eps),
                                              self._qy_c, self._qu_c, ESTIMATES.index(cfg.velocity), self._vel.gain,
                                              self._limit.copy())
        if cfg.backend == "reference" or cfg.qu == 0:
            return None
        rows_g = (cfg.n - cfg.n_o) * 2
        coefficients = SecondOrderPredictor(cfg.n, cfg.incremental).coefficients
        return kernels.GPC(model.kernel, cfg.n, cfg.n_o, cfg.n_u_eff, self._nu, cfg.incremental, self._ts,
                           float(cfg.eps), coefficients, self._qy[:rows_g].copy(), self._qu.copy(),
                           gpc.TAILS.index(cfg.tail), self._limit.copy() if cfg.bounds else None,
                           float(cfg.increment_limit or 0.0), cfg.output_bounds, ESTIMATES.index(cfg.velocity),
                           self._vel.gain, self._limit.copy())

    def notify_fault(self, drive: int, kind: str) -> None:
        """Drive ``drive`` (1..nu) has failed (``kind``: ``"zero"`` or ``"stuck"``). With
        ``fault_aware`` the controller redistributes over the remaining drives from now on;
        without, it notes the fault and carries on as before."""
        self.drives.notify(drive, kind)

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive inputs u(k) (nu,) [N or N m] from the measurement at step k and w(k+1 ... k+N)."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        y = np.asarray(measurement.y, dtype=float)
        dim = self._k
        if y.shape != (dim,) or not all(map(math.isfinite, y.tolist())):
            raise NumericalError(f"GPC: measured platform position must be {dim} finite numbers, got {y!r} at step {k}")
        w = reference.position
        if not (type(w) is np.ndarray and w.dtype == np.float64 and w.shape == (self.horizon, dim)):
            w = window_positions(reference, self.config.n, dim)
        if not reference.checked:  # the runner checked every sample before the run
            self._reach(w, k)  # finite, and within reach of the arms: else a clear error, not 1e6 N
        age = self.delay.update(k, float(measurement.t))
        hist = self._y_hist  # the readings y(k-1), y(k-2) (the compiled step keeps its own as well)
        self._y_hist = [y, hist[0]] if hist else [y]
        if self._kernel is not None:
            return self._compiled_control(k, y, w, age, float(measurement.t))
        if self._vel.uses_model:
            hist = self._virtual_history(y, hist, age)
        u = self._fast_step(y, hist, w) if self._fast else self._reference_step(y, hist, w)
        self._last_u = self._finite(u, k, float(measurement.t))
        return self._applied(u)

    def _compiled_control(self, k: int, y: np.ndarray, w: np.ndarray, age: int, t: float) -> np.ndarray:
        """The step on the compiled kernel: the state estimate and (7)-(19), (6) in one call; a
        step it declines after the estimate runs on the Python route (the reference, or the fast
        generic step) from the kernel's past positions."""
        past = self.delay.inputs_since() if age else None  # a delayed reading, eqs. (10)-(11)
        mask = None if self.drives.all_active else self.drives.mask  # fault_aware, drives lost
        action = self._action if self.config.incremental else self._last_u  # u(k-1): increments, increment_limit
        out = self._kernel.control(y, w, action, age, past, mask)
        if out.__class__ is tuple:
            u, designed = out
            self.delay.record(designed)
            self._last_u = u
            return u
        if out is False:  # the model cannot be evaluated at y: its own evaluation says why
            self._model.at(y)
            raise NumericalError(f"GPC: the model cannot be evaluated at the measured position {y!r} at step {k}")
        hist = self._kernel.history()
        if self._fast:  # the generic kernel: the Python step, its loop closure the next one's start
            self._last_u = u = self._finite(self._fast_step(y, hist, w), k, t)
            self._kernel.applied(u, self._near.s)
        else:
            self._last_u = u = self._finite(self._reference_step(y, hist, w), k, t)
            self._kernel.applied(u)
        return u

    @staticmethod
    def _finite(u: np.ndarray, k: int, t: float) -> np.ndarray:
        """u if every component is finite, else NumericalError naming the step (at time t [s])."""
        if not math.isfinite(sum(u.tolist())):  # NaN or inf in any component
            raise NumericalError(f"GPC: non-finite drive forces at step {k} (t = {t:.4f} s)")
        return u

    def _applied(self, u: np.ndarray) -> np.ndarray:
        """Keep u (for the model-based velocity estimates) and return it."""
        if self._vel.uses_model:  # as the drives apply it: clipped to their limits (floats: np.clip's numbers)
            applied = [min(max(x, -lim), lim) for x, lim in zip(u.tolist(), self._limit_list)]
            self._u_hist = [*self._u_hist[-MAX_DELAY:], applied]
        return u

    def _virtual_history(self, y: np.ndarray, hist: list[np.ndarray], age: int) -> list[np.ndarray]:
        """[p1, p2] whose backward differences from y are the estimates v̂(k), v̂(k-1)."""
        ts = self._ts
        accel = None
        if hist and len(self._u_hist) > age:  # the forces applied over the period before the reading
            v_diff = [(a - b) / ts for a, b in zip(y.tolist(), hist[0].tolist())]
            accel = model_acceleration(self._model, y, v_diff, self._u_hist[-1 - age])  # (4)-(5)
        v_prev = self._vel.velocity
        v = self._vel.update(y, accel)
        if not hist:
            return []
        if self.config.incremental:  # Δy(k)/Ts of (15) stays the measured difference; Δv(k) estimated
            p1 = hist[0]
            return [p1] if len(hist) < 2 else [p1, p1 - (y - p1) + ts * self._vel.increment]
        p1 = y - ts * v
        return [p1] if len(hist) < 2 else [p1, p1 - ts * v_prev]

    # ----------------------------------------------------------------------- reference route
    def _reference_step(self, y: np.ndarray, hist: list[np.ndarray], w: np.ndarray) -> np.ndarray:
        """One step as the module docstring states it: (5), (7)-(12) or (14), (17)-(19), (6)."""
        ts = self._ts
        v_k = self._velocity([y, *hist], 0)
        a, b, terms = self._discrete_model(y, v_k)
        if self.config.incremental:
            a, b = generic_step.incremental_model(a, b, ts)  # eq. (14)
            x = np.concatenate([y, v_k, (v_k - self._velocity([y, *hist], 1)) / ts])  # extended state (15)
        else:
            x = np.concatenate([y, v_k])
        x = self.delay.present_state(a, b, x)  # X(k), predicted if the reading is old
        designed = self._solve(a, b, x, w, terms)
        self.delay.record(designed)
        if not self.config.incremental:
            return self._to_drives(designed, terms)
        self._action = self._action + designed  # u(k) = u(k-1) + ũ(k), eq. (16)
        if self.config.design == "drives":
            # Increments lie in range(J(y)) at the y they were designed for; as J turns with y
            # their sum gains a null-space (antagonistic) part that moves nothing: drop it.
            jac = terms[0]
            self._action = jac @ np.linalg.solve(jac.T @ jac, jac.T @ self._action)
        return self._to_drives(self._action, terms)

    def _fast_step(self, y: np.ndarray, hist: list[np.ndarray], w: np.ndarray) -> np.ndarray:
        """``_reference_step`` on a generic model by ``controllers.generic_step``: one
        ``model.at(y, velocities)`` (f at every velocity of (7)-(8), g, J, F_g), (10) or (14) on
        prebuilt buffers, (17)-(19) by the compiled Riccati recursion; the same forces to 1e-9."""
        ts, cfg, step = self._ts, self.config, self._step
        now = y.tolist()  # the backward differences of (15) on floats (as numpy computes them)
        past = [p.tolist() for p in hist]
        v_k = [(yi - pi) / ts for yi, pi in zip(now, past[0])] if past else [0.0] * self._k
        a2, ev = step.velocity_matrix(v_k, lambda velocities: self._model.at(y, velocities, self._near))
        self._near = ev  # the loop closure of the next step starts here (the assembly mode kept)
        jac = self.drives.restrict(ev.drive_jacobian)  # R^T T = J^T (active rows)
        a, b = step.discrete_model(a2, ev.g if cfg.design == "force" else ev.g @ jac.T)  # (9) -> (10) or (14)
        if cfg.incremental:  # extended state (15)
            v_1 = [(pi - qi) / ts for pi, qi in zip(past[0], past[1])] if len(past) > 1 else [0.0] * self._k
            x = np.array(now + v_k + [(vi - wi) / ts for vi, wi in zip(v_k, v_1)])
        else:
            x = np.array(now + v_k)
        if self.delay.age:
            x = self.delay.present_state(a, b, x)  # X(k), predicted from an old reading
        designed = generic_step.first_move(a, b, self._c, x, w, self._qy_c, self._qu_c, cfg.n_o, cfg.n_u_eff,
                                           cfg.tail)  # (17)-(19), Riccati
        self.delay.record(designed)
        f_g = ev.gravity_force
        if not cfg.incremental:
            moved = designed
        else:
            self._action = moved = self._action + designed  # u(k) = u(k-1) + ũ(k), eq. (16)
        if cfg.design == "force":
            return np.dot(jac, generic_step.solve_normal(jac, moved - f_g))  # eq. (6)
        if not cfg.incremental:
            return jac @ generic_step.solve_normal(jac, -f_g) + moved  # eq. (6) with F = 0, plus ũ
        # Re-projection on range(J(y)) (``_reference_step``) and the gravity compensation in one solve.
        z = jac @ generic_step.solve_normal(jac, np.column_stack((jac.T @ moved, -f_g)))
        self._action = z[:, 0].copy()
        return z[:, 0] + z[:, 1]

    def _velocity(self, hist: list[np.ndarray], back: int) -> np.ndarray:
        """Backward-difference velocity at k - back [m/s] from [y(k), y(k-1), y(k-2)] (zero
        before enough samples)."""
        if len(hist) < back + 2:
            return np.zeros(self._k)
        return (hist[back] - hist[back + 1]) / self._ts

    def _discrete_model(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Exact ZOH discretization (A (2k,2k), B (2k,nu)) of the linearized (5) at X = [y, yd].

        Also returns what ``_to_drives`` needs at this y: (J (nu,k), F_g (k,)).
        """
        model = self._model
        f_x, g_y = model.dynamics(y, yd)  # eq. (5)
        lin = difference_linearization(self._f, y, yd, f_x=f_x, eps=self.config.eps)  # (7)-(9)
        jac = self.drives.restrict(model.drive_jacobian(y))  # J = dq/dy, R^T T = J^T (active rows)
        f_g = model.gravity_force(y)  # F_g, eq. (4)
        k = self._k
        b_c = np.zeros((2 * k, self._nu))
        if self.config.design == "force":
            b_c[k:] = g_y  # input F, eq. (5)
        else:
            b_c[k:] = g_y @ jac.T  # drive forces beyond gravity compensation: F = J^T u, eq. (4)
        a, b = gpc.zoh_discretize(lin.a_c, b_c, self._ts)  # (9) -> (10)
        return a, b, (jac, f_g)

    def _f(self, y: np.ndarray, yd: np.ndarray) -> np.ndarray:
        return self._model.dynamics(y, yd)[0]

    def _extended(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ã (3k, 3k), B̃ (3k, nu) of the incremental model (14) from A, B of (10)."""
        return generic_step.incremental_model(a, b, self._ts)

    def _solve(self, a: np.ndarray, b: np.ndarray, x: np.ndarray, w: np.ndarray, terms: tuple) -> np.ndarray:
        """First move (nu,) of the criterion (17)-(19) on (A, B, C = [I 0]) from state x."""
        cfg = self.config
        f, g = gpc.prediction_matrices(a, b, self._c, cfg.n)  # eqs. (11)-(12)
        if self._inequalities:
            return self._solve_constrained(f, g, x, w, terms)
        if cfg.bounds:
            jac, f_g = terms
            u_g = jac @ np.linalg.solve(jac.T @ jac, -f_g)  # gravity compensation, eq. (6) with F = 0
            v = gpc.solve_criterion_bounded(f, g, x, w.reshape(cfg.n, self._k), self._qy_c, self._qu_c, cfg.n_o,
                                            cfg.n_u_eff, -self._limit - u_g, self._limit - u_g, tail=cfg.tail,
                                            backend=self._qp_backend)  # box on ũ
            return v[: self._nu]
        v = gpc._solve(f, g, x, w.reshape(-1), self._qy, self._qu, cfg.n, self._k, self._nu, cfg.n_o, cfg.n_u_eff,
                       cfg.tail)
        return v[: self._nu].copy()

    def _solve_constrained(self, f: np.ndarray, g: np.ndarray, x: np.ndarray, w: np.ndarray,
                           terms: tuple) -> np.ndarray:
        """First move (nu,) of (17)-(19) with the configured inequalities on the stacked system:
        the force box (``bounds``), drive-force increments, predicted positions (``qp``)."""
        cfg, nu, n_u = self.config, self._nu, self.config.n_u_eff
        stacked, rhs = gpc._stacked_system(f, g, x, w.reshape(-1), self._qy, self._qu, cfg.n, self._k, nu, cfg.n_o,
                                           n_u, cfg.tail)  # eq. (19)
        jac, f_g = terms
        u_g = jac @ np.linalg.solve(jac.T @ jac, -f_g) if cfg.design == "drives" else np.zeros(nu)  # eq. (6), F = 0
        lb = np.tile(-self._limit - u_g, n_u) if cfg.bounds else None
        ub = np.tile(self._limit - u_g, n_u) if cfg.bounds else None
        parts = []
        if cfg.increment_limit is not None:  # u(k+j) - u(k+j-1) = ũ(k+j) - ũ(k+j-1), u(k-1) - u_g at j = 0
            u_prev = (self._last_u if self._last_u is not None else u_g) - u_g
            parts.append(qp.increment_constraints(n_u, nu, u_prev, -cfg.increment_limit, cfg.increment_limit))
        if cfg.output_bounds is not None:  # ŷ = F x + G M V, eq. (12)
            box = np.asarray(cfg.output_bounds, dtype=float)
            parts.append(qp.output_constraints(f, g, x, n_u, nu, box[0], box[1], cfg.tail))
        d, lo, hi = (np.vstack([p[i] for p in parts]) if i == 0 else np.concatenate([p[i] for p in parts])
                     for i in range(3))
        res = qp.solve_least_squares_qp(stacked, rhs, qp.Constraints.make(n_u * nu, lb, ub, d, lo, hi),
                                        backend=self._qp_backend)
        if res.status != qp.QPStatus.OPTIMAL:
            raise NumericalError(f"GPC: the constrained criterion has no optimum (status {res.status.name}: "
                                 "bounds, increment_limit and output_bounds cannot all hold)")
        return res.x[:nu]

    def _to_drives(self, designed: np.ndarray, terms: tuple) -> np.ndarray:
        """Drive forces (nu,): distribution (6) of F, or gravity compensation + designed u."""
        jac, f_g = terms
        if self.config.design == "force":
            return jac @ np.linalg.solve(jac.T @ jac, designed - f_g)  # eq. (6)
        return jac @ np.linalg.solve(jac.T @ jac, -f_g) + designed  # eq. (6) with F = 0, plus ũ


@register("gpc-full", aliases=("gpc",))
def make_gpc(
    n: int = 20,
    n_o: int = 0,
    n_u: int | None = None,
    qy: float = 1.0,
    qu: float = FULL_ACTION_QU,
    design: str = "force",
    eps: float = DEFAULT_EPSILON,
    fault_aware: bool = False,
    bounds: bool = False,
    delay: int | None = None,
    increment_limit: float | None = None,
    output_bounds: tuple | None = None,
    tail: str = "hold",
    velocity: str = FULL_ACTION_VELOCITY,
    backend: str = "auto",
) -> GPC:
    """Full-action GPC; parameters as in ``GPCConfig``."""
    return GPC(GPCConfig(n=n, n_o=n_o, n_u=n_u, qy=qy, qu=qu, design=design, eps=eps, fault_aware=fault_aware,
                         bounds=bounds, delay=delay, increment_limit=increment_limit, output_bounds=output_bounds,
                         tail=tail, velocity=velocity, backend=backend))


@register("gpc-incremental")
def make_gpc_incremental(
    n: int = 20,
    n_o: int = 0,
    n_u: int | None = None,
    qy: float = 1.0,
    qu: float = INCREMENTAL_QU,
    design: str = "force",
    eps: float = DEFAULT_EPSILON,
    fault_aware: bool = False,
    delay: int | None = None,
    tail: str = "hold",
    velocity: str = INCREMENTAL_VELOCITY,
    backend: str = "auto",
) -> GPC:
    """Incremental GPC; parameters as in ``GPCConfig`` (qu weighs the increments; ``bounds`` is
    a full-action option only)."""
    return GPC(GPCConfig(n=n, n_o=n_o, n_u=n_u, qy=qy, qu=qu, design=design, eps=eps, fault_aware=fault_aware,
                         delay=delay, incremental=True, tail=tail, velocity=velocity, backend=backend))
