"""Task-space PID with minimum-norm distribution (6), reporting diagnostics.

F = M_y (w'' + kp (w - y) + ki int(w - y) dt + kd (w' - y')), u = distribute(y, F); the
distribution includes gravity compensation, so the controller is not composed with ``+gravity``.
The window at step k starts at w(k+1); the PID compares y(k) with w(k), the first row of the
previous step's window (at k = 0 the current window's: runs start at rest on the reference).
"""

from __future__ import annotations

import numpy as np

from sliding_star.controllers.api import BackwardDifference, ModelTerms, ReferenceWindow, check_ts
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement


class TaskPID:
    """The controller (protocol of ``controllers.api``); see ``make_task_pid``."""

    horizon = 1  # the window's first row, w(k+1), kept for the next step

    def __init__(self, kp: float, ki: float, kd: float) -> None:
        for name, value in (("kp", kp), ("ki", ki), ("kd", kd)):
            if not (np.isfinite(value) and value >= 0):
                raise ParameterError(f"example-task-pid: {name} must be a finite number >= 0, got {value!r}")
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self._diag: dict[str, float] = {}

    def reset(self, model: RobotModel, ts: float) -> None:
        self.ts = check_ts(ts)
        self.terms, self.velocity = ModelTerms(model), BackwardDifference(self.ts)
        self.integral = np.zeros(2)
        self.upcoming: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        y = measurement.y
        yd = self.velocity.update(y)
        upcoming = tuple(np.array(a) for a in reference.sample(1))  # w(k+1); copies: windows are views
        w, wd, wdd = self.upcoming if self.upcoming is not None else upcoming  # w(k)
        self.upcoming = upcoming
        e = w - y
        self.integral += e * self.ts
        acc = wdd + self.kp * e + self.ki * self.integral + self.kd * (wd - yd)
        force = self.terms.reduced_mass(y) @ acc
        self._diag = {"force_norm": float(np.hypot(*force)), "integral_norm": float(np.hypot(*self.integral))}
        return self.terms.distribute(y, force)

    def diagnostics(self) -> dict[str, float]:
        """Named scalars of the last step: |F| [N] and |int e dt| [m s]."""
        return self._diag


def make_task_pid(kp: float = 2500.0, ki: float = 0.0, kd: float = 100.0) -> TaskPID:
    """Task-space PID with minimum-norm distribution and diagnostics.

    Parameters
    ----------
    kp : float
        Position gain [1/s^2], >= 0.
    ki : float
        Integral gain [1/s^3], >= 0 (0: a PD).
    kd : float
        Velocity gain [1/s], >= 0.
    """
    return TaskPID(kp, ki, kd)
