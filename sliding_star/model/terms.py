"""The data classes of the generic model in independent coordinates and the small linear
algebra it uses (``sliding_star.model.mjcf_model``): terms of the reduced model (3)-(5) of "Predictive
Control of Redundant Parallel Robots and Trajectory Planning", LAPACK solves with singular
configurations reported, and a batched cross product."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from sliding_star.errors import NumericalError

#: Largest gain of a solve with the loop-closure Jacobian before the configuration counts as singular.
SINGULAR_GAIN = 1e8


def _levi_civita() -> np.ndarray:
    """The Levi-Civita symbol as a (9, 3) map: a x b = (a outer b).ravel() @ it."""
    eps = np.zeros((9, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[3 * j + k, i], eps[3 * k + j, i] = 1.0, -1.0
    return eps


#: The Levi-Civita symbol as a (9, 3) map (``cross3``).
LEVI_CIVITA = _levi_civita()


class PointEvaluation:
    """The reduced model at one platform position y for several velocities, in one pass: the
    ``ModelPoint`` of a generic model (``GenericModel.at``, ``GenericModel.evaluate``).

    What a controller needs every step: (5) and its difference linearization (7)-(8) evaluate
    f at a few velocities and g, R^T T, F_g once at the same y. ``drift`` at a velocity not
    evaluated evaluates the model again at y (warm-started at s) and keeps the result; g is
    inverted when first needed (every velocity at rest needs none).

    Attributes
    ----------
    s : ndarray, shape (nv,)
        Joint coordinates of y, loops closed [m, rad].
    reduced_mass : ndarray, shape (k, k)
        R^T M R, eq. (3).
    g : ndarray, shape (k, k)
        g(y) = (R^T M R)^-1, eq. (5).
    drive_jacobian : ndarray, shape (nu, k)
        J with R^T T = J^T, eq. (4) (dq/dy times the gear).
    gravity_force : ndarray, shape (k,)
        F_g = R^T g_r, eq. (4) [N, N m].
    f : ndarray, shape (m, k)
        f(y, y'_j) of (5) for each of the m velocities given.
    y : ndarray, shape (k,) or None
        The platform position [m, rad].
    velocities : ndarray, shape (m, k) or None
        The velocities of ``f``.

    Parameters
    ----------
    g : ndarray or None
        g(y) if the evaluation has it (else inverted from ``reduced_mass`` when asked for).
    evaluate : callable or None
        ``evaluate(y, velocities, guess)`` of the model, for ``drift`` at other velocities.
    accelerate : callable or None
        ``acceleration(y, y', u)`` of the model, for ``acceleration``.
    """

    __slots__ = ("s", "reduced_mass", "drive_jacobian", "gravity_force", "f", "y", "velocities", "_g", "_evaluate",
                 "_accelerate", "_drift")

    def __init__(self, s: np.ndarray, reduced_mass: np.ndarray, g: np.ndarray | None, drive_jacobian: np.ndarray,
                 gravity_force: np.ndarray, f: np.ndarray, y: np.ndarray | None = None,
                 velocities: np.ndarray | None = None, evaluate: Callable | None = None,
                 accelerate: Callable | None = None) -> None:
        self.s, self.reduced_mass, self._g, self.drive_jacobian = s, reduced_mass, g, drive_jacobian
        self.gravity_force, self.f, self.y, self.velocities = gravity_force, f, y, velocities
        self._evaluate, self._accelerate, self._drift = evaluate, accelerate, None

    def attach(self, y: Sequence[float], velocities: np.ndarray, evaluate: Callable,
               accelerate: Callable) -> "PointEvaluation":
        """This evaluation with the point y (k,), its velocities (m, k) and the model's
        ``evaluate`` and ``acceleration`` (for an evaluation made without them: the compiled
        model's); returns itself."""
        self.y = np.array(y, dtype=float)
        self.velocities = np.atleast_2d(np.array(velocities, dtype=float))
        self._evaluate, self._accelerate = evaluate, accelerate
        return self

    @property
    def g(self) -> np.ndarray:
        """g(y) = (R^T M R)^-1 (k, k), eq. (5)."""
        if self._g is None:
            self._g = small_inverse(self.reduced_mass, "reduced mass matrix")
        return self._g

    def drift(self, v: Sequence[float]) -> np.ndarray:
        """f(y, v) (k,) of (5) at the velocity v (k,) [m/s^2, rad/s^2]."""
        key = tuple(np.asarray(v, dtype=float).tolist())
        cache = self._drift
        if cache is None:
            cache = self._drift = {}
            if self.velocities is not None:
                cache.update((tuple(row), fj) for row, fj in zip(self.velocities.tolist(), self.f))
        if key not in cache:
            if self._evaluate is None:
                raise NumericalError(f"f at the velocity {key} was not evaluated")
            cache[key] = self._evaluate(self.y, np.array([key]), self.s).f[0]
        return cache[key]

    def force_acceleration(self, v: Sequence[float], force: Sequence[float]) -> np.ndarray:
        """y'' = f(y, v) + g(y) F (k,) of (5) under the resultant F (k,)."""
        return self.drift(v) + self.g @ np.asarray(force, dtype=float)

    def acceleration(self, v: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """y'' (k,) under the drive inputs u (nu,), eqs. (4)-(5): the model's ``acceleration``
        at (y, v), R^T M R y'' = h + F_g + J^T u, on the loops closed here (one velocity pass)."""
        if self._accelerate is None:
            raise NumericalError("the acceleration needs the model this point was evaluated on")
        return self._accelerate(self.y, np.asarray(v, dtype=float), np.asarray(u, dtype=float))

    def distribute(self, force: Sequence[float]) -> np.ndarray:
        """Minimum-norm drive inputs u (nu,) [N or N m] for the resultant F (k,), eq. (6):
        u = J (J^T J)^-1 (F - F_g), gravity compensation included."""
        jac = self.drive_jacobian
        return jac @ np.linalg.solve(jac.T @ jac, np.asarray(force, dtype=float) - self.gravity_force)

    def inverse_dynamics(self, v: Sequence[float], a: Sequence[float]) -> np.ndarray:
        """The resultant F (k,) giving y'' = a at y' = v, from (5): F = R^T M R (y'' - f)."""
        return self.reduced_mass @ (np.asarray(a, dtype=float) - self.drift(v))


@dataclass(frozen=True)
class ModelTerms:
    """The terms of the reduced model (3)-(5) at one state (k platform coordinates, nu drives).

    Attributes
    ----------
    s, sd : ndarray, shape (nv,)
        Joint coordinates (qpos) [m, rad] and velocities s' = R y' [m/s, rad/s].
    r : ndarray, shape (nv, k)
        R = ds/dy, eq. (2).
    rdot_yd : ndarray, shape (nv,)
        R' y' = s'' at y'' = 0.
    reduced_mass : ndarray, shape (k, k)
        R^T M R, eq. (3) [kg, kg m, kg m^2].
    h : ndarray, shape (k,)
        R^T (g0 - M R' y') [N, N m].
    gravity_force : ndarray, shape (k,)
        F_g = R^T g_r, eq. (4) [N, N m].
    drive_map : ndarray, shape (k, nu)
        R^T T: platform force of unit drive inputs.
    """

    s: np.ndarray
    sd: np.ndarray
    r: np.ndarray
    rdot_yd: np.ndarray
    reduced_mass: np.ndarray
    h: np.ndarray
    gravity_force: np.ndarray
    drive_map: np.ndarray


@dataclass(slots=True)
class ClosedPoint:
    """The velocity-free terms of the generic model at one closed configuration (what every
    velocity shares; ``GenericModel`` internal, not frozen: a frozen dataclass costs a call per
    field on every construction, once per platform position).

    y (k,), s (nv,), inverse (nv - k, m): (pseudo-)inverse of Phi_s's other columns, r (nv, k):
    R, full_m (nv, nv): M, g_r (nv,): rest forces, rest_bias (nv,) or None: MuJoCo's bias forces at
    rest (kept where the passive forces do not change with the velocity), transport (6 nbody, 6 P) or None: body motion
    to the P connected points (``PointTransport``), rdot_map (m, k): Phi_s' s' to its share of
    R^T M R' y', reduced_mass (k, k), gravity_force (k,), drive_map (k, nu).
    """

    y: np.ndarray
    s: np.ndarray
    inverse: np.ndarray
    r: np.ndarray
    full_m: np.ndarray
    g_r: np.ndarray
    rest_bias: np.ndarray | None
    transport: np.ndarray | None
    rdot_map: np.ndarray
    reduced_mass: np.ndarray
    gravity_force: np.ndarray
    drive_map: np.ndarray


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (length 3), broadcast (two numpy calls, for small batches)."""
    outer = a[..., :, None] * b[..., None, :]
    return outer.reshape(outer.shape[:-2] + (9,)) @ LEVI_CIVITA


def small_inverse(a: np.ndarray, what: str) -> np.ndarray:
    """Inverse of a small square matrix by LAPACK's LU (getrf, getri: a fraction of the call
    overhead of ``numpy.linalg.inv``); a singular or non-finite one is reported."""
    lu, piv, info = lapack.dgetrf(a)
    if info == 0:
        inv, info = lapack.dgetri(lu, piv)
    if info != 0 or not np.isfinite(inv).all():
        raise NumericalError(f"{what}: singular configuration")
    return inv


def solve_checked(a: np.ndarray, b: np.ndarray, what: str) -> np.ndarray:
    """a^-1 b for square a (least squares otherwise); a singular or ill-conditioned a is reported."""
    if a.shape[0] == a.shape[1]:
        x, info = lapack.dgesv(a, b)[2:]
        if info != 0:
            raise NumericalError(f"{what}: singular configuration")
    else:
        x, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
        if rank < a.shape[1]:
            raise NumericalError(f"{what}: singular configuration")
    if not np.all(np.isfinite(x)) or np.abs(x).max() > SINGULAR_GAIN:
        raise NumericalError(f"{what}: singular configuration (gain {np.abs(x).max():.3g})")
    return x


class PointTransport:
    """Maps of MuJoCo's body motion (cacc or cvel rows (angular, linear) of every body, flattened
    to 6 nbody) to the P connected points of the loops: ``transport(lever)`` (6 nbody, 6 P) gives
    in its first 3 P columns o + omega x r (the point's linear acceleration or velocity from its
    body's com-based spatial vector, r the point from the body's subtree com) and in the last
    3 P the body's angular part; ``difference`` (3 P, m) takes the two points of each loop apart
    (first minus second) onto the kept constraint rows.

    Parameters
    ----------
    bodies : ndarray of int, shape (P,)
        The body of each point, two per loop in equality order.
    nbody : int
    rows : ndarray of int, shape (m,)
        The kept rows of the loops' 3 (P / 2) constraint rows.
    """

    #: (input angular component j, output component i, lever component, sign) of e_j x r.
    _SKEW = ((0, 1, 2, -1.0), (0, 2, 1, 1.0), (1, 0, 2, 1.0), (1, 2, 0, -1.0), (2, 0, 1, -1.0), (2, 1, 0, 1.0))

    def __init__(self, bodies: np.ndarray, nbody: int, rows: np.ndarray) -> None:
        n_points = len(bodies)
        width = 6 * n_points
        self.base = np.zeros((6 * nbody, width))
        flat, src, sign = [], [], []
        for p, b in enumerate(bodies):
            for j in range(3):
                self.base[6 * b + 3 + j, 3 * p + j] = 1.0                 # the spatial vector's linear part
                self.base[6 * b + j, 3 * n_points + 3 * p + j] = 1.0      # its angular part
            for j, i, k, s in self._SKEW:
                flat.append((6 * b + j) * width + 3 * p + i)
                src.append(3 * p + k)
                sign.append(s)
        self._flat, self._src, self._sign = np.array(flat), np.array(src), np.array(sign)
        diff = np.zeros((3 * n_points, 3 * (n_points // 2)))
        for e in range(n_points // 2):
            for i in range(3):
                diff[3 * (2 * e) + i, 3 * e + i], diff[3 * (2 * e + 1) + i, 3 * e + i] = 1.0, -1.0
        self.difference = diff[:, rows]
        self.n_points = n_points

    def transport(self, lever: np.ndarray) -> np.ndarray:
        """The map (6 nbody, 6 P) at the levers (P, 3) [m] of the points (class docstring)."""
        out = self.base.copy()
        out.put(self._flat, lever.take(self._src) * self._sign)  # alpha x r = sum_j alpha_j (e_j x r)
        return out
