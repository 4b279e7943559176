"""The exciting trajectory of an identification experiment: a finite Fourier series of the platform
coordinates, chosen to keep the regressor well conditioned.

Each platform coordinate moves about a centre c (the scenario reference's first position) as

    y(t) = c + A w(t) S(t),   S(t) = sum_{l=1..L} a_l sin(2 pi l f0 t) + b_l (cos(2 pi l f0 t) - 1)

(the periodic excitation of Swevers et al., normalised to max |S| = 1), with w(t) a quintic
ramp from 0 to 1 over the first ``ramp`` seconds and back to 0 over the last, so that the
trajectory starts and ends at rest at c. Among ``candidates`` random sets of coefficients
(seeded; a_l, b_l normal with the l-th harmonic's weight 1/l), each scaled by bisection to the
largest amplitude whose design samples stay inside the nominal model's workspace
(``check_workspace``) and whose nominal drive forces stay within ``force_fraction`` of the drive
limits, the one with the smallest condition number of the column-normalised regressor (``rows``
of ``model.JointDynamics``) is chosen. The scenario's own reference is not used beyond its
first position (a plain ``hold`` is enough).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sliding_star.errors import SlidingStarError
from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios.identify import model as model_mod
from sliding_star.scenarios.schema import ScenarioError

#: Largest amplitude tried per coordinate: x, z [m] and phi [rad].
MAX_AMPLITUDE = {"x": 0.2, "y": 0.2, "z": 0.2, "phi": 0.6}
#: Time step of the finite differences of the joint coordinates at the design points [s].
DIFFERENCE_STEP = 1e-3


@dataclass(frozen=True)
class ExcitationConfig:
    """How the exciting trajectory is designed.

    Parameters
    ----------
    duration : float
        Length of the experiment [s], ramps included.
    base_frequency : float
        Fundamental f0 of the Fourier series [Hz].
    harmonics : int
        Number L of harmonics.
    ramp : float
        Length of the ramp in and of the ramp out [s].
    candidates : int
        Random coefficient sets tried.
    force_fraction : float
        Largest nominal drive force along the design, as a fraction of the drive limits (the rest
        is left to the unknown parameters and the feedback).
    design_points : int
        Samples of the design (workspace, forces and condition number).
    seed : int
        Seed of the coefficients.
    """

    duration: float = 6.0
    base_frequency: float = 0.5
    harmonics: int = 4
    ramp: float = 0.5
    candidates: int = 6
    force_fraction: float = 0.5
    design_points: int = 100
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and 2.0 * self.ramp + 1.0 / self.base_frequency <= self.duration <= 600.0):
            raise ScenarioError(f"--duration: the experiment needs at least one period of {1 / self.base_frequency:g} s "
                                f"and the two ramps of {self.ramp:g} s (at most 600 s), got {self.duration:g} s")


@dataclass(frozen=True)
class Excitation:
    """The designed excitation.

    Attributes
    ----------
    trajectory : Trajectory
        The reference the experiment's controller tracks (sampled at Ts).
    centre : ndarray, shape (k,)
        Centre c [m, rad].
    amplitude : ndarray, shape (k,)
        A per coordinate [m, rad].
    condition_number : float
        Of the column-normalised regressor along the design (nominal model, no noise).
    peak_force : float
        Largest nominal drive force along the design, as a fraction of the drive limits.
    description : str
        One line for ``identified.toml``.
    """

    trajectory: Trajectory
    centre: np.ndarray
    amplitude: np.ndarray
    condition_number: float
    peak_force: float
    description: str


def _ramp(t: np.ndarray, duration: float, ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """w, w', w'' of the quintic ramp in and out (C2, 0 at both ends, 1 in between)."""
    w, wd, wdd = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
    for tau, sign in (((t / ramp), 1.0), (((duration - t) / ramp), -1.0)):
        on = tau < 1.0
        x = np.clip(tau[on], 0.0, 1.0)
        w[on] *= 10 * x**3 - 15 * x**4 + 6 * x**5
        wd[on] = sign * (30 * x**2 - 60 * x**3 + 30 * x**4) / ramp
        wdd[on] = (60 * x - 180 * x**2 + 120 * x**3) / ramp**2
    return w, wd, wdd


def series(coefficients: np.ndarray, f0: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """S, S', S'' (n, k) of the Fourier series with ``coefficients`` (k, L, 2) at times t (n,)."""
    k, n_harm, _ = coefficients.shape
    omega = 2.0 * math.pi * f0 * np.arange(1, n_harm + 1)
    arg = t[:, None] * omega[None, :]
    sin, cos = np.sin(arg), np.cos(arg)
    a, b = coefficients[..., 0], coefficients[..., 1]  # (k, L)
    s = sin @ a.T + (cos - 1.0) @ b.T
    sd = (cos * omega) @ a.T - (sin * omega) @ b.T
    sdd = -(sin * omega**2) @ a.T - (cos * omega**2) @ b.T
    return s, sd, sdd


def motion(coefficients: np.ndarray, amplitude: np.ndarray, centre: np.ndarray, cfg: ExcitationConfig,
           t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration (n, k) of the excitation at times t."""
    s, sd, sdd = series(coefficients, cfg.base_frequency, t)
    w, wd, wdd = (v[:, None] for v in _ramp(t, cfg.duration, cfg.ramp))
    return (centre + amplitude * w * s, amplitude * (wd * s + w * sd),
            amplitude * (wdd * s + 2.0 * wd * sd + w * sdd))


def _random_coefficients(rng: np.random.Generator, k: int, cfg: ExcitationConfig) -> np.ndarray:
    """Coefficients (k, L, 2) normalised so that max |S| = 1 over a period."""
    weight = 1.0 / np.arange(1, cfg.harmonics + 1)
    c = rng.standard_normal((k, cfg.harmonics, 2)) * weight[None, :, None]
    t = np.linspace(0.0, 1.0 / cfg.base_frequency, 400)
    peak = np.max(np.abs(series(c, cfg.base_frequency, t)[0]), axis=0)
    return c / peak[:, None, None]


def _inside(interface, positions: np.ndarray) -> bool:
    try:
        for y in positions:
            interface.check_workspace(y, "excitation")
    except SlidingStarError:
        return False
    return True


def design_rows(dyn: model_mod.JointDynamics, positions: np.ndarray, velocities: np.ndarray,
                accelerations: np.ndarray, friction: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
    """The regressor (n k, p) and the nominal drive forces (n, nu) along design samples, the joint
    velocities and accelerations by central differences of the closed loops over DIFFERENCE_STEP."""
    h = DIFFERENCE_STEP
    rows, forces, s0 = [], [], None
    for y, yd, ydd in zip(positions, velocities, accelerations):
        s0 = dyn.platform_state(y, s0)
        sp = dyn.platform_state(y + h * yd + 0.5 * h * h * ydd, s0)
        sm = dyn.platform_state(y - h * yd + 0.5 * h * h * ydd, s0)
        sd, sdd = (sp - sm) / (2 * h), (sp - 2 * s0 + sm) / h**2
        r = dyn.null_space(s0)
        force = r.T @ dyn.inverse(s0, sd, sdd)[0]  # what the drives must produce, (3)-(5)
        forces.append(np.linalg.pinv(r.T @ dyn.transmission) @ force)  # its minimum-norm distribution (6)
        rows.append(dyn.rows(s0, sd, sdd, np.zeros(dyn.model.nu), friction)[1])
    return np.concatenate(rows, axis=0), np.array(forces)


def condition_number(w: np.ndarray) -> float:
    """Condition number of the regressor with unit-norm columns (inf if a column is zero)."""
    norms = np.linalg.norm(w, axis=0)
    if w.size == 0 or np.any(norms == 0):
        return math.inf
    sv = np.linalg.svd(w / norms, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf


def design(dyn: model_mod.JointDynamics, centre: np.ndarray, output_names: tuple[str, ...], ts: float,
           friction: tuple[bool, bool], cfg: ExcitationConfig) -> tuple[Excitation, np.ndarray]:
    """The exciting trajectory about ``centre`` for the candidate ``dyn`` (module docstring).

    Returns
    -------
    excitation : Excitation
    regressor : ndarray
        The chosen design's regressor (for the identifiability check before the experiment).

    Raises
    ------
    ScenarioError
        If no amplitude keeps the design inside the workspace and the drive limits.

    Long: the candidates' loop with its bisection of the amplitude and the force check reads best whole.
    """
    rng = np.random.default_rng(cfg.seed)
    k = centre.size
    t_design = np.linspace(0.0, cfg.duration, cfg.design_points)
    limit = np.asarray(dyn.interface.force_limit, dtype=float)
    top = np.array([MAX_AMPLITUDE[n] for n in output_names])
    best = None
    for _ in range(cfg.candidates):
        coef = _random_coefficients(rng, k, cfg)
        lo, hi = 0.0, 1.0
        for _ in range(7):  # the largest amplitude whose design stays in the workspace
            mid = 0.5 * (lo + hi)
            if _inside(dyn.interface, motion(coef, mid * top, centre, cfg, t_design)[0]):
                lo = mid
            else:
                hi = mid
        scale = 0.9 * lo
        for _ in range(6):  # and within the drive limits
            if scale <= 0:
                break
            pos, vel, acc = motion(coef, scale * top, centre, cfg, t_design)
            w, forces = design_rows(dyn, pos, vel, acc, friction)
            peak = float(np.max(np.abs(forces) / limit))
            if peak <= cfg.force_fraction:
                break
            scale *= 0.8 * cfg.force_fraction / peak
        if scale <= 0 or peak > cfg.force_fraction:
            continue
        cond = condition_number(w)
        if best is None or cond < best[0]:
            best = (cond, coef, scale * top, peak, w)
    if best is None:
        raise ScenarioError(f"the excitation about {np.round(centre, 4).tolist()} cannot stay inside the workspace and "
                            f"within {cfg.force_fraction:g} of the drive limits; start the reference elsewhere")
    cond, coef, amplitude, peak, w = best
    n = int(round(cfg.duration / ts)) + 1
    t = np.arange(n) * ts
    pos, vel, acc = motion(coef, amplitude, centre, cfg, t)
    traj = Trajectory.from_platform(t, output_names, pos, vel, acc).with_meta(planner="excitation")
    amp = ", ".join(f"{n} {a:.3g}" for n, a in zip(output_names, amplitude))
    text = (f"Fourier series of {cfg.harmonics} harmonics of {cfg.base_frequency:g} Hz about "
            f"{np.round(centre, 4).tolist()} (amplitude {amp}), {cfg.ramp:g} s ramps, best of {cfg.candidates} "
            f"(seed {cfg.seed})")
    return Excitation(traj, centre, amplitude, cond, peak, text), w
