"""Kinematically optimal design of trajectories, the paper's section 4.1, eqs. (20)-(24).

Steps, as the paper lists them:

1. the path length l and the rotation range psi (20) (``planners.paths``);
2. the final time from the boundary velocities (21), ``t1 = 2 l / (v_i + v_f)``,
   ``t2 = 2 psi / (omega_i + omega_f)``, the larger one; where they give no answer (both
   boundary speeds zero) the time-optimal final time within the user's limits on speed and
   acceleration, and where the time (21) would break the limits, the shortest longer time that
   keeps them;
3. the geometric parameters rho = s(t) in [0, l] and psi(t) in [0, psi_f] (23) from polynomials
   of the acceleration (22) of 3rd or 5th order with the boundary conditions on s, v, a
   (5th order also zero jerk at both ends);
4. the coordinates w = p(rho(t)) sampled at Ts, with v and a analytic for parametric paths
   (``v = p'(rho) rho'``, ``a = p''(rho) rho'^2 + p'(rho) rho''``) and by the differences (24)
   for tables.

The limits apply to the Cartesian speed |v| and acceleration |a| (including the normal part
v^2 kappa on curved paths), and to |omega|, |alpha| for the rotation.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sliding_star.planners.paths import Path, TablePath
from sliding_star.planners.trajectory import Trajectory
from sliding_star.errors import ParameterError

#: Relative slack allowed on the limits (rounding).
LIMIT_RTOL = 1e-9
#: Points of the grid on which the peaks of a time law are searched.
GRID = 4001


@dataclass(frozen=True)
class KinematicConfig:
    """Configuration of the kinematic design.

    Attributes
    ----------
    ts : float
        Sampling period Ts of the result [s], > 0.
    order : int
        Order of the acceleration polynomial (22): 3 or 5.
    v_initial, v_final : float
        Path speed at the start and the end [m/s], >= 0.
    a_initial, a_final : float
        Path (tangential) acceleration at the start and the end [m/s^2]; the paper selects 0.
    v_max, a_max : float or None
        Limits on the speed [m/s] and the acceleration magnitude [m/s^2], > 0.
    t_final : float or None
        Final time T [s], > 0, instead of (21) and the limits (then checked against them).
    psi_initial : float
        Initial rotation [rad].
    psi_final : float or None
        Final rotation [rad]; None: no rotation in the result.
    omega_initial, omega_final : float
        Rotation rates at the start and the end [rad/s], in the sense of the rotation (>= 0).
    alpha_initial, alpha_final : float
        Rotation accelerations at the start and the end [rad/s^2], in the sense of the rotation
        (the paper selects 0).
    omega_max, alpha_max : float or None
        Limits on |omega| [rad/s] and |alpha| [rad/s^2], > 0.
    t0 : float
        Time of the first sample [s].
    """

    ts: float = 0.002
    order: int = 5
    v_initial: float = 0.0
    v_final: float = 0.0
    a_initial: float = 0.0
    a_final: float = 0.0
    v_max: float | None = None
    a_max: float | None = None
    t_final: float | None = None
    psi_initial: float = 0.0
    psi_final: float | None = None
    omega_initial: float = 0.0
    omega_final: float = 0.0
    alpha_initial: float = 0.0
    alpha_final: float = 0.0
    omega_max: float | None = None
    alpha_max: float | None = None
    t0: float = 0.0

    def __post_init__(self) -> None:
        def num(name: str, lo: float | None = None, strict: bool = False, optional: bool = False) -> None:
            v = getattr(self, name)
            if v is None and optional:
                return
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise ParameterError(f"kinematic {name} must be a finite number, got {v!r}")
            if lo is not None and (v <= lo if strict else v < lo):
                rng = f"({lo}, inf)" if strict else f"[{lo}, inf)"
                raise ParameterError(f"kinematic {name} must be in {rng}, got {v!r}")

        num("ts", 0.0, strict=True)
        if self.order not in (3, 5):
            raise ParameterError(f"kinematic order must be 3 or 5 (acceleration polynomial (22)), got {self.order!r}")
        for name in ("v_initial", "v_final", "omega_initial", "omega_final"):
            num(name, 0.0)
        for name in ("a_initial", "a_final", "alpha_initial", "alpha_final", "psi_initial", "t0"):
            num(name)
        num("psi_final", optional=True)
        for name in ("v_max", "a_max", "t_final", "omega_max", "alpha_max"):
            num(name, 0.0, strict=True, optional=True)


@dataclass(frozen=True)
class TimeLaw:
    """The geometric parameter rho(t) (23) from the acceleration polynomial (22).

    ``a(t) = sum_i c_i t^i`` (i = 0 ... order); ``v(t) = v0 + int a``, ``s(t) = int v``, s(0) = 0.
    Coefficients are kept normalised, ``d_i = c_i T^i``, so that ``a(t) = sum_i d_i (t/T)^i``.

    Attributes
    ----------
    distance : float
        s(T) [m] or [rad].
    duration : float
        T [s].
    v0, v1, a0, a1 : float
        Boundary velocities and accelerations.
    d : ndarray, shape (order + 1,)
        Normalised acceleration coefficients [m/s^2].
    """

    distance: float
    duration: float
    v0: float
    v1: float
    a0: float
    a1: float
    d: np.ndarray

    @classmethod
    def solve(cls, distance: float, duration: float, v0: float, v1: float, a0: float = 0.0, a1: float = 0.0,
              order: int = 5) -> "TimeLaw":
        """Coefficients of (22) from the boundary conditions on s, v, a (and zero jerk for order 5).

        Order 3: a(0) = a0 gives d_0; s(T) = l, v(T) = v1, a(T) = a1 give d_1..d_3.
        Order 5: additionally j(0) = 0 (d_1 = 0) and j(T) = 0 give d_2..d_5.
        """
        T = float(duration)
        i = np.arange(order + 1, dtype=float)
        rows, rhs = [], []
        # Double integration of (22): s(T) = v0 T + T^2 sum d_i / ((i+1)(i+2)), v(T) = v0 + T sum d_i / (i+1).
        rows.append(T**2 / ((i + 1) * (i + 2)))
        rhs.append(distance - v0 * T)
        rows.append(T / (i + 1))
        rhs.append(v1 - v0)
        rows.append(np.ones(order + 1))
        rhs.append(a1)
        e0 = np.zeros(order + 1)
        e0[0] = 1.0
        rows.append(e0)
        rhs.append(a0)
        if order == 5:
            e1 = np.zeros(order + 1)
            e1[1] = 1.0
            rows.append(e1)  # j(0) = 0
            rhs.append(0.0)
            rows.append(i / T)  # j(T) = 0
            rhs.append(0.0)
        d = np.linalg.solve(np.array(rows), np.array(rhs))
        return cls(float(distance), T, float(v0), float(v1), float(a0), float(a1), d)

    @property
    def order(self) -> int:
        return int(self.d.size - 1)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """s, v, a, jerk at times t (n,) [s], clipped to [0, T]."""
        T = self.duration
        tau = np.clip(np.asarray(t, dtype=float), 0.0, T) / T
        i = np.arange(self.d.size, dtype=float)
        pw = tau[:, None] ** i[None, :]
        a = pw @ self.d  # eq. (22)
        v = self.v0 + T * (pw * tau[:, None]) @ (self.d / (i + 1))
        s = self.v0 * T * tau + T**2 * (pw * tau[:, None] ** 2) @ (self.d / ((i + 1) * (i + 2)))  # eq. (23)
        jerk = np.zeros_like(tau)
        if self.d.size > 1:
            jerk = (tau[:, None] ** i[None, :-1]) @ (self.d[1:] * i[1:]) / T
        return s, v, a, jerk


@dataclass(frozen=True)
class _Axis:
    """One channel of the design: translation along the path or rotation.

    ``distance`` is signed (the rotation psi of (20) may be negative); the boundary speeds
    ``r0``, ``r1`` (>= 0) and accelerations ``a0``, ``a1`` are in the sense of the motion.
    """

    name: str
    distance: float
    r0: float
    r1: float
    a0: float
    a1: float
    v_max: float | None
    a_max: float | None
    path: Path | None = None

    def law(self, T: float, order: int) -> TimeLaw:
        sgn = -1.0 if self.distance < 0 else 1.0
        return TimeLaw.solve(self.distance, T, sgn * self.r0, sgn * self.r1, sgn * self.a0, sgn * self.a1, order)

    @property
    def at_rest(self) -> bool:
        return self.r0 == 0.0 and self.r1 == 0.0 and self.a0 == 0.0 and self.a1 == 0.0

    @property
    def limited(self) -> bool:
        return self.v_max is not None or self.a_max is not None

    @property
    def limit_names(self) -> str:
        return "v_max and/or a_max" if self.path is not None else "omega_max and/or alpha_max"

    def peaks(self, law: TimeLaw, t: np.ndarray) -> tuple[float, float, float, float, float]:
        """(peak speed, peak acceleration, min rate, min s, max s) over the times t."""
        s, v, a, _ = law.evaluate(t)
        sign = 1.0 if self.distance >= 0 else -1.0
        if self.path is None or self.distance == 0.0:
            return float(np.max(np.abs(v))), float(np.max(np.abs(a))), float(np.min(sign * v)), float(np.min(sign * s)), float(np.max(sign * s))
        tan, curv = _path_derivatives(self.path, s)
        acc = curv * (v**2)[:, None] + tan * a[:, None]
        return (float(np.max(np.abs(v))), float(np.max(np.linalg.norm(acc, axis=1))), float(np.min(v)),
                float(np.min(s)), float(np.max(s)))

    def feasible(self, law: TimeLaw, t: np.ndarray) -> tuple[bool, str]:
        vp, ap, vmin, smin, smax = self.peaks(law, t)
        scale = max(abs(self.distance), 1e-12)
        if vmin < -1e-9 * scale / law.duration or smin < -1e-9 * scale or smax > (1 + 1e-9) * scale:
            return False, f"the {self.name} motion would reverse"
        if self.v_max is not None and vp > self.v_max * (1 + LIMIT_RTOL):
            return False, f"peak {self.name} speed {vp:.4g} exceeds the limit {self.v_max:.4g}"
        if self.a_max is not None and ap > self.a_max * (1 + LIMIT_RTOL):
            return False, f"peak {self.name} acceleration {ap:.4g} exceeds the limit {self.a_max:.4g}"
        return True, ""


def _path_derivatives(path: Path, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dp/drho and d2p/drho2 at s; for tables, estimates from the table's vertices."""
    if path.parametric:
        return path.tangent(s), path.curvature(s)
    assert isinstance(path, TablePath)
    return _table_estimates(path, s)


def _table_estimates(path: TablePath, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts, sv = path.points, path._s
    if pts.shape[0] < 3:
        tan = np.tile(path.start_tangent(), (s.size, 1))
        return tan, np.zeros_like(tan)
    seg = np.diff(pts, axis=0)
    h = np.linalg.norm(seg, axis=1)
    u = seg / h[:, None]
    kappa = np.zeros_like(pts)
    kappa[1:-1] = 2.0 * (u[1:] - u[:-1]) / (h[1:] + h[:-1])[:, None]  # turning of the tangent per length
    kappa[0], kappa[-1] = kappa[1], kappa[-2]
    mid = 0.5 * (sv[1:] + sv[:-1])
    tan = np.column_stack([np.interp(s, mid, u[:, j]) for j in range(path.dim)])
    curv = np.column_stack([np.interp(s, sv, kappa[:, j]) for j in range(path.dim)])
    return tan, curv


def _grid(T: float, ts: float) -> np.ndarray:
    n = int(round(T / ts))
    return np.union1d(np.linspace(0.0, T, GRID), np.arange(n + 1) * ts)


def final_time(path: Path, config: KinematicConfig) -> tuple[float, str]:
    """Final time T [s] of the design and how it was chosen.

    Each channel (the path and the rotation) gives a time: (21) from its boundary speeds, or,
    at rest at both ends, the time-optimal one within its limits; T is the higher one. A channel
    without boundary speeds and without limits follows the time of the others (a rotation along
    a path timed by its speed limit, or a path along a rotation timed by omega_max/alpha_max).

    Returns
    -------
    T : float
        A whole multiple of Ts.
    how : str
        ``"given"`` (config.t_final), ``"boundary velocities (21)"``, ``"limits (time-optimal)"``
        or ``"limits (lengthened from (21))"``.

    Raises
    ------
    ParameterError
        No final time can be found (zero length and no time, no channel with boundary speeds or
        limits, a boundary speed above its limit, no time satisfying the limits, a given time
        too short).
    """
    axes = _axes(path, config)
    c = config
    if not axes:
        if c.t_final is None:
            raise ParameterError("path has zero length and no rotation: give t_final to hold the position")
        return _round_up(c.t_final, c.ts), "given"
    for ax in axes:
        if ax.v_max is not None and max(ax.r0, ax.r1) > ax.v_max * (1 + LIMIT_RTOL):
            raise ParameterError(f"boundary {ax.name} speed {max(ax.r0, ax.r1):.4g} exceeds the limit {ax.v_max:.4g}")
    if c.t_final is not None:
        T = _round_up(c.t_final, c.ts)
        for ax in axes:
            ok, why = ax.feasible(ax.law(T, c.order), _grid(T, c.ts))
            if not ok:
                raise ParameterError(f"t_final = {c.t_final} s is too short or incompatible: {why}")
        return T, "given"
    T, how = _estimate(axes, c)
    if all(ax.feasible(ax.law(T, c.order), _grid(T, c.ts))[0] for ax in axes):
        return T, how
    # The time (21) (or the estimate) breaks a limit: the shortest longer time that keeps them.
    how = "limits (lengthened from (21))" if how.startswith("boundary") else how
    return _lengthen(axes, c, T), how


def _estimate(axes: list[_Axis], c: KinematicConfig) -> tuple[float, str]:
    """The higher of the channels' times (21) and time-optimal times, rounded up to Ts."""
    if not any(ax.r0 + ax.r1 > 0.0 or ax.limited for ax in axes):
        ax = axes[0]
        raise ParameterError(
            f"the boundary {ax.name} speeds are both zero, so (21) gives no final time: give {ax.limit_names} "
            "(or t_final)"
        )
    # Eq. (21): t1 = 2 l / (v_i + v_f), t2 = 2 psi / (omega_i + omega_f); the higher one.
    t21 = [2.0 * abs(ax.distance) / (ax.r0 + ax.r1) for ax in axes if ax.r0 + ax.r1 > 0.0]
    T = max(t21) if t21 else 0.0
    how = "boundary velocities (21)"
    for ax in axes:
        if ax.r0 + ax.r1 > 0.0 or not ax.limited:
            continue
        if ax.at_rest:  # peaks scale exactly: speed ~ 1/T, acceleration ~ 1/T^2
            vp, ap, *_ = ax.peaks(ax.law(1.0, c.order), np.linspace(0.0, 1.0, 20 * GRID))
            cand = [vp / ax.v_max] if ax.v_max is not None else []
            cand += [math.sqrt(ap / ax.a_max)] if ax.a_max is not None else []
            if max(cand) > T:
                T, how = max(cand), "limits (time-optimal)"
    if T <= 0.0:
        T, how = c.ts, "limits (time-optimal)"
    return _round_up(T, c.ts), how


def _lengthen(axes: list[_Axis], c: KinematicConfig, T: float) -> float:
    """The shortest time from T on (a scan by 5 %, then bisection) at which every channel keeps its limits."""
    lo, hi = T, None
    for _ in range(200):
        cand = lo * 1.05
        if all(ax.feasible(ax.law(cand, c.order), _grid(cand, c.ts))[0] for ax in axes):
            hi = cand
            break
        lo = cand
        if lo > 1e3 * T + 1e3 * c.ts:
            break
    if hi is None:
        why = [ax.feasible(ax.law(lo, c.order), _grid(lo, c.ts))[1] for ax in axes]
        raise ParameterError(f"no final time satisfies the limits with these boundary speeds: {'; '.join(w for w in why if w)}")
    while hi - lo > max(1e-7 * hi, 0.5 * c.ts):
        mid = 0.5 * (lo + hi)
        if all(ax.feasible(ax.law(mid, c.order), _grid(mid, c.ts))[0] for ax in axes):
            hi = mid
        else:
            lo = mid
    return _round_up(hi, c.ts)


def _round_up(T: float, ts: float) -> float:
    return max(1, math.ceil(T / ts - 1e-9)) * ts


def _axes(path: Path, c: KinematicConfig) -> list[_Axis]:
    axes = []
    if path.length > 0.0:
        axes.append(_Axis("path", path.length, c.v_initial, c.v_final, c.a_initial, c.a_final, c.v_max, c.a_max, path))
    elif c.v_initial > 0 or c.v_final > 0:
        raise ParameterError("path has zero length but nonzero boundary speeds")
    if c.psi_final is not None and c.psi_final != c.psi_initial:
        axes.append(_rotation_axis(c))
    return axes


def _rotation_axis(c: KinematicConfig) -> _Axis:
    """The rotation channel: psi = psi_final - psi_initial (20), its boundary rates and limits."""
    dpsi = c.psi_final - c.psi_initial  # eq. (20)
    return _Axis("rotation", dpsi, c.omega_initial, c.omega_final, c.alpha_initial, c.alpha_final,
                 c.omega_max, c.alpha_max)


def _check_path(path: Path) -> None:
    if not isinstance(path, Path):
        raise ParameterError(f"kinematic design needs a planners.paths.Path, got {type(path).__name__}")
    if not math.isfinite(path.length):
        raise ParameterError("path length is not finite")


def _rotation(c: KinematicConfig, T: float, tk: np.ndarray) -> dict:
    """psi, psi_rate, psi_acceleration (n,) at the times tk of the rotation's time law (22)-(23),
    the boundary values exact; empty without a final rotation."""
    if c.psi_final is None:
        return {}
    n = tk.size
    dpsi = c.psi_final - c.psi_initial  # eq. (20)
    if dpsi == 0.0:
        return dict(psi=np.full(n, float(c.psi_initial)), psi_rate=np.zeros(n), psi_acceleration=np.zeros(n))
    axis = _rotation_axis(c)
    ps, pw, pa, _ = axis.law(T, c.order).evaluate(tk)  # eq. (23) for the rotation: rho = psi(t)
    psi = c.psi_initial + ps
    sgn = 1.0 if dpsi > 0 else -1.0
    psi[0], psi[-1] = c.psi_initial, c.psi_final  # exact boundary values
    pw[0], pw[-1] = sgn * c.omega_initial, sgn * c.omega_final
    pa[0], pa[-1] = sgn * c.alpha_initial, sgn * c.alpha_final
    return dict(psi=psi, psi_rate=pw, psi_acceleration=pa)


def plan_kinematic(path: Path, config: KinematicConfig | None = None) -> Trajectory:
    """Kinematically optimal trajectory along a path, eqs. (20)-(24).

    Parameters
    ----------
    path : planners.paths.Path
        2-D or 3-D path (parametric or a table).
    config : KinematicConfig
        Sampling, polynomial order, boundary conditions, limits (default ``KinematicConfig()``).

    Returns
    -------
    Trajectory
        Samples t = t0, t0 + Ts, ..., t0 + T; ``meta`` holds the final time, how it was chosen,
        the path length and the peak speed and acceleration of the samples.

    Raises
    ------
    ParameterError
        Invalid configuration or no final time (see ``final_time``).
    """
    c = config if config is not None else KinematicConfig()
    _check_path(path)
    T, how = final_time(path, c)
    n = int(round(T / c.ts))
    tk = np.arange(n + 1) * c.ts
    tk[-1] = T
    d = path.dim
    if path.length > 0.0:
        law = TimeLaw.solve(path.length, T, c.v_initial, c.v_final, c.a_initial, c.a_final, c.order)
        s, sd, sdd, _ = law.evaluate(tk)
        s[0], s[-1] = 0.0, path.length  # exact boundary values of (23)
        w = path.position(s)
        if path.parametric:
            tan, curv = path.tangent(s), path.curvature(s)
            v = tan * sd[:, None]
            a = curv * (sd**2)[:, None] + tan * sdd[:, None]
        else:
            assert isinstance(path, TablePath)
            # Eq. (24): backward differences; the first sample takes the boundary values, and so
            # does the last (so the held end state is consistent).
            v = np.empty_like(w)
            a = np.empty_like(w)
            v[0] = path.start_tangent() * c.v_initial
            v[1:] = np.diff(w, axis=0) / c.ts
            a[0] = path.start_tangent() * c.a_initial
            a[1:] = np.diff(v, axis=0) / c.ts
            if n >= 1:
                v[-1] = path.end_tangent() * c.v_final
                a[-1] = path.end_tangent() * c.a_final
    else:
        w = np.tile(path.start, (n + 1, 1))
        v = np.zeros((n + 1, d))
        a = np.zeros((n + 1, d))
    rot = _rotation(c, T, tk)
    speed = np.linalg.norm(v, axis=1)
    acc = np.linalg.norm(a, axis=1)
    meta = {
        "planner": "kinematic",
        "final_time": T,
        "final_time_from": how,
        "length": path.length,
        "path": type(path).__name__,
        "peak_speed": float(np.max(speed)),
        "peak_acceleration": float(np.max(acc)),
        "config": {k: v_ for k, v_ in asdict(c).items()},
    }
    if rot:
        meta.update(rotation=float(c.psi_final - c.psi_initial), peak_rotation_rate=float(np.max(np.abs(rot["psi_rate"]))),
                    peak_rotation_acceleration=float(np.max(np.abs(rot["psi_acceleration"]))))
    return Trajectory(t=c.t0 + tk, position=w, velocity=v, acceleration=a, meta=meta, **rot)
