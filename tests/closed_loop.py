"""Small closed-loop harness for the controller tests: reference motions and ``run``.

``run(controller, plant, model, traj, steps)`` resets plant and controller, then closes the loop
the runner closes (``scenarios.closed_loop.close_loop``: for k = 0 ... steps-1 measure, ask the
controller for u(k) with the window w(k+1 ... k+N), step the plant) and derives from its log
the true platform position at (k+1) Ts against w(k+1), the applied forces and the internal
force measured with the plant's true geometry at the true position where u(k) starts acting.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import FORCE_CONSTANT, WINDING_RESISTANCE, Plant
from sliding_star.scenarios.closed_loop import LoopOptions, close_loop

Trajectory = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def min_jerk(t: np.ndarray, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, s', s'' of the quintic 0 -> 1 over [0, t_end] with zero end velocities/accelerations."""
    tau = np.clip(np.asarray(t, dtype=float) / t_end, 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / t_end
    sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / t_end**2
    return s, sd, sdd


def figure_eight(t_end: float = 3.0, a: float = 0.1, b: float = 0.16) -> Trajectory:
    """Lissajous figure-eight through home, x = a sin th, z = (b/2) sin 2th, th = 2 pi s(t).

    Starts and ends at rest at home (0, 0); |y| <= a; peak speed about 2.2/t_end m/s.
    """

    def traj(t):
        s, sd, sdd = min_jerk(t, t_end)
        th, thd, thdd = 2 * np.pi * s, 2 * np.pi * sd, 2 * np.pi * sdd
        p = np.stack([a * np.sin(th), 0.5 * b * np.sin(2 * th)], axis=-1)
        dp = np.stack([a * np.cos(th), b * np.cos(2 * th)], axis=-1)
        ddp = np.stack([-a * np.sin(th), -2 * b * np.sin(2 * th)], axis=-1)
        v = dp * thd[..., None]
        acc = ddp * (thd**2)[..., None] + dp * thdd[..., None]
        return p, v, acc

    return traj


def point_to_point(y0, y1, t_move: float) -> Trajectory:
    """Straight min-jerk move y0 -> y1 over t_move, then hold."""
    y0, y1 = np.asarray(y0, float), np.asarray(y1, float)

    def traj(t):
        s, sd, sdd = min_jerk(t, t_move)
        d = y1 - y0
        return y0 + s[..., None] * d, sd[..., None] * d, sdd[..., None] * d

    return traj


@dataclass
class Result:
    error: np.ndarray  # (steps,) |y_true(k+1) - w(k+1)| [m]
    u: np.ndarray  # (steps, 3) applied forces [N]
    internal: np.ndarray  # (steps,) |internal force| with the true geometry [N]
    y: np.ndarray  # (steps, 2) true positions
    ts: float

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.error**2)))

    @property
    def max(self) -> float:
        return float(np.max(self.error))

    @property
    def final(self) -> float:
        return float(self.error[-1])

    @property
    def internal_rms(self) -> float:
        return float(np.sqrt(np.mean(self.internal**2)))

    @property
    def copper_energy(self) -> float:
        """sum(R i^2 Ts) over the three drives [J]."""
        return float(np.sum(WINDING_RESISTANCE * (self.u / FORCE_CONSTANT) ** 2) * self.ts)


def run(controller, plant: Plant, model: RobotModel, traj: Trajectory, steps: int) -> Result:
    """Reset plant (at w(0), w'(0)) and controller, close the loop (the runner's,
    ``scenarios.closed_loop``) and derive the errors and the internal force from its log."""
    ts = plant.ts
    n = controller.horizon
    times = np.arange(steps + n + 1) * ts
    w_all, v_all, a_all = traj(times)
    plant.reset(w_all[0], v_all[0])
    controller.reset(model, ts)
    log = close_loop(plant, controller, (w_all, v_all, a_all), steps, LoopOptions(diagnostics=False))
    assert log.status == "ok", log.status
    g = plant.geometry
    y_start = log.qpos[:, g.qadr_platform] + g.platform_offset  # true position where u(k) starts acting
    ys = np.vstack([y_start[1:], plant.platform_position()])  # the true position at (k+1) Ts
    true_model = RobotModel(plant.geometry)
    err = [np.linalg.norm(ys[k] - w_all[k + 1]) for k in range(steps)]
    internal = [np.linalg.norm(true_model.internal_force(y_start[k], log.force[k])) for k in range(steps)]
    return Result(np.array(err), log.force.copy(), np.array(internal), ys, ts)
