"""Identified plant parameters: the file ``identified.toml`` and the controllers' model made from it.

``sliding-star identify`` writes ``identified.toml`` (``scenarios.identify``); a scenario's
``[model] identified = "DIR/identified.toml"`` gives every controller and planner the robot's
nominal MJCF with those parameters applied (``identified_model``), while the plant stays what
``[plant]`` says. The file has three tables:

- ``[parameters]``: the estimates, each key named exactly as the ``[plant]`` key it estimates
  (``payload = 0.8``, ``viscous_friction = [6.0, 6.0, 6.0]``);
- ``[std]``: their standard deviations, the same keys;
- ``[excitation]``: what was run (``robot``, ``scenario``, ``controller``, ``trajectory``,
  ``duration``, ``condition_number``, ...); for a user's own MJCF also ``file``, the file's
  absolute path (the file is then refused for any other file).

A file with an unknown table or key, a value outside the ``[plant]`` key's range, the wrong count
of per-drive values, or made for another robot or another user's file is refused when the scenario is read, in one line
naming the file and the key (``ScenarioError``, exit status 2).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders import user_mjcf
from sliding_star.errors import SlidingStarError
from sliding_star.model.closed_form import RobotModel
from sliding_star.model.kinematics import Geometry
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.robots import registry
from sliding_star.scenarios.schema import ScenarioError, Table, did_you_mean

__all__ = ["IDENTIFIABLE", "TABLES", "RobotLike", "allowed_keys", "candidate", "identified_model", "read", "record"]

#: The ``[plant]`` keys an identification can estimate (the plant keys of every robot but ``robot``).
IDENTIFIABLE = ("payload", "platform_mass_scale", "arm_length_delta", "carriage_mass_scale", "arm_mass_scale",
                "viscous_friction", "coulomb_friction")
#: The keys of them a user's own MJCF file can take (``registry.FILE_KEYS``: no arm length, no arm mass).
FILE_IDENTIFIABLE = ("payload", "platform_mass_scale", "viscous_friction", "coulomb_friction")
#: A robot: its name in the registry or its record (a user's file has only a record).
RobotLike = str | registry.Robot
#: The tables of ``identified.toml``.
TABLES = ("parameters", "std", "excitation")
#: Largest identified.toml read [bytes].
MAX_FILE_BYTES = 100_000


def record(robot: RobotLike) -> registry.Robot:
    """The registry's record of a robot given by name or by its record."""
    return robot if isinstance(robot, registry.Robot) else registry.info(robot)


def allowed_keys(robot: RobotLike) -> tuple[str, ...]:
    """The ``[plant]`` keys that describe robot ``robot``'s plant and can be identified
    (``carriage_mass_scale`` only where the drives are prismatic; a user's file: those of its
    ``[plant]`` keys, ``FILE_IDENTIFIABLE``)."""
    rec = record(robot)
    if rec.source is not None:
        return tuple(k for k in FILE_IDENTIFIABLE if k in rec.plant_keys)
    rotary = rec.drive_kind == "rotary"
    return tuple(k for k in IDENTIFIABLE if not (rotary and k == "carriage_mass_scale"))


def _load_toml(path: Path, where: str) -> dict[str, Any]:
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{where}: {path} is too large for an identified.toml (at most {MAX_FILE_BYTES} bytes)")
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{where}: {path}: file not found (written by sliding-star identify --out DIR)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: {path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{where}: {path}: not UTF-8 text") from None
    except OSError as exc:
        raise ScenarioError(f"{where}: {path}: cannot read: {exc.strerror or exc}") from None


def _check_made_for(path: Path, excitation: Any, rec: registry.Robot) -> None:
    """Refuse a file made for another robot, or for another user's file (``[excitation].file``)."""
    made_for = excitation.get("robot") if isinstance(excitation, dict) else None
    if made_for != rec.name:
        raise ScenarioError(f"{path}: [excitation].robot: made for robot {made_for!r}, not for this scenario's "
                            f"robot {rec.name!r}")
    file = excitation.get("file") if isinstance(excitation, dict) else None
    if rec.source is None and file is not None:
        raise ScenarioError(f"{path}: [excitation].file: made for the MJCF file {file}, not for robot {rec.name!r}")
    if rec.source is not None and (not isinstance(file, str) or Path(file).resolve() != rec.source):
        raise ScenarioError(f"{path}: [excitation].file: made for {'the MJCF file ' + repr(file) if file else 'no file'}"
                            f", not for this scenario's file {str(rec.source)!r}")


def read(path: Path, robot: RobotLike, plant: Table, drives: int, where: str) -> dict[str, Any]:
    """The identified parameters of ``path``, checked against robot ``robot`` and the ``[plant]`` keys.

    Parameters
    ----------
    path : Path
        The identified.toml file.
    robot : str or Robot
        The scenario's robot (``[plant].robot``, or the record of a user's file).
    plant : Table
        The ``[plant]`` table (its keys give the types and ranges of the values).
    drives : int
        The robot's number of drives (per-drive keys have that many values).
    where : str
        ``"file: [model].identified"`` prefix of messages.

    Returns
    -------
    dict
        ``{"parameters": {key: value}, "std": {key: value}, "excitation": {...}}``, values as
        ``[plant]`` holds them (tuples for per-drive keys).

    Raises
    ------
    ScenarioError
        One line naming the file and the key.
    """
    raw = _load_toml(path, where)
    for name in raw:
        if name not in TABLES:
            raise ScenarioError(f"{path}: [{name}]: unknown table{did_you_mean(name, list(TABLES))}; "
                                f"an identified.toml has {', '.join(TABLES)}")
    excitation = raw.get("excitation", {})
    rec = record(robot)
    _check_made_for(path, excitation, rec)
    robot = rec.name
    params = raw.get("parameters")
    if not isinstance(params, dict) or not params:
        raise ScenarioError(f"{path}: [parameters]: missing (the identified values, keyed as [plant])")
    allowed = allowed_keys(rec)
    out: dict[str, Any] = {"parameters": {}, "std": {}, "excitation": dict(excitation)}
    for table in ("parameters", "std"):
        values = raw.get(table, {})
        if not isinstance(values, dict):
            raise ScenarioError(f"{path}: [{table}]: expected a table, got {values!r}")
        for key, value in values.items():
            if key not in allowed:
                raise ScenarioError(f"{path}: [{table}].{key}: unknown key{did_you_mean(key, list(allowed))}; "
                                    f"robot {robot!r} has {', '.join(allowed)}")
            if table == "std":
                numbers = value if isinstance(value, list) else [value]
                if not numbers or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
                                          for v in numbers):
                    raise ScenarioError(f"{path}: [std].{key}: expected standard deviations (numbers >= 0), "
                                        f"got {value!r}")
                out[table][key] = value
                continue
            checked = plant.key(key).check(value, f"{path}: [{table}].{key}")
            if isinstance(checked, tuple) and len(checked) != drives:
                raise ScenarioError(f"{path}: [{table}].{key}: robot {robot!r} has {drives} drives: expected "
                                    f"{drives} numbers, got {len(checked)}")
            out[table][key] = checked
    return out


def candidate(robot: RobotLike, parameters: dict[str, Any], mjcf_path: Path | None = None
              ) -> tuple[mujoco.MjModel, Any]:
    """Robot ``robot``'s nominal MJCF with ``parameters`` applied: its compiled model and the
    controllers' model of it.

    Through ``sliding_star.robots.registry.load(robot, perturbation)``: its plant model and
    ``true_model`` (the closed form ``RobotModel`` of Sliding Star's perturbed MJCF, the
    ``GenericModel`` of another robot's). Sliding Star's MJCF other than the shipped one
    (``[plant].mjcf``) is perturbed the same way (``sliding_star_mjcf.Perturbation``); a user's
    own file (its record) by ``Robot.plant_models`` (``user_mjcf.FilePerturbation``), its model the
    ``GenericModel`` of the edited file (its drive damping as the viscous friction).

    Parameters
    ----------
    robot : str or Robot
    parameters : dict
        ``[plant]`` keys and values (``read(...)["parameters"]``); the others stay nominal.
    mjcf_path : Path, optional
        Sliding Star's MJCF (default the shipped scene).

    Raises
    ------
    ScenarioError
        If the model refuses the values (one line naming them).
    """
    values = {k: (tuple(float(x) for x in v) if isinstance(v, (list, tuple, np.ndarray)) else float(v))
              for k, v in parameters.items()}
    try:
        if isinstance(robot, registry.Robot) and robot.source is not None:
            model, own = robot.plant_models(values)
            return model, GenericModel(own, robot.name, outputs=robot.output_names, home=user_mjcf.home_of(own))
        robot = record(robot).name
        shipped = mjcf_path is None or Path(mjcf_path).resolve() == mjcf.DEFAULT_MJCF.resolve()
        if robot == "sliding_star" and not shipped:
            model = mjcf.load_model(mjcf_path, mjcf.Perturbation(**values))
            return model, RobotModel(Geometry.from_model(model))
        loaded = registry.load(robot, values)
        return loaded.plant_model, loaded.true_model
    except SlidingStarError as exc:
        raise ScenarioError(f"identified parameters {values}: {exc}") from None


def identified_model(robot: RobotLike, parameters: dict[str, Any], mjcf_path: Path | None = None) -> Any:
    """The controllers' model of robot ``robot`` with the identified ``parameters`` (``candidate``)."""
    return candidate(robot, parameters, mjcf_path)[1]
