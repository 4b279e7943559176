"""LuGre friction of the drives: stiction, a Stribeck drop, presliding with damping.

The LuGre model (Canudas de Wit, Olsson, Astrom, Lischinsky, "A new model for control of
systems with friction", IEEE Trans. Automatic Control 40(3), 1995) describes the contact of a
carriage on its guide by the mean deflection z [m] of elastic bristles. Per drive, with v the
carriage velocity along the guide:

    dz/dt = v - sigma0 |v| z / g(v),     g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2)
    F     = sigma0 z + sigma1 dz/dt + sigma2 v          (the friction force, opposing v)

F_s is the breakaway (static) force, F_c the Coulomb force, v_s the Stribeck velocity, sigma0
the presliding stiffness, sigma1 the micro-damping of the bristles and sigma2 the viscous
coefficient. In steady sliding F = g(v) sgn(v) + sigma2 v; at rest the bristles are a spring of
stiffness sigma0 holding up to F_s, so a force below breakaway gives a bounded presliding
displacement (about F / sigma0) and no drift.

Integration over one physics step h with v frozen: the bristle ODE is linear in z,
dz/dt = v - a z with a = sigma0 |v| / g(v), so it is solved exactly,

    z(h) = z_ss + (z - z_ss) exp(-a h),      z_ss = sgn(v) g(v) / sigma0,

stable for any stiffness and step (a h exceeds 100 in fast sliding). The force held on the
carriage over the step is F = sigma0 z(h) + sigma1 (z(h) - z) / h + sigma2 v: the bristle
spring at the end of the step (implicit in the carriage velocity, which keeps the coupling to
the explicitly held force stable: for the presliding spring on a mass m the step is stable
while h (sigma1 + sigma2) / m + h^2 sigma0 / (2 m) < 2) and the exact mean bristle rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sliding_star.errors import NumericalError, ParameterError

#: Mass seen by each drive's presliding spring [kg]: the generalized eigenvalues of the reduced
#: mass (3) against J_q^T J_q (the three springs sigma0 on the carriages, as a platform stiffness)
#: are 2.61 kg at home and 2.4-2.8 kg across the workspace (a 1e6 N/m spring rings at 95-103 Hz).
DRIVE_MASS = 2.6
#: Largest value of h (sigma1 + sigma2) / m + h^2 sigma0 / (2 m) accepted (stable below 2; the
#: margin covers the lightest drive-space mass, 2.4 kg, and the coupling of the three drives).
STABILITY_MARGIN = 1.5


def _vec3(name: str, value, lo: float, hi: float) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in np.broadcast_to(np.asarray(value, dtype=float), (3,)))
    except (TypeError, ValueError):
        raise ParameterError(f"LuGre {name} must be 3 numbers, got {value!r}") from None
    if not all(math.isfinite(x) for x in v) or min(v) < lo or max(v) > hi:
        raise ParameterError(f"LuGre {name} must be 3 numbers in [{lo:g}, {hi:g}], got {value!r}")
    return v


def critical_damping(stiffness: float, mass: float = DRIVE_MASS) -> float:
    """Micro-damping sigma1 [N s/m] that damps the presliding spring critically: 2 sqrt(sigma0 m).

    Parameters
    ----------
    stiffness : float
        Presliding stiffness sigma0 [N/m].
    mass : float
        Mass on the spring [kg].
    """
    return 2.0 * math.sqrt(stiffness * mass)


@dataclass(frozen=True)
class LuGreConfig:
    """LuGre friction of the three drives (off when every ``static`` level is 0).

    A drive with ``static`` = 0 has no LuGre friction (its ``coulomb`` and ``viscous`` must be 0).

    Attributes
    ----------
    static : tuple of 3 float
        Breakaway force F_s per drive [N], in [0, 50].
    coulomb : tuple of 3 float
        Coulomb force F_c per drive [N], in (0, F_s] where F_s > 0.
    stribeck_velocity : tuple of 3 float
        Stribeck velocity v_s [m/s], in [1e-5, 0.1]: g(v) falls from F_s to F_c over about v_s.
    stiffness : tuple of 3 float
        Presliding (bristle) stiffness sigma0 [N/m], in [1e4, 1e7].
    damping_ratio : tuple of 3 float
        Damping ratio zeta of the presliding spring on ``DRIVE_MASS``, in [0, 2]:
        sigma1 = zeta * 2 sqrt(sigma0 * DRIVE_MASS) (``damping``).
    viscous : tuple of 3 float
        Viscous coefficient sigma2 [N s/m], in [0, 500].
    """

    static: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stribeck_velocity: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
    stiffness: tuple[float, float, float] = (1e6, 1e6, 1e6)
    damping_ratio: tuple[float, float, float] = (1.0, 1.0, 1.0)
    viscous: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        ranges = {"static": (0.0, 50.0), "coulomb": (0.0, 50.0), "stribeck_velocity": (1e-5, 0.1),
                  "stiffness": (1e4, 1e7), "damping_ratio": (0.0, 2.0), "viscous": (0.0, 500.0)}
        for name, (lo, hi) in ranges.items():
            object.__setattr__(self, name, _vec3(name.replace("_", " "), getattr(self, name), lo, hi))
        for i, (fs, fc, s2) in enumerate(zip(self.static, self.coulomb, self.viscous)):
            if fs > 0.0 and not 0.0 < fc <= fs:
                raise ParameterError(f"LuGre coulomb of drive {i + 1} must be in (0, static = {fs:g}] N, got {fc:g}")
            if fs == 0.0 and (fc > 0.0 or s2 > 0.0):
                raise ParameterError(f"LuGre drive {i + 1} has no static level: its coulomb and viscous must be 0 "
                                     "(guide friction without stiction: [plant] coulomb_friction, viscous_friction)")

    @property
    def enabled(self) -> bool:
        return any(v > 0 for v in self.static)

    @property
    def damping(self) -> tuple[float, float, float]:
        """Micro-damping sigma1 per drive [N s/m]."""
        return tuple(z * critical_damping(s) for z, s in zip(self.damping_ratio, self.stiffness))

    def check_step(self, dt: float) -> None:
        """Refuse a physics step dt [s] at which the presliding spring of an active drive on
        ``DRIVE_MASS`` would be near the stability limit of the step (module docstring).

        Raises
        ------
        ParameterError
            Naming the drive, the stiffness and damping, and the step.
        """
        for i, (fs, s0, s1, s2) in enumerate(zip(self.static, self.stiffness, self.damping, self.viscous)):
            index = dt * (s1 + s2) / DRIVE_MASS + dt * dt * s0 / (2.0 * DRIVE_MASS)
            if fs > 0.0 and index > STABILITY_MARGIN:
                raise ParameterError(
                    f"LuGre drive {i + 1}: stiffness {s0:g} N/m with damping {s1 + s2:g} N s/m is too stiff for the "
                    f"physics step {dt:g} s (h (sigma1 + sigma2) / m + h^2 sigma0 / 2m = {index:.2f} > "
                    f"{STABILITY_MARGIN:g}); lower the stiffness or the damping ratio")


class LuGreFriction:
    """State (bristle deflections) of the LuGre friction of the three drives (module docstring).

    Parameters
    ----------
    config : LuGreConfig
    dt : float
        Physics step h [s] over which each ``update`` holds its force, > 0.
    drives : int
        Number of drives (3 on Sliding Star; with another number every parameter of the
        config must be the same on its three entries, and applies to every drive).

    Attributes
    ----------
    z : list of float
        Bristle deflections [m] (0 for an inactive drive).
    force : list of float
        Force on each carriage along its guide over the last step [N] (minus the friction F).
    """

    def __init__(self, config: LuGreConfig, dt: float, drives: int = 3) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"LuGre friction: the physics step must be a positive number of seconds, got {dt!r}")
        config.check_step(dt)
        self.config = config
        self.dt = float(dt)
        per_drive = [config.static, config.coulomb, config.stribeck_velocity, config.stiffness, config.damping,
                     config.viscous]
        if drives != 3:  # another number of drives: the same values on every drive
            if any(len(set(values)) > 1 for values in per_drive):
                raise ParameterError(f"LuGre friction of {drives} drives: give one value per parameter "
                                     "(the same on every drive)")
            per_drive = [values[:1] * drives for values in per_drive]
        self.n_drives = int(drives)
        # per active drive: index, F_s - F_c, F_c, 1 / v_s, sigma0, sigma1, sigma2
        self._drives = [(i, fs - fc, fc, 1.0 / vs, s0, s1, s2)
                        for i, (fs, fc, vs, s0, s1, s2) in enumerate(zip(*per_drive)) if fs > 0.0]
        self.reset()

    def reset(self) -> None:
        """Relaxed bristles (z = 0): at rest with no friction force."""
        self.z = [0.0] * self.n_drives
        self.force = [0.0] * self.n_drives

    def update(self, v) -> list[float]:
        """Advance the bristles over one physics step with the carriage velocities v (3,) [m/s]
        frozen; return the forces (3,) [N] on the carriages for that step (opposing the motion).

        Raises
        ------
        NumericalError
            If a velocity is not finite (the physics has failed).
        """
        h, z, force = self.dt, self.z, self.force
        for i, dg, fc, inv_vs, s0, s1, s2 in self._drives:
            vi = float(v[i])
            zi = z[i]
            if vi == 0.0:
                force[i] = -s0 * zi
                continue
            if not math.isfinite(vi):
                raise NumericalError(f"LuGre friction: drive {i + 1} velocity must be finite, got {vi!r}")
            r = vi * inv_vs
            g = fc + dg * math.exp(-r * r)
            z_ss = math.copysign(g / s0, vi)  # steady-sliding deflection
            z_new = z_ss + (zi - z_ss) * math.exp(-s0 * abs(vi) * h / g)  # exact over the step
            force[i] = -(s0 * z_new + s1 * (z_new - zi) / h + s2 * vi)
            z[i] = z_new
        return force
