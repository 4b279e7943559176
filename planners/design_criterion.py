"""The criterion of the dynamic designs, built from its penalised rows only.

The designs minimise the square-root criterion (17)-(19) over all N inputs (N_u = N):

    J = sum_{i in rows} ||qy_i * (ŷ(k+i+1) - w_i)||^2 + sum_{l=0}^{N-1} ||qu * u(k+l)||^2,
    ŷ(k+i+1) = C A^(i+1) X(k) + sum_{l<=i} C A^(i-l) B u(k+l)                   (11)-(12)

With the initial insensitivity N_o of the curve-based design (25), N_o = N - k, only the last k
block rows are penalised: the other rows of G and (w - f) are zero in the stacked system (19).
Here only the penalised rows are built, from the Markov parameters C A^m B computed by doubling
(log2 N products of small matrices, no matrix powers one by one and no full G). With
``E = Qy G_rows Qu^-1`` and ``b = Qy (w - f)_rows``, V = Qu U solves the damped least squares
``min ||E V - b||^2 + ||V||^2``:

* few rows (curve-based: k ny = 4 rows against N nu columns): from the singular value
  decomposition ``E = S diag(s) W^T`` of the small wide matrix, ``V = W diag(s / (s^2 + 1)) S^T b``
  (the push-through identity ``(E^T E + I)^-1 E^T = E^T (E E^T + I)^-1`` in its well-conditioned
  form; no N nu x N nu factorisation);
* as many rows as columns or more (range-space, every row penalised): one Householder QR of the
  stacked ``[E b; I 0]`` (19).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from sliding_star.errors import NumericalError

_geqrf = sla.lapack.get_lapack_funcs("geqrf", dtype=np.float64)


def output_markov(a: np.ndarray, b: np.ndarray, c: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Markov parameters and free-response rows of the prediction equations (11)-(12).

    ``C A^m`` for m = 0 ... N by doubling: the rows known so far, times ``A^(2^i)``, give the
    next as many (A squared each time), so the cost is log2(N + 1) batched products.

    Parameters
    ----------
    a : ndarray, shape (nx, nx)
    b : ndarray, shape (nx, nu)
    c : ndarray, shape (ny, nx)
    n : int
        Prediction horizon N >= 1.

    Returns
    -------
    h : ndarray, shape (N, ny, nu)
        ``h[m] = C A^m B``, m = 0 ... N-1 (block (i, l) of G is ``h[i - l]``, eq. (12)).
    p : ndarray, shape (N, ny, nx)
        ``p[i] = C A^(i+1)``: the free response of output k+i+1 is ``p[i] @ X(k)``, eq. (12).
    """
    powers = c[None, :, :]  # C A^m, m = 0 ... len - 1
    square = a
    while powers.shape[0] < n + 1:
        powers = np.concatenate([powers, powers @ square])
        square = square @ square
    powers = powers[: n + 1]
    return powers[:n] @ b, powers[1:]


def penalised_rows(h: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The block rows ``rows`` of G (12): (len(rows) ny, N nu), block (i, l) = C A^(i-l) B for l <= i.

    Parameters
    ----------
    h : ndarray, shape (N, ny, nu)
        Markov parameters of ``output_markov``.
    rows : ndarray of int, shape (R,)
        0-based steps i of the penalised outputs ŷ(k+i+1).
    """
    n, ny, nu = h.shape
    lag = rows[:, None] - np.arange(n)[None, :]  # i - l
    blocks = h[np.clip(lag, 0, n - 1)]  # (R, N, ny, nu)
    blocks[lag < 0] = 0.0  # above the block diagonal
    return blocks.transpose(0, 2, 1, 3).reshape(rows.size * ny, n * nu)


def solve_penalised(h: np.ndarray, p: np.ndarray, x: np.ndarray, rows: np.ndarray, w: np.ndarray,
                    qy: float | np.ndarray, qu: float | np.ndarray) -> np.ndarray:
    """The inputs U minimising the criterion on its penalised rows (module docstring).

    Parameters
    ----------
    h, p : ndarray
        Markov parameters (N, ny, nu) and free-response rows (N, ny, nx) of ``output_markov``.
    x : ndarray, shape (nx,)
        Current state X(k).
    rows : ndarray of int, shape (R,)
        0-based steps of the penalised outputs (N_o ... N-1 for an initial insensitivity N_o).
    w : ndarray, shape (R, ny)
        Desired outputs of those steps.
    qy : float or ndarray, shape (ny,) or (R, ny)
        Square-root output penalization (> 0) of those steps.
    qu : float or ndarray, shape (nu,)
        Square-root input penalization, > 0.

    Returns
    -------
    U : ndarray, shape (N*nu,)
        u(k) ... u(k+N-1), flat and time-major (as ``controllers.gpc.solve_criterion``).

    Raises
    ------
    NumericalError
        A non-finite solution.
    """
    n, ny, nu = h.shape
    qy_rows = np.broadcast_to(np.asarray(qy, dtype=float), (rows.size, ny)).reshape(-1)
    qu_cols = np.tile(np.broadcast_to(np.asarray(qu, dtype=float), (nu,)), n)
    free = p[rows] @ x  # f = F X(k) on the penalised rows, eq. (12)
    e = penalised_rows(h, rows) * qy_rows[:, None] / qu_cols[None, :]  # Qy G Qu^-1
    rhs = qy_rows * (np.asarray(w, dtype=float).reshape(-1) - free.reshape(-1))  # Qy (w - f), eq. (19)
    m, cols = e.shape
    if m < cols:  # wide: push-through by the singular values of E
        s_left, s, wt = np.linalg.svd(e, full_matrices=False)
        v = wt.T @ (s / (s * s + 1.0) * (s_left.T @ rhs))
    else:  # tall or square: one QR of [E b; I 0], eq. (19)
        aug = np.zeros((m + cols, cols + 1), order="F")
        aug[:m, :cols] = e
        aug[:m, cols] = rhs
        aug[m:, :cols] = np.eye(cols)
        qr, _, _, info = _geqrf(aug, overwrite_a=True)
        if info != 0:
            raise NumericalError(f"design criterion: QR failed (LAPACK info {info})")
        v = sla.solve_triangular(qr[:cols, :cols], qr[:cols, cols], check_finite=False)
    u = v / qu_cols
    if not np.all(np.isfinite(u)):
        raise NumericalError("design criterion: the optimal inputs are not finite")
    return u
