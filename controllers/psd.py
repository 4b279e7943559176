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

Tuning: by default pole placement per drive on the drive-space inertia m at home, the diagonal
of ``J⁺ᵀ (RᵀMR) J⁺`` (1.74 kg for the shipped robot; the inertia one drive sees when the others
move consistently), with the closed loop ``m s^3 + Kd s^2 + Kp s + Ki`` given a triple pole at
-ω: Kp = 3 m ω², Ki = m ω³, Kd = 3 m ω, ω = 100 rad/s at Ts = 2 ms (Kp ≈ 5.2e4 N/m). On the
sampled loop (``controllers.psd_tuning.margins``) this design has a gain margin of 6.9 dB and a
phase margin of 23°. ``omega=None`` selects instead ``controllers.psd_tuning.tune``: the highest
crossover with gain margins >= 6 dB (both sides) and a phase margin >= 45° (Kp = 6.14e3 N/m,
Ki = 1.25e6 N/(m s), Kd = 467 N s/m, crossover 241 rad/s). The default stays the stiffer design
because it tracks better on every shipped case measured (docs/controllers.md): the comparisons
are made against the stronger baseline.

Velocity (``velocity``, ``controllers.velocity``): ``"difference"`` is the backward difference
of the error above (compiled or not). The model-based estimates run on the reference route with
``de/dt = J(w) w' - q'(k)``: the reference's own drive velocity at the sample it is taken at,
and q'(k) estimated from the encoders with the drive acceleration ``q'' = J a + J' y'`` of the
model acceleration a under the last drive forces (J' by the difference of J over the last
period). A wrapper that adds forces (gravity compensation) reports the total through
``note_applied``.

Other robots (a generic model: nu drives, prismatic [m, N] or rotary [rad, N m]): the same law
per drive on the drive coordinates, with the drive references q_ref(k) from the model's inverse
kinematics (Newton's method on the loop closures, warm-started at the previous step's
configuration: two or three iterations per step). The pole placement runs on the drive-space
inertia of each drive's unit (kg for prismatic, kg m² for rotary drives: the mean diagonal of
``J⁺ᵀ (RᵀMR) J⁺`` at home over the drives of that unit), so the gains are in N/m or N m/rad
(rotary_platform: 0.0764 kg m², Kp = 2.29e3 N m/rad, Ki = 7.64e4 N m/(rad s), Kd = 22.9 N m s/rad
at ω = 100 rad/s); ``mass`` and explicit gains apply to every drive. Compiled (backward
difference) on the compiled generic model's loop closure (``sliding_star.controllers._generic_kernels.GenericPSD``,
the drive references from the loops closed at w(k+1), started at the last reference's
configuration): the reference's forces to the closure's tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sliding_star.controllers.api import ReferenceWindow, check_backend, check_ts, window_positions
from sliding_star.controllers.psd_tuning import tune
from sliding_star.controllers.registry import register
from sliding_star.controllers.velocity import VelocityEstimator, check_velocity, model_acceleration
from sliding_star.controllers.compiled import generic_kernels, kernels, missing
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement

__all__ = ["PSDConfig", "PSD", "drive_inertias", "drive_space_inertia"]


def drive_inertias(model: Model, y: np.ndarray | None = None) -> np.ndarray:
    """Diagonal (nu,) of the drive-space inertia ``J⁺ᵀ (RᵀMR) J⁺`` at y (default home, y = 0)
    [kg for prismatic, kg m² for rotary drives]: the inertia each drive sees when the others move
    consistently."""
    y = np.zeros(int(model.n_outputs)) if y is None else np.asarray(y, dtype=float)
    jp = np.linalg.pinv(model.drive_jacobian(y))
    return np.diag(jp.T @ model.reduced_mass(y) @ jp)


def drive_space_inertia(model: Model, y: np.ndarray | None = None) -> float:
    """Mean diagonal of the drive-space inertia ``J⁺ᵀ (RᵀMR) J⁺`` at y [kg] (1.74 kg at home)."""
    return float(np.mean(drive_inertias(model, y)))


def unit_inertias(model: Model) -> np.ndarray:
    """Per drive (nu,): the mean of ``drive_inertias`` at home over the drives of the same unit
    (``model.drive_units``) [kg or kg m²]."""
    diag = drive_inertias(model)
    units = np.array(model.drive_units)
    if np.all(units == units[0]):
        return np.full(diag.size, float(np.mean(diag)))
    return np.array([float(np.mean(diag[units == unit])) for unit in units])


class DriveReference:
    """Drive positions q_ref (nu,) of platform positions: the drive coordinates of the model's
    joint coordinates, the loop closure (where a model needs one) started at the configuration
    of the previous call; a held reference is answered from the last call."""

    def __init__(self, model: Model) -> None:
        self._model = model
        self._s: np.ndarray | None = None
        self._last: tuple[list[float], np.ndarray] | None = None  # y and q_ref of the last call

    def __call__(self, y: np.ndarray) -> np.ndarray:
        """q_ref (nu,) [m or rad] of the platform position y (k,)."""
        key = y.tolist()
        if self._last is not None and key == self._last[0]:  # a held reference: its configuration serves again
            return self._last[1].copy()
        self._s = self._model.joint_coordinates(y, self._s)
        q_ref = self._s[self._model.drive_index]
        self._last = (key, q_ref)
        return q_ref.copy()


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
    omega : float or None
        Triple closed-loop pole at -omega [rad/s], > 0; None: the margin tuning (module
        docstring).
    mass : float or None
        Drive-space inertia [kg, or kg m² for rotary drives]; None: ``unit_inertias(model)`` at
        reset (one per drive unit; ``drive_space_inertia(model)`` where the drives are alike).
    kp, ki, kd : float or None
        Explicit gains [N/m], [N/(m s)], [N s/m] (N m/rad ... for rotary drives), >= 0 (override
        the pole placement).
    t_f : float or None
        Derivative filter time constant [s], >= 0; None: Ts/2.
    anti_windup : bool
        Clamp the integrators while the output saturates (default True).
    velocity : {"difference", "half-step", "observer", "disturbance"}
        Drive velocity estimate in the derivative (module docstring).
    backend : {"auto", "reference", "compiled"}
        ``"reference"``: the law below in numpy; ``"compiled"``: ``sliding_star.controllers._kernels.PSD``
        on Sliding Star, ``sliding_star.controllers._generic_kernels.GenericPSD`` on any other robot
        (the same forces to 1e-9; backward difference only); ``"auto"``: compiled where the
        kernels are built and the velocity is the backward difference.
    """

    omega: float | None = 100.0
    mass: float | None = None
    kp: float | None = None
    ki: float | None = None
    kd: float | None = None
    t_f: float | None = None
    anti_windup: bool = True
    velocity: str = "difference"
    backend: str = "auto"

    def __post_init__(self) -> None:
        _check_nonneg("omega", self.omega, positive=True)
        _check_nonneg("mass", self.mass, positive=True)
        for name in ("kp", "ki", "kd", "t_f"):
            _check_nonneg(name, getattr(self, name))
        if not isinstance(self.anti_windup, bool):
            raise ParameterError(f"PSD parameter anti_windup must be true or false, got {self.anti_windup!r}")
        check_backend(self.backend)
        check_velocity(self.velocity)
        if self.backend == "compiled" and self.velocity != "difference":
            raise ParameterError(f"backend 'compiled' needs velocity = 'difference', got {self.velocity!r}")


class PSD:
    """Decentralised discrete PID per drive on inverse-kinematics references (horizon 1).

    Attributes
    ----------
    kp, ki, kd : float or ndarray, shape (nu,)
        Gains in use after ``reset`` (per drive only on a robot whose drives differ in unit).
    integrator : ndarray, shape (nu,)
        Integrator states I(k) [N] (inspect them to see wind-up); updated in place every step,
        so copy it to keep a history.
    """

    horizon = 1

    def __init__(self, config: PSDConfig | None = None) -> None:
        self.config = config if config is not None else PSDConfig()
        self._model: Model | None = None
        self._kernel = None
        #: The backend in use after ``reset``: ``"reference"`` or ``"compiled"``.
        self.backend = ""

    def reset(self, model: Model, ts: float) -> None:
        """Compute the gains for the nominal model and Ts [s]; clear the integrators and filters."""
        cfg = self.config
        self._model = model
        self._ts = check_ts(ts)
        nu = int(model.n_drives)
        self._nu, self._k = nu, int(model.n_outputs)
        if cfg.mass is not None:
            m = cfg.mass
        else:  # one inertia per drive unit (one for all where the drives are alike)
            per_unit = unit_inertias(model)
            m = float(per_unit[0]) if np.all(per_unit == per_unit[0]) else per_unit
        kp, ki, kd = self._pole_placement(m)
        self.kp = cfg.kp if cfg.kp is not None else kp
        self.ki = cfg.ki if cfg.ki is not None else ki
        self.kd = cfg.kd if cfg.kd is not None else kd
        t_f = cfg.t_f if cfg.t_f is not None else self._ts / 2.0
        self._alpha = t_f / (t_f + self._ts)
        self._limit = np.asarray(model.force_limit, dtype=float)
        # The state, updated in place by every route: D (nu), I (nu), e(k-1) (nu), "e(k-1) known".
        self._state = np.zeros(3 * nu + 1)
        self._d, self.integrator, self._e_prev = self._state[0:nu], self._state[nu:2 * nu], self._state[2 * nu:3 * nu]
        self._known = 3 * nu
        self._kernel = None
        self._vel = VelocityEstimator(cfg.velocity, self._ts, nu)
        self._reference = DriveReference(model)
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # y, J(y), u of the last step
        generic = getattr(model, "compiled", None) if model.kernel is None and generic_kernels is not None else None
        if cfg.backend == "compiled" and model.kernel is None and generic is None:
            raise ParameterError(f"backend 'compiled': {missing or 'the model has no compiled kernel'}")
        if cfg.backend != "reference" and cfg.velocity == "difference":  # compiled, on the same state array
            if model.kernel is not None:
                self._kernel = kernels.PSD(model.kernel, self.kp, self.ki, self.kd, self._ts, self._alpha,
                                           self._limit.tolist(), bool(cfg.anti_windup), self._state)
            elif generic is not None:  # any other robot: the compiled generic model's loop closure
                self._kernel = generic_kernels.GenericPSD(generic, *(np.broadcast_to(np.asarray(g, dtype=float), (nu,))
                                                                     for g in (self.kp, self.ki, self.kd)),
                                                          self._ts, self._alpha, self._limit, bool(cfg.anti_windup),
                                                          self._state)
        self.backend = "compiled" if self._kernel is not None else "reference"

    def _pole_placement(self, m: float | np.ndarray) -> tuple:
        """(Kp, Ki, Kd) for the drive-space inertia m (a float, or one per drive)."""
        omega = self.config.omega
        if omega is not None:  # triple pole at -omega on m s^3 + Kd s^2 + Kp s + Ki
            return 3.0 * m * omega**2, m * omega**3, 3.0 * m * omega
        if np.ndim(m) == 0:
            gains = tune(float(m), self._ts)[0]  # highest crossover with GM >= 6 dB, PM >= 45 deg
            return gains.kp, gains.ki, gains.kd
        tuned = {mi: tune(mi, self._ts)[0] for mi in set(m.tolist())}  # one tuning per drive unit
        return tuple(np.array([getattr(tuned[mi], name) for mi in m.tolist()]) for name in ("kp", "ki", "kd"))

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive forces u(k) (nu,) [N or N m] from the encoders and the drive references IK(w(k+1))."""
        if self._kernel is not None:  # the whole step in one call; None: the reference decides (and says why)
            u = self._kernel.control(measurement.q, reference.position)
            if u is not None:
                return u
        return self.control_with_offset(k, measurement, reference, None)

    def gravity_compensated(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray | None:
        """``control`` plus the gravity compensation distribute(y, 0) (6) at the measured
        position, as ``GravityCompensated`` adds it, in one call of the compiled kernel (the
        total is the PSD's own: nothing to note); None where the kernel does not run it."""
        if self._kernel is None:
            return None
        return self._kernel.control(measurement.q, reference.position, measurement.y)

    def control_with_offset(self, k: int, measurement: Measurement, reference: ReferenceWindow,
                            offset: np.ndarray | None, target: tuple[np.ndarray, np.ndarray] | None = None
                            ) -> np.ndarray:
        """``offset`` (nu,) (a feedforward, or None) plus the PID law, saturated as one output
        (the anti-windup sees the sum); offsets run on the reference route. ``target``: the
        platform position (k,) and velocity (k,) the drive references come from instead of
        w(k+1), w'(k+1)."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        q = np.asarray(measurement.q, dtype=float)
        nu, dim = self._nu, self._k
        if q.shape != (nu,) or not all(map(math.isfinite, q.tolist())):
            raise NumericalError(f"PSD: drive encoders must be {nu} finite numbers, got {q!r} at step {k}")
        w = reference.position
        if target is not None:
            w1 = np.asarray(target[0], dtype=float)
        elif type(w) is np.ndarray and w.dtype == np.float64 and w.ndim == 2 and w.shape[0] >= 1 and w.shape[1] == dim:
            w1 = w[0]
        else:
            w1 = window_positions(reference, 1, dim)[0]
        if not np.isfinite(w1).all():
            raise NumericalError(f"PSD: the reference w(k+1) at step {k} is not finite: {w1!r}")
        if self._kernel is not None and offset is None:  # the window converted above (floats, N >= 1)
            u = self._kernel.control(q, w1[None, :])  # None: w(k+1) out of reach, forces not finite (the reference says)
            if u is not None:
                return u
        q_ref = self._reference(w1)
        e = q_ref - q
        e_prev = e if not self._state[self._known] else self._e_prev
        ts = self._ts
        if self._vel.uses_model:
            v1 = reference.velocity[0] if target is None else target[1]
            de = self._model.drive_jacobian(w1) @ np.asarray(v1, dtype=float) - self._drive_velocity(
                q, np.asarray(measurement.y, dtype=float))
        else:
            de = (e - e_prev) / ts  # backward difference
        d = self._alpha * self._d + (1.0 - self._alpha) * self.kd * de  # filtered D
        i_old = self.integrator.copy()
        i_new = i_old + self.ki * ts * e
        u0 = np.zeros(nu) if offset is None else np.asarray(offset, dtype=float)
        u = u0 + self.kp * e + i_new + d
        if self.config.anti_windup:
            # Clamping: hold the integrator where it would push a saturated output further out.
            windup = (np.abs(u) > self._limit) & (np.sign(u) == np.sign(e))
            i_new = np.where(windup, i_old, i_new)
            u = u0 + self.kp * e + i_new + d
        self._d[:], self.integrator[:], self._e_prev[:], self._state[self._known] = d, i_new, e, 1.0
        u = np.clip(u, -self._limit, self._limit)
        if not np.all(np.isfinite(u)):
            raise NumericalError(f"PSD: non-finite drive forces at step {k}")
        if self._vel.uses_model:
            self.note_applied(u)
        return u

    def feedforward_step(self, measurement: Measurement, previous: tuple, following: tuple) -> np.ndarray | None:
        """The compiled step of the PSD with model feedforward (``controllers.psd_ff``): drive
        forces (3,) [N] from the reference samples k (``previous``) and k+1 (``following``), each
        (position, velocity, acceleration) (2,); None where the kernel is not in use or declines
        (the caller runs the reference, ``control_with_offset``, which says what is wrong)."""
        if self._kernel is None:
            return None
        return self._kernel.step_feedforward(measurement.q, *previous, *following)

    def note_applied(self, u: np.ndarray) -> None:
        """The drive forces (nu,) commanded this step in all (a wrapper adding gravity
        compensation tells them); the model-based velocity estimates predict with them."""
        if self._last is not None:
            self._last = (self._last[0], self._last[1], np.asarray(u, dtype=float).copy())

    def _drive_velocity(self, q: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Model-based drive velocity estimate q'(k) (nu,) [m/s or rad/s] (module docstring)."""
        model, ts = self._model, self._ts
        jac = model.drive_jacobian(y)
        accel = None
        if self._last is not None:
            y_prev, jac_prev, u_prev = self._last
            v = (y - y_prev) / ts
            a = model_acceleration(model, y, v, u_prev)  # eqs. (4)-(5) under the last output
            accel = jac @ a + (jac - jac_prev) @ v / ts  # q'' = J y'' + J' y'
        self._last = (y, jac, np.zeros(self._nu))  # the output is filled in by note_applied
        return self._vel.update(q, accel)


@register("psd")
def make_psd(
    omega: float | None = 100.0,
    mass: float | None = None,
    kp: float | None = None,
    ki: float | None = None,
    kd: float | None = None,
    t_f: float | None = None,
    anti_windup: bool = True,
    velocity: str = "difference",
    backend: str = "auto",
) -> PSD:
    """Decentralised PID; parameters as in ``PSDConfig``."""
    return PSD(PSDConfig(omega=omega, mass=mass, kp=kp, ki=ki, kd=kd, t_f=t_f, anti_windup=anti_windup,
                         velocity=velocity, backend=backend))
