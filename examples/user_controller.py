"""A user's own controller in ~30 lines: task-space PD + minimum-norm distribution (6).

Implement the protocol of ``controllers.api`` (``horizon``, ``reset(model, ts)``,
``control(k, measurement, reference)``), register a factory under a name, and every tool that
makes controllers by name (``controllers.make``, scenario files) can use it; ``NAME+gravity``
composes gravity compensation as for the built-in controllers. Run it::

    python examples/user_controller.py

``tests/test_controllers.py::test_user_controller_example`` executes this file.
"""

from __future__ import annotations

import numpy as np

import controllers
from controllers import ReferenceWindow, register
from sliding_star.model import RobotModel
from sliding_star.plant import Measurement, Plant


class TaskPD:
    """F = M_y (kp (w - y) - kd y'), u = distribute(y, F): no internal preload by construction."""

    horizon = 1

    def __init__(self, kp: float = 2500.0, kd: float = 100.0) -> None:
        self.kp, self.kd = kp, kd  # [1/s^2], [1/s]: a critically damped pair at 50 rad/s

    def reset(self, model: RobotModel, ts: float) -> None:
        self.model, self.ts, self.y_prev = model, ts, None

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        y = measurement.y
        yd = np.zeros(2) if self.y_prev is None else (y - self.y_prev) / self.ts
        self.y_prev = y
        acc = self.kp * (reference.position[0] - y) + self.kd * (reference.velocity[0] - yd)
        force = self.model.reduced_mass(y) @ acc  # resultant F on the platform, eq. (4)
        return self.model.distribute(y, force)  # eq. (6), includes gravity compensation


@register("example-task-pd")
def make_task_pd(kp: float = 2500.0, kd: float = 100.0) -> TaskPD:
    return TaskPD(kp, kd)


def main(steps: int = 400) -> float:
    """Hold the platform at (0.03, 0.02) m from home for steps * 2 ms; return the final error [m]."""
    model, plant = RobotModel.from_mjcf(), Plant.from_mjcf(ts=0.002)
    ctrl = controllers.make("example-task-pd", kp=2500.0)
    target = np.array([0.03, 0.02])
    plant.reset((0.0, 0.0))
    ctrl.reset(model, plant.ts)
    window = ReferenceWindow(target[None, :], np.zeros((1, 2)), np.zeros((1, 2)))
    for k in range(steps):
        plant.step(ctrl.control(k, plant.measure(), window))
    return float(np.linalg.norm(plant.platform_position() - target))


if __name__ == "__main__":
    print(f"final error {main() * 1e6:.2f} um")
