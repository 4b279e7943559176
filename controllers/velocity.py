"""Velocity estimates from sampled positions: the choice every controller here makes.

The encoders give positions only. Four estimates of the velocity v(k) at the sampling instant
k from positions p(k), p(k-1), ... (platform coordinates for GPC, drive coordinates for PSD),
option ``velocity`` of every controller:

``"difference"``
    The backward difference of (15), ``v(k) = (p(k) - p(k-1)) / Ts``: the mean velocity over
    the last period, i.e. the velocity of half a sample ago (a lag of Ts/2 = 1 ms).
``"half-step"``
    The backward difference advanced by half a sample with the model,
    ``v(k) = (p(k) - p(k-1)) / Ts + (Ts/2) a(k-1)``, where a(k-1) is the acceleration the
    nominal model (4)-(5) predicts over the last period under the input applied over it (the
    controller's own last output). Exact for a constant acceleration over the period.
``"observer"``
    A steady-state Kalman filter per coordinate on the sampled double integrator driven by the
    same model acceleration a(k-1), ``x = [p, v]``::

        x⁻(k) = [[1, Ts], [0, 1]] x(k-1) + [Ts²/2, Ts] a(k-1)
        x(k)  = x⁻(k) + L (p(k) - p⁻(k))

    with L from the discrete algebraic Riccati equation for a white acceleration error of
    standard deviation ``sigma_a`` (what the model does not know: payload, friction) and a
    position noise ``sigma_p`` (the encoders). It filters noise that the differences amplify
    (by sqrt(2)/Ts), but follows a model error only through L.

``"disturbance"``
    The half-step estimate with the model's acceleration corrected by the acceleration it
    misses, measured by the encoders (a disturbance observer without a filter). On a plant held
    by a zero-order hold the acceleration is nearly constant over each period, ā(j) over
    [j Ts, (j+1) Ts]; the encoders then give ``d2(k) = (p(k) - 2 p(k-1) + p(k-2)) / Ts² =
    (ā(k-1) + ā(k-2)) / 2`` (the mean of the last two periods: half a sample late). With the
    model's accelerations a(k-1), a(k-2) over the same periods::

        d(k)    = d2(k) - (a(k-1) + a(k-2)) / 2      (the acceleration the model misses)
        â(k-1)  = a(k-1) + d(k)                      (the acceleration over the last period)
        v(k)    = (p(k) - p(k-1)) / Ts + (Ts/2) â(k-1)

    Exact where the model's error is constant over two periods; at rest under constant forces
    â = d2 = 0 whatever the model's error (a payload, friction), so it adds no offset. The
    velocity increment over the last period, ``increment = Ts â(k-1)``, is the state of the
    incremental GPC (15) (``(v(k) - v(k-1)) / Ts`` of the backward differences is d2(k), half
    a sample late).

Every estimate is zero at the first sample (runs start at rest); the observer starts there at
rest at the first reading. ``VelocityEstimator.increment`` is v(k) - v(k-1) of the estimate
(``Ts â(k-1)`` for ``"disturbance"``).

``controllers/c/_estimate.h`` is this module's estimate in C, run by the compiled GPC steps in
front of their step (the same operations in the same order); ``VelocityEstimator`` is its
reference and the reference route's estimate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from sliding_star.errors import ParameterError
from sliding_star.model.protocol import Model

__all__ = ["ESTIMATES", "ObserverNoise", "VelocityEstimator", "check_velocity", "model_acceleration",
           "observer_gain"]

ESTIMATES = ("difference", "half-step", "observer", "disturbance")


def check_velocity(kind: str) -> str:
    """``kind`` if it names an estimate, else a ``ParameterError`` naming the choices."""
    if kind not in ESTIMATES:
        raise ParameterError(f"velocity must be one of {ESTIMATES}, got {kind!r}")
    return kind


def model_acceleration(model: Model, y: np.ndarray, v: Sequence[float], u: Sequence[float]) -> np.ndarray:
    """Platform acceleration (k,) [m/s², rad/s²] of the nominal model (4)-(5) at (y, v) under
    drive inputs u (nu,) (arrays or lists of floats).

    ``y'' = f(y, y') + g(y) (Jᵀ u + F_g)`` from ``model.at(y)``: on Sliding Star's compiled
    closed form (about 1 µs) where the kernels are built, else the model's own evaluation (the
    same numbers to rounding; for a generic model one more model call per step).
    """
    return np.array(model.at(y).acceleration(v, u), dtype=float)


@dataclass(frozen=True)
class ObserverNoise:
    """Noise levels that set the observer's gain.

    Attributes
    ----------
    sigma_a : float
        Standard deviation of the acceleration the model misses [m/s²], > 0.
    sigma_p : float
        Standard deviation of the position reading [m], > 0.
    """

    sigma_a: float = 10.0
    sigma_p: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("sigma_a", "sigma_p"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (np.isfinite(v) and v > 0):
                raise ParameterError(f"observer {name} must be a number in (0, inf), got {v!r}")


def observer_gain(ts: float, noise: ObserverNoise) -> np.ndarray:
    """Steady-state Kalman gain L (2,) of the observer for one coordinate (module docstring).

    The process noise enters as the acceleration over a period, ``G = [Ts²/2, Ts]``,
    ``Q = sigma_a² G Gᵀ``; ``R = sigma_p²``.
    """
    a = np.array([[1.0, ts], [0.0, 1.0]])
    g = np.array([[0.5 * ts * ts], [ts]])
    c = np.array([[1.0, 0.0]])
    q = noise.sigma_a**2 * (g @ g.T)
    r = np.array([[noise.sigma_p**2]])
    p = scipy.linalg.solve_discrete_are(a.T, c.T, q, r)  # a priori covariance
    return (p @ c.T / (c @ p @ c.T + r)).ravel()


class VelocityEstimator:
    """One of the estimates of the module docstring for an n-vector of positions.

    Parameters
    ----------
    kind : {"difference", "half-step", "observer", "disturbance"}
    ts : float
        Sampling period [s].
    n : int
        Number of coordinates.
    noise : ObserverNoise or None
        Observer gain setting (default ``ObserverNoise()``); ignored by the other estimates.
    """

    def __init__(self, kind: str, ts: float, n: int, noise: ObserverNoise | None = None) -> None:
        self.kind = check_velocity(kind)
        self.ts = float(ts)
        self.n = int(n)
        self._gain = observer_gain(self.ts, noise or ObserverNoise()) if kind == "observer" else None
        self.reset()

    def reset(self) -> None:
        """Forget the past samples (the next one is the first)."""
        self._p_prev: list[float] | None = None  # p(k-1), p(k-2) [m]
        self._p_prev2: list[float] | None = None
        self._a_prev: list[float] | None = None  # model acceleration over the period before last
        self._d = [0.0] * self.n  # d(k) of "disturbance" [m/s²]
        self._v = [0.0] * self.n  # the last estimate v(k) as floats
        self._x: np.ndarray | None = None  # observer state [p (n), v (n)]
        #: The last estimate v(k) (n,) [m/s].
        self.velocity = np.zeros(self.n)
        #: The velocity increment over the last period (n,) [m/s] (module docstring).
        self.increment = np.zeros(self.n)

    @property
    def gain(self) -> np.ndarray | None:
        """The observer's gain L (2,) (``observer_gain``), None for the other estimates."""
        return self._gain

    @property
    def uses_model(self) -> bool:
        """Whether ``update`` needs the model acceleration (every estimate but ``"difference"``)."""
        return self.kind != "difference"

    def update(self, p: np.ndarray, accel: np.ndarray | None = None) -> np.ndarray:
        """The estimate v(k) (n,) [m/s] from p(k) (n,) and the model acceleration a(k-1) (n,).

        ``accel`` is the acceleration over the last period predicted by the model under the
        last applied input (ignored by ``"difference"``; None counts as zero).
        """
        if self.kind == "observer":
            return self._update_observer(np.asarray(p, dtype=float), accel)
        # The differences on Python floats: the same operations in the same order as numpy's
        # elementwise ones (the same numbers), without the call overhead on 2-3 coordinates.
        now = np.asarray(p, dtype=float).tolist()
        ts = self.ts
        a = [0.0] * self.n if accel is None else [float(x) for x in accel]
        prev, prev2, inc = self._p_prev, self._p_prev2, None
        if prev is None:
            v = [0.0] * self.n
        elif self.kind == "difference":
            v = [(x - y) / ts for x, y in zip(now, prev)]  # eq. (15)
        elif self.kind == "half-step":
            v = [(x - y) / ts + 0.5 * ts * ai for x, y, ai in zip(now, prev, a)]
        else:  # "disturbance"
            if prev2 is not None:  # d(k) from the second difference (module docstring)
                self._d = [(x - 2.0 * y + z) / (ts * ts) - 0.5 * (ai + bi)
                           for x, y, z, ai, bi in zip(now, prev, prev2, a, self._a_prev)]
            acc = [ai + di for ai, di in zip(a, self._d)]  # â(k-1)
            v = [(x - y) / ts + 0.5 * ts * ci for x, y, ci in zip(now, prev, acc)]
            inc = [ts * ci for ci in acc]
        self.increment = np.array([vi - wi for vi, wi in zip(v, self._v)] if inc is None else inc)
        self._p_prev2, self._p_prev, self._a_prev, self._v = prev, now, a, v
        self.velocity = np.array(v)
        return self.velocity

    def _update_observer(self, p: np.ndarray, accel: np.ndarray | None) -> np.ndarray:
        """``update`` of the ``"observer"`` estimate (module docstring)."""
        ts = self.ts
        a = np.zeros(self.n) if accel is None else np.asarray(accel, dtype=float)
        if self._x is None:
            v = np.zeros(self.n)
            self._x = np.concatenate([p, v])
        else:
            x_p = self._x[: self.n] + ts * self._x[self.n :] + 0.5 * ts * ts * a  # prediction
            v_p = self._x[self.n :] + ts * a
            innovation = p - x_p
            self._x = np.concatenate([x_p + self._gain[0] * innovation, v_p + self._gain[1] * innovation])
            v = self._x[self.n :].copy()
        self.increment = v - self.velocity
        self.velocity = v
        return v

    @property
    def disturbance(self) -> np.ndarray:
        """``"disturbance"``: the acceleration the model misses, d(k) (n,) [m/s²] (zeros else)."""
        return np.array(self._d)
