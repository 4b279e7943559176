"""LuGre friction of the drives: stiction, a Stribeck drop, presliding with damping.

The LuGre model (Canudas de Wit, Olsson, Astrom, Lischinsky, "A new model for control of
systems with friction", IEEE Trans. Automatic Control 40(3), 1995) describes the contact of a
carriage on its guide (or of a rotary drive in its bearing) by the mean deflection z [m or rad]
of elastic bristles. Per drive, with v the drive velocity (along the guide, or about the axis):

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

#: Mass seen by each drive's presliding spring on Sliding Star [kg]: the generalized eigenvalues of
#: the reduced mass (3) against J_q^T J_q (the three springs sigma0 on the carriages, as a platform
#: stiffness) are 2.61 kg at home and 2.4-2.8 kg across the workspace (a 1e6 N/m spring rings at
#: 95-103 Hz). Another robot gives its own (``LuGreConfig.drive_mass``, from the robot registry).
DRIVE_MASS = 2.6
#: Largest value of h (sigma1 + sigma2) / m + h^2 sigma0 / (2 m) accepted (stable below 2; the
#: margin covers the lightest drive-space mass, 2.4 kg on Sliding Star, and the coupling of the drives).
STABILITY_MARGIN = 1.5


def per_drive(name: str, value, lo: float, hi: float) -> tuple[float, ...]:
    """A per-drive parameter as a tuple of floats: a number (every drive alike) becomes one value,
    a sequence one value per drive; each finite and in [lo, hi].

    Raises
    ------
    ParameterError
        Naming ``name`` and the range.
    """
    try:
        v = tuple(float(x) for x in np.atleast_1d(np.asarray(value, dtype=float)).ravel())
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be numbers (one, or one per drive), got {value!r}") from None
    if not v or not all(math.isfinite(x) for x in v) or min(v) < lo or max(v) > hi:
        raise ParameterError(f"{name} must be numbers in [{lo:g}, {hi:g}] (one, or one per drive), got {value!r}")
    return v


def broadcast(values: tuple[float, ...], drives: int, name: str, robot: str = "") -> tuple[float, ...]:
    """``values`` for ``drives`` drives: a single value repeated, or exactly one per drive.

    Raises
    ------
    ParameterError
        Any other number of values (one line naming ``name``, the robot and its drives).
    """
    if len(values) == 1:
        return tuple(values) * drives
    if len(values) != drives:
        who = f"robot {robot!r}" if robot else "the plant"
        raise ParameterError(f"{name}: {who} has {drives} drives, got {len(values)} values")
    return tuple(values)


def critical_damping(stiffness: float, mass: float = DRIVE_MASS) -> float:
    """Micro-damping sigma1 [N s/m] that damps the presliding spring critically: 2 sqrt(sigma0 m).

    Parameters
    ----------
    stiffness : float
        Presliding stiffness sigma0 [N/m or N m/rad].
    mass : float
        Mass [kg] (or moment of inertia [kg m^2] on a rotary drive) on the spring.
    """
    return 2.0 * math.sqrt(stiffness * mass)


#: The per-drive fields of ``LuGreConfig`` and their ranges.
_RANGES = {"static": (0.0, 50.0), "coulomb": (0.0, 50.0), "stribeck_velocity": (1e-5, 0.1),
           "stiffness": (1e4, 1e7), "damping_ratio": (0.0, 2.0), "viscous": (0.0, 500.0)}


@dataclass(frozen=True)
class LuGreConfig:
    """LuGre friction of the drives (off when every ``static`` level is 0).

    Every per-drive field is a number (the same on every drive) or one value per drive; units are
    those of the robot's drives (N, m on a prismatic drive; N m, rad on a rotary one). A drive
    with ``static`` = 0 has no LuGre friction (its ``coulomb`` and ``viscous`` must be 0).

    Attributes
    ----------
    static : tuple of float
        Breakaway force F_s per drive [N or N m], in [0, 50].
    coulomb : tuple of float
        Coulomb force F_c per drive [N or N m], in (0, F_s] where F_s > 0.
    stribeck_velocity : tuple of float
        Stribeck velocity v_s [m/s or rad/s], in [1e-5, 0.1]: g(v) falls from F_s to F_c over about v_s.
    stiffness : tuple of float
        Presliding (bristle) stiffness sigma0 [N/m or N m/rad], in [1e4, 1e7].
    damping_ratio : tuple of float
        Damping ratio zeta of the presliding spring on ``drive_mass``, in [0, 2]:
        sigma1 = zeta * 2 sqrt(sigma0 * drive_mass) (``damping``).
    viscous : tuple of float
        Viscous coefficient sigma2 [N s/m or N m s/rad], in [0, 500].
    drive_mass : float
        Mass [kg] (moment of inertia [kg m^2] on rotary drives) each drive's presliding spring
        moves: ``DRIVE_MASS`` on Sliding Star; the robot registry has every robot's.
    """

    static: tuple[float, ...] = (0.0,)
    coulomb: tuple[float, ...] = (0.0,)
    stribeck_velocity: tuple[float, ...] = (1e-3,)
    stiffness: tuple[float, ...] = (1e6,)
    damping_ratio: tuple[float, ...] = (1.0,)
    viscous: tuple[float, ...] = (0.0,)
    drive_mass: float = DRIVE_MASS

    def __post_init__(self) -> None:
        for name, (lo, hi) in _RANGES.items():
            object.__setattr__(self, name, per_drive(f"LuGre {name.replace('_', ' ')}", getattr(self, name), lo, hi))
        m = self.drive_mass
        if isinstance(m, bool) or not isinstance(m, (int, float, np.floating)) or not (math.isfinite(m) and m > 0):
            raise ParameterError(f"LuGre drive mass must be a positive number (kg or kg m^2), got {m!r}")
        object.__setattr__(self, "drive_mass", float(m))
        n = self.drives
        for i, (fs, fc, s2) in enumerate(zip(*(broadcast(getattr(self, k), n, f"LuGre {k}")
                                               for k in ("static", "coulomb", "viscous")))):
            if fs > 0.0 and not 0.0 < fc <= fs:
                raise ParameterError(f"LuGre coulomb of drive {i + 1} must be in (0, static = {fs:g}], got {fc:g}")
            if fs == 0.0 and (fc > 0.0 or s2 > 0.0):
                raise ParameterError(f"LuGre drive {i + 1} has no static level: its coulomb and viscous must be 0 "
                                     "(guide friction without stiction: [plant] coulomb_friction, viscous_friction)")

    @property
    def drives(self) -> int:
        """The number of drives the values describe (1: the same on every drive)."""
        lengths = {len(getattr(self, k)) for k in _RANGES} - {1}
        if len(lengths) > 1:
            raise ParameterError("LuGre parameters: give one value for every drive or one per drive, not lists of "
                                 f"lengths {sorted(lengths)}")
        return lengths.pop() if lengths else 1

    @property
    def enabled(self) -> bool:
        return any(v > 0 for v in self.static)

    @property
    def damping(self) -> tuple[float, ...]:
        """Micro-damping sigma1 per drive [N s/m or N m s/rad] (the values' own count)."""
        n = self.drives
        return tuple(z * critical_damping(s, self.drive_mass) for z, s in
                     zip(broadcast(self.damping_ratio, n, "LuGre damping ratio"), broadcast(self.stiffness, n, "")))

    def for_drives(self, drives: int, robot: str = "") -> dict[str, tuple[float, ...]]:
        """Every per-drive value (and ``damping``) for ``drives`` drives.

        Raises
        ------
        ParameterError
            A field with neither one value nor ``drives`` (naming the field and the robot).
        """
        out = {k: broadcast(getattr(self, k), drives, f"LuGre {k}", robot) for k in _RANGES}
        out["damping"] = tuple(z * critical_damping(s, self.drive_mass)
                               for z, s in zip(out["damping_ratio"], out["stiffness"]))
        return out

    def check_step(self, dt: float) -> None:
        """Refuse a physics step dt [s] at which the presliding spring of an active drive on
        ``drive_mass`` would be near the stability limit of the step (module docstring).

        Raises
        ------
        ParameterError
            Naming the drive, the stiffness and damping, and the step.
        """
        v, m = self.for_drives(self.drives), self.drive_mass
        for i, (fs, s0, s1, s2) in enumerate(zip(v["static"], v["stiffness"], v["damping"], v["viscous"])):
            index = dt * (s1 + s2) / m + dt * dt * s0 / (2.0 * m)
            if fs > 0.0 and index > STABILITY_MARGIN:
                raise ParameterError(
                    f"LuGre drive {i + 1}: stiffness {s0:g} with damping {s1 + s2:g} (SI units) is too stiff for the "
                    f"physics step {dt:g} s on a drive mass of {m:g} (h (sigma1 + sigma2) / m + h^2 sigma0 / 2m = "
                    f"{index:.2f} > {STABILITY_MARGIN:g}); lower the stiffness or the damping ratio")


class LuGreFriction:
    """State (bristle deflections) of the LuGre friction of a robot's drives (module docstring).

    Parameters
    ----------
    config : LuGreConfig
    dt : float
        Physics step h [s] over which each ``update`` holds its force, > 0.
    drives : int, optional
        Number of drives (default: the config's own count, ``LuGreConfig.drives``); a field with
        one value applies to every drive.
    robot : str
        The robot's name, for messages.

    Attributes
    ----------
    z : list of float
        Bristle deflections [m or rad] (0 for an inactive drive).
    force : list of float
        Force (torque) on each drive over the last step [N or N m] (minus the friction F).

    Raises
    ------
    ParameterError
        A step that is not a positive number, a spring too stiff for it, or a field whose
        number of values is neither one nor ``drives``.
    """

    def __init__(self, config: LuGreConfig, dt: float, drives: int | None = None, robot: str = "") -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"LuGre friction: the physics step must be a positive number of seconds, got {dt!r}")
        self.n_drives = int(config.drives if drives is None else drives)
        v = config.for_drives(self.n_drives, robot)
        config.check_step(dt)
        self.config = config
        self.dt = float(dt)
        # per active drive: index, F_s - F_c, F_c, 1 / v_s, sigma0, sigma1, sigma2
        columns = zip(v["static"], v["coulomb"], v["stribeck_velocity"], v["stiffness"], v["damping"], v["viscous"])
        self._drives = [(i, fs - fc, fc, 1.0 / vs, s0, s1, s2)
                        for i, (fs, fc, vs, s0, s1, s2) in enumerate(columns) if fs > 0.0]
        self.reset()

    def reset(self) -> None:
        """Relaxed bristles (z = 0): at rest with no friction force."""
        self.z = [0.0] * self.n_drives
        self.force = [0.0] * self.n_drives

    def update(self, v) -> list[float]:
        """Advance the bristles over one physics step with the drive velocities v (nu,) [m/s or
        rad/s] frozen; return the forces (nu,) [N or N m] on the drives for that step (opposing
        the motion).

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
