"""The robot a scenario runs, read from the robot registry (``sliding_star.robots.registry``).

``[plant].robot`` names a record of the registry: what the robot is, how its plant's MJCF is
built from the ``[plant]`` keys it accepts, its nominal model, its default scenario. ``[plant].mjcf``
gives a file instead: a Sliding Star MJCF (one with Sliding Star's named elements: its closed
form runs it) or any other closed-loop MJCF, the user's own robot (a record made from the file,
``registry.from_file``, its outputs the platform joints or ``[plant].output_site`` with
``[plant].outputs``). Both are checked when the scenario is read (``resolve``): a file that
breaks the contract is a ``ScenarioError`` naming the scenario, the MJCF file and the element.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sliding_star.builders import mjcf_files
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.errors import ModelError, SlidingStarError
from sliding_star.model import contract
from sliding_star.robots import registry
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.plant.plant import Plant

__all__ = ["DEFAULT_ROBOT", "mjcf_path", "platform_coordinates", "resolve", "robot", "robot_names"]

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


def mjcf_path(name: str | Path, base: Path, where: str) -> Path:
    """``[plant].mjcf`` as a file: relative to the scenario's folder ``base``, else in ``mjcf/``.

    Raises
    ------
    ScenarioError
        Naming ``where`` and the folders looked in.
    """
    name = Path(name)
    candidates = [base / name, mjcf.MJCF_DIR / name] if not name.is_absolute() else [name]
    for c in candidates:
        if c.is_file():
            return c
    raise ScenarioError(f"{where}: MJCF file {str(name)!r} not found (looked in "
                        + ", ".join(str(c.parent) for c in candidates) + ")")


def _is_sliding_star_file(path: Path) -> bool:
    """Whether a file has Sliding Star's named elements (its closed form then runs it)."""
    try:
        model = mjcf_files.compile_spec(mjcf_files.read_spec(path), path)
        mjcf.check_contract(model, str(path))
    except ModelError as exc:
        return "not a Sliding Star model: missing" not in str(exc)
    return True


def resolve(plant: dict[str, Any], given: dict[str, Any], base: Path, where: str) -> registry.Robot:
    """The record of a scenario's robot, its file's contract checked.

    Parameters
    ----------
    plant : dict
        ``[plant]`` with its defaults (``robot``, ``mjcf``, ``output_site``, ``outputs``).
    given : dict
        ``[plant]`` as the file gives it (which keys it names).
    base : Path
        The scenario file's folder (relative MJCF paths).
    where : str
        ``"file: [plant]"`` for messages.

    Raises
    ------
    ScenarioError
        An unknown robot; a file that breaks the contract (naming the MJCF file and the
        element); a Sliding Star file with ``output_site``; ``mjcf`` with another robot.
    """
    if "mjcf" not in given and not any(k in given for k in ("output_site", "outputs")):
        return robot(plant["robot"])
    if plant["robot"] != DEFAULT_ROBOT:
        return robot(plant["robot"])  # check_robot_keys refuses the keys of files for it
    file = mjcf_path(plant["mjcf"], base, f"{where}.mjcf")
    own = plant["output_site"] is not None or plant["outputs"] is not None
    try:
        if not own and _is_sliding_star_file(file):
            contract.inspect_file(file).require()  # its loops closed at home, its drives' ranges
            return robot(DEFAULT_ROBOT)
        if "robot" in given:
            raise ScenarioError(f"{where}.robot: {plant['robot']!r} with an MJCF file that is not a Sliding Star file "
                                f"({file}): leave out robot, the file is its own robot")
        return registry.from_file(file, plant["output_site"], plant["outputs"])
    except ScenarioError:
        raise
    except SlidingStarError as exc:
        raise ScenarioError(f"{where}.mjcf: {exc}") from None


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
