"""Geometric paths parameterised by arc length, for the kinematic design (20)-(24).

Every path maps the geometric parameter rho in [0, length] (arc length [m]) to a position (d,)
with d = 2 (the robot's x, z) or 3 (x, y, z). Parametric paths also give the first and second
derivatives by arc length, ``dp/drho`` (the unit tangent) and ``d2p/drho2`` (the curvature
vector), so the kinematic design computes v and a analytically; densely sampled tables
(``TablePath``) give positions only and the design uses the differences (24).

The length (20) ``l = int ds`` is exact for lines, arcs, circles, helices and blended polylines;
for a general parametric curve (``ParametricCurve``, e.g. ``Lemniscate``) it is computed by
composite Gauss-Legendre quadrature of |dp/dtheta| (to ~1e-13 relative), and every path can also
be measured by fine polylines, ``polyline_length(n)``, the paper's substitute (20).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import numpy as np

from sliding_star.errors import ParameterError


def _vec(name: str, value: object, dims: tuple[int, ...] = (2, 3)) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a point of numbers, got {value!r}") from None
    if arr.size not in dims or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be a finite point with {' or '.join(map(str, dims))} coordinates [m], got {value!r}")
    return arr


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number > 0, got {value!r}") from None
    if not (np.isfinite(v) and v > 0.0):
        raise ParameterError(f"{name} must be finite and > 0, got {value!r}")
    return v


class Path(ABC):
    """A path by arc length.

    Attributes
    ----------
    dim : int
        Number of coordinates d (2 or 3).
    length : float
        Path length l (20) [m].
    parametric : bool
        True if ``tangent`` and ``curvature`` are available (analytic v and a).
    """

    dim: int
    length: float
    parametric: bool = True

    @abstractmethod
    def position(self, rho: np.ndarray) -> np.ndarray:
        """Positions (n, d) [m] at arc lengths rho (n,) [m], clipped to [0, length]."""

    def tangent(self, rho: np.ndarray) -> np.ndarray:
        """dp/drho (n, d) [-], the unit tangent (parametric paths; a table has none)."""
        raise ParameterError(f"{type(self).__name__} is sampled: it has no analytic derivatives, "
                             "use the differences (24)")

    def curvature(self, rho: np.ndarray) -> np.ndarray:
        """d2p/drho2 (n, d) [1/m], the curvature vector (parametric paths; a table has none)."""
        raise ParameterError(f"{type(self).__name__} is sampled: it has no analytic derivatives, "
                             "use the differences (24)")

    @property
    def start(self) -> np.ndarray:
        """Position at rho = 0."""
        return self.position(np.array([0.0]))[0]

    @property
    def end(self) -> np.ndarray:
        """Position at rho = length."""
        return self.position(np.array([self.length]))[0]

    def polyline_length(self, n: int = 100_000) -> float:
        """Length by n fine abscissa segments substituting the path, eq. (20) [m].

        Samples the path uniformly in its own parameter (``_sample_parameter``) so the estimate
        does not depend on the arc-length map it is meant to check.
        """
        pts = self._sample_parameter(int(n) + 1)
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))

    def _sample_parameter(self, m: int) -> np.ndarray:
        return self.position(np.linspace(0.0, self.length, m))

    def table(self, n: int) -> "TablePath":
        """A densely sampled table of this path: n points uniform in arc length."""
        return TablePath(self.position(np.linspace(0.0, self.length, int(n))))

    def _rho(self, rho: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(rho, dtype=float).reshape(-1), 0.0, self.length)


# ------------------------------------------------------------------------------- elementary
class Line(Path):
    """Straight segment from ``start`` to ``end`` (2-D or 3-D) [m]."""

    def __init__(self, start: object, end: object) -> None:
        self.p0 = _vec("line start", start)
        self.p1 = _vec("line end", end)
        if self.p0.size != self.p1.size:
            raise ParameterError("line start and end must have the same number of coordinates")
        self.dim = self.p0.size
        self.length = float(np.linalg.norm(self.p1 - self.p0))  # eq. (20), exact
        self._u = (self.p1 - self.p0) / self.length if self.length > 0 else np.zeros(self.dim)

    def position(self, rho: np.ndarray) -> np.ndarray:
        return self.p0 + self._rho(rho)[:, None] * self._u

    def tangent(self, rho: np.ndarray) -> np.ndarray:
        return np.tile(self._u, (self._rho(rho).size, 1))

    def curvature(self, rho: np.ndarray) -> np.ndarray:
        return np.zeros((self._rho(rho).size, self.dim))


class Arc(Path):
    """Circular arc in the x-z plane (2-D).

    Parameters
    ----------
    center : (2,) [m]
    radius : float [m], > 0
    start_angle : float [rad]
        Angle of the start point from +x towards +z.
    sweep : float [rad], != 0
        Signed swept angle (positive counter-clockwise in x-z).
    """

    def __init__(self, center: object, radius: float, start_angle: float, sweep: float) -> None:
        self.c = _vec("arc center", center, (2,))
        self.r = _positive("arc radius", radius)
        self.theta0 = float(start_angle)
        self.sweep = float(sweep)
        if not (np.isfinite(self.theta0) and np.isfinite(self.sweep)) or self.sweep == 0.0:
            raise ParameterError(f"arc start_angle must be finite and sweep finite and != 0 rad, got {start_angle}, {sweep}")
        self.dim = 2
        self.length = self.r * abs(self.sweep)  # eq. (20), exact
        self._s = np.sign(self.sweep)

    def _theta(self, rho: np.ndarray) -> np.ndarray:
        return self.theta0 + self._s * self._rho(rho) / self.r

    def position(self, rho: np.ndarray) -> np.ndarray:
        th = self._theta(rho)
        return self.c + self.r * np.column_stack([np.cos(th), np.sin(th)])

    def tangent(self, rho: np.ndarray) -> np.ndarray:
        th = self._theta(rho)
        return self._s * np.column_stack([-np.sin(th), np.cos(th)])

    def curvature(self, rho: np.ndarray) -> np.ndarray:
        th = self._theta(rho)
        return -np.column_stack([np.cos(th), np.sin(th)]) / self.r


class Circle(Arc):
    """Full circle (2-D) starting and ending at ``start_angle``; ``ccw`` sets the direction."""

    def __init__(self, center: object, radius: float, start_angle: float = 0.0, ccw: bool = True) -> None:
        super().__init__(center, radius, start_angle, 2 * np.pi if ccw else -2 * np.pi)


class Helix(Path):
    """Circular helix (3-D) about an axis parallel to z.

    ``p(theta) = center + (r cos theta, r sin theta, pitch theta / (2 pi))`` for theta from
    ``start_angle`` over ``turns`` turns; the arc length is ``sqrt(r^2 + c^2) theta``,
    ``c = pitch / (2 pi)``, so the length ``2 pi turns sqrt(r^2 + c^2)`` is exact.
    """

    def __init__(self, center: object, radius: float, pitch: float, turns: float, start_angle: float = 0.0) -> None:
        self.c = _vec("helix center", center, (3,))
        self.r = _positive("helix radius", radius)
        self.pitch = float(pitch)
        self.turns = _positive("helix turns", turns)
        self.theta0 = float(start_angle)
        if not np.isfinite(self.pitch) or not np.isfinite(self.theta0):
            raise ParameterError("helix pitch and start_angle must be finite")
        self.dim = 3
        self._cz = self.pitch / (2 * np.pi)
        self._k = float(np.hypot(self.r, self._cz))  # ds/dtheta
        self.length = 2 * np.pi * self.turns * self._k  # eq. (20), exact

    def _theta(self, rho: np.ndarray) -> np.ndarray:
        return self.theta0 + self._rho(rho) / self._k

    def position(self, rho: np.ndarray) -> np.ndarray:
        th = self._theta(rho)
        return self.c + np.column_stack([self.r * np.cos(th), self.r * np.sin(th), self._cz * (th - self.theta0)])

    def tangent(self, rho: np.ndarray) -> np.ndarray:
        th = self._theta(rho)
        return np.column_stack([-self.r * np.sin(th), self.r * np.cos(th), np.full_like(th, self._cz)]) / self._k

    def curvature(self, rho: np.ndarray) -> np.ndarray:
        th = self._theta(rho)
        return np.column_stack([-self.r * np.cos(th), -self.r * np.sin(th), np.zeros_like(th)]) / self._k**2


# ---------------------------------------------------------------------------- general curves
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


class ParametricCurve(Path):
    """A curve p(theta), theta in [theta0, theta1], re-parameterised by arc length.

    The arc length s(theta) = int |p'(theta)| dtheta is tabulated on ``n_table`` intervals by
    8-point Gauss-Legendre quadrature (eq. (20) to ~1e-13 relative for smooth curves); theta(rho)
    is found by interpolating that table and two Newton steps on s(theta) - rho = 0.

    Parameters
    ----------
    p, dp, ddp : callable
        theta (n,) -> (n, d): position [m], dp/dtheta, d2p/dtheta2.
    theta0, theta1 : float
        Parameter range, theta1 > theta0.
    n_table : int
        Number of intervals of the arc-length table.

    Notes
    -----
    |p'(theta)| must not vanish (a regular curve); the derivatives by arc length are
    ``dp/drho = p'/|p'|`` and ``d2p/drho2 = (p'' - (t . p'') t) / |p'|^2`` with ``t = p'/|p'|``.
    """

    def __init__(self, p, dp, ddp, theta0: float, theta1: float, n_table: int = 4096) -> None:
        if not (np.isfinite(theta0) and np.isfinite(theta1) and theta1 > theta0):
            raise ParameterError(f"curve parameter range must be finite with theta1 > theta0, got [{theta0}, {theta1}]")
        self._p, self._dp, self._ddp = p, dp, ddp
        self.theta0, self.theta1 = float(theta0), float(theta1)
        self._th = np.linspace(self.theta0, self.theta1, int(n_table) + 1)
        h = np.diff(self._th)
        nodes = (self._th[:-1, None] + 0.5 * h[:, None] * (_GL_X[None, :] + 1.0)).reshape(-1)
        speed = np.linalg.norm(self._dp(nodes), axis=1)
        if not np.all(np.isfinite(speed)):
            raise ParameterError("curve derivative is not finite on its parameter range")
        if np.min(speed) <= 1e-12 * max(np.max(speed), 1e-300):
            raise ParameterError("curve is not regular: |dp/dtheta| vanishes on its parameter range")
        seg = 0.5 * h * (speed.reshape(-1, _GL_X.size) @ _GL_W)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self._s[-1])  # eq. (20)
        p0 = np.asarray(self._p(np.array([self.theta0])), dtype=float)
        self.dim = int(p0.shape[1])

    def _speed(self, th: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self._dp(th), axis=1)

    def _arclength(self, th: np.ndarray) -> np.ndarray:
        """s(theta) by quadrature from the nearest table node below."""
        i = np.clip(np.searchsorted(self._th, th, side="right") - 1, 0, self._th.size - 2)
        a = self._th[i]
        h = th - a
        nodes = a[:, None] + 0.5 * h[:, None] * (_GL_X[None, :] + 1.0)
        sp = self._speed(nodes.reshape(-1)).reshape(nodes.shape)
        return self._s[i] + 0.5 * h * (sp @ _GL_W)

    def theta(self, rho: np.ndarray) -> np.ndarray:
        """Curve parameter theta (n,) at arc lengths rho (n,) [m]."""
        rho = self._rho(rho)
        th = np.interp(rho, self._s, self._th)
        for _ in range(3):  # Newton on s(theta) - rho
            th = th - (self._arclength(th) - rho) / self._speed(th)
            th = np.clip(th, self.theta0, self.theta1)
        return th

    def position(self, rho: np.ndarray) -> np.ndarray:
        return np.asarray(self._p(self.theta(rho)), dtype=float)

    def tangent(self, rho: np.ndarray) -> np.ndarray:
        d = self._dp(self.theta(rho))
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def curvature(self, rho: np.ndarray) -> np.ndarray:
        th = self.theta(rho)
        d, dd = self._dp(th), self._ddp(th)
        sp2 = np.sum(d * d, axis=1, keepdims=True)
        return (dd - (np.sum(d * dd, axis=1, keepdims=True) / sp2) * d) / sp2

    def _sample_parameter(self, m: int) -> np.ndarray:
        return np.asarray(self._p(np.linspace(self.theta0, self.theta1, m)), dtype=float)


class Lemniscate(ParametricCurve):
    """Figure-eight (lemniscate of Gerono) through ``center`` in the x-z plane.

    ``x = cx + a sin(theta)``, ``z = cz + (b / 2) sin(2 theta)``, theta in [0, 2 pi]: it starts
    and ends at the center, runs through (cx + a, cz) and (cx - a, cz), crossing itself at the
    center; the z extent is +-b/2. ``ccw=False`` mirrors z (the other sense of the loops);
    ``laps`` repeats the figure (theta in [0, 2 pi laps]). With b <= a every point is within a of
    the center.

    Parameters
    ----------
    center : (2,) [m]
    a : float [m], > 0
        Half-width in x.
    b : float [m], > 0
        Full height of each loop in z (|z - cz| <= b/2).
    """

    def __init__(self, center: object = (0.0, 0.0), a: float = 0.1, b: float = 0.1, ccw: bool = True,
                 laps: int = 1, n_table: int = 4096) -> None:
        c = _vec("lemniscate center", center, (2,))
        a = _positive("lemniscate a", a)
        b = _positive("lemniscate b", b) * (1.0 if ccw else -1.0)
        self.center, self.a, self.b = c, a, b

        def p(th: np.ndarray) -> np.ndarray:
            return np.column_stack([c[0] + a * np.sin(th), c[1] + 0.5 * b * np.sin(2 * th)])

        def dp(th: np.ndarray) -> np.ndarray:
            return np.column_stack([a * np.cos(th), b * np.cos(2 * th)])

        def ddp(th: np.ndarray) -> np.ndarray:
            return np.column_stack([-a * np.sin(th), -2 * b * np.sin(2 * th)])

        if not isinstance(laps, (int, np.integer)) or laps < 1:
            raise ParameterError(f"lemniscate laps must be an integer >= 1, got {laps!r}")
        self.laps = int(laps)
        super().__init__(p, dp, ddp, 0.0, 2 * np.pi * self.laps, n_table * self.laps)


# ------------------------------------------------------------------------------- composites
class CompositePath(Path):
    """Consecutive paths joined end to start (each of the same dimension)."""

    def __init__(self, segments: list[Path]) -> None:
        if not segments:
            raise ParameterError("a composite path needs at least one segment")
        self.segments = list(segments)
        self.dim = self.segments[0].dim
        if any(s.dim != self.dim for s in self.segments):
            raise ParameterError("all segments of a composite path must have the same dimension")
        self.parametric = all(s.parametric for s in self.segments)
        lengths = np.array([s.length for s in self.segments])
        self._s0 = np.concatenate([[0.0], np.cumsum(lengths)])
        self.length = float(self._s0[-1])  # eq. (20): sum of the segment lengths

    def _eval(self, rho: np.ndarray, what: str) -> np.ndarray:
        rho = self._rho(rho)
        i = np.clip(np.searchsorted(self._s0, rho, side="right") - 1, 0, len(self.segments) - 1)
        out = np.empty((rho.size, self.dim))
        for j in np.unique(i):
            m = i == j
            out[m] = getattr(self.segments[j], what)(rho[m] - self._s0[j])
        return out

    def position(self, rho: np.ndarray) -> np.ndarray:
        return self._eval(rho, "position")

    def tangent(self, rho: np.ndarray) -> np.ndarray:
        return self._eval(rho, "tangent")

    def curvature(self, rho: np.ndarray) -> np.ndarray:
        return self._eval(rho, "curvature")

    def polyline_length(self, n: int = 100_000) -> float:
        per = max(2, int(n) // len(self.segments))
        return float(sum(s.polyline_length(per) for s in self.segments))


def polyline(points: object, blend_radius: float = 0.0) -> CompositePath:
    """Polyline through ``points`` (2-D) with each interior corner blended by a circular arc.

    The arc of radius ``blend_radius`` is tangent to both segments; where the segments are too
    short for it, the radius is reduced so that the tangent points stay within half of each
    adjacent segment. The blended path has a continuous tangent (the curvature jumps between
    line and arc, so the normal acceleration v^2/r jumps there). With radius 0 the corners are
    sharp and the kinematic design should stop at them (plan each segment separately).

    Parameters
    ----------
    points : array_like, shape (m, 2), m >= 2
        Vertices [m]; consecutive duplicates are not allowed.
    blend_radius : float
        Corner radius [m], >= 0.
    """
    try:
        pts = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("polyline points must be an (m, 2) array of numbers") from None
    if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] != 2:
        raise ParameterError(f"polyline points must have shape (m, 2) with m >= 2, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ParameterError("polyline points must be finite")
    seg = np.diff(pts, axis=0)
    seglen = np.linalg.norm(seg, axis=1)
    if np.any(seglen <= 0.0):
        raise ParameterError(f"polyline has a zero-length segment after point {int(np.flatnonzero(seglen <= 0)[0])}")
    if not (np.isfinite(blend_radius) and blend_radius >= 0.0):
        raise ParameterError(f"polyline blend_radius must be finite and >= 0 m, got {blend_radius}")
    u = seg / seglen[:, None]
    segments: list[Path] = []
    cur = pts[0]
    for i in range(1, pts.shape[0] - 1):
        u0, u1 = u[i - 1], u[i]
        cross = u0[0] * u1[1] - u0[1] * u1[0]
        turn = float(np.arctan2(cross, float(u0 @ u1)))  # signed turning angle
        if blend_radius == 0.0 or abs(turn) < 1e-12:
            segments.append(Line(cur, pts[i]))
            cur = pts[i]
            continue
        tan_half = np.tan(abs(turn) / 2)
        r = min(blend_radius, 0.5 * min(seglen[i - 1], seglen[i]) / tan_half)
        d = r * tan_half  # distance from the corner to the tangent points
        a_pt, b_pt = pts[i] - d * u0, pts[i] + d * u1
        if np.linalg.norm(a_pt - cur) > 1e-15:
            segments.append(Line(cur, a_pt))
        n0 = np.array([-u0[1], u0[0]]) * np.sign(turn)  # towards the center
        center = a_pt + r * n0
        start = float(np.arctan2(*(a_pt - center)[::-1]))
        segments.append(Arc(center, r, start, turn))
        cur = b_pt
    segments.append(Line(cur, pts[-1]))
    return CompositePath(segments)


# ------------------------------------------------------------------------------------- tables
class TablePath(Path):
    """A densely sampled curve given by the user: points (m, d), d = 2 or 3.

    The geometric parameter selects coordinates from the table: the cumulative chord length is
    the arc length (the length (20) by the abscissa segments of the table) and positions between
    entries are interpolated linearly. No analytic derivatives: the kinematic design uses the
    differences (24). Consecutive duplicate points are dropped.
    """

    parametric = False

    def __init__(self, points: object) -> None:
        try:
            pts = np.array(points, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError("path table must be an (m, 2) or (m, 3) array of numbers") from None
        if pts.ndim != 2 or pts.shape[0] < 1 or pts.shape[1] not in (2, 3):
            raise ParameterError(f"path table must have shape (m, 2) or (m, 3) with m >= 1 points, got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            row = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
            raise ParameterError(f"path table must be finite, point {row} is not")
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], step > 0.0])
        self.points = pts[keep]
        self.dim = pts.shape[1]
        self._s = np.concatenate([[0.0], np.cumsum(step[step > 0.0])])
        self.length = float(self._s[-1])  # eq. (20): sum of the abscissa segments

    def position(self, rho: np.ndarray) -> np.ndarray:
        rho = self._rho(rho)
        if self.points.shape[0] == 1:
            return np.tile(self.points[0], (rho.size, 1))
        return np.column_stack([np.interp(rho, self._s, self.points[:, j]) for j in range(self.dim)])

    def polyline_length(self, n: int = 0) -> float:
        return self.length

    def start_tangent(self) -> np.ndarray:
        """Unit direction of the first table segment (zeros for a single point)."""
        if self.points.shape[0] < 2:
            return np.zeros(self.dim)
        d = self.points[1] - self.points[0]
        return d / np.linalg.norm(d)

    def end_tangent(self) -> np.ndarray:
        """Unit direction of the last table segment (zeros for a single point)."""
        if self.points.shape[0] < 2:
            return np.zeros(self.dim)
        d = self.points[-1] - self.points[-2]
        return d / np.linalg.norm(d)

