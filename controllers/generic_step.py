"""The pieces of the fast GPC step on any robot's generic model (k outputs, nu drives).

Sliding Star's compiled step (``sliding_star.controllers._kernels.GPC``) has the model, the prediction and
the criterion in closed form for k = 2, nu = 3. For a model without that kernel (any other
robot of the family: ``model.kernel`` is None) the GPC runs the same equations on these pieces:

- the model terms at the measured y from one ``model.at(y, velocities)``: f at every
  velocity the difference linearization (7)-(8) needs (``velocity_probes``), g, J, F_g;
- the exact zero-order-hold discretization (10) of the 2k-state model (9)
  ``X' = [[0, I], [0, A2]] X + [[0], [Bg]] u`` in closed form (``zoh_second_order``): with
  ``α = A2 Ts``, ``φ1 = Σ α^m/(m+1)!`` and ``φ2 = Σ α^m/(m+2)!``,

      A = [[I, Ts φ1], [0, exp(α)]],   B = [[Ts² φ2 Bg], [Ts φ1 Bg]]                  (10)

  (``controllers.predictor`` states the same); φ2 by a short Horner series while |α|_1 is
  small (the sampled robot: |α|_1 ~ 1e-3), else from one matrix exponential;
  ``GenericStep`` runs the controller's step on buffers built once per run: all blocks of (10)
  or (14) from one product of a coefficient table with the powers of α, the constant blocks
  written once;
- the incremental extension (14) (``incremental_model``);
- criterion (17)-(19) by the square-root Riccati recursion, compiled (``sliding_star.controllers._riccati``,
  the solver ``_riccati.h`` of the Sliding Star kernel) where it is built, else
  ``controllers.riccati`` in numpy (``first_move``).

Each piece is tested against the reference it replaces: ``difference_linearization``,
``gpc.zoh_discretize``, ``gpc.prediction_matrices`` with the stacked QR of (19); ``GenericStep``
against the functions here. ``controllers/c/_generic_step.h`` is ``GenericStep`` in C, the
compiled generic GPC step's (``sliding_star.controllers._generic_kernels``): this module is its
readable reference and the step that runs where that kernel is not built or declines.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from sliding_star.controllers.riccati import solve_criterion_riccati
from sliding_star.errors import NumericalError

try:
    from sliding_star.controllers import _riccati as compiled_riccati
except ImportError:  # not built: the numpy recursion (the same moves to rounding)
    compiled_riccati = None

__all__ = ["GenericStep", "compiled_riccati", "first_move", "incremental_model", "solve_normal",
           "velocity_matrix", "velocity_probes", "zoh_second_order"]

#: Largest |α|_1 of the Horner series of φ2; the series is cut where its remainder drops below
#: 1e-18 relative (order <= 16 at this radius: 0.5^17 / 19! < 1e-22).
SERIES_RADIUS = 0.5
_SERIES_MAX_ORDER = 16


def velocity_probes(yd: np.ndarray, eps: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """The velocities at which the difference linearization (7)-(8) evaluates f, in one array.

    The same sequence as ``controllers.linearization.difference_linearization``: row 0 is y'
    itself; then for each component i the velocity with components 0 ... i zeroed (``lo``) and,
    where |y'_i| < eps, the probe with component i replaced by eps (``hi``). Rows that are
    all zero are not listed (f(y, 0) = 0, section 2.1).

    Returns
    -------
    velocities : ndarray, shape (m, k)
        The rows to evaluate f at (m <= 2k + 1).
    plan : list of (hi, lo), one per component
        Row indices into ``velocities`` (-1: the zero velocity, f = 0); ``hi`` is -2 where the
        component's difference starts from the previous ``lo`` (|y'_i| >= eps).
    """
    n = yd.size
    rows = [yd.copy()]
    plan = []
    v = yd.copy()
    for i in range(n):
        hi = -2
        if abs(v[i]) < eps:
            probe = v.copy()
            probe[i] = eps
            rows.append(probe)
            hi = len(rows) - 1
        v[i] = 0.0
        lo = -1
        if v.any():
            rows.append(v.copy())
            lo = len(rows) - 1
        plan.append((hi, lo))
    return np.array(rows), plan


def velocity_matrix(yd: np.ndarray, f: np.ndarray, plan: list[tuple[int, int]], eps: float) -> np.ndarray:
    """A2 (k, k) of (7)-(8) from f (m, k) at the rows of ``velocity_probes`` (A1 = 0, (8))."""
    n = yd.size
    a2 = np.empty((n, n))
    zero = np.zeros(n)
    f_hi = f[0]
    for i, (hi, lo) in enumerate(plan):
        f_lo = f[lo] if lo >= 0 else zero
        if hi >= 0:  # zero replaced by eps in its own difference, section 2.2
            a2[:, i] = (f[hi] - f_lo) / eps
        else:
            a2[:, i] = (f_hi - f_lo) / yd[i]  # Δf_2i / y'_i, eq. (8)
        f_hi = f_lo
    return a2


#: 1/(m+2)!, m = 0 ... the largest order: the coefficients of φ2.
_PHI2_COEFFICIENTS = tuple(1.0 / float(np.prod(np.arange(1, m + 3))) for m in range(_SERIES_MAX_ORDER + 1))
_EYES = {k: np.eye(k) for k in range(1, 7)}


def _phi2(alpha: np.ndarray, eye: np.ndarray) -> np.ndarray | None:
    """φ2(α) = Σ α^m/(m+2)! by Horner's rule, or None if |α|_1 exceeds ``SERIES_RADIUS``."""
    norm = float(np.abs(alpha).sum(axis=0).max())
    if not norm <= SERIES_RADIUS:
        return None
    c = _PHI2_COEFFICIENTS
    order, term = 0, norm * c[1]  # term = norm^(order+1) / (order+3)!: the first term left out
    while order < _SERIES_MAX_ORDER and term > 0.5e-18:
        order += 1
        term *= norm / (order + 3)
    p = c[order] * eye
    for m in range(order - 1, -1, -1):
        p = alpha @ p
        p += c[m] * eye
    return p


def zoh_second_order(a2: np.ndarray, bg: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization (10) of ``X' = [[0, I], [0, A2]] X + [[0], [Bg]] u`` (module docstring).

    Parameters
    ----------
    a2 : ndarray, shape (k, k)
        Velocity matrix of (7)-(8) [1/s].
    bg : ndarray, shape (k, nu)
        Input matrix of the accelerations (g, or g J^T).
    ts : float
        Sampling period [s].

    Returns
    -------
    A : ndarray, shape (2k, 2k)
    B : ndarray, shape (2k, nu)
    """
    k = a2.shape[0]
    alpha = a2 * ts
    eye = _EYES[k] if k in _EYES else np.eye(k)
    phi2 = _phi2(alpha, eye)
    if phi2 is None:  # a fast motion or a large step: exp of [[α, I, 0], [0, 0, I], [0, 0, 0]]
        m = np.zeros((3 * k, 3 * k))
        m[:k, :k] = alpha
        m[:k, k : 2 * k] = eye
        m[k : 2 * k, 2 * k :] = eye
        e = sla.expm(m)
        phi1, phi2 = e[:k, k : 2 * k], e[:k, 2 * k :]
    else:
        phi1 = eye + alpha @ phi2
    a = np.zeros((2 * k, 2 * k))
    a[:k, :k] = eye
    a[:k, k:] = ts * phi1
    a[k:, k:] = eye + alpha @ phi1  # exp(α)
    b = np.vstack([(ts * ts) * (phi2 @ bg), ts * (phi1 @ bg)])
    return a, b


def incremental_model(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Ã (3k, 3k), B̃ (3k, nu) of the incremental model (14) from A (2k, 2k), B (2k, nu) of (10)."""
    k = a.shape[0] // 2
    a_t = np.zeros((3 * k, 3 * k))  # eq. (14)
    a_t[:k, :k] = np.eye(k)
    a_t[:k, k:] = a[:k] * ts  # C A Ts
    a_t[k:, k:] = a
    return a_t, np.vstack([b[:k], b / ts])  # [C B; B / Ts]


def first_move(a: np.ndarray, b: np.ndarray, c: np.ndarray, x: np.ndarray, w: np.ndarray, qy: float, qu: float,
               n_o: int, n_u: int, tail: str) -> np.ndarray:
    """u(k) (nu,) of criterion (17)-(19) on (A, B, C) from x by the square-root Riccati recursion
    (compiled where built; arguments as ``controllers.riccati.solve_criterion_riccati``)."""
    if compiled_riccati is not None:
        return compiled_riccati.solve(a, b, c, x, w, qy, qu, n_o, n_u, tail, True)
    return solve_criterion_riccati(a, b, c, x, w, qy, qu, n_o, n_u, tail, first_only=True)


def _series_order(norm: float) -> int:
    """The order of φ2's Horner series at |α|_1 = ``norm`` (the rule of ``_phi2``)."""
    c = _PHI2_COEFFICIENTS
    order, term = 0, norm * c[1]
    while order < _SERIES_MAX_ORDER and term > 0.5e-18:
        order += 1
        term *= norm / (order + 3)
    return order


class GenericStep:
    """The fast generic GPC step's model part for one configuration, on buffers built once.

    The same numbers as ``velocity_probes``, ``velocity_matrix``, ``zoh_second_order`` and
    ``incremental_model`` to rounding, with the constant blocks of A (10) or Ã (14) written once
    and per step only what changes. Within the series radius φ2, φ1 and exp(α) are the power
    series Σ c_m α^m cut at the order of ``_phi2``'s Horner series (the remainder of exp(α)
    then below 1e-16 relative, at most (order + 2)(order + 3) times φ2's), all blocks of (10)
    or (14) from one product of a coefficient table with the powers I, α, ..., α^order.

    Parameters
    ----------
    k, nu : int
        Platform coordinates and designed inputs.
    ts : float
        Sampling period [s].
    eps : float
        Replacement of zero velocity components in (7)-(8) [m/s].
    incremental : bool
        The extended model (14) instead of (10).
    """

    def __init__(self, k: int, nu: int, ts: float, eps: float, incremental: bool) -> None:
        self.k, self.nu, self.ts, self.eps, self.incremental = k, nu, ts, eps, incremental
        nx = 3 * k if incremental else 2 * k
        self._a = np.zeros((nx, nx))
        self._a[: 2 * k, : 2 * k] = np.eye(2 * k)  # [[I, Ts I], [0, I]] of (14) or the I of (10)
        if incremental:
            self._a[:k, k : 2 * k] = ts * np.eye(k)
        self._powers = np.empty((_SERIES_MAX_ORDER + 1, k, k))
        self._powers[0] = np.eye(k)
        self._flat = self._powers.reshape(_SERIES_MAX_ORDER + 1, k * k)
        self._tables = [self._table(order) for order in range(_SERIES_MAX_ORDER + 1)]
        self._staircase = np.triu(np.ones((k, k)))  # row i: y' with components 0 ... i-1 zeroed
        self._zero_row = np.zeros((1, k))
        self._shifted = np.zeros((k, k))

    def _table(self, order: int) -> np.ndarray:
        """Coefficients (blocks, order + 1) of the blocks of (10) or (14) in α^0 ... α^order:
        the input blocks (B = blocks @ Bg) first, then A's changing blocks."""
        phi2, phi1, expo = (np.array([1.0 / math.factorial(m + j) for m in range(order + 1)]) for j in (2, 1, 0))
        ts = self.ts
        if self.incremental:  # B̃ = [Ts² φ2; Ts φ2; φ1] Bg; Ã: Ts² φ1, Ts φ1, exp(α)
            return np.array([ts * ts * phi2, ts * phi2, phi1, ts * ts * phi1, ts * phi1, expo])
        return np.array([ts * ts * phi2, ts * phi1, ts * phi1, expo])  # B = [Ts² φ2; Ts φ1] Bg; A: Ts φ1, exp(α)

    def velocity_matrix(self, yd: list[float], evaluate) -> tuple[np.ndarray, object]:
        """A2 (k, k) of (7)-(8) at the velocity y' (k floats) and the evaluation
        ``evaluate(velocities)`` (f (m, k) at the rows of ``velocity_probes`` in its attribute ``f``)."""
        eps, v = self.eps, list(yd)
        if min(map(abs, v)) >= eps:  # every component moves: rows y', then components zeroed one by one
            yd = np.array(v)
            ev = evaluate(yd * self._staircase)
            f, shifted = ev.f, self._shifted  # shifted: f of the next row (zero velocity after the last)
            shifted[:-1] = f[1:]
            return (f - shifted).T / yd, ev  # Δf_2i / y'_i, eq. (8)
        rows, hi_rows, lo_rows, den = [list(v)], [], [], []
        prev = 0  # the row of the previous lo (row 0: y' itself)
        for i in range(self.k):
            if abs(v[i]) < eps:  # zero replaced by eps in its own difference, section 2.2
                probe = list(v)
                probe[i] = eps
                rows.append(probe)
                hi_rows.append(len(rows) - 1)
                den.append(eps)
            else:
                hi_rows.append(prev)
                den.append(v[i])
            v[i] = 0.0
            if any(v):
                rows.append(list(v))
                prev = len(rows) - 1
            else:
                prev = -1  # the zero velocity: f = 0 (the row appended below)
            lo_rows.append(prev)
        ev = evaluate(np.array(rows))
        f = np.concatenate((ev.f, self._zero_row))
        return (f[hi_rows] - f[lo_rows]).T / np.array(den), ev  # eqs. (7)-(8)

    def discrete_model(self, a2: np.ndarray, bg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A, B of (10), or Ã, B̃ of (14), from A2 (k, k) and Bg (k, nu). A is a buffer of this
        object, overwritten by the next call."""
        k, ts = self.k, self.ts
        alpha = a2 * ts
        norm = max([sum(map(abs, column)) for column in zip(*alpha.tolist())])  # |α|_1
        if not norm <= SERIES_RADIUS:  # a fast motion or a large step: the exponential route
            a, b = zoh_second_order(a2, bg, ts)
            return incremental_model(a, b, ts) if self.incremental else (a, b)
        order = _series_order(norm)
        powers = self._powers
        powers[1] = alpha
        for m in range(2, order + 1):
            np.dot(powers[m - 1], alpha, out=powers[m])
        blocks = np.dot(self._tables[order], self._flat[: order + 1])  # rows: B's blocks, then A's changing column
        a = self._a
        if self.incremental:
            a[:, 2 * k :] = blocks[3:].reshape(3 * k, k)  # [Ts² φ1; Ts φ1; exp(α)] of (14)
            return a, np.dot(blocks[:3].reshape(3 * k, k), bg)
        a[:, k:] = blocks[2:].reshape(2 * k, k)  # [Ts φ1; exp(α)] of (10)
        return a, np.dot(blocks[:2].reshape(2 * k, k), bg)


def solve_normal(jac: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(J^T J)^-1 rhs for J (nu, k) and rhs (k,) or (k, r) (LAPACK's dgesv, as ``np.linalg.solve``)."""
    x, info = lapack.dgesv(np.dot(jac.T, jac), rhs)[2:]  # as np.linalg.solve, without its checks
    if info != 0:
        raise NumericalError("GPC: singular drive Jacobian (J^T J not invertible)")
    return x
