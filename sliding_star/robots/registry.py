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
  ``GenericModel`` of the plant (with backlash, of its ``rigid_twin``) as the true model.

Every robot's plant is ``sliding_star.plant.plant.Plant`` (``make_plant``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np

from sliding_star.builders import generators
from sliding_star.builders import robot_perturbation as perturbations
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders.robot_perturbation import RobotPerturbation
from sliding_star.errors import ModelError, ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.model.kinematics import Geometry
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.model.protocol import Model
from sliding_star.plant.effects import PlantEffects
from sliding_star.plant.friction import DRIVE_MASS
from sliding_star.plant.plant import Plant

__all__ = ["COMMON_KEYS", "LoadedRobot", "Robot", "RobotPerturbation", "info", "load", "make_plant", "names", "robots"]

#: ``[plant]`` keys every robot accepts: the robot, the model edits and the drives' friction.
COMMON_KEYS = ("robot", "payload", "arm_length_delta", "arm_mass_scale", "platform_mass_scale", "viscous_friction",
               "coulomb_friction", "hysteresis_friction", "hysteresis_stiffness", "lugre_static", "lugre_coulomb",
               "lugre_stribeck_velocity", "lugre_stiffness", "lugre_damping_ratio", "lugre_viscous", "backlash")
#: Keys of prismatic drives (carriages) and of rotary drives.
PRISMATIC_KEYS = ("carriage_mass_scale", "motor_mass")
ROTARY_KEYS = ("motor_inertia",)

#: Drive-space mass of the generated robots' presliding friction springs (``Robot.drive_mass``):
#: the generalized eigenvalues of the reduced mass (3) against J_q^T J_q at home, as measured
#: (tests/test_robots.py): star4 2.50 kg (2.45-2.51 kg across its workspace); the rotary platform
#: 0.095-0.106 kg m^2 (0.077-0.155 kg m^2).
STAR4_DRIVE_MASS = 2.5
ROTARY_DRIVE_MASS = 0.1


@dataclass(frozen=True)
class Robot:
    """One robot of the family.

    Attributes
    ----------
    name : str
    description : str
        One sentence (what ``sliding-star robots`` lists).
    parameters : generators.PrismaticStar or generators.RotaryPlatform
        The generator parameters (Sliding Star's are those of its shipped file).
    default_scenario : str
        The shipped scenario that shows the robot (benchmarks run it).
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
    """

    name: str
    description: str
    parameters: generators.PrismaticStar | generators.RotaryPlatform
    default_scenario: str
    plant_keys: tuple[str, ...]
    drive_mass: float
    build: Callable[..., tuple[mujoco.MjModel, mujoco.MjModel]]
    model_of: Callable[..., Model]
    nominal: Callable[..., Model]

    @property
    def prismatic(self) -> bool:
        return isinstance(self.parameters, generators.PrismaticStar)

    @property
    def drives(self) -> int:
        """Number of drives nu."""
        return perturbations.legs(self.parameters)

    @property
    def dof(self) -> int:
        """Platform coordinates k (= nv - rank Phi_s)."""
        return 2 if self.prismatic else 3

    @property
    def drive_kind(self) -> str:
        """``"prismatic"`` (forces [N], positions [m]) or ``"rotary"`` (torques [N m], angles [rad])."""
        return "prismatic" if self.prismatic else "rotary"

    @property
    def output_names(self) -> tuple[str, ...]:
        return ("x", "z") if self.prismatic else ("x", "z", "phi")

    @property
    def output_units(self) -> tuple[str, ...]:
        return ("m", "m") if self.prismatic else ("m", "m", "rad")

    @property
    def drive_units(self) -> tuple[str, ...]:
        """Unit of each drive input: "N" or "N m"."""
        return ("N" if self.prismatic else "N m",) * self.drives

    @property
    def position_unit(self) -> str:
        """Unit of a drive position (a gap, an encoder step): "m" or "rad"."""
        return "m" if self.prismatic else "rad"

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
        plant keys (JSON-ready)."""
        return {"name": self.name, "description": self.description, "drives": self.drives, "dof": self.dof,
                "drive_kind": self.drive_kind, "output_names": list(self.output_names),
                "outputs": list(self.output_names), "output_units": list(self.output_units),
                "drive_units": list(self.drive_units), "default_scenario": self.default_scenario,
                "plant_keys": list(self.plant_keys)}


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


def description(params: generators.PrismaticStar | generators.RotaryPlatform) -> str:
    """One sentence on a robot, from its generator parameters (what ``sliding-star robots`` lists)."""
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
    star = isinstance(params, generators.PrismaticStar)
    own = PRISMATIC_KEYS if star else ROTARY_KEYS
    sliding = name == "sliding_star"
    return Robot(name=name, description=description(params), parameters=params, default_scenario=scenario,
                 plant_keys=COMMON_KEYS + own + (("mjcf",) if sliding else ()), drive_mass=drive_mass,
                 build=_sliding_star_models if sliding else _generated_models,
                 model_of=_closed_form if sliding else _mjcf_model,
                 nominal=_sliding_star_nominal if sliding else _generated_nominal)


#: The robots by name, Sliding Star (the default) first.
ROBOTS: dict[str, Robot] = {r.name: r for r in (
    _record("sliding_star", "paper_experiment", DRIVE_MASS),
    _record("star4", "star4", STAR4_DRIVE_MASS),
    _record("rotary_platform", "rotary_platform", ROTARY_DRIVE_MASS),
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
