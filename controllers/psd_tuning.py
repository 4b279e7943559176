"""Tuning of the PSD baselines: the highest bandwidth with stated stability margins.

The nominal loop of one drive is the sampled, held and (optionally) delayed double integrator
of the drive-space inertia m at home (``psd.drive_space_inertia``, 1.74 kg for the shipped
robot) closed by the discrete PID of ``controllers.psd``:

    P(z) = Ts² (z + 1) / (2 m (z - 1)²) · z^-d          (ZOH of 1 / (m s²); d samples of delay)
    C(z) = Kp + Ki Ts z / (z - 1) + (1 - a) Kd (z - 1) / (Ts (z - a)),  a = T_f / (T_f + Ts)

The runner applies u(k), computed from the encoders read at k Ts, over [k Ts, (k+1) Ts) with
no further delay, so d = 0 describes it (``delay`` models a controller that needs a sample).

The gains have the shape ``Kp = 3 p m ω², Ki = m ω³, Kd = 3 m ω`` (T_f = Ts/2); p = 1 is the
triple pole at -ω of ``m s³ + Kd s² + Kp s + Ki`` (the pole-placement default of
``controllers.psd``), a smaller p moves the PD zero down and gives phase lead at the crossover.
``tune`` returns, over a grid of p in [0.1, 1], the design with the highest gain-crossover
frequency (the bandwidth) whose sampled loop is stable with a gain margin >= ``gm_db`` on both
sides and a phase margin >= ``pm_deg``. Both sides: the loop has three poles at z = 1 (the
integrator and the double integrator), so its phase starts at -270° and there is a phase
crossover below the gain crossover too, where a *lower* gain would destabilise the loop
(``Margins.gm_low_db``).

Numbers for the shipped robot (m = 1.740 kg, Ts = 2 ms, d = 0, GM >= 6 dB, PM >= 45°) are in
docs/controllers.md; the triple pole alone (p = 1) reaches ω = 52 rad/s (crossover 167 rad/s),
and the former default ω = 100 rad/s has PM 23° and GM 6.9 dB.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from sliding_star.errors import ParameterError

__all__ = ["Margins", "PSDGains", "SHAPES", "loop_response", "margins", "pid_gains", "tune"]


@dataclass(frozen=True)
class PSDGains:
    """Gains of one PSD design.

    Attributes
    ----------
    omega : float
        Triple-pole design frequency ω [rad/s].
    kp, ki, kd : float
        [N/m], [N/(m s)], [N s/m].
    t_f : float
        Derivative filter time constant [s].
    p : float
        Shape factor of the proportional gain (1: triple pole).
    """

    omega: float
    kp: float
    ki: float
    kd: float
    t_f: float
    p: float = 1.0


@dataclass(frozen=True)
class Margins:
    """Stability margins of the sampled loop L(z) = C(z) P(z).

    Attributes
    ----------
    stable : bool
        Every closed-loop pole strictly inside the unit circle.
    crossover : float
        Gain-crossover frequency [rad/s] (the highest where |L| = 1).
    pm_deg : float
        Phase margin at the crossover [deg].
    gm_db : float
        Gain margin [dB]: -20 log10 |L| at the first phase crossover above the gain crossover
        (inf if there is none below the Nyquist frequency).
    gm_low_db : float
        Lower gain margin [dB]: 20 log10 |L| at the phase crossover below the gain crossover
        (inf if there is none).
    """

    stable: bool
    crossover: float
    pm_deg: float
    gm_db: float
    gm_low_db: float


def pid_gains(mass: float, omega: float, ts: float, p: float = 1.0) -> PSDGains:
    """``Kp = 3 p m ω², Ki = m ω³, Kd = 3 m ω``, T_f = Ts/2 (p = 1: triple pole at -ω)."""
    return PSDGains(omega, 3.0 * p * mass * omega**2, mass * omega**3, 3.0 * mass * omega, ts / 2.0, p)


def _loop_polynomials(g: PSDGains, mass: float, ts: float, delay: int) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of L(z) (coefficients, highest power first)."""
    a = g.t_f / (g.t_f + ts)
    kdd = (1.0 - a) * g.kd / ts
    # C(z) over the common denominator (z - 1)(z - a).
    pz1, pza = np.array([1.0, -1.0]), np.array([1.0, -a])
    c_num = np.polyadd(np.polyadd(g.kp * np.polymul(pz1, pza), g.ki * ts * np.polymul([1.0, 0.0], pza)),
                       kdd * np.polymul(pz1, pz1))
    c_den = np.polymul(pz1, pza)
    p_num = ts**2 / (2.0 * mass) * np.array([1.0, 1.0])  # ZOH of 1 / (m s^2)
    p_den = np.polymul(np.polymul(pz1, pz1), np.r_[1.0, np.zeros(delay)])  # (z - 1)^2 z^d
    return np.polymul(c_num, p_num), np.polymul(c_den, p_den)


def loop_response(g: PSDGains, mass: float, ts: float, omega: np.ndarray, delay: int = 0) -> np.ndarray:
    """L(e^{jωTs}) (complex, shape of omega) of the PSD loop at frequencies omega [rad/s]."""
    num, den = _loop_polynomials(g, mass, ts, delay)
    z = np.exp(1j * np.asarray(omega, dtype=float) * ts)
    return np.polyval(num, z) / np.polyval(den, z)


def _crossing(x: np.ndarray, f: np.ndarray, i: int) -> float:
    """Linear interpolation of the zero of f between samples i and i + 1."""
    return float(x[i] - f[i] * (x[i + 1] - x[i]) / (f[i + 1] - f[i]))


def margins(g: PSDGains, mass: float, ts: float, delay: int = 0, points: int = 20000) -> Margins:
    """Stability, crossover, phase and gain margins of the sampled PSD loop (module docstring).

    The frequency response is sampled on a logarithmic grid of ``points`` frequencies from
    1e-3 of the Nyquist frequency to just below it; crossings are interpolated linearly.
    """
    num, den = _loop_polynomials(g, mass, ts, delay)
    stable = bool(np.all(np.abs(np.roots(np.polyadd(den, num))) < 1.0))  # 1 + L = 0
    nyq = np.pi / ts
    w = np.geomspace(1e-3 * nyq, nyq * (1.0 - 1e-6), points)
    resp = loop_response(g, mass, ts, w, delay)
    mag = np.abs(resp)
    # Phase unwrapped from -270 deg at low frequency (three poles at z = 1).
    phase = np.unwrap(np.angle(resp))
    phase -= 2.0 * np.pi * np.round((phase[0] + 1.5 * np.pi) / (2.0 * np.pi))
    ldb = 20.0 * np.log10(mag)
    cross = np.nonzero(np.diff(np.sign(ldb)))[0]
    if cross.size == 0:
        raise ParameterError("PSD tuning: the loop gain never crosses 1 below the Nyquist frequency")
    ic = int(cross[-1])
    wc = _crossing(w, ldb, ic)
    ph_c = np.interp(wc, w[ic : ic + 2], phase[ic : ic + 2])
    pm = float(np.degrees(ph_c) + 180.0)
    rel = phase + np.pi  # zero at the -180 deg crossings
    pcs = np.nonzero(np.diff(np.sign(rel)))[0]
    gm, gm_low = np.inf, np.inf
    for i in pcs:
        wp = _crossing(w, rel, int(i))
        l_db = float(np.interp(wp, w[i : i + 2], ldb[i : i + 2]))
        if wp > wc:
            gm = min(gm, -l_db)
        else:
            gm_low = min(gm_low, l_db)
    return Margins(stable, wc, pm, gm, gm_low)


SHAPES = tuple(float(v) for v in np.geomspace(0.1, 1.0, 13))  #: grid of p searched by ``tune``


def _highest_omega(mass: float, ts: float, p: float, gm_db: float, pm_deg: float, delay: int) -> float | None:
    """Largest ω (bisection, 1e-4 relative) meeting the margins for shape p; None if none does."""

    def ok(om: float) -> bool:
        m = margins(pid_gains(mass, om, ts, p), mass, ts, delay, points=3000)
        return m.stable and m.gm_db >= gm_db and m.gm_low_db >= gm_db and m.pm_deg >= pm_deg

    grid = np.geomspace(1e-3, 1.0, 60) * np.pi / ts
    good = [i for i, om in enumerate(grid) if ok(float(om))]
    if not good:
        return None
    i = good[-1]
    lo, hi = float(grid[i]), float(grid[min(i + 1, grid.size - 1)])
    while hi - lo > 1e-4 * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


@functools.lru_cache(maxsize=16)  # a pure function of its arguments, ~1 s each
def tune(mass: float, ts: float, gm_db: float = 6.0, pm_deg: float = 45.0, delay: int = 0,
         shapes: tuple[float, ...] = SHAPES) -> tuple[PSDGains, Margins]:
    """The PSD design of highest crossover with GM >= gm_db (both sides) and PM >= pm_deg.

    Parameters
    ----------
    mass : float
        Drive-space inertia [kg], > 0.
    ts : float
        Sampling period [s], > 0.
    gm_db, pm_deg : float
        Required gain margin [dB] and phase margin [deg], >= 0.
    delay : int
        Samples of delay in the loop (0: the runner's loop).
    shapes : tuple of float
        Values of p searched (module docstring).

    Returns
    -------
    gains : PSDGains
    margins : Margins
        Of the returned design (on the fine frequency grid of ``margins``).
    """
    if not (mass > 0 and ts > 0 and gm_db >= 0 and pm_deg >= 0 and delay >= 0):
        raise ParameterError(f"PSD tuning: need mass > 0, ts > 0, margins >= 0, delay >= 0; got mass={mass!r}, "
                             f"ts={ts!r}, gm_db={gm_db!r}, pm_deg={pm_deg!r}, delay={delay!r}")
    best: tuple[float, PSDGains, Margins] | None = None
    for p in shapes:
        om = _highest_omega(mass, ts, p, gm_db, pm_deg, delay)
        if om is None:
            continue
        gains = pid_gains(mass, om, ts, p)
        m = margins(gains, mass, ts, delay)
        if best is None or m.crossover > best[0]:
            best = (m.crossover, gains, m)
    if best is None:
        raise ParameterError(f"PSD tuning: no design meets GM >= {gm_db} dB and PM >= {pm_deg} deg")
    return best[1], best[2]
