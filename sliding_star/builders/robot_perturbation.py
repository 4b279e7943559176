"""How the plant of a generated robot differs from its generator parameters, and its backlash.

``RobotPerturbation`` edits the ``MjSpec`` of a robot of ``sliding_star.builders.generators``
(a payload, mass factors, per-leg link length errors, per-drive viscous and Coulomb friction) the
way ``sliding_star.builders.sliding_star_mjcf.Perturbation`` edits the shipped Sliding Star.

Backlash (``RobotPerturbation.backlash``) is built as on Sliding Star (mjcf/README.md): per drive
with a gap, a *motor body* ``motor{i}`` is a child of the driven body (the carriage
``carriage{i}`` of a prismatic star, the first link ``upper{i}`` of a rotary leg) on a joint
``motor{i}`` along (about) the drive's own axis, limited to [-gap/2, gap/2] [m or rad] with the
loops' stiff critically damped end stops. The actuator ``drive{i}`` acts on the motor body from
the ground through a site transmission on site ``motor{i}`` (a force along the guide, or a
torque about the hinge axis), so its reaction goes to the stator. The motor's reflected mass
(prismatic: ``motor_mass`` [kg], taken from the carriage) or its reflected rotor inertia (rotary:
``motor_inertia`` [kg m^2] about the axis, taken from the link's inertia about its centre) moves
to the motor body, so the model outside the gap is unchanged. A rotary motor body sits on the
fixed base axis: its mass there (``ROTOR_MASS``) does no work.

``rigid_twin`` is the same plant with every motor welded to its driven body and the drives back
on the drive joints: the model of the plant's own geometry in the plant's own coordinates (its
qpos includes the motor joints, at 0), which ``sliding_star.model.mjcf_model.GenericModel`` reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sliding_star.builders import generators
from sliding_star.builders.sliding_star_mjcf import BACKLASH_SOLIMP, BACKLASH_SOLREF
from sliding_star.errors import ParameterError

#: Largest total gap accepted [m or rad], as on Sliding Star.
MAX_BACKLASH = 0.01
#: Mass of a rotary drive's motor body on the fixed base axis [kg] (it does no work there).
ROTOR_MASS = 1e-3
#: Inertia of a motor body about the axes it does not turn about [kg m^2] (as on Sliding Star).
MOTOR_SIDE_INERTIA = 1e-5


@dataclass(frozen=True)
class Interval:
    """The values a perturbation field may take: from lo to hi [unit], each end open or closed."""

    lo: float
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = True
    unit: str = ""

    def holds(self, v: float) -> bool:
        """Whether the number v is finite and in the interval."""
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return bool(np.isfinite(v)) and above and below

    def text(self) -> str:
        """The interval as a message says it: ``>= 0 kg``, ``> 0`` or ``in (0, 1] kg``."""
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.hi):
            return f"{'>' if self.lo_open else '>='} {self.lo:g}{unit}"
        return f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}{unit}"


def check_fields(p: object, numbers: dict[str, Interval],
                 per_drive: dict[str, Interval]) -> dict[str, float | tuple[float, ...]]:
    """Check a perturbation's fields: each of ``numbers`` a number in its interval, each of
    ``per_drive`` one number or a sequence of them (one per drive) in its interval.

    Returns
    -------
    dict
        The per-drive fields as floats (one number given) or tuples of floats.

    Raises
    ------
    ParameterError
        The first field out of its interval (named, with the interval).
    """
    for name, interval in numbers.items():
        v = getattr(p, name)
        if not interval.holds(v):
            verb = "be" if math.isinf(interval.hi) else "lie"
            raise ParameterError(f"perturbation {name} must {verb} {interval.text()}, got {v}")
    out: dict[str, float | tuple[float, ...]] = {}
    for name, interval in per_drive.items():
        raw = getattr(p, name)
        values = tuple(float(v) for v in np.atleast_1d(np.asarray(raw, dtype=float)))
        if not values or not all(interval.holds(v) for v in values):
            raise ParameterError(f"perturbation {name} must be numbers {interval.text()}, got {raw!r}")
        out[name] = values if np.ndim(raw) else values[0]
    return out


#: The intervals of RobotPerturbation's fields: numbers, then per-drive values.
ROBOT_NUMBERS = {"payload": Interval(0.0, unit="kg"), "carriage_mass_scale": Interval(0.0, lo_open=True),
                 "arm_mass_scale": Interval(0.0, lo_open=True), "platform_mass_scale": Interval(0.0, lo_open=True),
                 "motor_inertia": Interval(0.0, lo_open=True),
                 "motor_mass": Interval(0.0, 1.0, lo_open=True, hi_open=False, unit="kg")}
ROBOT_PER_DRIVE = {"arm_length_delta": Interval(-0.1, 0.1, lo_open=True), "viscous_friction": Interval(0.0),
                   "coulomb_friction": Interval(0.0), "backlash": Interval(0.0, MAX_BACKLASH)}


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
    backlash : float or tuple of float
        Total gap in each drive's transmission [m or rad], in [0, 0.01); 0: rigid (module docstring).
    motor_mass : float
        Reflected motor mass of a prismatic drive [kg], in (0, 1], taken from the carriage (only
        with backlash).
    motor_inertia : float
        Reflected rotor inertia of a rotary drive about its axis [kg m^2], > 0, taken from the
        first link's inertia about its centre (only with backlash).
    """

    payload: float = 0.0
    arm_length_delta: float | tuple[float, ...] = 0.0
    carriage_mass_scale: float = 1.0
    arm_mass_scale: float = 1.0
    platform_mass_scale: float = 1.0
    viscous_friction: float | tuple[float, ...] = 0.0
    coulomb_friction: float | tuple[float, ...] = 0.0
    backlash: float | tuple[float, ...] = 0.0
    motor_mass: float = 0.5
    motor_inertia: float = 0.002

    def __post_init__(self) -> None:
        for name, value in check_fields(self, ROBOT_NUMBERS, ROBOT_PER_DRIVE).items():
            object.__setattr__(self, name, value)

    def per_leg(self, name: str, legs: int, robot: str) -> tuple[float, ...]:
        """The per-leg field ``name`` as ``legs`` values (a number, or all zeros, broadcast)."""
        values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
        if values.size == 1 or not np.any(values):
            return tuple(float(v) for v in np.broadcast_to(values[:1], (legs,)))
        if values.size != legs:
            raise ParameterError(f"robot '{robot}': perturbation {name} needs 1 or {legs} values "
                                 f"(one per drive), got {values.size}")
        return tuple(float(v) for v in values)


def legs(params: generators.Parameters) -> int:
    """Number of legs (= drives) of a generated robot."""
    return generators.legs(params)


def _prismatic(params: generators.Parameters) -> bool:
    """Whether a generated robot's legs are carriages with arms (a star or a linear delta)."""
    return not isinstance(params, generators.RotaryPlatform)


def _rod(body, mass: float, length: float) -> None:
    """A uniform rod along the body's x axis (as the generators make them)."""
    body.mass = mass
    body.ipos = [length / 2.0, 0.0, 0.0]
    body.inertia = [float(np.min(body.inertia)), mass * length**2 / 12.0, mass * length**2 / 12.0]


def perturb(spec: mujoco.MjSpec, params: generators.Parameters,
            p: RobotPerturbation) -> None:
    """Edit a generated robot's spec in place by a perturbation (backlash included).

    Raises
    ------
    ParameterError
        A perturbation the robot does not have, or per-leg values of the wrong count (naming
        the robot).
    """
    star, n, name = _prismatic(params), legs(params), params.name
    if not star and p.carriage_mass_scale != 1.0:
        raise ParameterError(f"robot '{name}': perturbation carriage_mass_scale needs carriages (prismatic drives)")
    deltas = p.per_leg("arm_length_delta", n, name)
    viscous = p.per_leg("viscous_friction", n, name)
    coulomb = p.per_leg("coulomb_friction", n, name)
    for i in range(1, n + 1):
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
    add_backlash(spec, params, p.per_leg("backlash", n, name), p.motor_mass, p.motor_inertia)


def _driven_body(spec: mujoco.MjSpec, star: bool, i: int):
    return spec.body(f"carriage{i}" if star else f"upper{i}")


def add_backlash(spec: mujoco.MjSpec, params: generators.Parameters,
                 gaps: tuple[float, ...], motor_mass: float, motor_inertia: float) -> None:
    """Add a motor body in a dead zone of +-gap/2 to every drive with a gap (module docstring).

    Raises
    ------
    ParameterError
        A motor mass (inertia) not below the carriage's mass (the link's inertia), naming the robot.
    """
    star = _prismatic(params)
    for i, gap in enumerate(gaps, start=1):
        if gap <= 0.0:
            continue
        body, joint = _driven_body(spec, star, i), spec.joint(f"drive{i}")
        axis = np.asarray(joint.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        if star:
            if motor_mass >= body.mass:
                raise ParameterError(f"robot '{params.name}': perturbation motor_mass {motor_mass} kg must be below "
                                     f"the mass of carriage{i} ({body.mass} kg)")
            body.mass = body.mass - motor_mass
            mass, inertia = motor_mass, [MOTOR_SIDE_INERTIA] * 3
            kind, gear = mujoco.mjtJoint.mjJNT_SLIDE, list(axis) + [0.0, 0.0, 0.0]
        else:
            link = np.asarray(body.inertia, dtype=float)  # about the link's centre: (axial, about y, about z)
            if motor_inertia >= min(link[1], link[2]):
                raise ParameterError(f"robot '{params.name}': perturbation motor_inertia {motor_inertia} kg m^2 must "
                                     f"be below the inertia of upper{i} about its centre ({link[1]:.4g} kg m^2)")
            body.inertia = link - np.array([0.0, motor_inertia, motor_inertia])
            mass, inertia = ROTOR_MASS, [MOTOR_SIDE_INERTIA, motor_inertia, motor_inertia]
            kind, gear = mujoco.mjtJoint.mjJNT_HINGE, [0.0, 0.0, 0.0] + list(axis)
        motor = body.add_body(name=f"motor{i}", pos=[0.0, 0.0, 0.0], mass=mass, inertia=inertia,
                              explicitinertial=True)
        motor.add_joint(name=f"motor{i}", type=kind, axis=axis, range=[-gap / 2.0, gap / 2.0],
                        limited=mujoco.mjtLimited.mjLIMITED_TRUE, solref_limit=list(BACKLASH_SOLREF),
                        solimp_limit=list(BACKLASH_SOLIMP), damping=0.0, armature=0.0, frictionloss=0.0)
        motor.add_site(name=f"motor{i}", pos=[0.0, 0.0, 0.0], size=[0.005, 0.005, 0.005])
        act = spec.actuator(f"drive{i}")
        act.trntype = mujoco.mjtTrn.mjTRN_SITE
        act.target = f"motor{i}"
        act.gear = gear
    if any(g > 0.0 for g in gaps):
        for k in list(spec.keys):  # the home keyframe no longer fits the joints: qpos0 is home
            spec.delete(k)


def rigid_twin(spec: mujoco.MjSpec, params: generators.Parameters) -> bool:
    """Weld every motor body of a spec with backlash to its driven body and put each drive back on
    its drive joint (gear 1): the plant without its gaps in the plant's coordinates. The weld
    keeps the relative pose of qpos0, where the motor is in the middle of its gap. Edits ``spec``
    in place; returns whether it had any motor."""
    star, any_motor = _prismatic(params), False
    for i in range(1, legs(params) + 1):
        if spec.body(f"motor{i}") is None:
            continue
        any_motor = True
        act = spec.actuator(f"drive{i}")
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.target = f"drive{i}"
        act.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        spec.add_equality(name=f"motor{i}_rigid", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                          name1=f"motor{i}", name2=_driven_body(spec, star, i).name,
                          solref=list(generators.LOOP_SOLREF), solimp=list(generators.LOOP_SOLIMP))
    return any_motor


def build(params: generators.Parameters, p: RobotPerturbation | None
          ) -> tuple[mujoco.MjModel, mujoco.MjModel | None]:
    """The plant model of a generated robot (its scene's light and camera added, perturbed) and,
    with backlash, its ``rigid_twin`` (else None)."""
    def spec() -> mujoco.MjSpec:
        s = generators.add_scene(generators.build_spec(params))
        if p is not None:
            perturb(s, params, p)
        return s

    plant = spec().compile()
    if p is None or not any(g > 0.0 for g in p.per_leg("backlash", legs(params), params.name)):
        return plant, None
    twin = spec()
    rigid_twin(twin, params)
    return plant, twin.compile()
