"""The robot a scenario runs, read from the robot registry (``sliding_star.robots.registry``).

``[plant].robot`` names a record of the registry: what the robot is, how its plant's MJCF is
built from the ``[plant]`` keys it accepts, its nominal model, its default scenario. This module
only reads it for the scenarios: an unknown name is a ``ScenarioError``, and the closed loop
finds the platform's coordinates in the plant's qpos here.
"""

from __future__ import annotations

import numpy as np

from sliding_star.robots import registry
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.plant.plant import Plant

__all__ = ["DEFAULT_ROBOT", "platform_coordinates", "robot", "robot_names"]

#: The robot of a scenario without ``[plant].robot``.
DEFAULT_ROBOT = registry.names()[0]


def robot_names() -> tuple[str, ...]:
    """Names of the robots a scenario can run, the default first."""
    return registry.names()


def robot(name: str) -> registry.Robot:
    """The registry's record of the robot ``name``; ``ScenarioError`` naming the known ones."""
    if name not in registry.names():
        raise ScenarioError(f"unknown robot {name!r}; known: {', '.join(robot_names())}")
    return registry.info(name)


def platform_coordinates(plant: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the plant's qpos holds the platform coordinates and the drives.

    Returns
    -------
    platform : ndarray of int, shape (k,)
        qpos addresses of the platform coordinates y.
    offset : ndarray, shape (k,)
        y = qpos[platform] + offset [m, rad] (Sliding Star: its platform site's position).
    drive : ndarray of int, shape (nu,)
        qpos addresses of the drive joints, in actuator order.
    """
    return plant.platform_index, plant.platform_offset, plant.drive_index
