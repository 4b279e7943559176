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
of a plant with backlash against their end stops), in the runner's loop (``closed_loop``: the
hold is its controller; no faults or payload changes); after ``hold`` seconds the floor is the
distance between that forward kinematics and the true platform position. docs/realism.md
("The settled floor") shows how it moves with the equalities' time constant and with gravity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sliding_star.scenarios import closed_loop, runner
from sliding_star.errors import NumericalError, ParameterError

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
    """The settled floor of a prepared scenario of any robot [m] (its position coordinates).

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
        |FK(q) - y| [m] at rest at the goal: FK the forward kinematics of the drive positions q
        through the controllers' (nominal) model, y the true platform position, over the
        coordinates in metres.
    """
    plant = runner.new_plant(prep)
    ts = prep.scenario.timing["ts"]
    goal = np.array(prep.reference[0][-1], dtype=float)
    plant.reset(goal)
    hold = _GoalHold(plant, goal, config)
    at_goal = (goal[None, :], np.zeros((1, goal.size)), np.zeros((1, goal.size)))
    options = closed_loop.LoopOptions(label="settled-floor hold", events=False, diagnostics=False)
    log = closed_loop.close_loop(plant, hold, at_goal, max(1, int(round(config.hold / ts))), options)
    if log.status != "ok":
        raise NumericalError(f"settled_floor of {prep.scenario.path}: the hold at the goal {log.status}")
    y = hold.fk(plant.data.qpos[plant.drive_index])
    metre = [i for i, unit in enumerate(prep.nominal.output_units) if unit == "m"]
    return float(np.linalg.norm((y - plant.platform_position())[metre]))


class _GoalHold:
    """The hold as a controller of the runner's loop: the plant's *true* gravity compensation
    (6) with a PD on the forward kinematics of the carriage positions (the plant's state, not
    its sensors) through the sensor model (the controllers' geometry); the window is not used."""

    horizon = 1

    def __init__(self, plant: Any, goal: np.ndarray, config: FloorConfig) -> None:
        self.plant, self.goal, self.config, self.ts = plant, goal, config, plant.ts
        self.true, self.fk, self.drives = plant.true_model, plant.sensor_position, plant.drive_index
        self.y_prev = self.fk(plant.data.qpos[self.drives])

    def reset(self, model: Any, ts: float) -> None:
        """Made ready in ``__init__`` (at the plant's state after its reset)."""

    def control(self, k: int, measurement: Any, window: Any) -> np.ndarray:
        """The drive forces of step k [N]: eq. (6) with the plant's own gravity force (4) and the PD force."""
        c = self.config
        y = self.fk(self.plant.data.qpos[self.drives])
        pd = c.kp * (self.goal - y) - c.kd * (y - self.y_prev) / self.ts
        self.y_prev = y
        return self.true.distribute(y, pd)
