"""A user's own controller in ~40 lines: task-space PD + minimum-norm distribution (6).

Implement the protocol of ``controllers.api`` (``horizon``, ``reset(model, ts)``,
``control(k, measurement, reference)``) and write a factory; nothing is registered in the
project. Name the factory ``"module:factory"`` in a scenario file: the module is imported from
``sys.path`` or from the scenario file's folder, so ``examples/user_pd.toml`` beside this file
runs it, and a sweep varies its parameters::

    sliding-star run examples/user_pd.toml
    sliding-star sweep examples/user_pd.toml --param controllers.task-pd.kp=1000,2500,5000

``distribute(y, F)`` of (6) already compensates gravity (F is the total resultant: F = 0 holds
the platform), so this controller is *not* composed with ``+gravity`` (that would compensate
gravity twice). ``ModelTerms`` computes the model terms with the compiled kernel (about 6 µs a
call against 130 µs for the ``RobotModel`` methods).

The window at step k holds w(k+1) ... w(k+N), not w(k) (docs/controllers.md, "The reference
window"): the PD compares y(k) with w(k), the window's first row of the step before. Compared
with w(k+1) instead, it reads one period of the reference's motion as an error and tracks the
test trajectory 0.76 mm RMS instead of 0.16 mm (``tests/test_reference_window.py``). Run it
alone::

    python examples/user_controller.py
"""

from __future__ import annotations

import numpy as np

from sliding_star.controllers.api import BackwardDifference, ModelTerms, ReferenceWindow, check_ts
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement, Plant


class TaskPD:
    """F = M_y (w'' + kp (w - y) + kd (w' - y')) at sample k, u = distribute(y, F): no internal
    preload."""

    horizon = 1  # the window's first row, w(k+1), kept for the next step

    def __init__(self, kp: float = 2500.0, kd: float = 100.0) -> None:
        self.kp, self.kd = kp, kd  # [1/s^2], [1/s]: a critically damped pair at 50 rad/s

    def reset(self, model: RobotModel, ts: float) -> None:
        self.terms, self.velocity = ModelTerms(model), BackwardDifference(check_ts(ts))
        self.upcoming: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def present(self, reference: ReferenceWindow) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """w(k), w'(k), w''(k): the row w(k+1) of the previous step's window (at k = 0 this
        window's, since runs start at rest on the reference)."""
        upcoming = tuple(np.array(a) for a in reference.sample(1))  # copies: windows are views
        now = self.upcoming if self.upcoming is not None else upcoming
        self.upcoming = upcoming
        return now

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        y = measurement.y
        yd = self.velocity.update(y)  # backward difference, zero at k = 0
        w, wd, wdd = self.present(reference)  # w(k), the sample of the measurement's instant
        acc = wdd + self.kp * (w - y) + self.kd * (wd - yd)
        force = self.terms.reduced_mass(y) @ acc  # resultant F on the platform, eq. (4)
        return self.terms.distribute(y, force)  # eq. (6), includes gravity compensation


def make_task_pd(kp: float = 2500.0, kd: float = 100.0) -> TaskPD:
    """Task-space PD with minimum-norm distribution.

    Parameters
    ----------
    kp : float
        Position gain [1/s^2], > 0.
    kd : float
        Velocity gain [1/s], >= 0 (2 sqrt(kp) is critically damped).
    """
    return TaskPD(kp, kd)


def main(steps: int = 400) -> float:
    """Hold the platform at (0.03, 0.02) m from home for steps * 2 ms; return the final error [m]."""
    model, plant = RobotModel.from_mjcf(), Plant.from_mjcf(ts=0.002)
    ctrl = make_task_pd(kp=2500.0)
    target = np.array([0.03, 0.02])
    plant.reset((0.0, 0.0))
    ctrl.reset(model, plant.ts)
    window = ReferenceWindow(target[None, :], np.zeros((1, 2)), np.zeros((1, 2)))
    for k in range(steps):
        plant.step(ctrl.control(k, plant.measure(), window))
    return float(np.linalg.norm(plant.platform_position() - target))


if __name__ == "__main__":
    print(f"final error {main() * 1e6:.3f} um")
