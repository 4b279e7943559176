"""The robot family by name: what each robot is, its plant model (perturbed) and its nominal model.

``load(name, perturbation)`` gives the plant's MjModel and the controllers' nominal model of a
robot of ``sliding_star.builders.generators.ROBOTS``:

- ``"sliding_star"``: the shipped ``mjcf/scene.xml`` (perturbed by ``sliding_star.builders.sliding_star_mjcf.Perturbation``,
  backlash included) and Sliding Star's closed form ``RobotModel``, exactly as the scenarios have
  always loaded them;
- a generated robot: its spec from the generator parameters with the scene's light and camera
  (``robots.build_model(..., scene=True)``, the same model as ``mjcf/robots/<name>_scene.xml`` without
  the files' 6-digit rounding), perturbed through its parameters (``RobotPerturbation``), and the
  ``GenericModel`` of the unperturbed robot.

``true_model`` is the nominal-interface model of a plant's own (perturbed) MjModel, for metrics
computed with the true geometry (internal force); ``make_plant`` makes the plant of any robot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Union

import mujoco
import numpy as np

from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders import generators as robots
from sliding_star.plant.effects import PlantEffects
from sliding_star.errors import ModelError, ParameterError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.plant.generic_plant import GenericPlant
from sliding_star.model.kinematics import Geometry
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Plant

#: Perturbations that exist only on the shipped Sliding Star (``mjcf.Perturbation``).
SLIDING_STAR_ONLY = ("backlash", "motor_mass")

NominalModel = Union[RobotModel, GenericModel]


@dataclass(frozen=True)
class RobotInfo:
    """What a robot of the family is.

    Attributes
    ----------
    name : str
    description : str
        One sentence.
    drives : int
        Number of drives nu.
    dof : int
        Platform coordinates k (= nv - rank Phi_s).
    drive_kind : str
        ``"prismatic"`` (forces [N]) or ``"rotary"`` (torques [N m]).
    output_names : tuple of str
        Names of the platform coordinates, ``("x", "z")`` or ``("x", "z", "phi")``.
    parameters : robots.PrismaticStar or robots.RotaryPlatform
        The generator parameters.
    """

    name: str
    description: str
    drives: int
    dof: int
    drive_kind: str
    output_names: tuple[str, ...]
    parameters: robots.PrismaticStar | robots.RotaryPlatform

    def as_dict(self) -> dict:
        """Name, description, drives, dof, drive kind and output names (JSON-ready)."""
        return {"name": self.name, "description": self.description, "drives": self.drives, "dof": self.dof,
                "drive_kind": self.drive_kind, "output_names": list(self.output_names)}


@dataclass(frozen=True)
class RobotPerturbation:
    """How the plant of a generated robot differs from its generator parameters (all zero: ideal).

    Per-leg values are a number (every leg) or one value per drive.

    Parameters
    ----------
    payload : float
        Mass added at the platform [kg], >= 0 (and 1e-4 kg m^2 per kg to its inertia, as on
        Sliding Star).
    arm_length_delta : float or tuple of float
        Change of the length of each leg's link to the platform [m] (the arm of a prismatic
        star, the second link of a rotary leg), |delta| < 0.1; it stays a uniform rod.
    carriage_mass_scale : float
        Factor on the carriages' masses and inertias (prismatic stars only).
    arm_mass_scale : float
        Factor on the links' masses (arms; both links of a rotary leg).
    platform_mass_scale : float
        Factor on the platform's mass and inertia.
    viscous_friction, coulomb_friction : float or tuple of float
        Viscous friction [N s/m or N m s/rad] and Coulomb friction [N or N m] of each drive joint
        (MuJoCo joint damping and frictionloss), >= 0.
    """

    payload: float = 0.0
    arm_length_delta: float | tuple[float, ...] = 0.0
    carriage_mass_scale: float = 1.0
    arm_mass_scale: float = 1.0
    platform_mass_scale: float = 1.0
    viscous_friction: float | tuple[float, ...] = 0.0
    coulomb_friction: float | tuple[float, ...] = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.payload) and self.payload >= 0.0):
            raise ParameterError(f"perturbation payload must be >= 0 kg, got {self.payload}")
        for name in ("carriage_mass_scale", "arm_mass_scale", "platform_mass_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0.0):
                raise ParameterError(f"perturbation {name} must be > 0, got {v}")
        for name, lo, hi in (("arm_length_delta", -0.1, 0.1), ("viscous_friction", 0.0, np.inf),
                             ("coulomb_friction", 0.0, np.inf)):
            raw = getattr(self, name)
            values = tuple(float(v) for v in np.atleast_1d(np.asarray(raw, dtype=float)))
            if not values or not all(np.isfinite(values)) or min(values) < lo or max(values) >= hi \
                    or (lo < 0 and min(values) <= lo):
                raise ParameterError(f"perturbation {name} must be numbers in "
                                     f"{'(' if lo < 0 else '['}{lo:g}, {hi:g}), got {raw!r}")
            object.__setattr__(self, name, values if np.ndim(raw) else values[0])

    def per_leg(self, name: str, legs: int, robot: str) -> tuple[float, ...]:
        """The per-leg field ``name`` as ``legs`` values (a number, or all zeros, broadcast)."""
        values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
        if values.size == 1 or not np.any(values):
            return tuple(float(v) for v in np.broadcast_to(values[:1], (legs,)))
        if values.size != legs:
            raise ParameterError(f"robot '{robot}': perturbation {name} needs 1 or {legs} values "
                                 f"(one per drive), got {values.size}")
        return tuple(float(v) for v in values)


@dataclass(frozen=True)
class LoadedRobot:
    """A robot ready to run: what ``load`` returns.

    Attributes
    ----------
    info : RobotInfo
    plant_model : mujoco.MjModel
        The plant's model (perturbed).
    nominal : RobotModel or GenericModel
        The controllers' model of the unperturbed robot.
    true_model : RobotModel or GenericModel
        The same interface built from ``plant_model`` (the plant's true geometry, for metrics).
    """

    info: RobotInfo
    plant_model: mujoco.MjModel
    nominal: NominalModel
    true_model: NominalModel


def names() -> tuple[str, ...]:
    """Names of the robots of the family."""
    return tuple(robots.ROBOTS)


def _redundant(extra: int) -> str:
    return {1: "one drive", 2: "two drives"}.get(extra, f"{extra} drives") + " more than the platform needs"


def description(params: robots.PrismaticStar | robots.RotaryPlatform) -> str:
    """One sentence on a robot, from its generator parameters (what ``sliding-star robots`` lists)."""
    if isinstance(params, robots.RotaryPlatform):
        return (f"a platform that moves and turns (x, z, phi) on {len(params.leg_angles)} legs of two links "
                f"({params.upper_length:g} m, {params.lower_length:g} m), rotary drives at the base; "
                f"{_redundant(len(params.leg_angles) - 3)}.")
    angles = ", ".join(f"{a:g}" for a in params.guide_angles)
    what = "the paper's robot, " if params.name == "sliding_star" else ""
    return (f"{what}{len(params.guide_angles)} prismatic drives (guides at {angles} deg), arms of "
            f"{params.arm_length:g} m to a platform point (x, z); {_redundant(len(params.guide_angles) - 2)}.")


def info(name: str) -> RobotInfo:
    """What the robot ``name`` is (``RobotInfo``, from its parameters: no model is built);
    ``ModelError`` for an unknown name."""
    params = _parameters(name)
    star = isinstance(params, robots.PrismaticStar)
    legs = len(params.guide_angles if star else params.leg_angles)
    return RobotInfo(name=name, description=description(params), drives=legs, dof=2 if star else 3,
                     drive_kind="prismatic" if star else "rotary",
                     output_names=("x", "z") if star else ("x", "z", "phi"), parameters=params)


def _parameters(name: str) -> robots.PrismaticStar | robots.RotaryPlatform:
    if not isinstance(name, str) or name not in robots.ROBOTS:
        raise ModelError(f"unknown robot {name!r}, known: {', '.join(robots.ROBOTS)}")
    return robots.ROBOTS[name]


def true_model(name: str, plant_model: mujoco.MjModel) -> NominalModel:
    """The nominal-interface model of a plant's own MjModel: Sliding Star's closed form of its
    geometry (``RobotModel(Geometry.from_model(...))``) or the ``GenericModel`` of it."""
    _parameters(name)
    if name == "sliding_star":
        return RobotModel(Geometry.from_model(plant_model))
    return GenericModel(plant_model, f"{name} plant")


def load(name: str, perturbation: mjcf.Perturbation | RobotPerturbation | Mapping | None = None) -> LoadedRobot:
    """The plant model (perturbed) and the nominal model of the robot ``name``.

    Parameters
    ----------
    name : str
        A name of ``names()``.
    perturbation : Perturbation, RobotPerturbation or mapping, optional
        Sliding Star takes ``mjcf.Perturbation`` (or a mapping of its fields); a generated robot
        takes ``RobotPerturbation`` (or a mapping of its fields, where Sliding-Star-only fields
        at their defaults are ignored and otherwise refused).

    Raises
    ------
    ModelError, ParameterError
        Unknown robot; a perturbation the robot does not have (one line naming the robot).
    """
    robot = info(name)
    if name == "sliding_star":
        if isinstance(perturbation, Mapping):
            perturbation = mjcf.Perturbation(**dict(perturbation))
        if perturbation is not None and not isinstance(perturbation, mjcf.Perturbation):
            raise ParameterError(f"robot 'sliding_star': perturbation must be a sliding_star.builders.sliding_star_mjcf.Perturbation, "
                                 f"got {type(perturbation).__name__}")
        plant_model = mjcf.load_model(None, perturbation)
        nominal = RobotModel(Geometry.from_model(mjcf.load_model()))
    else:
        p = _robot_perturbation(name, perturbation)
        spec = robots.add_scene(robots.build_spec(robot.parameters))
        if p is not None:
            _perturb(spec, robot, p)
        plant_model = spec.compile()
        nominal = GenericModel(robots.build_model(robot.parameters), name)
    return LoadedRobot(info=robot, plant_model=plant_model, nominal=nominal, true_model=true_model(name, plant_model))


def _robot_perturbation(name: str, p) -> RobotPerturbation | None:
    """A generated robot's perturbation from what ``load`` was given (refusals name the robot)."""
    if p is None or isinstance(p, RobotPerturbation):
        return p
    if isinstance(p, mjcf.Perturbation):
        p = {f.name: getattr(p, f.name) for f in fields(p)}
    if not isinstance(p, Mapping):
        raise ParameterError(f"robot '{name}': perturbation must be a RobotPerturbation or a mapping, "
                             f"got {type(p).__name__}")
    known = {f.name for f in fields(RobotPerturbation)}
    defaults = mjcf.Perturbation()
    kept = {}
    for key, value in p.items():
        if key in SLIDING_STAR_ONLY:
            if np.any(np.asarray(value, dtype=float) != np.asarray(getattr(defaults, key), dtype=float)):
                raise ParameterError(f"robot '{name}': perturbation {key} exists on Sliding Star only")
        elif key not in known:
            raise ParameterError(f"robot '{name}': unknown perturbation {key!r}, known: {', '.join(sorted(known))}")
        else:
            kept[key] = value
    return RobotPerturbation(**kept)


def _rod(body, mass: float, length: float) -> None:
    """A uniform rod along the body's x axis (as the generators make them)."""
    body.mass = mass
    body.ipos = [length / 2.0, 0.0, 0.0]
    body.inertia = [float(np.min(body.inertia)), mass * length**2 / 12.0, mass * length**2 / 12.0]


def _perturb(spec: mujoco.MjSpec, robot: RobotInfo, p: RobotPerturbation) -> None:
    """Edit a generated robot's spec in place by a perturbation."""
    star, legs = robot.drive_kind == "prismatic", robot.drives
    if not star and p.carriage_mass_scale != 1.0:
        raise ParameterError(f"robot '{robot.name}': perturbation carriage_mass_scale needs carriages "
                             "(prismatic drives)")
    deltas = p.per_leg("arm_length_delta", legs, robot.name)
    viscous = p.per_leg("viscous_friction", legs, robot.name)
    coulomb = p.per_leg("coulomb_friction", legs, robot.name)
    for i in range(1, legs + 1):
        link, tip = (spec.body(f"arm{i}"), spec.site(f"arm{i}_tip")) if star else \
            (spec.body(f"lower{i}"), spec.site(f"leg{i}_tip"))
        length = float(tip.pos[0]) + deltas[i - 1]
        tip.pos = [length, 0.0, 0.0]
        link.geoms[0].fromto = [0.0, 0.0, 0.0, length, 0.0, 0.0]
        _rod(link, link.mass * p.arm_mass_scale, length)
        if star:
            carriage = spec.body(f"carriage{i}")
            carriage.mass = carriage.mass * p.carriage_mass_scale
            carriage.inertia = np.asarray(carriage.inertia) * p.carriage_mass_scale
        else:
            upper = spec.body(f"upper{i}")
            _rod(upper, upper.mass * p.arm_mass_scale, float(upper.ipos[0]) * 2.0)
        joint = spec.joint(f"drive{i}")
        damping = np.zeros_like(np.asarray(joint.damping, dtype=float))
        damping[0] = viscous[i - 1]
        joint.damping = damping
        joint.frictionloss = coulomb[i - 1]
    platform = spec.body("platform")
    platform.mass = platform.mass * p.platform_mass_scale + p.payload
    platform.inertia = np.asarray(platform.inertia) * p.platform_mass_scale + p.payload * 1e-4


def make_plant(robot: str | LoadedRobot | mujoco.MjModel, ts: float = 0.002, effects: PlantEffects | None = None,
               sensor_model: NominalModel | None = None, dt: float | None = None) -> Plant | GenericPlant:
    """The plant of a robot: Sliding Star's ``Plant`` or a ``GenericPlant``.

    Parameters
    ----------
    robot : str, LoadedRobot or mujoco.MjModel
        A robot name (its unperturbed plant), what ``load`` gave, or a compiled model (Sliding
        Star's naming contract: ``Plant``; otherwise the generic one: ``GenericPlant``).
    ts : float
        Control period [s].
    effects : PlantEffects, optional
        Plant effects (``GenericPlant`` refuses those it does not model, in one line).
    sensor_model : RobotModel or GenericModel, optional
        The model whose forward kinematics turns the encoders into y (a controller's nominal
        calibration); default the plant's own. For Sliding Star its ``geometry`` is used.
    dt : float, optional
        Physics timestep [s] (default: the model's, 0.5 ms).
    """
    if isinstance(robot, str):
        robot = load(robot)
    if isinstance(robot, LoadedRobot):
        model, sliding = robot.plant_model, robot.info.name == "sliding_star"
    elif isinstance(robot, mujoco.MjModel):
        model = robot
        try:
            mjcf.check_contract(model)
            sliding = True
        except ModelError:
            sliding = False
    else:
        raise ParameterError(f"robot must be a robot name, a LoadedRobot or an MjModel, got {type(robot).__name__}")
    if dt is not None:
        model.opt.timestep = float(dt)
    if sliding:
        geometry = None if sensor_model is None else getattr(sensor_model, "geometry", None)
        if sensor_model is not None and geometry is None:
            raise ParameterError("the sensor model of a Sliding Star plant must be a RobotModel (closed form)")
        return Plant(model, ts=ts, sensor_geometry=geometry, effects=effects)
    if sensor_model is not None and not isinstance(sensor_model, GenericModel):
        raise ParameterError(f"the sensor model of a generic plant must be a GenericModel, got "
                             f"{type(sensor_model).__name__}")
    return GenericPlant(model, ts=ts, sensor_model=sensor_model, effects=effects)
