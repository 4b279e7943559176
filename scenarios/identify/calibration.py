"""Kinematic calibration of the arm lengths from the redundant drive encoders.

A redundantly actuated robot measures more drive positions q (nu,) than its platform has
coordinates (k): the loops over-determine the platform, and encoder readings are consistent only
with the true geometry. For candidate arm length changes delta (``arm_length_delta``, nu), each
sample's residual is

    r_k(delta) = f(s_k(delta); delta),   s_k(delta) = argmin_s |f(s; delta)|, s's drive rows q_k

the loop-closure residuals f (1) of the least-squares configuration of the readings (the forward
kinematics): zero for readings of a robot with the candidate's geometry, up to the encoder
noise. The arm lengths enter
this nonlinearly; they are found by MuJoCo's box-bounded Levenberg-Marquardt least squares
(``mujoco.minimize.least_squares``, the optimiser behind ``mujoco.sysid``) from delta = 0, with
the covariance from its Jacobian at the optimum and the residual variance on the nu - k
redundant directions of each sample (the formula of ``mujoco.sysid.calculate_intervals``).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mujoco import minimize

from sliding_star.errors import SlidingStarError
from sliding_star.scenarios.identify import model as model_mod
from sliding_star.scenarios.schema import ScenarioError

#: Bound on each arm length change [m] (the ``[plant].arm_length_delta`` range).
BOUND = 0.02


@dataclass(frozen=True)
class Calibration:
    """The calibrated arm length changes.

    Attributes
    ----------
    delta : ndarray, shape (nu,)
        Arm length changes [m].
    std : ndarray, shape (nu,)
        Their standard deviations [m].
    condition_number : float
        Of the Jacobian of the residuals in delta at the optimum (columns normalised).
    rms_residual : float
        RMS of the residuals at the optimum [m or rad].
    samples : int
        Encoder readings used.
    iterations : int
    """

    delta: np.ndarray
    std: np.ndarray
    condition_number: float
    rms_residual: float
    samples: int
    iterations: int


class _Residuals:
    """r(delta) over a set of readings: the loop-closure residuals of each reading's least-squares
    configuration in the candidate geometry (zero where the readings agree); each reading's
    closure starts from its configuration of the last call (the same to the closure tolerance)."""

    def __init__(self, robot: str, values: dict[str, Any], readings: np.ndarray, mjcf_path: Path | None) -> None:
        self.robot, self.values, self.readings, self.mjcf_path = robot, values, readings, mjcf_path
        self.guesses: list[np.ndarray | None] = [None] * len(readings)

    def __call__(self, delta: np.ndarray) -> np.ndarray:
        dyn = model_mod.JointDynamics(self.robot, {**self.values, "arm_length_delta": tuple(delta)},
                                      mjcf_path=self.mjcf_path)
        out = []
        try:
            guess = None
            for i, q in enumerate(self.readings):
                s = dyn.joint_state(q, self.guesses[i] if self.guesses[i] is not None else guess)
                self.guesses[i] = guess = s
                out.append(dyn.loop_residual(s))
        except SlidingStarError:
            return np.full(len(self.readings) * dyn.closure_rows.size, 1.0)  # out of reach: a large residual
        return np.concatenate(out)


def calibrate(robot: str, values: dict[str, Any], readings: np.ndarray, n_outputs: int,
              mjcf_path: Path | None = None) -> Calibration:
    """Arm length changes of the robot from encoder readings (module docstring).

    Parameters
    ----------
    robot : str
    values : dict
        The other ``[plant]`` values of the candidate (they do not change the kinematics).
    readings : ndarray, shape (n, nu)
        Encoder readings [m or rad], samples far enough apart that their noise is independent.
    n_outputs : int
        k, the platform coordinates.

    Raises
    ------
    ScenarioError
        If the readings leave an arm length undetermined (the experiment's fault: named).
    """
    n, nu = readings.shape

    one = _Residuals(robot, values, readings, mjcf_path)

    def residual(x: np.ndarray) -> np.ndarray:  # vectorised over columns, as mujoco.minimize calls it
        x = np.asarray(x, dtype=float).reshape(nu, -1)
        return np.stack([one(x[:, j]) for j in range(x.shape[1])], axis=1)

    bounds = [np.full((nu, 1), -BOUND), np.full((nu, 1), BOUND)]
    x, trace = minimize.least_squares(np.zeros(nu), residual, bounds=bounds, eps=1e-7, xtol=1e-10, gtol=1e-14,
                                      max_iter=30, verbose=0, output=io.StringIO())
    x = np.asarray(x, dtype=float).ravel()
    r = residual(x)[:, 0]
    jac = np.asarray(minimize.jacobian_fd(residual, x.reshape(-1, 1), r.reshape(-1, 1), 1e-7, 0)[0], dtype=float)
    norms = np.linalg.norm(jac, axis=0)
    sv = np.linalg.svd(jac / np.where(norms > 0, norms, 1.0), compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 and np.all(norms > 0) else math.inf
    if not np.isfinite(cond) or cond > 1e6:
        weak = int(np.argmin(norms))
        raise ScenarioError(f"arm_length_delta of drive{weak + 1} cannot be identified by this experiment: the encoder "
                            f"readings do not determine it (Jacobian condition number {cond:.3g}); leave "
                            "arm_length_delta out of --parameters")
    dof = n * (nu - n_outputs) - nu  # each sample has nu - k redundant directions
    s2 = float(r @ r) / max(dof, 1)
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    return Calibration(delta=x, std=np.sqrt(np.diag(cov)), condition_number=cond,
                       rms_residual=float(np.sqrt(np.mean(r**2))), samples=n, iterations=len(trace))
