"""On-line difference linearization (7)-(9): no derivatives, only differences of f.

For a model ``y'' = f(y, y') + g(y) F`` whose nonlinear term vanishes at zero velocity for any y
(the property the paper's section 2.1 guarantees for (5)), the velocity term is written as

    f(y, y') = a1(y, y') y + a2(y, y') y'                                           (7)

with a1 = 0 (the position differences Δf_1i of (8) vanish) and the columns of a2 from
differences of f with the velocity components zeroed one by one, (8):

    a2[:, i] = (f(y, 0..0, y'_i, ..., y'_n) - f(y, 0..0, 0, y'_(i+1), ..., y'_n)) / y'_i.

The differences telescope, so ``a2 y' = f(y, y') - f(y, 0) = f(y, y')`` exactly and the state
matrix ``A_c = [[0, I], [a1, a2]]`` of (9) reproduces ``[y'; f(y, y')]`` at the current state.

Zeros: a velocity component with |y'_i| < eps is replaced by eps *in its own difference*
(``(f(.., eps, ..) - f(.., 0, ..)) / eps``), so the column is the slope of f over [0, eps]
instead of 0/0; the following differences keep the true zero, so exactness at the current state
is kept (to within |y'_i| * eps * |d2f/dy'2|, i.e. nothing, for |y'_i| < eps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["Linearization", "difference_linearization", "DEFAULT_EPSILON"]

#: Default replacement for zero velocity components [m/s].
DEFAULT_EPSILON = 1e-8


@dataclass(frozen=True)
class Linearization:
    """Result of the difference linearization at one state X = [y, y'].

    Attributes
    ----------
    f : ndarray, shape (n,)
        f(y, y') at the state [m/s^2].
    a1 : ndarray, shape (n, n)
        Position matrix of (7) (zero, see (8)) [1/s^2].
    a2 : ndarray, shape (n, n)
        Velocity matrix of (7)-(8) [1/s].
    a_c : ndarray, shape (2n, 2n)
        State matrix of (9): ``[[0, I], [a1, a2]]``.
    """

    f: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    a_c: np.ndarray


def difference_linearization(
    fun: Callable[[np.ndarray, np.ndarray], np.ndarray],
    y: np.ndarray,
    yd: np.ndarray,
    *,
    f_x: np.ndarray | None = None,
    eps: float = DEFAULT_EPSILON,
) -> Linearization:
    """Linearize ``f(y, y')`` at the current state by differences, eqs. (7)-(9).

    Parameters
    ----------
    fun : callable
        ``fun(y, yd) -> f`` (n,), with ``fun(y, 0) = 0`` for every y (section 2.1).
    y : array_like, shape (n,)
        Positions [m].
    yd : array_like, shape (n,)
        Velocities [m/s].
    f_x : ndarray, shape (n,), optional
        ``fun(y, yd)`` if the caller already has it (saves one evaluation).
    eps : float
        Replacement of zero velocity components [m/s], > 0.

    Returns
    -------
    Linearization
        With ``a_c @ [y, yd] == [yd, fun(y, yd)]`` to rounding.
    """
    y = np.asarray(y, dtype=float)
    yd = np.asarray(yd, dtype=float)
    n = y.size
    f_x = np.asarray(fun(y, yd), dtype=float) if f_x is None else np.asarray(f_x, dtype=float)
    a2 = np.empty((n, n))
    v = yd.copy()
    f_hi = f_x  # f(y, 0..0, y'_i, ..., y'_n)
    for i in range(n):
        if abs(v[i]) < eps:  # zero replaced by epsilon in its own difference, section 2.2
            vi = eps
            probe = v.copy()
            probe[i] = vi
            hi = np.asarray(fun(y, probe), dtype=float)
            v[i] = 0.0
            lo = np.asarray(fun(y, v), dtype=float) if np.any(v) else np.zeros(n)  # f(y, 0) = 0
            a2[:, i] = (hi - lo) / vi  # eq. (8)
            f_hi = lo
            continue
        vi = v[i]
        v[i] = 0.0
        lo = np.asarray(fun(y, v), dtype=float) if np.any(v) else np.zeros(n)  # f(y, 0) = 0
        a2[:, i] = (f_hi - lo) / vi  # Δf_2i / y'_i, eq. (8)
        f_hi = lo
    a1 = np.zeros((n, n))  # Δf_1i = 0, eq. (8)
    a_c = np.zeros((2 * n, 2 * n))
    a_c[:n, n:] = np.eye(n)  # eq. (9)
    a_c[n:, :n] = a1
    a_c[n:, n:] = a2
    return Linearization(f=f_x, a1=a1, a2=a2, a_c=a_c)
