"""Sliding Star: a MuJoCo testbed for predictive control of redundantly actuated parallel robots.

The package's layers, each importing only from those before it:

- ``sliding_star.errors``: the exceptions;
- ``sliding_star.builders``: how each robot's MJCF is built (the shipped Sliding Star file and its
  perturbations, the generated robots);
- ``sliding_star.model``: the model in independent coordinates (2)-(6) — Sliding Star's closed
  form and the model of any closed-loop MJCF — and its compiled kernel;
- ``sliding_star.plant``: the MuJoCo plant behind drives and sensors, and its effects;
- ``sliding_star.robots``: the registry of the robots;
- ``sliding_star.controllers``, ``sliding_star.planners``, ``sliding_star.scenarios`` (the
  repository's top-level folders ``controllers/``, ``planners/``, ``scenarios/``).

The names below are the model's public entry points.
"""

from gymnasium.envs.registration import register as register_env

from sliding_star.builders.sliding_star_mjcf import DEFAULT_MJCF, Perturbation, load_model
from sliding_star.errors import (
    ModelError,
    NumericalError,
    ParameterError,
    SlidingStarError,
    WorkspaceError,
)
from sliding_star.model.closed_form import RobotModel
from sliding_star.model.kinematics import Geometry

register_env(id="SlidingStar-v0", entry_point="sliding_star.scenarios.gym_env:SlidingStarEnv")

__all__ = [
    "DEFAULT_MJCF",
    "Geometry",
    "ModelError",
    "NumericalError",
    "ParameterError",
    "Perturbation",
    "RobotModel",
    "SlidingStarError",
    "WorkspaceError",
    "load_model",
]
