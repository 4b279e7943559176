"""Loading the Sliding Star MJCF, checking its naming contract, and perturbing it.

The names below are a contract used by the kinematics, the plant, the tests and the tools; a
model that breaks it is refused with one message naming everything that is missing.
Perturbed copies of the model (payload, arm lengths, masses, guide friction) are made with
``mujoco.MjSpec`` so that the plant can differ from the nominal model the controllers use.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.errors import ModelError

#: Folder of the shipped MJCF files (``mjcf/`` beside the packages, in a checkout and installed).
MJCF_DIR = Path(__file__).resolve().parent.parent / "mjcf"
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
    """

    payload: float = 0.0
    arm_length_delta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    carriage_mass_scale: float = 1.0
    arm_mass_scale: float = 1.0
    platform_mass_scale: float = 1.0
    viscous_friction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb_friction: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("arm_length_delta", "viscous_friction", "coulomb_friction"):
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
        for name in ("viscous_friction", "coulomb_friction"):
            if min(getattr(self, name)) < 0.0:
                raise ModelError(f"perturbation {name} must be >= 0, got {getattr(self, name)}")
        if any(abs(v) >= 0.1 for v in self.arm_length_delta):
            raise ModelError(
                f"perturbation arm_length_delta must lie in (-0.1, 0.1) m, got {self.arm_length_delta}"
            )

    @property
    def is_ideal(self) -> bool:
        """True when the perturbation changes nothing."""
        return self == Perturbation()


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
    for name in ACTUATORS:
        a = model.actuator(name)
        if a.trnid[0] != model.joint(name).id or not np.isclose(a.gear[0], 1.0):
            problems.append(f"actuator '{name}' must drive joint '{name}' with gear 1")
    if model.nq != model.nv or model.nv != 8:
        problems.append(f"the cut tree must have 8 joint coordinates, found nq={model.nq}, nv={model.nv}")
    for name in LOOPS:
        if model.equality(name).type[0] != mujoco.mjtEq.mjEQ_CONNECT:
            problems.append(f"equality '{name}' must be a connect")
    if problems:
        raise ModelError(f"{source}: " + "; ".join(problems))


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
        model = _compile(spec, path)
    return model
