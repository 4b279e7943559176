"""The GPC core: pure functions on any discrete linear model (A, B, C).

Used by the GPC controllers and by the predictive trajectory planners. Nothing here knows the
robot; every function works on any state-space model

    X(k+1) = A X(k) + B u(k),    y(k) = C X(k)                                   (10)

with nx states, nu inputs and ny outputs.

Conventions
-----------
* Stacked vectors are flat and time-major: ``U = [u(k); u(k+1); ...; u(k+N-1)]`` (N*nu,),
  ``Y = [y(k+1); ...; y(k+N)]`` (N*ny,); ``U.reshape(N, nu)`` gives one row per step.
* Penalizations are the paper's *square-root* weights Q̄ of (17): the criterion is
  ``sum_j ||qy * (ŷ(k+j) - w(k+j))||^2 + sum_j ||qu * u(k+j-1)||^2``, so the equivalent
  quadratic weights are ``Q = C^T diag(qy)^2 C`` and ``R = diag(qu)^2``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import scipy.linalg as sla

from sliding_star.controllers import qp
from sliding_star.controllers.compiled import qp_kernel
from sliding_star.errors import NumericalError, ParameterError

__all__ = [
    "TAILS",
    "prediction_matrices",
    "solve_criterion_bounded",
    "solve_criterion",
    "solve_least_squares",
    "zoh_discretize",
    "validate_horizons",
    "validate_penalization",
]

#: Conventions for the moves beyond the control horizon N_u: held at u(k+N_u-1), or zero.
TAILS = ("hold", "zero")


# --------------------------------------------------------------------------------- validation
def _is_int(v: object) -> bool:
    return type(v) is int or (isinstance(v, numbers.Integral) and not isinstance(v, bool))


def validate_horizons(n: int, n_o: int = 0, n_u: int | None = None) -> tuple[int, int, int]:
    """Check the horizons of criterion (17) and return them as ints.

    Parameters
    ----------
    n : int
        Prediction horizon N >= 1 [samples].
    n_o : int
        Initial insensitivity N_o, 0 <= N_o <= N - 1: outputs k+1 ... k+N_o are not penalised.
    n_u : int, optional
        Control horizon N_u, 1 <= N_u <= N (default N): inputs beyond it are held.

    Raises
    ------
    ParameterError
        One line naming the horizon and its allowed range.
    """
    if not _is_int(n) or n < 1:
        raise ParameterError(f"horizon N must be an integer >= 1, got {n!r}")
    n = int(n)
    if n_u is None:
        n_u = n
    if not _is_int(n_o) or not 0 <= n_o <= n - 1:
        raise ParameterError(f"horizon N_o must be an integer in [0, N-1] = [0, {n - 1}], got {n_o!r}")
    if not _is_int(n_u) or not 1 <= n_u <= n:
        raise ParameterError(f"horizon N_u must be an integer in [1, N] = [1, {n}], got {n_u!r}")
    return n, int(n_o), int(n_u)


def validate_penalization(name: str, value: object, rows: int, width: int) -> np.ndarray:
    """Broadcast a penalization to shape (rows, width) and check it is finite and >= 0.

    Parameters
    ----------
    name : str
        Name used in the error message (``qy``, ``qu``).
    value : float or array_like
        Scalar, one weight per component (width,), or one row per step (rows, width).
    rows, width : int
        Target shape.

    Raises
    ------
    ParameterError
        Non-finite, negative or wrongly shaped penalization.
    """
    arr = checked_penalization(name, value, rows, width)
    return arr if arr.shape == (rows, width) else np.full((rows, width), arr)


def checked_penalization(name: str, value: object, rows: int, width: int) -> np.ndarray:
    """``validate_penalization`` without the broadcast: the penalization as a float array of
    shape (), (width,) or (rows, width), checked finite and >= 0."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"penalization {name} must be a number >= 0 or an array of them, got {value!r}") from None
    if arr.ndim > 2 or (arr.ndim >= 1 and arr.shape[-1] != width) or (arr.ndim == 2 and arr.shape[0] != rows):
        raise ParameterError(
            f"penalization {name} must be a scalar, shape ({width},) or ({rows}, {width}), got shape {arr.shape}"
        )
    flat = arr.ravel().tolist()  # the checks on floats: a few weights, no numpy call overhead
    if not all(map(math.isfinite, flat)) or min(flat, default=0.0) < 0.0:
        raise ParameterError(f"penalization {name} must be finite and >= 0 (allowed range [0, inf)), got {value!r}")
    return arr


# ----------------------------------------------------------------------------- discretization
def zoh_discretize(a_c: np.ndarray, b_c: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of X' = A_c X + B_c u.

    ``A = exp(A_c Ts)``, ``B = int_0^Ts exp(A_c s) ds B_c``, both from one matrix exponential of
    the block matrix ``[[A_c, B_c], [0, 0]] Ts`` (Van Loan), so singular A_c (the robot's
    double integrators) is handled exactly.

    Parameters
    ----------
    a_c : array_like, shape (nx, nx)
        Continuous state matrix [1/s].
    b_c : array_like, shape (nx, nu)
        Continuous input matrix.
    ts : float
        Sampling period [s], > 0.

    Returns
    -------
    A : ndarray, shape (nx, nx)
    B : ndarray, shape (nx, nu)
    """
    a_c = np.asarray(a_c, dtype=float)
    b_c = np.asarray(b_c, dtype=float)
    if b_c.ndim == 1:
        b_c = b_c[:, None]
    nx = a_c.shape[0]
    if a_c.shape != (nx, nx) or b_c.shape[0] != nx:
        raise ParameterError(f"zoh_discretize: A_c must be square and B_c have {nx} rows, got {a_c.shape}, {b_c.shape}")
    if not (np.isfinite(ts) and ts > 0):
        raise ParameterError(f"Ts must be a positive number of seconds, got {ts!r}")
    nu = b_c.shape[1]
    m = np.zeros((nx + nu, nx + nu))
    m[:nx, :nx] = a_c * ts
    m[:nx, nx:] = b_c * ts
    e = _expm(m)
    return e[:nx, :nx].copy(), e[:nx, nx:].copy()


#: Below this 1-norm the Taylor series of exp(M) to order 12 is exact to rounding
#: (remainder <= 0.1^13 / 13! < 1e-22 relative).
_TAYLOR_NORM = 0.1
_TAYLOR_ORDER = 12


def _expm(m: np.ndarray) -> np.ndarray:
    """exp(M): Taylor series for the small-norm matrices of sampled robot models, else scipy."""
    if not np.abs(m).sum(axis=0).max() <= _TAYLOR_NORM:
        return sla.expm(m)
    # Order K: smallest with remainder norm^(K+1)/(K+1)! below 1e-20 (K <= 12).
    norm = float(np.abs(m).sum(axis=0).max())
    order, term = 1, norm
    while order < _TAYLOR_ORDER and term * norm / (order + 1) > 1e-20:
        order += 1
        term *= norm / order
    # Horner form: I + M (I + M/2 (I + M/3 (... (I + M/K)))).
    eye = np.eye(m.shape[0])
    e = eye + m / order
    for j in range(order - 1, 0, -1):
        e = eye + (m @ e) / j
    return e


# -------------------------------------------------------------------------- prediction (11)-(12)
def prediction_matrices(a: np.ndarray, b: np.ndarray, c: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Equations of predictions (11)-(12): ``Y = F X(k) + G U`` over the horizon N.

    Built by the recursion ``P_0 = C``, ``H_j = P_{j-1} B = C A^(j-1) B``,
    ``P_j = P_{j-1} A = C A^j`` (no matrix powers), then G is filled as a block lower-triangular
    Toeplitz matrix of the Markov parameters H_j.

    Parameters
    ----------
    a : array_like, shape (nx, nx)
    b : array_like, shape (nx, nu)
    c : array_like, shape (ny, nx)
    n : int
        Prediction horizon N >= 1.

    Returns
    -------
    F : ndarray, shape (N*ny, nx)
        Block rows C A, C A^2, ..., C A^N (the free response, eq. (12) ``f = F X(k)``).
    G : ndarray, shape (N*ny, N*nu)
        Block (i, l) = C A^(i-l) B for i >= l, zero above the diagonal, eq. (12).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.asarray(c, dtype=float)
    if b.ndim == 1:
        b = b[:, None]
    if c.ndim == 1:
        c = c[None, :]
    nx = a.shape[0]
    if a.shape != (nx, nx) or b.shape[0] != nx or c.shape[1] != nx:
        raise ParameterError(
            f"prediction_matrices: need A (nx, nx), B (nx, nu), C (ny, nx); got {a.shape}, {b.shape}, {c.shape}"
        )
    n, _, _ = validate_horizons(n)
    ny, nu = c.shape[0], b.shape[1]
    f = np.empty((n * ny, nx))
    h = np.empty((n * ny, nu))  # stacked Markov parameters C A^(j-1) B, j = 1..N
    p = c
    for j in range(n):
        rows = slice(j * ny, (j + 1) * ny)
        h[rows] = p @ b  # C A^j B, eq. (11)
        p = p @ a
        f[rows] = p  # C A^(j+1), eq. (12)
    g = np.zeros((n * ny, n * nu))
    for l in range(n):  # block column l holds H_1 ... H_(N-l) from block row l down, eq. (12)
        g[l * ny :, l * nu : (l + 1) * nu] = h[: (n - l) * ny]
    return f, g


# --------------------------------------------------------------------------- criterion (17)-(19)
def solve_least_squares(m: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solution of ``m x ≈ rhs`` by orthogonal-triangular decomposition.

    QR with column pivoting ``m P = Q R``; if R is numerically rank deficient (rank r), a
    second QR of the first r rows of R transposed completes the orthogonal decomposition and
    gives the minimum-norm solution (the remark under (19): redundant inputs, qu = 0).

    Parameters
    ----------
    m : ndarray, shape (rows, cols)
    rhs : ndarray, shape (rows,)

    Returns
    -------
    x : ndarray, shape (cols,)
    """
    q, r, perm = sla.qr(m, mode="economic", pivoting=True, check_finite=False)
    qtb = q.T @ rhs
    cols = m.shape[1]
    diag = np.abs(np.diag(r))
    if diag.size == 0 or diag[0] == 0.0:
        return np.zeros(cols)
    tol = max(m.shape) * np.finfo(float).eps * diag[0]
    rank = int(np.count_nonzero(diag > tol))
    x = np.empty(cols)
    if rank == cols:
        x[perm] = sla.solve_triangular(r, qtb, check_finite=False)
        return x
    # Complete orthogonal decomposition: R[:r] = T^T Z^T with Z (cols, r) orthonormal.
    z, t = sla.qr(r[:rank].T, mode="economic", check_finite=False)
    x[perm] = z @ sla.solve_triangular(t, qtb[:rank], trans="T", check_finite=False)
    return x


def _solve_full_rank(m: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Least squares for a stacked system (19) known to have full column rank (all qu > 0).

    One Householder QR (LAPACK geqrf) of ``[m | rhs]``: its last column holds Q^T rhs, then one
    triangular solve. Falls back to the pivoted solver if R is numerically singular.
    """
    cols = m.shape[1]
    aug = np.empty((m.shape[0], cols + 1), order="F")
    aug[:, :cols] = m
    aug[:, cols] = rhs
    qr, _, _, info = _geqrf(aug, overwrite_a=True)
    diag = np.abs(np.diag(qr[:cols, :cols]))
    if info != 0 or diag.min() <= max(m.shape) * np.finfo(float).eps * diag.max():
        return solve_least_squares(m, rhs)
    return sla.solve_triangular(qr[:cols, :cols], qr[:cols, cols], check_finite=False)


_geqrf = sla.lapack.get_lapack_funcs("geqrf", dtype=np.float64)


def _infer_dims(f: np.ndarray, g: np.ndarray, w: np.ndarray, qy: np.ndarray, qu: np.ndarray) -> tuple[int, int, int]:
    rows, cols = g.shape
    if w.ndim == 2:
        n, ny = w.shape
    elif qy.ndim >= 1:
        ny = qy.shape[-1]
        n = rows // ny if ny else 0
    elif qu.ndim >= 1:
        nu = qu.shape[-1]
        n = cols // nu if nu else 0
        ny = rows // n if n else 0
    else:
        raise ParameterError("solve_criterion: pass w with shape (N, ny) (or qy / qu as per-component arrays) so N is known")
    if n < 1 or ny < 1 or n * ny != rows or cols % n:
        raise ParameterError(f"solve_criterion: G {g.shape} does not fit N = {n} steps of {ny} outputs")
    return n, ny, cols // n


def solve_criterion(
    f: np.ndarray,
    g: np.ndarray,
    x: np.ndarray,
    w: np.ndarray,
    qy: float | np.ndarray,
    qu: float | np.ndarray,
    n_o: int,
    n_u: int,
    tail: str = "hold",
) -> np.ndarray:
    """Minimise criterion (17)-(18) in square-root form (19) by orthogonal-triangular decomposition.

    ``J = sum_{j=N_o+1}^{N} ||qy_j * (ŷ(k+j) - w(k+j))||^2 + sum_{j=1}^{N_u} ||qu_j * u(k+j-1)||^2``
    with ``ŷ = F x + G U`` and the inputs beyond the control horizon held at their last value,
    ``u(k+j) = u(k+N_u-1)`` for j >= N_u. The stacked system
    ``[Qy G M; Qu] V = [Qy (w - F x); 0]`` (19) (M repeats the last free move) is solved in the
    least-squares sense by QR with column pivoting; a rank-deficient system (redundant inputs with
    qu = 0) gets its minimum-norm solution.

    Parameters
    ----------
    f : ndarray, shape (N*ny, nx)
        Free-response matrix of ``prediction_matrices``.
    g : ndarray, shape (N*ny, N*nu)
        Forced-response matrix of ``prediction_matrices``.
    x : ndarray, shape (nx,)
        Current state X(k).
    w : ndarray, shape (N, ny) or (N*ny,)
        Desired outputs w(k+1) ... w(k+N). Give it 2-D (or give qy as an (ny,) array) so N
        and ny are known.
    qy : float or ndarray, shape (ny,) or (N, ny)
        Output penalization Q̄_y (square-root weight, >= 0); per step if 2-D.
    qu : float or ndarray, shape (nu,) or (N_u, nu)
        Input penalization Q̄_u (square-root weight, >= 0); per step if 2-D.
    n_o : int
        Initial insensitivity N_o in [0, N-1].
    n_u : int
        Control horizon N_u in [1, N].
    tail : {"hold", "zero"}
        Inputs beyond N_u: held at u(k+N_u-1) (M repeats the last free move) or zero (M = [I 0]).

    Returns
    -------
    U : ndarray, shape (N*nu,)
        The optimal input sequence u(k) ... u(k+N-1), flat and time-major (entries beyond N_u
        repeat u(k+N_u-1), or are zero); the controller applies ``U[:nu]``.

    Raises
    ------
    ParameterError
        Invalid horizons or penalizations (one line naming the parameter and the allowed range),
        or inconsistent shapes.
    """
    f = np.asarray(f, dtype=float)
    g = np.asarray(g, dtype=float)
    x = np.asarray(x, dtype=float).reshape(-1)
    w_arr = np.asarray(w, dtype=float)
    qy_arr = np.asarray(qy, dtype=float) if not isinstance(qy, str) else qy
    qu_arr = np.asarray(qu, dtype=float) if not isinstance(qu, str) else qu
    if isinstance(qy_arr, str) or isinstance(qu_arr, str):
        raise ParameterError("penalizations qy and qu must be numbers >= 0 (allowed range [0, inf))")
    n, ny, nu = _infer_dims(f, g, w_arr, qy_arr, qu_arr)
    n, n_o, n_u = validate_horizons(n, n_o, n_u)
    if f.shape != (n * ny, x.size) or w_arr.size != n * ny:
        raise ParameterError(f"solve_criterion: F {f.shape}, x {x.shape}, w {w_arr.shape} do not fit N = {n}, ny = {ny}")
    qy_b = validate_penalization("qy", qy_arr, n, ny)
    qu_b = validate_penalization("qu", qu_arr, n_u, nu)
    check_tail(tail)
    v = _solve(f, g, x, w_arr.reshape(-1), qy_b.reshape(-1), qu_b.reshape(-1), n, ny, nu, n_o, n_u, tail)
    return hold_inputs(v, n, nu, tail)


def check_tail(tail: object) -> str:
    """``tail`` if it is one of ``TAILS``, else ParameterError."""
    if tail not in TAILS:
        raise ParameterError(f"tail must be one of {TAILS}, got {tail!r}")
    return tail


def hold_inputs(v: np.ndarray, n: int, nu: int, tail: str = "hold") -> np.ndarray:
    """Expand the N_u free moves V (N_u*nu,) to the full sequence U (N*nu,): the last one held
    (``tail="hold"``) or zeros (``"zero"``)."""
    n_u = v.size // nu
    if n_u == n:
        return v
    rest = np.tile(v[-nu:], n - n_u) if tail == "hold" else np.zeros((n - n_u) * nu)
    return np.concatenate([v, rest])


def _solve(
    f: np.ndarray,
    g: np.ndarray,
    x: np.ndarray,
    w: np.ndarray,
    qy: np.ndarray,
    qu: np.ndarray,
    n: int,
    ny: int,
    nu: int,
    n_o: int,
    n_u: int,
    tail: str = "hold",
) -> np.ndarray:
    """Unchecked core of ``solve_criterion``: weights already flat (N*ny,), (N_u*nu,).

    Returns the N_u free moves V (N_u*nu,).
    """
    stacked, rhs = _stacked_system(f, g, x, w, qy, qu, n, ny, nu, n_o, n_u, tail)
    if qu.size and qu.min() > 0.0:  # Qu block makes the columns independent: plain QR suffices
        return _solve_full_rank(stacked, rhs)
    return solve_least_squares(stacked, rhs)  # possibly rank deficient: minimum-norm solution


# -------------------------------------------------------------------------- bounded criterion
def solve_criterion_bounded(
    f: np.ndarray,
    g: np.ndarray,
    x: np.ndarray,
    w: np.ndarray,
    qy: float | np.ndarray,
    qu: float | np.ndarray,
    n_o: int,
    n_u: int,
    lower: float | np.ndarray,
    upper: float | np.ndarray,
    *,
    max_iter: int | None = None,
    tail: str = "hold",
    backend: str = "auto",
) -> np.ndarray:
    """Minimise criterion (17)-(18) in square-root form (19) with bounds on the inputs.

    The same stacked system as ``solve_criterion``, ``[Qy G M; Qu] V ≈ [Qy (w - F x); 0]``
    (19), solved subject to ``lower <= u(k+j) <= upper`` for the N_u free moves (the held
    inputs beyond N_u equal the last one, so they are bounded too). Method: one QR of the
    stacked system reduces it to the small triangular problem ``min ||R V - Q^T b||``
    (``||A V - b||^2 = ||R V - Q^T b||^2 + const``), then the dual active-set method of
    Goldfarb and Idnani on R (``qp.bounded_least_squares``): it starts from the unbounded
    minimiser and adds the most violated bound, updating the factorisation of the active set
    instead of recomputing it.

    Parameters
    ----------
    f, g, x, w, qy, qu, n_o, n_u
        As in ``solve_criterion``.
    lower, upper : float or ndarray, shape (nu,) or (N_u, nu)
        Bounds on each input (``-inf``/``inf`` allowed), ``lower <= upper``.
    max_iter : int, optional
        Cap on the bounds added and dropped (default 10 * N_u * nu + 10).
    tail : {"hold", "zero"}
        Inputs beyond N_u, as in ``solve_criterion``.
    backend : {"auto", "reference", "compiled"}
        The QP: compiled (``sliding_star.controllers._qp``; ``"auto"``: where it is built) or
        the Python reference of ``controllers.qp``; the same minimiser to rounding.

    Returns
    -------
    U : ndarray, shape (N*nu,)
        The optimal bounded input sequence u(k) ... u(k+N-1), time-major (entries beyond N_u
        repeat u(k+N_u-1)); the controller applies ``U[:nu]``.

    Raises
    ------
    ParameterError
        Invalid horizons, penalizations, shapes or bounds (lower > upper, NaN).
    NumericalError
        Stacked matrix numerically rank deficient (qu = 0 with redundant inputs), or no optimum
        within max_iter.
    """
    f = np.asarray(f, dtype=float)
    g = np.asarray(g, dtype=float)
    x = np.asarray(x, dtype=float).reshape(-1)
    w_arr = np.asarray(w, dtype=float)
    qy_arr = np.asarray(qy, dtype=float)
    qu_arr = np.asarray(qu, dtype=float)
    n, ny, nu = _infer_dims(f, g, w_arr, qy_arr, qu_arr)
    n, n_o, n_u = validate_horizons(n, n_o, n_u)
    if f.shape != (n * ny, x.size) or w_arr.size != n * ny:
        raise ParameterError(f"solve_criterion_bounded: F {f.shape}, x {x.shape}, w {w_arr.shape} do not fit N = {n}, ny = {ny}")
    check_tail(tail)
    if qp.compiled_backend(backend):  # the stacked system (19) formed and solved in one call of the compiled QP
        return _bounded_on_kernel(f, g, x, w_arr, (qy_arr, qu_arr), (n, ny, nu, n_o, n_u), (lower, upper), max_iter,
                                  tail)
    qy_b = validate_penalization("qy", qy_arr, n, ny).reshape(-1)
    qu_b = validate_penalization("qu", qu_arr, n_u, nu).reshape(-1)
    lo = _bounds("lower", lower, n_u, nu)
    hi = _bounds("upper", upper, n_u, nu)
    if (lo > hi).any():
        raise ParameterError("solve_criterion_bounded: lower bound above upper bound")
    stacked, rhs = _stacked_system(f, g, x, w_arr.reshape(-1), qy_b, qu_b, n, ny, nu, n_o, n_u, tail)
    v = qp.bounded_least_squares(stacked, rhs, lo, hi, max_iter=max_iter, backend=backend)
    return hold_inputs(v, n, nu, tail)


def _bounded_on_kernel(f: np.ndarray, g: np.ndarray, x: np.ndarray, w: np.ndarray, weights: tuple, dims: tuple,
                       box: tuple, max_iter: int | None, tail: str) -> np.ndarray:
    """``solve_criterion_bounded`` on the compiled QP (``sliding_star.controllers._qp.criterion_bounded``,
    which broadcasts the weights and bounds checked here)."""
    n, ny, nu, n_o, n_u = dims
    qy = checked_penalization("qy", weights[0], n, ny).reshape(-1)
    qu = checked_penalization("qu", weights[1], n_u, nu).reshape(-1)
    lo, hi = (_checked_bounds(name, v, n_u, nu).reshape(-1) for name, v in (("lower", box[0]), ("upper", box[1])))
    try:
        v, iterations, status = qp_kernel.criterion_bounded(f, g, x, w.reshape(-1), qy, qu, n, ny, nu, n_o, n_u,
                                                            tail == "hold", lo, hi, -1 if max_iter is None else int(max_iter))
    except ValueError:  # the box's check: every other shape was checked above
        raise ParameterError("solve_criterion_bounded: lower bound above upper bound") from None
    if status != qp.QPStatus.OPTIMAL:
        raise NumericalError(qp.failure(qp.QPStatus(status), iterations))
    return hold_inputs(v, n, nu, tail)


def _bounds(name: str, value: float | np.ndarray, n_u: int, nu: int) -> np.ndarray:
    return np.full((n_u, nu), _checked_bounds(name, value, n_u, nu)).reshape(-1)


def _checked_bounds(name: str, value: float | np.ndarray, n_u: int, nu: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"bound {name} must be a number or an array of them, got {value!r}") from None
    if arr.ndim > 2 or (arr.ndim >= 1 and arr.shape[-1] != nu) or (arr.ndim == 2 and arr.shape[0] != n_u):
        raise ParameterError(f"bound {name} must be a scalar, shape ({nu},) or ({n_u}, {nu}), got shape {arr.shape}")
    if any(map(math.isnan, arr.ravel().tolist())):
        raise ParameterError(f"bound {name} must not be NaN")
    return arr


def _stacked_system(f, g, x, w, qy, qu, n, ny, nu, n_o, n_u, tail="hold") -> tuple[np.ndarray, np.ndarray]:
    """The stacked matrix and right-hand side of (19); weights flat (N*ny,), (N_u*nu,)."""
    r0 = n_o * ny  # outputs k+1 ... k+N_o are free, eq. (17)
    gs = g[r0:, : n_u * nu]
    if n_u < n and tail == "hold":  # inputs beyond N_u equal u(k+N_u-1): sum their columns into the last free move
        gs = gs.copy()
        gs[:, (n_u - 1) * nu :] = g[r0:, (n_u - 1) * nu :].reshape(-1, n - n_u + 1, nu).sum(axis=1)
    qyv = qy[r0:]
    m_rows = gs.shape[0]
    stacked = np.empty((m_rows + n_u * nu, n_u * nu))
    stacked[:m_rows] = qyv[:, None] * gs  # Qy G, eq. (19)
    stacked[m_rows:] = np.diag(qu)  # Qu, eq. (19)
    rhs = np.zeros(m_rows + n_u * nu)
    rhs[:m_rows] = qyv * (w[r0:] - f[r0:] @ x)  # Qy (w - f), eq. (19)
    return stacked, rhs
