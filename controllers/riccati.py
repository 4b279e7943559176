"""Criterion (17)-(19) solved stage by stage: a square-root (QR-based) Riccati recursion.

The GPC criterion in square-root form (17)-(19) on the model (10),

    J = sum_{j=N_o+1}^{N} ||qy_j * (C x_j - w_j)||^2 + sum_{j=1}^{N_u} ||qu_j * u_{j-1}||^2,
    x_{j+1} = A x_j + B u_j,   x_0 = X(k),

is the least-squares problem that ``controllers.gpc.solve_criterion`` stacks into (19) and
factorises with one QR of (N ny + N_u nu) x N_u nu, O((N nu)^3). Here the same problem is
solved backwards in time, one small orthogonal-triangular decomposition per stage, O(N (nx+nu)^3):
the cost-to-go from stage j on is kept as ``||R_j x_j - r_j||^2 + const`` (R_j upper
triangular, the square root of the Riccati matrix), and one stage is the QR

    [ R_{j+1} B   R_{j+1} A   r_{j+1} ]            [ R_uu  R_ux  r_u ]
    [ diag(qu_j)      0          0    ]  = Q_j  *  [  0    R_j   r_j ]
    [     0       qy_j * C   qy_j * w_j ]          [  0     0     *  ]

(the output rows only where step j is penalised, j > N_o). Its first rows give the optimal move
as a function of the state, ``u_j = R_uu^{-1} (r_u - R_ux x_j)``; a forward pass through the
model (10) from x_0 = X(k) recovers u_0 and, if wanted, the whole sequence.

Moves beyond the control horizon (j >= N_u) are either held, ``u_j = u_{N_u-1}`` (``tail =
"hold"``, the convention of ``solve_criterion``), or zero (``tail = "zero"``). Held moves are
handled by augmenting the state with the held input v from stage N_u - 1 on: for j >= N_u the
cost-to-go is a function of [x_j; v], propagated by ``[x; v] -> [A x + B v; v]``, and stage
N_u - 1 minimises over v.

The u columns of every stage matrix contain the rows diag(qu_j), so R_uu^T R_uu >= diag(qu_j)^2:
with qu > 0 the pivots |R_uu[i, i]| are >= min qu_j and the recursion never divides by a small
number; it requires qu > 0. With qu = 0 and redundant inputs the problem is rank deficient; its
minimum-norm solution comes from the stacked QR of (19) (``solve_criterion``).

``controllers/c/_riccati.h`` is the same algorithm in C (wrapped as ``sliding_star.controllers._riccati``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from sliding_star.controllers.api import check_backend
from sliding_star.controllers.compiled import riccati_kernel
from sliding_star.controllers.gpc import TAILS, validate_horizons, validate_penalization
from sliding_star.errors import NumericalError, ParameterError

__all__ = ["TAILS", "solve_criterion_riccati"]



def solve_criterion_riccati(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, x: np.ndarray, w: np.ndarray,
    qy: float | np.ndarray,
    qu: float | np.ndarray,
    n_o: int,
    n_u: int,
    tail: str = "hold",
    first_only: bool = False,
    backend: str = "auto",
) -> np.ndarray:
    """Minimise criterion (17)-(18) by a square-root Riccati recursion (one small QR per stage).

    Same minimiser as ``solve_criterion(*prediction_matrices(a, b, c, N), x, w, qy, qu, n_o,
    n_u)`` (the stacked system (19)) for ``tail="hold"``, in O(N (nx+nu)^3) operations.

    Parameters
    ----------
    a : array_like, shape (nx, nx)
        State matrix A of (10) (stable or not).
    b : array_like, shape (nx, nu)
        Input matrix B of (10).
    c : array_like, shape (ny, nx)
        Output matrix C of (10).
    x : array_like, shape (nx,)
        Current state X(k).
    w : array_like, shape (N, ny) or (N*ny,)
        Desired outputs w(k+1) ... w(k+N); its size fixes the horizon N.
    qy : float or array_like, shape (ny,) or (N, ny)
        Output penalization Q̄_y of (17) (square-root weight, >= 0); per step if 2-D.
    qu : float or array_like, shape (nu,) or (N_u, nu)
        Input penalization Q̄_u of (17) (square-root weight, > 0 here); per step if 2-D.
    n_o : int
        Initial insensitivity N_o in [0, N-1].
    n_u : int
        Control horizon N_u in [1, N].
    tail : {"hold", "zero"}
        Moves beyond N_u: held at u(k+N_u-1) (as ``solve_criterion``) or zero.
    first_only : bool
        Return only the first move u(k) (nu,) (skips the forward pass).
    backend : {"auto", "reference", "compiled"}
        The recursion in C (``_riccati.h``; ``"auto"``: where built) or this module's numpy, its
        reference: the same moves to rounding, the same errors.

    Returns
    -------
    U : ndarray, shape (N*nu,), or (nu,) if ``first_only``
        The optimal inputs u(k) ... u(k+N-1), flat and time-major; the controller applies
        ``U[:nu]``.

    Raises
    ------
    ParameterError
        Invalid shapes, horizons, penalizations (qu must be > 0), tail, or non-finite data.
    NumericalError
        The recursion produced a non-finite value (an overflowing model).
    """
    if _compiled(backend):  # the C checks its arguments as below
        return riccati_kernel.solve(a, b, c, x, w, qy, qu, n_o, n_u, tail, first_only)
    a, b, c, x, w = _model_arrays(a, b, c, x, w)
    nx, nu, ny = a.shape[0], b.shape[1], c.shape[0]
    n, n_o, n_u = validate_horizons(w.size // ny, n_o, n_u)
    w = w.reshape(n, ny)
    qy_b = validate_penalization("qy", qy, n, ny)
    qu_b = validate_penalization("qu", qu, n_u, nu)
    if not np.all(qu_b > 0.0):
        raise ParameterError(
            "penalization qu must be > 0 for the Riccati recursion (allowed range (0, inf)); "
            "use gpc.solve_criterion (stacked QR, minimum norm) for qu = 0"
        )
    if tail not in TAILS:
        raise ParameterError(f"tail must be one of {TAILS}, got {tail!r}")
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below
        stages = _backward(a, b, c, w, qy_b, qu_b, n_o, n_u, tail)
        u = _forward(a, b, x, stages, n, n_u, tail, first_only)
    if not np.all(np.isfinite(u)):
        raise NumericalError("solve_criterion_riccati: the recursion overflowed (non-finite moves)")
    return u


def _compiled(backend: str) -> bool:
    """Whether the recursion runs in C (``backend`` "auto" where built, "compiled"), else numpy."""
    check_backend(backend)
    if backend == "compiled" and riccati_kernel is None:
        raise ParameterError("backend 'compiled': sliding_star.controllers._riccati is not built (pip install -e . "
                             "with a C compiler)")
    return backend != "reference" and riccati_kernel is not None


def _model_arrays(a, b, c, x, w) -> tuple[np.ndarray, ...]:
    """A, B, C, x, w as float arrays with checked shapes (1-D b is one input, 1-D c one output)."""
    arrays = []
    for name, v in (("A", a), ("B", b), ("C", c), ("x", x), ("w", w)):
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"solve_criterion_riccati: {name} must be an array of numbers, got {v!r}") from None
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"solve_criterion_riccati: {name} must be finite")
        arrays.append(arr)
    a, b, c, x, w = arrays
    b = b[:, None] if b.ndim == 1 else b
    c = c[None, :] if c.ndim == 1 else c
    x = x.reshape(-1)
    nx = a.shape[0] if a.ndim == 2 else -1
    if (a.shape != (nx, nx) or b.ndim != 2 or b.shape[0] != nx or b.shape[1] < 1 or c.ndim != 2
            or c.shape[1] != nx or c.shape[0] < 1 or x.size != nx or nx < 1):
        raise ParameterError(
            f"solve_criterion_riccati: need A (nx, nx), B (nx, nu), C (ny, nx), x (nx,); "
            f"got {a.shape}, {b.shape}, {c.shape}, {x.shape}"
        )
    ny = c.shape[0]
    if w.size == 0 or w.size % ny or (w.ndim == 2 and w.shape[1] != ny) or w.ndim > 2:
        raise ParameterError(f"solve_criterion_riccati: w must have shape (N, {ny}) or (N*{ny},), got {w.shape}")
    return a, b, c, x, w.reshape(-1)


def _triangular(stacked: np.ndarray, rows: int) -> np.ndarray:
    """The upper-triangular factor of an orthogonal-triangular decomposition, ``rows`` rows
    (zero rows added if the matrix has fewer)."""
    r = np.linalg.qr(stacked, mode="r")
    out = np.zeros((rows, stacked.shape[1]))
    k = min(rows, r.shape[0])
    out[:k] = r[:k]
    return out


def _output_rows(c: np.ndarray, w: np.ndarray, qy: np.ndarray, j: int, n_o: int, width: int) -> np.ndarray:
    """[qy_j C, 0, qy_j w_j] (ny, width) for step j (1-based) if it is penalised (j > N_o),
    else no rows; the state occupies the first nx columns, the target the last, eq. (17)."""
    ny, nx = c.shape
    if j <= n_o:
        return np.zeros((0, width))
    rows = np.zeros((ny, width))
    rows[:, :nx] = qy[j - 1][:, None] * c
    rows[:, -1] = qy[j - 1] * w[j - 1]
    return rows


def _backward(a, b, c, w, qy, qu, n_o, n_u, tail) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Backward pass: the factors (R_uu, R_ux, r_u) of stages 0 ... N_u-1.

    The cost-to-go from stage j is ``||T[:, :-1] z - T[:, -1]||^2`` with T upper triangular,
    z = x_j, or [x_j; v] in the held tail (j >= N_u, v the held input).
    """
    nx, nu = b.shape
    n = w.shape[0]
    held = tail == "hold" and n_u < n
    nz = nx + nu if held else nx
    # Stage N: the last output only (N > N_o always), eq. (17).
    t = _triangular(_output_rows(c, w, qy, n, n_o, nz + 1), nz)
    for j in range(n - 1, n_u - 1, -1):  # tail stages: u_j = v (held) or 0, no choice
        top = t[:, :nx] @ a  # cost-to-go at x_{j+1} = A x_j + B v seen from x_j
        if held:
            top = np.hstack([top, t[:, :nx] @ b + t[:, nx:nz]])
        prop = np.hstack([top, t[:, -1:]])
        t = _triangular(np.vstack([prop, _output_rows(c, w, qy, j, n_o, nz + 1)]), nz)
    stages = []
    for j in range(n_u - 1, -1, -1):  # free moves u_j, j = N_u-1 ... 0, each one QR
        r_x = t[:, :nx]
        bu = r_x @ b + (t[:, nx : nx + nu] if j == n_u - 1 and held else 0.0)  # v = u_{N_u-1}
        out = _output_rows(c, w, qy, j, n_o, nx + 1)  # no rows at j = 0 (x_0 is given)
        stacked = np.vstack([
            np.hstack([bu, r_x @ a, t[:, -1:]]),  # [R B, R A, r]
            np.hstack([np.diag(qu[j]), np.zeros((nu, nx + 1))]),  # [diag(qu_j), 0, 0], eq. (17)
            np.hstack([np.zeros((out.shape[0], nu)), out]),  # [0, qy_j C, qy_j w_j], eq. (17)
        ])
        r = _triangular(stacked, nu + nx)
        stages.append((r[:nu, :nu], r[:nu, nu : nu + nx], r[:nu, -1]))
        t = r[nu:, nu:]  # cost-to-go from stage j on, on x_j
    stages.reverse()
    return stages


def _forward(a, b, x, stages, n: int, n_u: int, tail: str, first_only: bool) -> np.ndarray:
    """Forward pass through (10): u_j = R_uu^{-1} (r_u - R_ux x_j), then the tail."""
    nu = b.shape[1]
    moves = []
    for r_uu, r_ux, r_u in stages:
        u = sla.solve_triangular(r_uu, r_u - r_ux @ x, check_finite=False)  # |pivots| >= min qu
        if first_only:
            return u
        moves.append(u)
        x = a @ x + b @ u  # eq. (10)
    held = moves[-1] if tail == "hold" else np.zeros(nu)
    moves.extend([held] * (n - n_u))
    return np.concatenate(moves)
