"""A model-based PD of any robot of the family with a known internal preload, for the scenario tests.

``PreloadPD`` is a computed-torque PD in the platform coordinates with the minimum-norm
distribution (6) plus a known internal preload along the null space of J^T, so that the
internal-force metric has an exact expected value (the runs use each robot's real plant).
"""

from __future__ import annotations

import numpy as np

from sliding_star.model.mjcf_model import GenericModel
from sliding_star.plant.plant import Measurement

class PreloadPD:
    """u = J (J^T J)^-1 (M (a_ref + kp e + kd e') - M f - F_g) + preload * n, n a unit vector of
    the null space of J^T (the nominal model at the measured y)."""

    horizon = 1

    def __init__(self, kp: float = 400.0, kd: float = 40.0, preload: float = 0.0) -> None:
        self.kp, self.kd, self.preload = kp, kd, preload

    def reset(self, model: GenericModel, ts: float) -> None:
        self.model, self.ts, self.previous = model, ts, None
        self.unchecked = 0  # windows not marked checked (the runner marks every one)

    def control(self, k: int, measurement: Measurement, reference) -> np.ndarray:
        y = measurement.y
        yd = np.zeros_like(y) if self.previous is None else (y - self.previous) / self.ts
        self.previous = y.copy()
        self.unchecked += not reference.checked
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
