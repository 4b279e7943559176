"""The robot's prediction (10)-(12), (14) in closed form: the coefficients of its series.

The linearized model (9) of the robot, ``X' = [[0, I], [0, A2]] X + [[0], [Bg]] u`` with the
2x2 velocity matrix A2 of (7)-(8) and two outputs y (C = [I 0]), sampled with a zero-order hold
(10) has, with ``α = A2 Ts`` and the commuting series ``φ1 = Σ α^m/(m+1)!``,
``φ2 = Σ α^m/(m+2)!``, ``S_j = Σ_{i<j} exp(i α)``,

    A = [[I, Ts φ1], [0, exp(α)]],  B = [[Ts² φ2 Bg], [Ts φ1 Bg]]                (10)
    C A^j = [I, Ts φ1 S_j],   H_j = C A^(j-1) B = Ts² (φ2 + φ1 S_(j-1) φ1) Bg    (11)-(12)

and for the incremental model (14) (state [y, ΔX/Ts], input increments), with
``T_j = S_1 + ... + S_j``: ``C̃ Ã^j = [I, j Ts I, Ts² φ1 T_j]`` and
``H̃_j = Ts² (j φ2 + φ1 T_(j-1) φ1) Bg``. Every block is a power series in the 2x2 matrix α
whose coefficients depend only on N: ``SecondOrderPredictor`` computes them once. The compiled
GPC step (``sliding_star.controllers._kernels.GPC``) evaluates the series: it reduces the powers of α by
Cayley-Hamilton to ``α^m = p_m α + q_m I`` and gets all N blocks from one small product with
these coefficients, while ``N |α|_1 <= SERIES_RADIUS`` (the series exact to rounding; beyond
it the step declines and the reference route, ``zoh_discretize`` + ``prediction_matrices``,
runs). The reference route is what these closed forms are tested against. The series in α
are written for Sliding Star's k = 2 (Cayley-Hamilton on 2x2 matrices): they serve its compiled
kernel only; other robots' GPC uses the general closed form (10) of ``controllers.generic_step``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SERIES_ORDER", "SERIES_RADIUS", "SecondOrderPredictor"]

#: Largest series order and the largest N |α|_1 the closed form accepts: 2^25 / 25! < 1e-17,
#: so the truncated series are exact to rounding (the compiled kernel has the same constants).
SERIES_ORDER = 24
SERIES_RADIUS = 2.0


class SecondOrderPredictor:
    """Coefficients of the closed-form prediction of the linearized robot model, for horizon N.

    Parameters
    ----------
    n : int
        Prediction horizon N.
    incremental : bool
        The incremental model (14) instead of (10).

    Attributes
    ----------
    coefficients : ndarray, shape (3 N, SERIES_ORDER + 3), C-contiguous
        Rows 0 .. N-1: the free response of step j = 1 .. N (columns 0, 1 weigh the j Ts d1
        term of (14) and y; column 2 + m the m-th power of α acting on the scaled state);
        rows N .. 2N-1: the Markov parameters H_j; rows 2N .. 3N-1: their running sums (the
        inputs held beyond N_u), column 2 + m weighing α^m Ts² Bg (column 2: the constant).
    """

    def __init__(self, n: int, incremental: bool) -> None:
        self.n = n
        self.incremental = incremental
        k = SERIES_ORDER
        fact = np.cumprod(np.concatenate([[1.0], np.arange(1.0, k + 3)]))
        phi1 = 1.0 / fact[1 : k + 2]
        phi2 = 1.0 / fact[2 : k + 3]
        i = np.arange(n + 1, dtype=float)
        powers = i[:, None] ** np.arange(k + 1)[None, :]
        powers[0, 0] = 1.0
        exp_i = powers / fact[: k + 1]  # exp(i α) coefficients, i = 0..N
        s = np.vstack([np.zeros(k + 1), np.cumsum(exp_i, axis=0)[:n]])  # S_j, j = 0..N

        def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return np.array([np.convolve(a, row)[: k + 1] for row in np.atleast_2d(b)])

        if incremental:
            t = np.cumsum(s, axis=0)  # T_j = S_1 + ... + S_j (S_0 = 0), j = 0..N
            free = mul(phi1, t[1:])  # φ1 T_j, j = 1..N
            inner = mul(phi1, mul(phi1, t[:n]))  # φ1 T_(j-1) φ1
            markov = np.arange(1, n + 1)[:, None] * phi2[None, :] + inner
        else:
            free = mul(phi1, s[1:])  # φ1 S_j
            markov = phi2[None, :] + mul(phi1, mul(phi1, s[:n]))  # φ2 + φ1 S_(j-1) φ1
        series = np.vstack([free, markov, np.cumsum(markov, axis=0)])
        extra = np.zeros((3 * n, 2))
        extra[:n, 0] = np.arange(1, n + 1) if incremental else 0.0
        extra[:n, 1] = 1.0
        self.coefficients = np.ascontiguousarray(np.hstack([extra, series]))
