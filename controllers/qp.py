"""A dual active-set QP for the bounded criterion (17)-(19): Goldfarb-Idnani on the factor R.

The problem is the square-root criterion (19) with linear inequalities,

    min_v 1/2 ||S v - r||^2   subject to   lb <= v <= ub   and   lo <= D v <= hi,

where S (m x n, m >= n) is the stacked matrix of (19) with full column rank (every qu > 0): the
box holds the drive forces, the rows of D the force increments (differences of consecutive
moves) or the predicted outputs (rows of the prediction G of (12)).

Method (D. Goldfarb and A. Idnani, "A numerically stable dual method for solving strictly
convex quadratic programs", Math. Programming 27, 1983):

1. One QR ``S = Q R`` gives the unconstrained minimiser ``v0 = R^-1 (Q^T r)`` and the
   criterion as ``1/2 ||R (v - v0)||^2 + const``: the Hessian is ``H = R^T R`` (never formed).
   If v0 meets every constraint it is the answer (the common case costs an unbounded solve).
2. Otherwise the dual method starts from v0 and adds the most violated constraint at a time,
   dropping an active one whenever its multiplier would turn negative. With N the normals of the
   active constraints it keeps the thin QR ``R^-T N = Q_a R_a``: Goldfarb and Idnani's
   ``J = R^-1 [Q_a Q_2]`` with ``J_1 = R^-1 Q_a`` applied by triangular solves with R (neither
   R^-1 nor Q_2 is formed). Adding a constraint appends a Gram-Schmidt column (orthogonalised
   twice) to Q_a, dropping one restores R_a by Givens rotations (applied to Q_a too). Every
   iterate minimises the criterion on its active constraints with multipliers >= 0, so the
   first iterate without a violated constraint is optimal; the dual objective rises at every
   full step, so no active set repeats and the method ends in finitely many steps (or finds the
   constraints infeasible).
3. A warm start (the previous control step's active set) first takes those constraints as
   equalities, drops the ones whose multipliers come out negative, and continues from there.

Constraints are numbered ``0 ... n-1`` for the box on v and ``n ... n+p-1`` for the rows of D; an
active constraint is at its lower side (``v_k = lb_k``, ``D_j v = lo_j``) or its upper side.
``controllers/c/_qp.h`` is the same algorithm in C (``sliding_star.controllers._qp``): the public
solves (``solve_least_squares_qp``, ``solve_triangular_qp``, ``bounded_least_squares``, and
``gpc.solve_criterion_bounded`` through them) run on it with ``backend="auto"`` (the default)
where it is built, the same active sets, iterations and minimisers to rounding; this module's
Python (``backend="reference"``) is the readable reference it is tested against.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from sliding_star.controllers.api import check_backend
from sliding_star.controllers.compiled import qp_kernel
from sliding_star.errors import NumericalError, ParameterError

__all__ = [
    "Constraints",
    "QPResult",
    "QPStatus",
    "bounded_least_squares",
    "compiled_backend",
    "failure",
    "increment_constraints",
    "output_constraints",
    "shifted_active_set",
    "solve_least_squares_qp",
    "solve_triangular_qp",
]

#: A constraint is violated when its normalised slack is below -FEASIBILITY_TOL (1 + |bound|).
FEASIBILITY_TOL = 1e-10
#: A new normal is taken as dependent on the active ones when ||J_2^T n|| <= DEPENDENCE_TOL ||J^T n||.
DEPENDENCE_TOL = 1e-10

_geqrf = sla.lapack.get_lapack_funcs("geqrf", dtype=np.float64)


class QPStatus(enum.IntEnum):
    """How a solve ended (the C header ``_qp.h`` uses the same numbers)."""

    OPTIMAL = 0
    INFEASIBLE = 1  # the constraints have no common point (a dual ray was found)
    ITERATION_LIMIT = 2  # max_iter additions and drops without reaching the optimum
    SINGULAR = 3  # S is numerically rank deficient, or a value turned non-finite


@dataclass(frozen=True)
class Constraints:
    """``lb <= v <= ub`` and ``lo <= D v <= hi`` (``-inf``/``inf`` allowed); see ``make``.

    Attributes
    ----------
    lb, ub : ndarray, shape (n,)
    d : ndarray, shape (p, n)
    lo, hi : ndarray, shape (p,)
    """

    lb: np.ndarray
    ub: np.ndarray
    d: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    norms: np.ndarray = field(repr=False)  # ||D_j||, for normalised slacks

    @classmethod
    def make(cls, n: int, lb=None, ub=None, d=None, lo=None, hi=None) -> "Constraints":
        """Validate and broadcast the constraints of an n-variable problem.

        Parameters
        ----------
        n : int
            Number of variables.
        lb, ub : float or array_like, shape (n,), optional
            Box on v (default unbounded).
        d : array_like, shape (p, n), optional
            Rows of the general constraints (default none).
        lo, hi : float or array_like, shape (p,), optional
            Their bounds (default unbounded).

        Raises
        ------
        ParameterError
            Wrong shapes, NaN, ``lb > ub``, ``lo > hi`` or a zero row of D.
        """
        d_arr = np.zeros((0, n)) if d is None else np.asarray(d, dtype=float)
        if d_arr.ndim != 2 or d_arr.shape[1] != n:
            raise ParameterError(f"constraint matrix D must have shape (p, {n}), got {d_arr.shape}")
        p = d_arr.shape[0]
        vals = [_vector(name, v, size, default)
                for name, v, size, default in (("lb", lb, n, -np.inf), ("ub", ub, n, np.inf),
                                               ("lo", lo, p, -np.inf), ("hi", hi, p, np.inf))]
        if (vals[0] > vals[1]).any() or (p and (vals[2] > vals[3]).any()):
            raise ParameterError("a lower bound is above its upper bound (lb > ub or lo > hi): no feasible point")
        if not p:  # no rows: nothing more to check
            return cls(*vals[:2], d_arr, *vals[2:], np.zeros(0))
        if not np.all(np.isfinite(d_arr)):
            raise ParameterError("constraint matrix D must be finite")
        norms = np.sqrt((d_arr * d_arr).sum(axis=1))
        if np.any(norms == 0.0):
            raise ParameterError("constraint matrix D has a zero row")
        return cls(*vals[:2], d_arr, *vals[2:], norms)

    @property
    def count(self) -> int:
        """n + p, the number of two-sided constraints."""
        return self.lb.size + self.lo.size

    def normal(self, k: int, upper: bool) -> tuple[np.ndarray, float]:
        """Normal a and bound b of constraint k on one side, written ``a^T v >= b``."""
        n = self.lb.size
        if k < n:
            a = np.zeros(n)
            a[k] = -1.0 if upper else 1.0
            return a, (-self.ub[k] if upper else self.lb[k])
        j = k - n
        return (-self.d[j], -self.hi[j]) if upper else (self.d[j].copy(), self.lo[j])

    def most_violated(self, v: np.ndarray, skip: set[int]) -> tuple[int, bool] | None:
        """The constraint (k, upper side?) violated most at v (normalised), or None."""
        dv = self.d @ v
        slack = np.concatenate([v - self.lb, self.ub - v, (dv - self.lo) / self.norms, (self.hi - dv) / self.norms])
        bound = np.concatenate([self.lb, self.ub, self.lo / self.norms, self.hi / self.norms])
        with np.errstate(invalid="ignore"):
            scaled = slack / (1.0 + np.abs(bound))  # inf / inf (unbounded side): NaN, never violated
        scaled[~np.isfinite(bound)] = np.inf
        n = self.lb.size
        p = self.lo.size
        for k in skip:  # active constraints hold with equality: not candidates
            scaled[[k, n + k] if k < n else [n + k, n + p + k]] = np.inf
        i = int(np.argmin(scaled))
        if not scaled[i] < -FEASIBILITY_TOL:
            return None
        if i < 2 * n:  # order: box lower, box upper, rows lower, rows upper
            return i % n, i >= n
        return n + (i - 2 * n) % p, i >= 2 * n + p


def _vector(name: str, value, size: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(size, default)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"bound {name} must be a number or an array of numbers, got {value!r}") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size != size):
        raise ParameterError(f"bound {name} must be a scalar or have shape ({size},), got shape {arr.shape}")
    if any(map(math.isnan, arr.ravel().tolist())):  # on floats: no numpy call overhead
        raise ParameterError(f"bound {name} must not be NaN")
    return np.full(size, arr)


@dataclass(frozen=True)
class QPResult:
    """The answer of a solve.

    Attributes
    ----------
    x : ndarray, shape (n,)
        The minimiser (the last iterate if the status is not OPTIMAL).
    active : ndarray of int, shape (q,)
        Indices of the active constraints (box ``0 ... n-1``, rows of D ``n ... n+p-1``).
    upper : ndarray of bool, shape (q,)
        Whether each is active at its upper side.
    multipliers : ndarray, shape (q,)
        Their Lagrange multipliers (>= 0): ``S^T (S x - r) = sum_j u_j a_j`` with ``a_j`` the
        inward normal (``+e_k`` at a lower bound, ``-e_k`` at an upper one, ``+-D_j`` likewise).
    iterations : int
        Constraints added and dropped (those of the warm start included).
    status : QPStatus
    """

    x: np.ndarray
    active: np.ndarray
    upper: np.ndarray
    multipliers: np.ndarray
    iterations: int
    status: QPStatus


def compiled_backend(backend: str) -> bool:
    """Whether a solve runs on the compiled QP (``sliding_star.controllers._qp``): ``backend``
    ``"auto"`` where it is built, ``"compiled"`` (a ParameterError where it is not), never with
    ``"reference"``."""
    check_backend(backend)
    if backend == "compiled" and qp_kernel is None:
        raise ParameterError("backend 'compiled': sliding_star.controllers._qp is not built (pip install -e . "
                             "with a C compiler)")
    return backend != "reference" and qp_kernel is not None


def _kernel_solve(solve, first: np.ndarray, second: np.ndarray, cons: Constraints,
                  warm_start: tuple[np.ndarray, np.ndarray] | None, max_iter: int | None) -> QPResult:
    """One call of the compiled QP (``_qp.solve_least_squares`` or ``solve_triangular``) as a QPResult."""
    rows = cons.lo.size > 0
    active, upper = (None, None) if warm_start is None else warm_start
    try:
        x, act, up, mult, iters, status = solve(first, second, cons.lb, cons.ub, cons.d if rows else None,
                                                cons.lo if rows else None, cons.hi if rows else None, active, upper,
                                                -1 if max_iter is None else int(max_iter))
    except ValueError as exc:  # a warm start out of range: the reference's message and class
        raise ParameterError(str(exc)) from None
    return QPResult(x, act.astype(np.intp, copy=False), up, mult, iters, QPStatus(status))


class _ActiveFactor:
    """``J_1 = R^-1 Q_a`` kept as Q_a (n, q) and R_a (q, q): ``R^-T N = Q_a R_a`` for the active normals N.

    The thin factor of Goldfarb and Idnani's ``J = R^-1 [Q_a Q_2]``: the primal step
    ``J_2 J_2^T a = R^-1 (I - Q_a Q_a^T) R^-T a`` needs no Q_2, and R^-1 is applied by
    triangular solves (never formed), so a step costs two solves with R and O(n q).
    """

    def __init__(self, r: np.ndarray) -> None:
        n = r.shape[0]
        self.r = r
        self.qa = np.zeros((n, n))
        self.ra = np.zeros((n, n))
        self.q = 0

    def project(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """For a normal a: ``d_1 = Q_a^T R^-T a``, the rest ``w = (I - Q_a Q_a^T) R^-T a``
        (Gram-Schmidt, twice) and whether a depends on the active normals (``||w||`` tiny)."""
        b = sla.solve_triangular(self.r, a, trans="T", check_finite=False)  # R^-T a
        q1 = self.qa[:, : self.q]
        d1 = q1.T @ b
        w = b - q1 @ d1
        again = q1.T @ w  # reorthogonalisation: w orthogonal to Q_a to rounding
        w -= q1 @ again
        d1 += again
        return d1, w, bool(w @ w <= DEPENDENCE_TOL**2 * (b @ b))

    def dual(self, d1: np.ndarray) -> np.ndarray:
        """The dual step ``R_a^-1 d_1`` (the change of the active multipliers per unit step)."""
        q = self.q
        return sla.solve_triangular(self.ra[:q, :q], d1, check_finite=False) if q else np.zeros(0)

    def add(self, d1: np.ndarray, w: np.ndarray) -> None:
        """Append the normal with ``project`` = (d_1, w): Q_a gains w / ||w||, R_a [d_1; ||w||]."""
        q = self.q
        h = math.sqrt(float(w @ w))
        self.qa[:, q] = w / h
        self.ra[:q, q] = d1
        self.ra[q, q] = h
        self.q += 1

    def drop(self, pos: int) -> None:
        """Remove the active normal at position pos; Givens rotations restore R_a (and Q_a)."""
        q, ra = self.q, self.ra
        ra[:q, pos : q - 1] = ra[:q, pos + 1 : q]
        ra[:q, q - 1] = 0.0
        for i in range(pos, q - 1):  # R_a is upper Hessenberg from column pos on
            c, s = _givens(ra[i, i], ra[i + 1, i])
            _rotate(ra[i, i : q - 1], ra[i + 1, i : q - 1], c, s)
            ra[i + 1, i] = 0.0
            _rotate(self.qa[:, i], self.qa[:, i + 1], c, s)
        self.qa[:, q - 1] = 0.0
        self.q -= 1

    def multipliers(self, rhs: np.ndarray) -> np.ndarray:
        """``u = (N^T H^-1 N)^-1 rhs = R_a^-1 R_a^-T rhs``."""
        ra = self.ra[: self.q, : self.q]
        w = sla.solve_triangular(ra, rhs, trans="T", check_finite=False)
        return sla.solve_triangular(ra, w, check_finite=False)

    def minimiser(self, v0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``v0 + H^-1 N u = v0 + R^-1 Q_a R_a u``: the minimiser on the active set."""
        q = self.q
        return v0 + sla.solve_triangular(self.r, self.qa[:, :q] @ (self.ra[:q, :q] @ u), check_finite=False)


def _givens(a: float, b: float) -> tuple[float, float]:
    """(c, s) with ``c a + s b = sqrt(a^2 + b^2)`` and ``-s a + c b = 0``."""
    h = math.sqrt(a * a + b * b)
    return (1.0, 0.0) if h == 0.0 else (a / h, b / h)


def _rotate(x: np.ndarray, y: np.ndarray, c: float, s: float) -> None:
    """In place: ``x, y = c x + s y, -s x + c y``."""
    tmp = c * x + s * y
    y[:] = c * y - s * x
    x[:] = tmp


class _Solver:
    """State of one dual active-set solve: iterate, factor, active set and multipliers."""

    def __init__(self, r: np.ndarray, v0: np.ndarray, cons: Constraints, max_iter: int) -> None:
        self.v0, self.x, self.cons, self.max_iter = v0, v0.copy(), cons, max_iter
        self.fac = _ActiveFactor(r)
        self.active: list[tuple[int, bool]] = []
        self.u = np.zeros(0)
        self.iterations = 0

    def result(self, status: QPStatus) -> QPResult:
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.u))):
            status = QPStatus.SINGULAR
        act = np.array([k for k, _ in self.active], dtype=np.intp)
        up = np.array([s for _, s in self.active], dtype=bool)
        return QPResult(self.x, act, up, self.u.copy(), self.iterations, status)

    def _add(self, d1: np.ndarray, w: np.ndarray, k: int, upper: bool, u_new: float) -> None:
        self.fac.add(d1, w)
        self.active.append((k, upper))
        self.u = np.append(self.u, u_new)
        self.iterations += 1

    def _drop(self, pos: int) -> None:
        self.fac.drop(pos)
        del self.active[pos]
        self.u = np.delete(self.u, pos)
        self.iterations += 1

    def warm_start(self, active: np.ndarray, upper: np.ndarray) -> None:
        """Take the given constraints as equalities, then drop those with negative multipliers."""
        n_con = self.cons.count
        for k, up in zip(np.asarray(active).tolist(), np.asarray(upper).tolist()):
            if not (isinstance(k, int) and 0 <= k < n_con) or any(k == a for a, _ in self.active):
                raise ParameterError(f"warm start: constraint index {k!r} repeated or outside [0, {n_con - 1}]")
            a, b = self.cons.normal(k, bool(up))
            d1, w, dependent = self.fac.project(a)
            if math.isfinite(b) and not dependent:
                self._add(d1, w, k, bool(up), 0.0)
        while self.active:
            normals = [self.cons.normal(k, up) for k, up in self.active]
            rhs = np.array([b - a @ self.v0 for a, b in normals])  # N^T v = b on the active set
            self.u = self.fac.multipliers(rhs)
            negative = np.flatnonzero(self.u < 0.0)
            if negative.size == 0:
                break
            for pos in negative[::-1]:  # the highest position first: the others keep theirs
                self._drop(int(pos))
        self.x = self.fac.minimiser(self.v0, self.u) if self.active else self.v0.copy()

    def run(self) -> QPStatus:
        """The dual iterations (Goldfarb-Idnani step 2) from the current dual-feasible point."""
        while True:
            worst = self.cons.most_violated(self.x, {k for k, _ in self.active})
            if worst is None:
                return QPStatus.OPTIMAL
            k, upper = worst
            a, b = self.cons.normal(k, upper)
            u_new = 0.0
            while True:  # until constraint k is added
                if self.iterations >= self.max_iter:
                    return QPStatus.ITERATION_LIMIT
                d1, w, dependent = self.fac.project(a)
                dual = self.fac.dual(d1)
                # Partial step: the largest t keeping u - t dual >= 0 (an active one to drop).
                ratios = np.where(dual > 0.0, self.u / np.where(dual > 0.0, dual, 1.0), np.inf)
                pos = int(np.argmin(ratios)) if ratios.size else -1
                t_dual = float(ratios[pos]) if ratios.size else math.inf
                if dependent:  # no primal step possible: a dual step only
                    if not math.isfinite(t_dual):
                        return QPStatus.INFEASIBLE
                    self.u -= t_dual * dual
                    u_new += t_dual
                    self._drop(pos)
                    continue
                z = sla.solve_triangular(self.fac.r, w, check_finite=False)  # H z = a - N dual
                t_full = -(a @ self.x - b) / float(w @ w)  # a^T z = ||w||^2: makes a^T x = b
                t = min(t_dual, t_full)
                self.x = self.x + t * z
                self.u = self.u - t * dual
                u_new += t
                if t_full <= t_dual:
                    self._add(d1, w, k, upper, u_new)
                    break
                self._drop(pos)


def solve_triangular_qp(
    r: np.ndarray,
    v0: np.ndarray,
    constraints: Constraints,
    *,
    warm_start: tuple[np.ndarray, np.ndarray] | None = None,
    max_iter: int | None = None,
    backend: str = "auto",
) -> QPResult:
    """``min 1/2 ||R (v - v0)||^2`` subject to ``constraints``, by the dual active-set method.

    Parameters
    ----------
    r : ndarray, shape (n, n)
        Upper triangular factor of S (``S = Q R``), nonsingular.
    v0 : ndarray, shape (n,)
        The unconstrained minimiser ``R^-1 (Q^T r)``.
    constraints : Constraints
    warm_start : (active, upper), optional
        An initial active set, e.g. ``(res.active, res.upper)`` of the previous control step.
    max_iter : int, optional
        Cap on constraints added and dropped (default 10 (n + p) + 10).
    backend : {"auto", "reference", "compiled"}
        The compiled QP (``"auto"``: where it is built) or this module's Python.

    Returns
    -------
    QPResult
        Status OPTIMAL, INFEASIBLE, ITERATION_LIMIT or SINGULAR (``min |R_ii| <= n eps max |R_ii|``
        when a constraint is violated at v0, or non-finite values); never raises for a numerical
        reason.
    """
    v0 = np.asarray(v0, dtype=float)
    if compiled_backend(backend):
        r = np.asarray(r, dtype=float)
        if r.ndim != 2 or r.shape != (v0.size, v0.size) or constraints.lb.size != v0.size:
            raise ParameterError(f"triangular QP: need r (n, n), v0 (n,) and {v0.size} variables; got r {r.shape}, "
                                 f"v0 {v0.shape}, {constraints.lb.size} variables")
        return _kernel_solve(qp_kernel.solve_triangular, r, v0, constraints, warm_start, max_iter)
    max_iter = 10 * constraints.count + 10 if max_iter is None else int(max_iter)
    if constraints.most_violated(v0, set()) is None:  # the unconstrained minimiser is feasible
        status = QPStatus.OPTIMAL if np.all(np.isfinite(v0)) else QPStatus.SINGULAR
        return QPResult(v0.copy(), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=bool), np.zeros(0), 0, status)
    r = np.asarray(r, dtype=float)
    diag = np.abs(np.diag(r))
    if not (np.all(np.isfinite(v0)) and diag.min() > r.shape[0] * np.finfo(float).eps * diag.max()):
        return QPResult(v0.copy(), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=bool), np.zeros(0), 0,
                        QPStatus.SINGULAR)
    solver = _Solver(r, v0, constraints, max_iter)
    if warm_start is not None:
        solver.warm_start(*warm_start)
    return solver.result(solver.run())


def solve_least_squares_qp(
    a: np.ndarray,
    b: np.ndarray,
    constraints: Constraints,
    *,
    warm_start: tuple[np.ndarray, np.ndarray] | None = None,
    max_iter: int | None = None,
    backend: str = "auto",
) -> QPResult:
    """``min 1/2 ||a v - b||^2`` subject to ``constraints`` (a: full column rank).

    One Householder QR (LAPACK geqrf) of ``[a | b]`` gives R and ``Q^T b``, one triangular solve
    the unconstrained minimiser; then ``solve_triangular_qp``. Status SINGULAR, without
    iterations, if R is numerically singular (``min |R_ii| <= max(a.shape) eps max |R_ii|``).

    Parameters
    ----------
    a : ndarray, shape (m, n), m >= n
    b : ndarray, shape (m,)
    constraints, warm_start, max_iter, backend
        As in ``solve_triangular_qp``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float).reshape(-1)
    if a.ndim != 2:
        raise ParameterError(f"least-squares QP: a must be 2-dimensional, got shape {a.shape}")
    m, n = a.shape
    if m < n or n < 1 or b.size != m or constraints.lb.size != n:
        raise ParameterError(f"least-squares QP: need a (m, n) with m >= n, b (m,), {n} variables; got a {a.shape}, "
                             f"b {b.shape}, {constraints.lb.size} variables")
    if compiled_backend(backend):  # the same steps in C: geqrf of [a | b], back substitution, the dual active set
        return _kernel_solve(qp_kernel.solve_least_squares, a, b, constraints, warm_start, max_iter)
    aug = np.empty((m, n + 1), order="F")
    aug[:, :n] = a
    aug[:, n] = b
    qr, _, _, info = _geqrf(aug, overwrite_a=True)
    r = np.triu(qr[:n, :n])
    diag = np.abs(np.diag(r))
    if info != 0 or not diag.min() > max(m, n) * np.finfo(float).eps * diag.max():
        return QPResult(np.full(n, np.nan), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=bool), np.zeros(0), 0,
                        QPStatus.SINGULAR)
    v0 = sla.solve_triangular(r, qr[:n, n], check_finite=False)
    return solve_triangular_qp(r, v0, constraints, warm_start=warm_start, max_iter=max_iter)


def shifted_active_set(active: np.ndarray, upper: np.ndarray, nu: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The previous control step's active box bounds moved one step on, for a warm start.

    Move j of step k is move j-1 of step k+1 (time-major unknowns, nu per step): box
    constraint i becomes i - nu, the first step's are dropped, and so are rows of D (their
    meaning depends on D).

    Parameters
    ----------
    active, upper : ndarray, shape (q,)
        ``QPResult.active`` and ``QPResult.upper`` of the previous step.
    nu, n : int
        Inputs per step and number of unknowns (box constraints are 0 ... n-1).
    """
    active = np.asarray(active, dtype=np.intp)
    keep = (active >= nu) & (active < n)
    return active[keep] - nu, np.asarray(upper, dtype=bool)[keep]


# ------------------------------------------------------------------ constraints of (17)-(19)
def increment_constraints(n_u: int, nu: int, u_prev: np.ndarray, lower, upper) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows D, bounds lo, hi of ``lower <= u(k+j) - u(k+j-1) <= upper``, j = 0 ... N_u-1.

    Parameters
    ----------
    n_u, nu : int
        Control horizon and inputs per step; the unknowns are the N_u moves V (N_u*nu,).
    u_prev : array_like, shape (nu,)
        u(k-1), the input applied at the previous step.
    lower, upper : float or array_like, shape (nu,)
        Bounds on each increment (``-inf``/``inf`` allowed).

    Returns
    -------
    d : ndarray, shape (N_u*nu, N_u*nu)
    lo, hi : ndarray, shape (N_u*nu,)
    """
    cols = n_u * nu
    d = np.eye(cols) - np.eye(cols, k=-nu)  # u(k+j) - u(k+j-1)
    u_prev = np.asarray(u_prev, dtype=float).reshape(nu)
    lo = np.tile(np.broadcast_to(np.asarray(lower, dtype=float), (nu,)), n_u)
    hi = np.tile(np.broadcast_to(np.asarray(upper, dtype=float), (nu,)), n_u)
    lo[:nu] += u_prev  # the first increment is taken from u(k-1)
    hi[:nu] += u_prev
    return d, lo, hi


def output_constraints(f: np.ndarray, g: np.ndarray, x: np.ndarray, n_u: int, nu: int, lower, upper,
                       tail: str = "hold") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows D, bounds lo, hi of ``lower <= ŷ(k+j) <= upper``, j = 1 ... N, ``Ŷ = F x + G U`` (12).

    The inputs beyond N_u equal the last free move (``tail="hold"``), so D is G with its held
    columns summed into the last free move's (the G M of (19)); with ``tail="zero"`` they are
    zero and D is G's first N_u nu columns.

    Parameters
    ----------
    f : ndarray, shape (N*ny, nx)
    g : ndarray, shape (N*ny, N*nu)
    x : ndarray, shape (nx,)
        The state X(k).
    n_u, nu : int
    lower, upper : float or array_like, shape (ny,)
        Bounds on each output (``-inf``/``inf`` allowed).
    tail : {"hold", "zero"}
        The inputs beyond N_u (``gpc.solve_criterion``).

    Returns
    -------
    d : ndarray, shape (N*ny, N_u*nu)
    lo, hi : ndarray, shape (N*ny,)
    """
    g = np.asarray(g, dtype=float)
    rows, n = g.shape[0], g.shape[1] // nu
    d = g[:, : n_u * nu].copy()
    if tail == "hold":
        d[:, (n_u - 1) * nu :] = g[:, (n_u - 1) * nu :].reshape(rows, n - n_u + 1, nu).sum(axis=1)
    free = np.asarray(f, dtype=float) @ np.asarray(x, dtype=float)  # F X(k), eq. (12)
    ny = rows // n
    lo = np.tile(np.broadcast_to(np.asarray(lower, dtype=float), (ny,)), n) - free
    hi = np.tile(np.broadcast_to(np.asarray(upper, dtype=float), (ny,)), n) - free
    return d, lo, hi


# ------------------------------------------------------------- drop-ins for the bounded GPC
def bounded_least_squares(
    a: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray, *, max_iter: int | None = None,
    backend: str = "auto",
) -> np.ndarray:
    """``min ||a v - b||`` subject to ``lower <= v <= upper``, a of full column rank.

    ``solve_least_squares_qp`` on a box (``backend`` as there: the compiled QP where built).

    Raises
    ------
    ParameterError
        Shapes or bounds invalid.
    NumericalError
        a numerically rank deficient, or no optimum within max_iter (one line, with the status).
    """
    a = np.asarray(a, dtype=float)
    if a.ndim != 2:
        raise ParameterError(f"bounded least squares: a must be 2-dimensional, got shape {a.shape}")
    if compiled_backend(backend):  # the box checked as Constraints.make checks it, one call of the compiled QP
        b = np.asarray(b, dtype=float).reshape(-1)
        (m, n), lb, ub = a.shape, _vector("lb", lower, a.shape[1], -np.inf), _vector("ub", upper, a.shape[1], np.inf)
        if m < n or n < 1 or b.size != m:
            raise ParameterError(f"least-squares QP: need a (m, n) with m >= n, b (m,); got a {a.shape}, b {b.shape}")
        try:
            x, _, _, _, iterations, status = qp_kernel.solve_least_squares(a, b, lb, ub, None, None, None, None, None,
                                                                           -1 if max_iter is None else int(max_iter))
        except ValueError:  # the box's check (every shape was checked above)
            raise ParameterError("a lower bound is above its upper bound (lb > ub or lo > hi): no feasible point") \
                from None
        if status != QPStatus.OPTIMAL:
            raise NumericalError(failure(QPStatus(status), iterations))
        return x
    res = solve_least_squares_qp(a, b, Constraints.make(a.shape[1], lower, upper), max_iter=max_iter, backend=backend)
    if res.status != QPStatus.OPTIMAL:
        raise NumericalError(failure(res.status, res.iterations))
    return res.x


def failure(status: QPStatus, iterations: int) -> str:
    """The one-line message of a bounded least-squares solve that ended without an optimum."""
    why = {QPStatus.INFEASIBLE: "the constraints have no common point",
           QPStatus.ITERATION_LIMIT: f"no optimum within max_iter = {iterations} iterations",
           QPStatus.SINGULAR: "the stacked matrix is numerically rank deficient (a zero qu?) or a value "
                              "turned non-finite"}[status]
    return f"bounded least squares: status {status.name}: {why}"
