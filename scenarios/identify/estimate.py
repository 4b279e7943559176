"""Least squares on the regressor: the parameters that enter the dynamics linearly, with their
standard deviations, and the check that the experiment identifies each of them.

From the recorded encoder readings q(k) and drive forces u(k) (``experiment.Experiment``):

1. the readings and the forces are low-pass filtered forwards and backwards (a zero-phase
   Butterworth filter, the same on both, ``FilterConfig``); each force sample, held over
   [t_k, t_k + Ts), is first centred on t_k as (u(k-1) + u(k)) / 2;
2. the joint coordinates s(k) of the filtered readings (the candidate's forward kinematics and
   loop closure), their velocities and accelerations by central differences;
3. the equations (3)-(5) of ``model.JointDynamics`` at every ``decimation``-th sample (the
   filter leaves little between them: their errors are close to independent, as in the
   base-parameter method), leaving out the samples where a drive moves slower than
   ``min_speed`` when Coulomb friction is identified (its sign is undefined there). MuJoCo's
   frictionloss is a soft constraint that opposes q' + q''/b (``model.JointDynamics.slip``, b =
   105/s at the default ``solreffriction``), not q' alone: the Coulomb columns and the speed
   test use that. The Coulomb force steps at every reversal, and the filter smooths the step in
   the measured forces: the Coulomb columns' sign is filtered by the same filter (parallel
   filtering: the equations are linear in the parameters, so filtering both sides keeps them);
4. weighted least squares within the ``[plant]`` keys' ranges (``scipy.optimize.lsq_linear``),
   each platform coordinate's rows weighted by the inverse of its residual's standard deviation
   (a first unweighted pass gives it), the covariance sigma^2 (W^T W)^-1 from the residuals.

Before the estimate, the regressor is checked: with its columns normalised, a QR decomposition
with column pivoting finds the columns that are (numerically) combinations of the others. Each
such parameter is reported by name with the combination of parameters that is identifiable
(the base parameters of Gautier and Khalil), never fixed silently to its nominal value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal

from sliding_star.scenarios.identify.model import NOMINAL, Unknown
from sliding_star.scenarios.schema import ScenarioError

#: Largest condition number of the column-normalised regressor accepted.
MAX_CONDITION = 1e3


class IdentificationError(ScenarioError):
    """The experiment cannot identify a parameter (named, with what it does identify)."""


@dataclass(frozen=True)
class FilterConfig:
    """Signal processing of the estimate.

    Parameters
    ----------
    cutoff : float
        Cut-off frequency of the zero-phase Butterworth low-pass filter [Hz].
    order : int
        Order of the filter (applied forwards and backwards: twice that).
    decimation : int
        Every how many samples an equation is taken.
    min_speed : float
        Smallest drive speed of a sample used while Coulomb friction is identified [m/s or rad/s].
    edge : float
        Time left out at each end (the filter's transients) [s].
    validation : float
        Fraction of the experiment, at its end, held out for validation.
    """

    cutoff: float = 20.0
    order: int = 4
    decimation: int = 5
    min_speed: float = 0.01
    edge: float = 0.2
    validation: float = 0.25


def lowpass(x: np.ndarray, ts: float, cfg: FilterConfig) -> np.ndarray:
    """The zero-phase low-pass filtered signals x (n, m) along time."""
    sos = scipy.signal.butter(cfg.order, cfg.cutoff, fs=1.0 / ts, output="sos")
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def centred_forces(u: np.ndarray) -> np.ndarray:
    """Forces held over [t_k, t_k + Ts) centred on t_k: (u(k-1) + u(k)) / 2 (u(0) at k = 0)."""
    out = u.copy()
    out[1:] = 0.5 * (u[1:] + u[:-1])
    return out


@dataclass
class Equations:
    """The stacked equations b = W theta (3)-(5) of a set of samples.

    Attributes
    ----------
    b : ndarray, shape (n, k)
        R^T (T u - tau(theta0)) per sample [N, N m].
    w : ndarray, shape (n, k, p)
        Regressor per sample.
    force : ndarray, shape (n, k)
        R^T T u, the drives' platform force per sample.
    drive_force : ndarray, shape (n, nu)
        The (centred, filtered) drive forces u.
    distribution : ndarray, shape (n, nu, k)
        pinv(R^T T): the minimum-norm drive forces of a platform force, eq. (6).
    t : ndarray, shape (n,)
        Times [s].
    """

    b: np.ndarray
    w: np.ndarray
    force: np.ndarray
    drive_force: np.ndarray
    distribution: np.ndarray
    t: np.ndarray

    def select(self, mask: np.ndarray) -> "Equations":
        """The equations of the samples where ``mask`` is true."""
        return Equations(self.b[mask], self.w[mask], self.force[mask], self.drive_force[mask],
                         self.distribution[mask], self.t[mask])


@dataclass(frozen=True)
class Estimate:
    """The least-squares estimate.

    Attributes
    ----------
    theta : ndarray, shape (p,)
        Changes of the parameters from their nominal values (columns' order).
    std : ndarray, shape (p,)
        Standard deviations.
    condition_number : float
        Of the weighted, column-normalised regressor.
    sigma : ndarray, shape (k,)
        Residual standard deviation per platform coordinate [N, N m].
    rows : int
        Equations used.
    at_bound : tuple of int
        Columns whose estimate lies on a bound of its ``[plant]`` range.
    """

    theta: np.ndarray
    std: np.ndarray
    condition_number: float
    sigma: np.ndarray
    rows: int
    at_bound: tuple[int, ...]


def identifiability(w: np.ndarray, columns: list[Unknown], max_condition: float = MAX_CONDITION) -> float:
    """The condition number of the column-normalised regressor w (rows, p), after checking that every
    column is identifiable.

    Raises
    ------
    IdentificationError
        Naming the first parameter that is a combination of the others, and the combination of
        parameters that the experiment identifies instead (the base parameter).
    """
    norms = np.linalg.norm(w, axis=0)
    for j, n in enumerate(norms):
        if not n > 0:
            raise IdentificationError(f"{columns[j].label} cannot be identified by this experiment: it does not enter "
                                      "the equations (nothing excites it); leave it out of --parameters")
    ws = w / norms
    sv = np.linalg.svd(ws, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if cond <= max_condition:
        return cond
    _, r, piv = scipy.linalg.qr(ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = min(max(1, int(np.sum(diag > diag[0] / max_condition))), len(columns) - 1)
    base, j = piv[:rank], piv[rank]
    beta = scipy.linalg.solve_triangular(r[:rank, :rank], r[:rank, rank])  # ws_j ~ ws_base beta
    gamma = beta * norms[j] / norms[base]  # w_j ~ sum_b gamma_b w_b: the data fix theta_b + gamma_b theta_j
    tied = [(int(b), float(g)) for b, g in zip(base, gamma) if abs(g) * norms[b] > 1e-3 * norms[j]]
    tied.sort(key=lambda bg: -abs(bg[1]) * norms[bg[0]])
    combination = " and ".join(f"{_change(columns[b])} + {g:.4g} x {_change(columns[j])}" for b, g in tied[:2])
    partner = columns[tied[0][0]] if tied else columns[j]
    raise IdentificationError(
        f"{columns[j].label} cannot be identified by this experiment apart from {partner.label} (regressor "
        f"condition number {cond:.3g} > {max_condition:g}, rank {rank} of {len(columns)}): only "
        f"{combination or _change(columns[j])} is identifiable; leave {columns[j].key} or {partner.key} out of "
        "--parameters")


def _change(unknown: Unknown) -> str:
    """The change of an unknown from its nominal value, as the combinations name it."""
    nominal = NOMINAL[unknown.key]
    return unknown.label if nominal == 0 else f"({unknown.label} - {nominal:g})"


def solve(eq: Equations, columns: list[Unknown], bounds: tuple[np.ndarray, np.ndarray]) -> Estimate:
    """The weighted, bounded least-squares estimate (module docstring, step 4).

    Parameters
    ----------
    eq : Equations
        The fitting equations.
    columns : list of Unknown
        What each regressor column is (for messages).
    bounds : (ndarray, ndarray)
        Lower and upper bounds of theta (p,) (the ``[plant]`` ranges less the nominal values).
    """
    n, k, p = eq.w.shape
    sigma = np.ones(k)
    for _ in range(2):  # unweighted, then weighted by each coordinate's residual spread
        a = (eq.w / sigma[None, :, None]).reshape(n * k, p)
        y = (eq.b / sigma[None, :]).reshape(n * k)
        norms = np.linalg.norm(a, axis=0)
        norms = np.where(norms > 0, norms, 1.0)
        cond = identifiability(a, columns)
        fit = scipy.optimize.lsq_linear(a / norms, y, bounds=(bounds[0] * norms, bounds[1] * norms), method="bvls",
                                        tol=1e-12)
        theta = fit.x / norms
        residual = eq.b - np.einsum("nkp,p->nk", eq.w, theta)
        sigma = np.sqrt(np.mean(residual**2, axis=0) * n / max(n - p / k, 1.0))
        sigma = np.where(sigma > 0, sigma, 1.0)
    a = (eq.w / sigma[None, :, None]).reshape(n * k, p)
    cov = np.linalg.pinv(a.T @ a)  # the weighted residuals have unit variance
    at_bound = tuple(int(j) for j in np.flatnonzero((np.abs(theta - bounds[0]) < 1e-12) |
                                                     (np.abs(theta - bounds[1]) < 1e-12)))
    return Estimate(theta=theta, std=np.sqrt(np.diag(cov)), condition_number=cond, sigma=sigma, rows=n * k,
                    at_bound=at_bound)


def predicted_drive_forces(eq: Equations, theta: np.ndarray) -> np.ndarray:
    """The drive forces (n, nu) the model with theta predicts: the measured ones moved by the
    minimum-norm change (6) that makes them produce the predicted platform force (their
    internal part, which moves nothing, is what the controller chose and stays)."""
    predicted = eq.force - eq.b + np.einsum("nkp,p->nk", eq.w, theta)
    return eq.drive_force + np.einsum("nuk,nk->nu", eq.distribution, predicted - eq.force)
