"""Decentralised discrete PID ("PSD") per drive: the paper's comparison baseline (name ``"psd"``).

Each drive i follows its own reference q_ref,i(k) = IK(w(k+1))_i (inverse kinematics of the
nominal model; w(k+1) is the first sample of the window, the value the force held over
[k Ts, (k+1) Ts) should reach) with

    e(k) = q_ref(k) - q(k)                                   (encoder reading)
    I(k) = I(k-1) + Ki Ts e(k)                               (skipped while clamped, see below)
    D(k) = a D(k-1) + (1 - a) Kd (e(k) - e(k-1)) / Ts,  a = T_f / (T_f + Ts)   (filtered)
    u(k) = sat(Kp e(k) + I(k) + D(k))

Anti-windup by clamping (conditional integration): when the unsaturated output exceeds the drive
limit and the error would drive it further out, the integration step is undone. With
``anti_windup=False`` the integrators integrate whatever happens: under an arm-length calibration
error the three drives' references are inconsistent with the true robot, the integrators fight
each other and run away (the documented failure mode).

Default tuning: pole placement per drive on the drive-space inertia m at home, the
diagonal of ``J⁺ᵀ (RᵀMR) J⁺`` (1.74 kg for the shipped robot; the inertia one drive sees when
the others move consistently), with the closed loop ``m s^3 + Kd s^2 + Kp s + Ki`` given a
triple pole at -ω: Kp = 3 m ω², Ki = m ω³, Kd = 3 m ω, ω = 100 rad/s at Ts = 2 ms (ω Ts = 0.2,
fast but well inside the discrete stability limit with the hold delay and the derivative filter
T_f = Ts/2). The result is a stiff loop (Kp ≈ 5.2e4 N/m): on an ideal plant it tracks well, which
is a fair comparison with GPC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.api import ReferenceWindow, check_backend, check_ts, window_positions
from controllers.registry import register
from sliding_star.compiled import kernels, missing
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model import RobotModel
from sliding_star.plant import Measurement

__all__ = ["PSDConfig", "PSD", "drive_space_inertia"]


def drive_space_inertia(model: RobotModel, y: np.ndarray = (0.0, 0.0)) -> float:
    """Mean diagonal of the drive-space inertia ``J⁺ᵀ (RᵀMR) J⁺`` at y [kg] (1.74 kg at home)."""
    y = np.asarray(y, dtype=float)
    jp = np.linalg.pinv(model.drive_jacobian(y))
    return float(np.mean(np.diag(jp.T @ model.reduced_mass(y) @ jp)))


def _check_nonneg(name: str, v: object, allow_none: bool = True, positive: bool = False) -> None:
    if v is None and allow_none:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v) or v < 0 or (positive and v == 0):
        rng = "(0, inf)" if positive else "[0, inf)"
        raise ParameterError(f"PSD parameter {name} must be a number in {rng}, got {v!r}")


@dataclass(frozen=True)
class PSDConfig:
    """PSD parameters; gains left at None follow the pole-placement default.

    Attributes
    ----------
    omega : float
        Triple closed-loop pole at -omega [rad/s], > 0.
    mass : float or None
        Drive-space inertia [kg]; None: ``drive_space_inertia(model)`` at reset.
    kp, ki, kd : float or None
        Explicit gains [N/m], [N/(m s)], [N s/m], >= 0 (override the pole placement).
    t_f : float or None
        Derivative filter time constant [s], >= 0; None: Ts/2.
    anti_windup : bool
        Clamp the integrators while the output saturates (default True).
    backend : {"auto", "reference", "compiled"}
        ``"reference"``: the law below in numpy; ``"compiled"``: ``sliding_star._kernels.PSD``
        (the same forces to 1e-9); ``"auto"``: compiled where the kernels are built.
    """

    omega: float = 100.0
    mass: float | None = None
    kp: float | None = None
    ki: float | None = None
    kd: float | None = None
    t_f: float | None = None
    anti_windup: bool = True
    backend: str = "auto"

    def __post_init__(self) -> None:
        _check_nonneg("omega", self.omega, allow_none=False, positive=True)
        _check_nonneg("mass", self.mass, positive=True)
        for name in ("kp", "ki", "kd", "t_f"):
            _check_nonneg(name, getattr(self, name))
        if not isinstance(self.anti_windup, bool):
            raise ParameterError(f"PSD parameter anti_windup must be true or false, got {self.anti_windup!r}")
        check_backend(self.backend)


class PSD:
    """Decentralised discrete PID per drive on inverse-kinematics references (horizon 1).

    Attributes
    ----------
    kp, ki, kd : float
        Gains in use after ``reset``.
    integrator : ndarray, shape (3,)
        Integrator states I(k) [N] (inspect them to see wind-up); updated in place every step,
        so copy it to keep a history.
    """

    horizon = 1

    def __init__(self, config: PSDConfig | None = None) -> None:
        self.config = config if config is not None else PSDConfig()
        self._model: RobotModel | None = None
        #: The backend in use after ``reset``: ``"reference"`` or ``"compiled"``.
        self.backend = ""

    def reset(self, model: RobotModel, ts: float) -> None:
        """Compute the gains for the nominal model and Ts [s]; clear the integrators and filters."""
        cfg = self.config
        self._model = model
        self._ts = check_ts(ts)
        m = cfg.mass if cfg.mass is not None else drive_space_inertia(model)
        w = cfg.omega
        # Triple pole at -omega on m s^3 + Kd s^2 + Kp s + Ki.
        self.kp = cfg.kp if cfg.kp is not None else 3.0 * m * w**2
        self.ki = cfg.ki if cfg.ki is not None else m * w**3
        self.kd = cfg.kd if cfg.kd is not None else 3.0 * m * w
        t_f = cfg.t_f if cfg.t_f is not None else self._ts / 2.0
        self._alpha = t_f / (t_f + self._ts)
        self._limit = np.asarray(model.geometry.force_limit, dtype=float)
        # The state, updated in place by every route: D (3), I (3), e(k-1) (3), "e(k-1) known".
        self._state = np.zeros(10)
        self._d, self.integrator, self._e_prev = self._state[0:3], self._state[3:6], self._state[6:9]
        self._kernel = None
        if cfg.backend == "compiled" and model.kernel is None:
            raise ParameterError(f"backend 'compiled': {missing or 'the model has no compiled kernel'}")
        if cfg.backend != "reference" and model.kernel is not None:  # compiled, on the same state array
            self._kernel = kernels.PSD(model.kernel, self.kp, self.ki, self.kd, self._ts, self._alpha,
                                       self._limit.tolist(), bool(cfg.anti_windup), self._state)
        self.backend = "compiled" if self._kernel is not None else "reference"

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive forces u(k) (3,) [N] from the encoders and the drive references IK(w(k+1))."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        q = np.asarray(measurement.q, dtype=float)
        if q.shape != (3,) or not all(map(math.isfinite, q.tolist())):
            raise NumericalError(f"PSD: drive encoders must be 3 finite numbers, got {q!r} at step {k}")
        w = reference.position
        if type(w) is np.ndarray and w.dtype == np.float64 and w.ndim == 2 and w.shape[0] >= 1 and w.shape[1] == 2:
            w1 = w[0]
        else:
            w1 = window_positions(reference, 1)[0]
        if not np.isfinite(w1).all():
            raise NumericalError(f"PSD: the reference w(k+1) at step {k} is not finite: {w1!r}")
        if self._kernel is not None:
            wx, wz = w1.tolist()
            u = self._kernel.step(q, wx, wz)  # None: w(k+1) out of reach (the reference raises)
            if u is not None:
                if not math.isfinite(sum(u.tolist())):  # |u| <= limit unless NaN
                    raise NumericalError(f"PSD: non-finite drive forces at step {k}")
                return u
        q_ref = self._model.inverse_kinematics(w1)
        e = q_ref - q
        e_prev = e if not self._state[9] else self._e_prev
        ts = self._ts
        d = self._alpha * self._d + (1.0 - self._alpha) * self.kd * (e - e_prev) / ts  # filtered D
        i_old = self.integrator.copy()
        i_new = i_old + self.ki * ts * e
        u = self.kp * e + i_new + d
        if self.config.anti_windup:
            # Clamping: hold the integrator where it would push a saturated output further out.
            windup = (np.abs(u) > self._limit) & (np.sign(u) == np.sign(e))
            i_new = np.where(windup, i_old, i_new)
            u = self.kp * e + i_new + d
        self._d[:], self.integrator[:], self._e_prev[:], self._state[9] = d, i_new, e, 1.0
        u = np.clip(u, -self._limit, self._limit)
        if not np.all(np.isfinite(u)):
            raise NumericalError(f"PSD: non-finite drive forces at step {k}")
        return u


@register("psd")
def make_psd(
    omega: float = 100.0,
    mass: float | None = None,
    kp: float | None = None,
    ki: float | None = None,
    kd: float | None = None,
    t_f: float | None = None,
    anti_windup: bool = True,
    backend: str = "auto",
) -> PSD:
    """Decentralised PID; parameters as in ``PSDConfig``."""
    return PSD(PSDConfig(omega=omega, mass=mass, kp=kp, ki=ki, kd=kd, t_f=t_f, anti_windup=anti_windup,
                         backend=backend))
