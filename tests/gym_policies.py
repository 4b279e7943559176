"""Policies for the tests of the learning environment and the policy controller, importable as
``"gym_policies:NAME"`` (this folder is on sys.path under pytest).

``toward_reference``: a linear policy for Sliding Star,
u = u_g + A M (w''(k+1) + kp (w(k+1) - y) + kd (w'(k+1) - y')), with u_g and A the minimum-norm
distribution (6) at home (gravity compensation and the forces of a unit resultant) and M the
reduced mass (3) at home: it tracks a short move well enough to stay far from the abort error.
"""

from __future__ import annotations

import numpy as np

from sliding_star.controllers.policy import ObservationLayout
from sliding_star.model.closed_form import RobotModel

_MODEL = RobotModel.from_mjcf()
_HOME = np.zeros(2)
_GRAVITY = _MODEL.distribute(_HOME, np.zeros(2))
_UNIT = np.column_stack([_MODEL.distribute(_HOME, e) - _GRAVITY for e in np.eye(2)])  # (3, 2) [N per N]
_MASS = _MODEL.reduced_mass(_HOME)  # (2, 2) [kg]
_SLICES = ObservationLayout(3, 2, 10).slices()


class TowardReference:
    """u = u_g + A M (w'' + kp (w - y) + kd (w' - y')) [N] with the window's first sample;
    counts its resets (``resets``)."""

    def __init__(self, kp: float = 2500.0, kd: float = 100.0) -> None:
        self.kp, self.kd, self.resets = kp, kd, 0

    def reset(self) -> None:
        self.resets += 1

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        y, yd = obs[_SLICES["y"]], obs[_SLICES["y_dot"]]
        w, wd, wdd = (obs[_SLICES[name]][:2] for name in ("w", "w_dot", "w_ddot"))
        return _GRAVITY + _UNIT @ (_MASS @ (wdd + self.kp * (w - y) + self.kd * (wd - yd)))


toward_reference = TowardReference()


def zero(obs: np.ndarray) -> np.ndarray:
    """No residual: u = the base controller's."""
    return np.zeros(3)


def wrong_shape(obs: np.ndarray) -> np.ndarray:
    return np.zeros(2)


not_callable = 3.0
