"""The robot family by name: one record per robot, read by the scenarios, the CLI, the benchmarks and the tests.

A ``Robot`` says what a robot is (its generator parameters, drives, platform coordinates and
units, a one-sentence description), how its plant's MJCF is built from the ``[plant]`` keys it
accepts (``plant_models``) and what its nominal model is (``nominal_model``), its default
scenario and the mass each drive's presliding friction spring moves (``drive_mass``):

- ``"sliding_star"``: the shipped ``mjcf/scene.xml`` (or another Sliding Star MJCF), perturbed by
  ``sliding_star.builders.sliding_star_mjcf.Perturbation`` (backlash included), and Sliding Star's
  closed form ``RobotModel`` (of the nominal file; of the plant's own geometry as its true model);
- a generated robot (``star4``, ``rotary_platform``): its spec from the generator parameters with
  the scene's light and camera (the same model as ``mjcf/robots/<name>_scene.xml`` without the
  files' 6-digit rounding), perturbed by ``sliding_star.builders.robot_perturbation.RobotPerturbation``
  (backlash included), the ``GenericModel`` of the unperturbed robot as the nominal model and the
  ``GenericModel`` of the plant (with backlash, of its ``rigid_twin``) as the true model;
- a user's own MJCF file (``from_file``): a record made from the file once its contract holds
  (``sliding_star.model.contract``), named after the file's model, its plant the file with the
  ``[plant]`` keys that apply to any file (``FILE_KEYS``: payload, platform mass, drive friction)
  (``sliding_star.builders.user_mjcf``), its nominal and true models the ``GenericModel`` of
  the file and of the plant, its drive mass measured from its model at home.

Every robot's plant is ``sliding_star.plant.plant.Plant`` (``make_plant``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np

import scipy.linalg

from sliding_star.builders import generators
from sliding_star.builders import robot_perturbation as perturbations
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders import user_mjcf
from sliding_star.builders.robot_perturbation import RobotPerturbation
from sliding_star.errors import ModelError, ParameterError
from sliding_star.model import contract
from sliding_star.model.closed_form import RobotModel
from sliding_star.model.kinematics import Geometry
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.model.protocol import Model
from sliding_star.plant.effects import PlantEffects
from sliding_star.plant.friction import DRIVE_MASS
from sliding_star.plant.plant import Plant

__all__ = ["COMMON_KEYS", "FILE_KEYS", "LoadedRobot", "Robot", "RobotPerturbation", "from_file", "info", "load",
           "make_plant", "names", "robots"]

#: ``[plant]`` keys every robot accepts: the robot, the model edits and the drives' friction.
COMMON_KEYS = ("robot", "payload", "arm_length_delta", "arm_mass_scale", "platform_mass_scale", "viscous_friction",
               "coulomb_friction", "hysteresis_friction", "hysteresis_stiffness", "lugre_static", "lugre_coulomb",
               "lugre_stribeck_velocity", "lugre_stiffness", "lugre_damping_ratio", "lugre_viscous", "backlash")
#: Keys of prismatic drives (carriages) and of rotary drives.
PRISMATIC_KEYS = ("carriage_mass_scale", "motor_mass")
ROTARY_KEYS = ("motor_inertia",)
#: ``[plant]`` keys of a user's own MJCF file: the file, its outputs, what edits any file (payload,
#: platform mass, drive friction) and the drives' friction effects.
FILE_KEYS = ("mjcf", "output_site", "outputs") + user_mjcf.FilePerturbation.keys() + (
    "hysteresis_friction", "hysteresis_stiffness", "lugre_static", "lugre_coulomb", "lugre_stribeck_velocity",
    "lugre_stiffness", "lugre_damping_ratio", "lugre_viscous")

#: Drive-space mass of the generated robots' presliding friction springs (``Robot.drive_mass``):
#: the generalized eigenvalues of the reduced mass (3) against J_q^T J_q at home, as measured
#: (tests/test_robots.py): star4 2.50 kg (2.45-2.51 kg across its workspace); the rotary platform
#: 0.095-0.106 kg m^2 (0.077-0.155 kg m^2); delta4 2.0 kg vertically, 2.35 kg sideways (their mean 2.23).
STAR4_DRIVE_MASS = 2.5
ROTARY_DRIVE_MASS = 0.1
DELTA4_DRIVE_MASS = 2.2


@dataclass(frozen=True)
class Robot:
    """One robot of the family, or a user's own file.

    Attributes
    ----------
    name : str
    description : str
        One sentence (what ``sliding-star robots`` lists).
    parameters : generators parameters or None
        The generator parameters (Sliding Star's are those of its shipped file); None for a file.
    default_scenario : str
        The shipped scenario that shows the robot (benchmarks run it); "" for a file.
    plant_keys : tuple of str
        The ``[plant]`` keys of a scenario it accepts (the others are refused for it).
    drive_mass : float
        Mass [kg] (moment of inertia [kg m^2] on rotary drives) a drive's presliding friction
        spring moves (``LuGreConfig.drive_mass``).
    build : callable
        ``build(robot, keys, mjcf_path) -> (plant MjModel, own MjModel)``: the plant's MJCF from
        the ``[plant]`` keys given and the MJCF of its own geometry in its coordinates
        (``plant_models``).
    model_of : callable
        ``model_of(robot, own MjModel) -> model``: the plant's true model (``true_model``).
    nominal : callable
        ``nominal(robot, mjcf_path) -> model``: the controllers' model (``nominal_model``).
    drives, dof : int
        Number of drives nu and of platform coordinates k (= nv - rank Phi_s).
    output_names, output_units : tuple of str
        The platform coordinates y and their units ("m", "rad").
    drive_units : tuple of str
        Unit of each drive input: "N" or "N m".
    source : Path or None
        A user's MJCF file (None for the family's robots).
    output_site : str or None
        The site whose coordinates are a user's file's outputs (None: its platform joints).
    """

    name: str
    description: str
    parameters: generators.PrismaticStar | generators.RotaryPlatform | generators.LinearDelta | None
    default_scenario: str
    plant_keys: tuple[str, ...]
    drive_mass: float
    build: Callable[..., tuple[mujoco.MjModel, mujoco.MjModel]]
    model_of: Callable[..., Model]
    nominal: Callable[..., Model]
    drives: int
    dof: int
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    drive_units: tuple[str, ...]
    source: Path | None = None
    output_site: str | None = None

    @property
    def prismatic(self) -> bool:
        """Whether every drive is prismatic (forces [N])."""
        return all(u == "N" for u in self.drive_units)

    @property
    def drive_kind(self) -> str:
        """``"prismatic"`` (forces [N], positions [m]), ``"rotary"`` (torques [N m], angles [rad])
        or ``"mixed"``."""
        if self.prismatic:
            return "prismatic"
        return "rotary" if all(u == "N m" for u in self.drive_units) else "mixed"

    @property
    def position_unit(self) -> str:
        """Unit of a drive position (a gap, an encoder step): "m" or "rad" (mixed drives: "m, rad")."""
        return {"prismatic": "m", "rotary": "rad"}.get(self.drive_kind, "m, rad")

    def plant_models(self, keys: Mapping[str, Any] | None = None, mjcf_path: Path | None = None
                     ) -> tuple[mujoco.MjModel, mujoco.MjModel]:
        """The plant's MjModel from ``[plant]`` keys (those of the model edits; defaults where
        missing) and the MjModel of its own geometry in its coordinates (``true_model`` reads it:
        the plant itself, or with backlash on a generated robot its rigid twin).

        Raises
        ------
        ModelError, ParameterError
            A value the robot's MJCF cannot take (one line).
        """
        return self.build(self, dict(keys or {}), mjcf_path)

    def true_model(self, own: mujoco.MjModel) -> Model:
        """The plant's own model (its true geometry, for its reset and the metrics) of the MjModel
        ``plant_models`` gave as its own: Sliding Star's closed form, else the generic model."""
        return self.model_of(self, own)

    def nominal_model(self, mjcf_path: Path | None = None) -> Model:
        """The controllers' model of the unperturbed robot."""
        return self.nominal(self, mjcf_path)

    def refused_keys(self, keys: Mapping[str, Any], defaults: Mapping[str, Any]) -> list[str]:
        """The keys of ``keys`` this robot does not accept that differ from their ``defaults``."""
        return [k for k, v in keys.items() if k not in self.plant_keys and not _same(v, defaults.get(k))]

    def as_dict(self) -> dict:
        """Name, description, drives, dof, drive kind, outputs and units, default scenario and
        plant keys (JSON-ready; a file's record with its file and output site)."""
        out = {"name": self.name, "description": self.description, "drives": self.drives, "dof": self.dof,
               "drive_kind": self.drive_kind, "output_names": list(self.output_names),
               "outputs": list(self.output_names), "output_units": list(self.output_units),
               "drive_units": list(self.drive_units), "default_scenario": self.default_scenario,
               "plant_keys": list(self.plant_keys)}
        if self.source is not None:
            out.update(file=str(self.source), output_site=self.output_site)
        return out


def _same(a: Any, b: Any) -> bool:
    """Whether two key values are equal (a per-drive list against its default's repeated value)."""
    try:
        return bool(np.all(np.asarray(a, dtype=float) == np.asarray(b, dtype=float)))
    except (TypeError, ValueError):
        return a == b


def _fields_of(cls: type, keys: Mapping[str, Any]) -> dict[str, Any]:
    names = {f.name for f in fields(cls)}
    return {k: v for k, v in keys.items() if k in names}


def _sliding_star_models(robot: Robot, keys: Mapping[str, Any], mjcf_path: Path | None
                         ) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """The shipped Sliding Star MJCF (or ``mjcf_path``), perturbed (its closed form reads its
    own geometry from it, motors included)."""
    plant_model = mjcf.load_model(mjcf_path, mjcf.Perturbation(**_fields_of(mjcf.Perturbation, keys)))
    return plant_model, plant_model


def _closed_form(robot: Robot, own: mujoco.MjModel) -> Model:
    return RobotModel(Geometry.from_model(own))


def _sliding_star_nominal(robot: Robot, mjcf_path: Path | None) -> Model:
    return RobotModel(Geometry.from_model(mjcf.load_model(mjcf_path)))


def _generated_models(robot: Robot, keys: Mapping[str, Any], mjcf_path: Path | None
                      ) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """A generated robot's plant (perturbed, with backlash) and the MJCF of its own geometry
    (with backlash: its rigid twin, in the plant's coordinates)."""
    perturbation = RobotPerturbation(**_fields_of(RobotPerturbation, keys)) if keys else None
    plant_model, twin = perturbations.build(robot.parameters, perturbation)
    return plant_model, twin if twin is not None else plant_model


def _mjcf_model(robot: Robot, own: mujoco.MjModel) -> Model:
    return GenericModel(own, f"{robot.name} plant")


def _generated_nominal(robot: Robot, mjcf_path: Path | None) -> Model:
    return GenericModel(generators.build_model(robot.parameters), robot.name)


def _redundant(extra: int) -> str:
    return {1: "one drive", 2: "two drives"}.get(extra, f"{extra} drives") + " more than the platform needs"


def description(params: generators.Parameters) -> str:
    """One sentence on a robot, from its generator parameters (what ``sliding-star robots`` lists)."""
    if isinstance(params, generators.LinearDelta):
        n = len(params.column_angles)
        return (f"a platform that moves in space without turning (x, y, z) under {n} vertical columns (a linear "
                f"delta): carriages with arms of {params.arm_length:g} m on universal joints; {_redundant(n - 3)}.")
    if isinstance(params, generators.RotaryPlatform):
        return (f"a platform that moves and turns (x, z, phi) on {len(params.leg_angles)} legs of two links "
                f"({params.upper_length:g} m, {params.lower_length:g} m), rotary drives at the base; "
                f"{_redundant(len(params.leg_angles) - 3)}.")
    angles = ", ".join(f"{a:g}" for a in params.guide_angles)
    what = "the paper's robot, " if params.name == "sliding_star" else ""
    return (f"{what}{len(params.guide_angles)} prismatic drives (guides at {angles} deg), arms of "
            f"{params.arm_length:g} m to a platform point (x, z); {_redundant(len(params.guide_angles) - 2)}.")


def _record(name: str, scenario: str, drive_mass: float) -> Robot:
    params = generators.ROBOTS[name]
    rotary = isinstance(params, generators.RotaryPlatform)
    own = ROTARY_KEYS if rotary else PRISMATIC_KEYS
    sliding = name == "sliding_star"
    outputs = generators.output_names(params)
    return Robot(name=name, description=description(params), parameters=params, default_scenario=scenario,
                 plant_keys=COMMON_KEYS + own + (("mjcf",) if sliding else ()), drive_mass=drive_mass,
                 build=_sliding_star_models if sliding else _generated_models,
                 model_of=_closed_form if sliding else _mjcf_model,
                 nominal=_sliding_star_nominal if sliding else _generated_nominal,
                 drives=perturbations.legs(params), dof=len(outputs), output_names=outputs,
                 output_units=tuple(user_mjcf.OUTPUT_UNITS[n] for n in outputs),
                 drive_units=("N m" if rotary else "N",) * perturbations.legs(params))


#: The robots by name, Sliding Star (the default) first.
ROBOTS: dict[str, Robot] = {r.name: r for r in (
    _record("sliding_star", "paper_experiment", DRIVE_MASS),
    _record("star4", "star4", STAR4_DRIVE_MASS),
    _record("rotary_platform", "rotary_platform", ROTARY_DRIVE_MASS),
    _record("delta4", "delta4", DELTA4_DRIVE_MASS),
)}


def names() -> tuple[str, ...]:
    """Names of the robots of the family, the default first."""
    return tuple(ROBOTS)


def robots() -> tuple[Robot, ...]:
    """Every robot's record, the default first."""
    return tuple(ROBOTS.values())


def info(name: str) -> Robot:
    """The record of the robot ``name`` (no model is built); ``ModelError`` for an unknown name."""
    if not isinstance(name, str) or name not in ROBOTS:
        raise ModelError(f"unknown robot {name!r}, known: {', '.join(ROBOTS)}")
    return ROBOTS[name]


@dataclass(frozen=True)
class LoadedRobot:
    """A robot ready to run: what ``load`` returns.

    Attributes
    ----------
    info : Robot
    plant_model : mujoco.MjModel
        The plant's model (perturbed).
    nominal : Model
        The controllers' model of the unperturbed robot.
    true_model : Model
        The model of the plant's own geometry in its coordinates (its reset and metrics).
    """

    info: Robot
    plant_model: mujoco.MjModel
    nominal: Model
    true_model: Model


def _keys(robot: Robot, p: mjcf.Perturbation | RobotPerturbation | Mapping | None) -> dict[str, Any]:
    """A perturbation as ``[plant]``-style keys of the robot (refusals name the robot)."""
    if p is None:
        return {}
    if isinstance(p, (mjcf.Perturbation, RobotPerturbation)):
        if isinstance(p, mjcf.Perturbation) != (robot.name == "sliding_star"):
            raise ParameterError(f"robot {robot.name!r}: perturbation must be a "
                                 f"{'Perturbation' if robot.name == 'sliding_star' else 'RobotPerturbation'}, "
                                 f"got {type(p).__name__}")
        return {f.name: getattr(p, f.name) for f in fields(p)}
    if not isinstance(p, Mapping):
        raise ParameterError(f"robot {robot.name!r}: perturbation must be a RobotPerturbation or a mapping, "
                             f"got {type(p).__name__}")
    cls = mjcf.Perturbation if robot.name == "sliding_star" else RobotPerturbation
    known = {f.name for f in fields(cls)} & set(robot.plant_keys)
    defaults = {**{f.name: f.default for f in fields(RobotPerturbation)}, **{f.name: f.default for f in fields(mjcf.Perturbation)}}
    kept = {}
    for key, value in p.items():
        if key in known:
            kept[key] = value
        elif key not in defaults:
            raise ParameterError(f"robot {robot.name!r}: unknown perturbation {key!r}, known: {', '.join(sorted(known))}")
        elif not _same(value, defaults[key]):
            raise ParameterError(f"robot {robot.name!r}: perturbation {key} does not apply to it "
                                 f"(its perturbations: {', '.join(sorted(known))})")
    return kept


def load(name: str, perturbation: mjcf.Perturbation | RobotPerturbation | Mapping | None = None) -> LoadedRobot:
    """The plant model (perturbed), the nominal model and the true model of the robot ``name``.

    Parameters
    ----------
    name : str
        A name of ``names()``.
    perturbation : Perturbation, RobotPerturbation or mapping, optional
        Sliding Star takes ``mjcf.Perturbation`` (or a mapping of its fields); a generated robot
        takes ``RobotPerturbation`` (or a mapping of its fields; another robot's fields at their
        defaults are ignored, otherwise refused).

    Raises
    ------
    ModelError, ParameterError
        Unknown robot; a perturbation the robot does not have (one line naming the robot).
    """
    robot = info(name)
    plant_model, own = robot.plant_models(_keys(robot, perturbation))
    return LoadedRobot(info=robot, plant_model=plant_model, nominal=robot.nominal_model(),
                       true_model=robot.true_model(own))


def make_plant(robot: str | LoadedRobot, ts: float = 0.002, effects: PlantEffects | None = None,
               sensor_model: Model | None = None, dt: float | None = None) -> Plant:
    """The plant of a robot.

    Parameters
    ----------
    robot : str or LoadedRobot
        A robot name (its unperturbed plant) or what ``load`` gave.
    ts : float
        Control period [s].
    effects : PlantEffects, optional
        Plant effects, in the robot's units (per-drive values of the wrong count are refused).
    sensor_model : Model, optional
        The model whose forward kinematics turns the encoders into y (a controller's nominal
        calibration); default the plant's own.
    dt : float, optional
        Physics timestep [s] (default: the model's, 0.5 ms).
    """
    if isinstance(robot, str):
        robot = load(robot)
    if not isinstance(robot, LoadedRobot):
        raise ParameterError(f"robot must be a robot name or a LoadedRobot, got {type(robot).__name__}")
    if dt is not None:
        robot.plant_model.opt.timestep = float(dt)
    return Plant(robot.plant_model, ts=ts, sensor_model=sensor_model, effects=effects, true_model=robot.true_model)


# ------------------------------------------------------------------------------ a user's file
def _file_models(robot: Robot, keys: Mapping[str, Any], mjcf_path: Path | None
                 ) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """A user's file with its outputs, payload body and the ``[plant]`` keys that edit it."""
    perturbation = user_mjcf.FilePerturbation(**_fields_of(user_mjcf.FilePerturbation, keys)) if keys else None
    models = user_mjcf.build(robot.source, robot.output_site, robot.output_names, perturbation)
    if perturbation is None or not np.any(perturbation.backlash):
        return models.model, models.model
    twin = user_mjcf.build(robot.source, robot.output_site, robot.output_names, perturbation, twin=True)
    return models.model, twin.model


def _file_model(robot: Robot, own: mujoco.MjModel) -> Model:
    return GenericModel(own, f"{robot.name} plant", outputs=robot.output_names, home=user_mjcf.home_of(own))


def _file_nominal(robot: Robot, mjcf_path: Path | None) -> Model:
    models = user_mjcf.build(robot.source, robot.output_site, robot.output_names)
    return GenericModel(models.model, robot.name, outputs=models.outputs, home=models.home)


def drive_space_mass(model: GenericModel) -> float:
    """The mass (inertia) a drive's presliding spring moves: the mean of the generalized
    eigenvalues of the reduced mass (3) against J_q^T J_q at home [kg or kg m^2]."""
    y0 = model.home[model.platform_index]
    jac = model.drive_jacobian(y0)
    values = scipy.linalg.eigh(model.reduced_mass(y0), jac.T @ jac, eigvals_only=True)
    return float(np.mean(values))


def _file_name(model: mujoco.MjModel, path: Path) -> str:
    name = model.names[: model.names.index(b"\0")].decode() if model.names else ""
    return name if name and name != "MuJoCo Model" else path.stem


def from_file(path: str | Path, output_site: str | None = None, outputs: Any = None) -> Robot:
    """The record of a user's own MJCF file (module docstring), its contract checked.

    Parameters
    ----------
    path : str or Path
        The MJCF file.
    output_site : str, optional
        The site whose coordinates are the outputs (default: the file's platform joints).
    outputs : sequence of str, optional
        The outputs (``sliding_star.builders.user_mjcf.OUTPUT_NAMES``).

    Raises
    ------
    ModelError
        One line naming the file and every point of its contract that fails
        (``sliding_star.model.contract``).
    """
    path = Path(path)
    found = contract.inspect_file(path, output_site, outputs)
    found.require()
    models = found.models
    nominal = GenericModel(models.model, str(path), outputs=models.outputs, home=models.home)
    name = _file_name(models.model, path)
    units = tuple(nominal.drive_units)
    kinds = sorted({d.kind for d in found.drives})
    where = f"site '{output_site}'" if output_site else "its platform joints"
    text = (f"{path.name}: {len(units)} {' and '.join(kinds)} drive(s), outputs ({', '.join(models.outputs)}) of "
            f"{where}; {_redundant(found.redundancy) if found.redundancy else 'no redundant drive'}.")
    return Robot(name=name, description=text, parameters=None, default_scenario="", plant_keys=FILE_KEYS,
                 drive_mass=drive_space_mass(nominal), build=_file_models, model_of=_file_model, nominal=_file_nominal,
                 drives=len(units), dof=found.dof, output_names=tuple(models.outputs),
                 output_units=tuple(nominal.output_units), drive_units=units, source=path.resolve(),
                 output_site=output_site)
