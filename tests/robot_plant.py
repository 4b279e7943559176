"""A plain MuJoCo plant and a model-based PD of any robot of the family, for the scenario tests.

``ModelPlant`` has the part of ``sliding_star.plant.Plant``'s interface the runner uses (reset,
measure, step, events, the platform force) on any closed-loop MJCF: drive inputs held over Ts,
saturated at the actuators' limits; the platform position read off the platform joints (an ideal
platform sensor). ``PreloadPD`` is a computed-torque PD in the platform coordinates
with the minimum-norm distribution (6) plus a known internal preload along the null space of
J^T, so that the internal-force metric has an exact expected value.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sliding_star.generic_model import GenericModel
from sliding_star.plant import Measurement


class ModelPlant:
    """MuJoCo physics of a robot of the family, drives held over Ts (no effects)."""

    def __init__(self, model: mujoco.MjModel, nominal: GenericModel, ts: float, effects: object = None) -> None:
        self.model, self.nominal, self.ts = model, nominal, float(ts)
        self.data = mujoco.MjData(model)
        self.n_sub = int(round(ts / model.opt.timestep))
        self._true = GenericModel(model, "plant")
        self._sites = [(int(model.eq_obj1id[i]), int(model.eq_obj2id[i])) for i in range(model.neq)]
        self.force_limit = nominal.force_limit.copy()
        self.step_loop_violation = 0.0

    def reset(self, y0: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self._true.joint_coordinates(np.asarray(y0, dtype=float))
        mujoco.mj_forward(self.model, self.data)

    def _violation(self) -> float:
        x = self.data.site_xpos
        return max(float(np.linalg.norm(x[a] - x[b])) for a, b in self._sites)

    def measure(self) -> Measurement:
        q = self.data.qpos[self._true.drive_index].copy()
        return Measurement(float(self.data.time), q, self.data.qpos[self._true.platform_index].copy())

    def step(self, u: np.ndarray) -> np.ndarray:
        applied = np.clip(np.asarray(u, dtype=float), -self.force_limit, self.force_limit)
        self.data.ctrl[:] = applied
        worst = 0.0
        for _ in range(self.n_sub):
            mujoco.mj_step(self.model, self.data)
            mujoco.mj_kinematics(self.model, self.data)
            worst = max(worst, self._violation())
        self.step_loop_violation = worst
        return applied

    def apply_events(self) -> list:
        return []

    def next_event_time(self) -> float:
        return math.inf

    def set_platform_force(self, force: np.ndarray) -> None:
        body = self.model.body("platform").id
        self.data.xfrc_applied[body, [0, 2]] = np.asarray(force, dtype=float)


class PreloadPD:
    """u = J (J^T J)^-1 (M (a_ref + kp e + kd e') - M f - F_g) + preload * n, n a unit vector of
    the null space of J^T (the nominal model at the measured y)."""

    horizon = 1

    def __init__(self, kp: float = 400.0, kd: float = 40.0, preload: float = 0.0) -> None:
        self.kp, self.kd, self.preload = kp, kd, preload

    def reset(self, model: GenericModel, ts: float) -> None:
        self.model, self.ts, self.previous = model, ts, None

    def control(self, k: int, measurement: Measurement, reference) -> np.ndarray:
        y = measurement.y
        yd = np.zeros_like(y) if self.previous is None else (y - self.previous) / self.ts
        self.previous = y.copy()
        w, wd, wdd = reference.sample(1)
        ev = self.model.evaluate(y, yd[None, :])
        accel = wdd + self.kp * (w - y) + self.kd * (wd - yd)
        force = ev.reduced_mass @ (accel - ev.f[0])          # F of (5) for y'' = accel
        j = ev.drive_jacobian                                 # (nu, k), R^T T = J^T
        u = j @ np.linalg.solve(j.T @ j, force - ev.gravity_force)  # eq. (6)
        null = np.linalg.svd(j.T)[2][-1]                      # unit, J^T null = 0
        return u + self.preload * null


def make_preload_pd(kp: float = 400.0, kd: float = 40.0, preload: float = 0.0) -> PreloadPD:
    """Factory of ``PreloadPD`` for scenario files (``robot_plant:make_preload_pd``)."""
    return PreloadPD(kp, kd, preload)
