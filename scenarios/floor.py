"""The settled floor of a scenario: the smallest final error a controller that sees the drives can reach.

The error metrics compare the reference with the *true* platform position (the platform's slide
joints in the physics); every controller sees the drive encoders and computes the platform by
forward kinematics of the closed loops. Under a steady load (gravity, a payload) the loops'
``<connect>`` equalities are soft springs (MuJoCo's ``solref``/``solimp``) and stretch, so the
platform rests a few nanometres from where the drives' kinematics put it. A controller that
brings its measured position exactly onto the goal still ends that far from it: the floor.

``settled_floor(prep)`` measures it on a fresh plant of the prepared scenario: the platform is
put at rest at the last reference sample and held there by the plant's *true* gravity
compensation (6) with a small PD on the carriages' forward kinematics (which settles the motors
of a plant with backlash against their end stops); after ``hold`` seconds the floor is the
distance between that forward kinematics and the true platform position. docs/realism.md
("The settled floor") shows how it moves with the equalities' time constant and with gravity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sliding_star.scenarios import runner
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.errors import ParameterError

__all__ = ["FloorConfig", "settled_floor"]


@dataclass(frozen=True)
class FloorConfig:
    """The hold that measures the floor.

    Attributes
    ----------
    hold : float
        Time the platform is held at the goal before the floor is read [s], > 0; the equalities
        settle in a few of their 2 ms time constants.
    kp : float
        Stiffness of the PD on the carriages' forward kinematics [N/m], >= 0.
    kd : float
        Damping of that PD [N s/m], >= 0.
    """

    hold: float = 0.3
    kp: float = 1e4
    kd: float = 300.0

    def __post_init__(self) -> None:
        for name in ("hold", "kp", "kd"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v >= 0.0
            if not ok or (name == "hold" and v == 0.0):
                raise ParameterError(f"FloorConfig.{name} must be a finite number {'> 0' if name == 'hold' else '>= 0'}"
                                     f", got {v!r}")


def settled_floor(prep: runner.Prepared, config: FloorConfig = FloorConfig()) -> float:
    """The settled floor of a prepared Sliding Star scenario [m].

    Parameters
    ----------
    prep : Prepared
        From ``scenarios.runner.prepare``; its plant model (payload, friction, backlash, the
        equalities' solver parameters) is used as it is.
    config : FloorConfig
        The hold.

    Returns
    -------
    float
        |FK(q) - y| [m] at rest at the goal: FK the forward kinematics of the carriage positions q
        through the controllers' (nominal) geometry, y the true platform position.

    Raises
    ------
    ScenarioError
        If the scenario's robot is not Sliding Star (the closed-form kinematics are its own).
    """
    plant = runner.new_plant(prep)
    if plant.geometry is None:
        raise ScenarioError(f"{prep.scenario.path}: settled_floor needs Sliding Star's closed-form kinematics, not "
                            f"robot {prep.scenario.plant['robot']!r}")
    ts = prep.scenario.timing["ts"]
    goal = np.array(prep.reference[0][-1], dtype=float)
    plant.reset(goal)
    true, fk, drives = plant.true_model, plant.sensor_position, plant.drive_index
    y_prev = fk(plant.data.qpos[drives])
    for _ in range(max(1, int(round(config.hold / ts)))):
        y = fk(plant.data.qpos[drives])
        pd = config.kp * (goal - y) - config.kd * (y - y_prev) / ts
        plant.step(true.distribute(y, pd))  # eq. (6) with the plant's own gravity force (4)
        y_prev = y
    y = fk(plant.data.qpos[drives])
    return float(np.linalg.norm(y - plant.platform_position()))
