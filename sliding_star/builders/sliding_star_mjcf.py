"""Loading the Sliding Star MJCF, checking its naming contract, and perturbing it.

The names below are a contract used by the kinematics, the plant, the tests and the tools; a
model that breaks it is refused with one message naming everything that is missing.
Perturbed copies of the model (payload, arm lengths, masses, guide friction, backlash in the
drive transmissions) are made with ``mujoco.MjSpec`` so that the plant can differ from the
nominal model the controllers use.

Backlash (``Perturbation.backlash``) adds, per drive with a gap, a *motor body* ``motor{i}`` as a
child of ``carriage{i}`` on a slide joint ``motor{i}`` along the guide: its coordinate is the
motor's displacement relative to the carriage, limited to [-gap/2, gap/2] (a real dead zone:
inside it motor and carriage move freely against each other, at its ends the joint limit, a
stiff critically damped constraint, transmits the force). The drive ``drive{i}`` then acts on
the motor body from the ground, through a site transmission on site ``motor{i}`` along the
guide (gear = the guide direction), so that its reaction goes to the stator, not the carriage.
The motor's reflected mass ``motor_mass`` is moved from the carriage to the motor body, so the
total mass on the guide, and the model outside the gap, are unchanged. The coordinate 0 is the
middle of the gap, so a plant reset to a platform position starts centred.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.errors import ModelError


class MuJoCoWarning(UserWarning):
    """A warning of the MuJoCo engine (an unstable simulation, a full buffer), as a Python warning."""


def _mujoco_warning(text: str) -> None:
    warnings.warn(f"MuJoCo: {text}", MuJoCoWarning, stacklevel=2)


# MuJoCo's warnings become Python warnings (reported by the caller, filtered or recorded like any
# other) instead of lines on stderr and a MUJOCO_LOG.TXT in the working directory. MuJoCo keeps
# one warning handler per process; this module installs it once, when first imported.
mujoco.set_mju_user_warning(_mujoco_warning)

#: Folder of the shipped MJCF files: the package ``sliding_star.mjcf`` (the repository's ``mjcf/``).
MJCF_DIR = Path(str(files("sliding_star.mjcf")))
#: The default plant: the scene that includes the robot.
DEFAULT_MJCF = MJCF_DIR / "scene.xml"

LEGS = (1, 2, 3)
DRIVE_JOINTS = tuple(f"drive{i}" for i in LEGS)
ARM_JOINTS = tuple(f"arm{i}" for i in LEGS)
PLATFORM_JOINTS = ("platform_x", "platform_z")
ACTUATORS = tuple(f"drive{i}" for i in LEGS)
LOOPS = tuple(f"loop{i}" for i in LEGS)
TIP_SITES = tuple(f"arm{i}_tip" for i in LEGS)
ARM_BODIES = tuple(f"arm{i}" for i in LEGS)
CARRIAGE_BODIES = tuple(f"carriage{i}" for i in LEGS)
PLATFORM = "platform"
#: Optional motor joints/bodies/sites (present only in a plant with backlash).
MOTOR_JOINTS = tuple(f"motor{i}" for i in LEGS)
#: Time constant and damping ratio of the backlash end stops (like the loop closures, mjcf/README.md).
BACKLASH_SOLREF = (0.002, 1.0)
BACKLASH_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class Perturbation:
    """How the plant differs from the nominal MJCF (all zero: the ideal plant).

    Parameters
    ----------
    payload : float
        Mass added at the platform point [kg], >= 0.
    arm_length_delta : tuple of 3 float
        Change of each arm's length [m] (tip moved along the arm; the arm stays a uniform rod).
    carriage_mass_scale, arm_mass_scale, platform_mass_scale : float
        Factors (> 0) on the masses and inertias of the carriages, arms and platform.
    viscous_friction : tuple of 3 float
        Viscous friction coefficient on each guide [N s/m], >= 0 (MuJoCo joint damping).
    coulomb_friction : tuple of 3 float
        Coulomb friction force on each guide [N], >= 0 (MuJoCo ``frictionloss``; a soft
        constraint that creeps slowly, so it understates real stiction).
    backlash : tuple of 3 float
        Total gap (dead zone) in each drive's transmission [m], in [0, 0.01); 0: rigid.
    motor_mass : float
        Reflected mass of the motor (rotor inertia seen along the guide) [kg], in (0, 1];
        only used with backlash, taken from the carriage's mass.
    """

    payload: float = 0.0
    arm_length_delta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    carriage_mass_scale: float = 1.0
    arm_mass_scale: float = 1.0
    platform_mass_scale: float = 1.0
    viscous_friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb_friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    backlash: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor_mass: float = 0.5

    def __post_init__(self) -> None:
        for name in ("arm_length_delta", "viscous_friction", "coulomb_friction", "backlash"):
            value = tuple(float(v) for v in np.broadcast_to(getattr(self, name), (3,)))
            object.__setattr__(self, name, value)
            if not all(np.isfinite(value)):
                raise ModelError(f"perturbation {name} must be finite, got {value}")
        if not (np.isfinite(self.payload) and self.payload >= 0.0):
            raise ModelError(f"perturbation payload must be >= 0 kg, got {self.payload}")
        for name in ("carriage_mass_scale", "arm_mass_scale", "platform_mass_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0.0):
                raise ModelError(f"perturbation {name} must be > 0, got {v}")
        if not all(0.0 <= v < 0.01 for v in self.backlash):
            raise ModelError(f"perturbation backlash must lie in [0, 0.01) m, got {self.backlash}")
        if not (np.isfinite(self.motor_mass) and 0.0 < self.motor_mass <= 1.0):
            raise ModelError(f"perturbation motor_mass must lie in (0, 1] kg, got {self.motor_mass}")
        for name in ("viscous_friction", "coulomb_friction"):
            if min(getattr(self, name)) < 0.0:
                raise ModelError(f"perturbation {name} must be >= 0, got {getattr(self, name)}")
        if any(abs(v) >= 0.1 for v in self.arm_length_delta):
            raise ModelError(
                f"perturbation arm_length_delta must lie in (-0.1, 0.1) m, got {self.arm_length_delta}"
            )

    @property
    def is_ideal(self) -> bool:
        """True when the perturbation changes nothing (``motor_mass`` matters only with backlash)."""
        return self == Perturbation(motor_mass=self.motor_mass) and not self.has_backlash

    @property
    def has_backlash(self) -> bool:
        """True when some drive has a gap in its transmission."""
        return any(v > 0.0 for v in self.backlash)


def _load_spec(path: Path) -> mujoco.MjSpec:
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: MJCF file not found")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"{path}: cannot parse MJCF: {first}") from None


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"{path}: cannot compile MJCF: {first}") from None


def check_contract(model: mujoco.MjModel, source: str = "MJCF") -> None:
    """Check that a compiled model follows the Sliding Star naming contract.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled model.
    source : str
        Name of the file, used in the message.

    Raises
    ------
    ModelError
        Naming every missing element, or a wrong number of drives, in one line.
    """
    missing = []
    wanted = [
        (mujoco.mjtObj.mjOBJ_JOINT, "joint", DRIVE_JOINTS + ARM_JOINTS + PLATFORM_JOINTS),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", ACTUATORS),
        (mujoco.mjtObj.mjOBJ_BODY, "body", (PLATFORM,) + CARRIAGE_BODIES + ARM_BODIES),
        (mujoco.mjtObj.mjOBJ_SITE, "site", (PLATFORM,) + TIP_SITES),
        (mujoco.mjtObj.mjOBJ_EQUALITY, "equality", LOOPS),
    ]
    for obj, kind, names in wanted:
        for name in names:
            if mujoco.mj_name2id(model, obj, name) < 0:
                missing.append(f"{kind} '{name}'")
    if model.nu != 3:
        missing.append(f"exactly 3 drives (actuators), found {model.nu}")
    if missing:
        raise ModelError(f"{source}: not a Sliding Star model: missing " + ", ".join(missing))
    problems = []
    for name in DRIVE_JOINTS:
        j = model.joint(name)
        if j.type[0] != mujoco.mjtJoint.mjJNT_SLIDE:
            problems.append(f"joint '{name}' must be a slide joint")
    for name in ARM_JOINTS:
        if model.joint(name).type[0] != mujoco.mjtJoint.mjJNT_HINGE:
            problems.append(f"joint '{name}' must be a hinge joint")
    for name, axis in zip(PLATFORM_JOINTS, ([1.0, 0, 0], [0, 0, 1.0])):
        j = model.joint(name)
        if j.type[0] != mujoco.mjtJoint.mjJNT_SLIDE or not np.allclose(j.axis, axis):
            problems.append(f"joint '{name}' must be a slide joint along {axis}")
    n_motor = 0
    for i, name in zip(LEGS, ACTUATORS):
        a = model.actuator(name)
        if a.trntype[0] == mujoco.mjtTrn.mjTRN_SITE:
            ok = _check_motor(model, i, a)
            n_motor += 1
            if ok:
                problems.append(ok)
        elif a.trnid[0] != model.joint(name).id or not np.isclose(a.gear[0], 1.0):
            problems.append(f"actuator '{name}' must drive joint '{name}' with gear 1 "
                            f"(or site 'motor{i}' of a motor body with backlash)")
    if model.nq != model.nv or model.nv != 8 + n_motor:
        problems.append(f"the cut tree must have {8 + n_motor} joint coordinates, found nq={model.nq}, nv={model.nv}")
    for name in LOOPS:
        if model.equality(name).type[0] != mujoco.mjtEq.mjEQ_CONNECT:
            problems.append(f"equality '{name}' must be a connect")
    if problems:
        raise ModelError(f"{source}: " + "; ".join(problems))


def _check_motor(model: mujoco.MjModel, i: int, act) -> str:
    """Problem with the backlash motor of leg i ('' if none): site, body, joint and gear."""
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"motor{i}")
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"motor{i}")
    if site < 0 or joint < 0 or act.trnid[0] != site:
        return f"actuator 'drive{i}' on a site must act on site 'motor{i}' of a body with slide joint 'motor{i}'"
    body = model.site_bodyid[site]
    if (model.jnt_bodyid[joint] != body or model.body_parentid[body] != model.body(f"carriage{i}").id
            or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_SLIDE):
        return f"body of site 'motor{i}' must be a child of 'carriage{i}' on slide joint 'motor{i}'"
    axis = model.jnt_axis[model.joint(f"drive{i}").id]
    if not (np.allclose(model.jnt_axis[joint], axis) and np.allclose(act.gear[0:3], axis)
            and np.allclose(act.gear[3:6], 0.0)):
        return f"joint 'motor{i}' and the gear of actuator 'drive{i}' must lie along the guide of 'drive{i}'"
    return ""


def motor_joint_ids(model: mujoco.MjModel) -> dict[int, int]:
    """Leg number -> joint id of its backlash motor joint, for the legs that have one."""
    out = {}
    for i, name in zip(LEGS, MOTOR_JOINTS):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            out[i] = j
    return out


def _add_backlash(spec: mujoco.MjSpec, p: Perturbation, path: Path) -> None:
    """Add a motor body per drive with a gap (module docstring) and move the keyframes along."""
    before = _compile(spec, path)
    keys = [(k.name, np.asarray(k.qpos, dtype=float).copy()) for k in spec.keys]
    for k in list(spec.keys):
        spec.delete(k)
    for i, gap in zip(LEGS, p.backlash):
        if gap <= 0.0:
            continue
        carriage = spec.body(f"carriage{i}")
        if p.motor_mass >= carriage.mass:
            raise ModelError(f"{path}: perturbation motor_mass {p.motor_mass} kg must be below the "
                             f"mass of carriage{i} ({carriage.mass} kg)")
        carriage.mass = carriage.mass - p.motor_mass
        axis = np.asarray(spec.joint(f"drive{i}").axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        motor = carriage.add_body(name=f"motor{i}", pos=[0.0, 0.0, 0.0], mass=p.motor_mass,
                                  inertia=[1e-5, 1e-5, 1e-5], explicitinertial=True)
        motor.add_joint(name=f"motor{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis,
                        range=[-gap / 2.0, gap / 2.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                        solref_limit=list(BACKLASH_SOLREF), solimp_limit=list(BACKLASH_SOLIMP),
                        damping=0.0, armature=0.0, frictionloss=0.0)
        motor.add_site(name=f"motor{i}", pos=[0.0, 0.0, 0.0], size=[0.005, 0.005, 0.005])
        act = spec.actuator(f"drive{i}")
        act.trntype = mujoco.mjtTrn.mjTRN_SITE
        act.target = f"motor{i}"
        act.gear = list(axis) + [0.0, 0.0, 0.0]
    after = _compile(spec, path)
    for name, qpos in keys:  # keyframes: the old joints keep their values, motors start centred
        if qpos.size != before.nq:
            continue
        new = np.zeros(after.nq)
        for j in range(before.njnt):
            jname = mujoco.mj_id2name(before, mujoco.mjtObj.mjOBJ_JOINT, j)
            new[after.jnt_qposadr[after.joint(jname).id]] = qpos[before.jnt_qposadr[j]]
        spec.add_key(name=name, qpos=new)


def _apply(spec: mujoco.MjSpec, p: Perturbation) -> None:
    """Edit a spec in place according to a perturbation."""
    for i, delta in zip(LEGS, p.arm_length_delta):
        if delta == 0.0 and p.arm_mass_scale == 1.0:
            continue
        tip = spec.site(f"arm{i}_tip")
        body = spec.body(f"arm{i}")
        length = float(np.linalg.norm(tip.pos)) + delta
        direction = np.asarray(tip.pos) / np.linalg.norm(tip.pos)
        tip.pos = direction * length
        geom = spec.geom(f"arm{i}")
        geom.fromto = np.concatenate([np.zeros(3), direction * length])
        # Keep the arm a uniform rod of the new length: com at mid-length, I = m L^2 / 12.
        mass = body.mass * p.arm_mass_scale
        body.mass = mass
        body.ipos = direction * length / 2.0
        axial = float(np.min(body.inertia))
        body.inertia = [axial, mass * length**2 / 12.0, mass * length**2 / 12.0]
    for name in CARRIAGE_BODIES:
        body = spec.body(name)
        body.mass = body.mass * p.carriage_mass_scale
        body.inertia = np.asarray(body.inertia) * p.carriage_mass_scale
    platform = spec.body(PLATFORM)
    platform.mass = platform.mass * p.platform_mass_scale + p.payload
    platform.inertia = np.asarray(platform.inertia) * p.platform_mass_scale + p.payload * 1e-4
    for name, viscous, coulomb in zip(DRIVE_JOINTS, p.viscous_friction, p.coulomb_friction):
        joint = spec.joint(name)
        damping = np.zeros_like(np.asarray(joint.damping, dtype=float))
        damping[0] = viscous
        joint.damping = damping
        joint.frictionloss = coulomb


def load_model(path: str | Path | None = None, perturbation: Perturbation | None = None) -> mujoco.MjModel:
    """Load the Sliding Star MJCF, optionally perturbed, and check its naming contract.

    Parameters
    ----------
    path : str or Path, optional
        MJCF file; default ``mjcf/scene.xml``.
    perturbation : Perturbation, optional
        Changes applied with ``MjSpec`` before compiling (default: none).

    Returns
    -------
    mujoco.MjModel

    Raises
    ------
    ModelError
        Missing or unparsable file, or a model that breaks the naming contract.
    """
    path = Path(path) if path is not None else DEFAULT_MJCF
    spec = _load_spec(path)
    model = _compile(spec, path)
    check_contract(model, str(path))
    if perturbation is not None and not perturbation.is_ideal:
        _apply(spec, perturbation)
        if perturbation.has_backlash:
            _add_backlash(spec, perturbation, path)
        model = _compile(spec, path)
        check_contract(model, str(path))
    return model
