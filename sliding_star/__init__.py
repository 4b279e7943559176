"""Sliding Star: the robot, its MJCF plant and its model in independent coordinates."""

from sliding_star.errors import (
    ModelError,
    NumericalError,
    ParameterError,
    SlidingStarError,
    WorkspaceError,
)
from sliding_star.kinematics import Geometry
from sliding_star.mjcf import DEFAULT_MJCF, Perturbation, load_model
from sliding_star.model import RobotModel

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
