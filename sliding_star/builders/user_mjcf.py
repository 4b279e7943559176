"""A user's own closed-loop MJCF as the testbed runs it: its outputs, its payload and its perturbation.

Any file whose loops are closed by MuJoCo equality constraints (``connect``, ``weld``, ``joint``)
and whose drives are its actuators runs here. Its outputs y are either

- its platform joints ``platform_x``, ``platform_y``, ``platform_z`` (slides, [m]) and
  ``platform_phi`` (a hinge about -y, [rad]), those present (or those ``outputs`` names, in its
  order); or
- a site (``output_site``) and the coordinates of it that ``outputs`` names: its world position
  x, y, z [m] and, where it turns in the x-z plane, its turn phi about -y from its orientation at
  home [rad].

A site's coordinates become joint coordinates of the model by an *output body* (``OUTPUT_BODY``):
a body of negligible mass (``VIRTUAL_MASS``, its weight compensated) on three slides along x, y,
z (and, with phi, three hinges about -y, x and z), tied to the site by an equality (a connect, or
with phi a weld) and added after the file's bodies, so the file's joint coordinates keep their
places in qpos and the output body's follow. The slides named by ``outputs`` are the platform
joints ``platform_x`` ... ``platform_phi``; the others are coordinates like any other, closed with
the loops. The model then reads y as it reads any platform joints (loop closure, null space (2),
reduced model (3)-(6)); the plant deactivates the output equality and sets the output body's
coordinates from the site at every step (``sliding_star.plant.plant``). At home the output body's
coordinates are the site's (the home keyframe extended by them): x, y, z its position, phi and
the other turns 0.

A payload sits in a body of its own (``PAYLOAD_BODY``, no joint) at the output point: the output
site, or the origin of the platform joints' body; ``platform_mass_scale`` scales the mass and
inertia of the body that carries it.

Backlash (``FilePerturbation.backlash``) is built as on the family's robots
(``sliding_star.builders.robot_perturbation``): per drive with a gap a motor body
``sliding_star_motor{i}`` in the driven body (the body of the drive's joint, which must be that
body's first joint) on a joint along (about) the drive's axis, limited to [-gap/2, gap/2] with the
family's stiff end stops, the actuator moved to a site transmission on the motor. A prismatic
drive's motor takes ``motor_mass`` from the driven body and sits at its centre of mass; a rotary
drive's motor sits on the axis with the rotor inertia ``motor_inertia`` about it, taken from the
joint's armature if that holds it, else from the driven body's moment about the axis (the axis
then a principal axis of that body's inertia along a body axis; on a thin link, whose moments
would no longer be a valid inertia, a moment about another axis is lowered to the largest valid
one, by at most motor_inertia). The true model is the plant's rigid twin (every motor welded to its body, the
actuators back on their joints); the home keyframe gets the motors at the middle of their gaps.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.builders import mjcf_files
from sliding_star.builders.robot_perturbation import (MAX_BACKLASH, MOTOR_SIDE_INERTIA, ROTOR_MASS, Interval,
                                                       check_fields)
from sliding_star.builders.sliding_star_mjcf import BACKLASH_SOLIMP, BACKLASH_SOLREF
from sliding_star.errors import ModelError, ParameterError

__all__ = ["ORIENTATION_OUTPUTS", "OUTPUT_BODY", "OUTPUT_NAMES", "OUTPUT_UNITS", "PAYLOAD_BODY", "PLATFORM_JOINTS",
           "POSITION_OUTPUTS", "VIRTUAL_MASS", "FileModels", "FilePerturbation", "build", "check_output_names",
           "home_of", "motor_name", "platform_body", "platform_outputs"]

#: Name of the output body, its site and its equality (reserved).
OUTPUT_BODY = "sliding_star_output"
#: Name of the payload's body (reserved).
PAYLOAD_BODY = "sliding_star_payload"
#: The output coordinates a platform can have, in the order platform joints are taken.
OUTPUT_NAMES = ("x", "y", "z", "phi")
POSITION_OUTPUTS = ("x", "y", "z")
ORIENTATION_OUTPUTS = ("phi",)
#: Units of the outputs and the platform joint of each.
OUTPUT_UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad"}
PLATFORM_JOINTS = {name: f"platform_{name}" for name in OUTPUT_NAMES}
#: Mass [kg] and inertia [kg m^2] of the output body (below any rounding of the reduced model (3)).
VIRTUAL_MASS = 1e-12
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: The output body's hinges with phi: the turn about -y first, then about x and z.
_TURNS = (("phi", (0.0, -1.0, 0.0)), ("rx", (1.0, 0.0, 0.0)), ("rz", (0.0, 0.0, 1.0)))


def home_of(model: mujoco.MjModel) -> np.ndarray:
    """The home configuration of a model ``build`` compiled (its keyframe ``home``)."""
    return np.asarray(model.key(mjcf_files.HOME_KEY).qpos, dtype=float).copy()


def check_output_names(outputs: object, source: str) -> tuple[str, ...]:
    """Output names as a tuple of distinct names of ``OUTPUT_NAMES``; ``ModelError`` otherwise."""
    names = (outputs,) if isinstance(outputs, str) else outputs
    try:
        names = tuple(names)  # type: ignore[arg-type]
    except TypeError:
        raise ModelError(f"{source}: outputs must be a list of names among {', '.join(OUTPUT_NAMES)}, "
                         f"got {outputs!r}") from None
    unknown = [n for n in names if n not in OUTPUT_NAMES]
    if unknown or not names:
        what = f"unknown output {unknown[0]!r}" if unknown else "no output"
        raise ModelError(f"{source}: outputs: {what}; an output is one of {', '.join(OUTPUT_NAMES)} "
                         "(x, y, z [m] and phi [rad], the turn about -y)")
    if len(set(names)) != len(names):
        raise ModelError(f"{source}: outputs: {list(names)} names an output twice")
    return names  # type: ignore[return-value]


def platform_outputs(model: mujoco.MjModel) -> tuple[str, ...]:
    """The outputs whose platform joints the model has, in the order of ``OUTPUT_NAMES``."""
    return tuple(n for n in OUTPUT_NAMES if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, PLATFORM_JOINTS[n]) >= 0)


def platform_body(model: mujoco.MjModel) -> int:
    """The body a payload is added to: the body of the output site (through the output
    equality), else of the platform joints, else the body named ``platform``; -1 if none."""
    eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OUTPUT_BODY)
    if eq >= 0:
        return int(model.site_bodyid[model.eq_obj1id[eq]])
    for name in PLATFORM_JOINTS.values():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            return int(model.jnt_bodyid[j])
    return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "platform"))


def _quat_of(xmat: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=float).reshape(-1))
    return q


def _output_body(spec: mujoco.MjSpec, model: mujoco.MjModel, home: np.ndarray, site: str,
                 outputs: tuple[str, ...], source: str) -> np.ndarray:
    """Add the output body tied to ``site`` (module docstring); returns its home coordinates."""
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
        known = ", ".join(f"'{n}'" for n in names if n) or "none"
        raise ModelError(f"{source}: output_site '{site}': the file has no site of that name (its sites: {known})")
    present = platform_outputs(model)
    if present:
        raise ModelError(f"{source}: output_site '{site}': the file also has platform joints "
                         f"({', '.join(PLATFORM_JOINTS[n] for n in present)}); give the outputs by one or the other")
    if model.body_weldid[model.site_bodyid[sid]] == 0:
        raise ModelError(f"{source}: output_site '{site}': its body does not move (it is fixed to the world)")
    data = mujoco.MjData(model)
    data.qpos[:] = home
    mujoco.mj_kinematics(model, data)
    position = data.site_xpos[sid].copy()
    turns = any(n in ORIENTATION_OUTPUTS for n in outputs)
    body = spec.worldbody.add_body(name=OUTPUT_BODY, pos=position.tolist(), mass=VIRTUAL_MASS,
                                   inertia=[VIRTUAL_MASS] * 3, explicitinertial=True, gravcomp=1.0)
    coordinates = []
    for axis, value in zip(POSITION_OUTPUTS, position.tolist()):
        name = PLATFORM_JOINTS[axis] if axis in outputs else f"{OUTPUT_BODY}_{axis}"
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(_AXES[axis]), ref=value)
        coordinates.append(value)  # the absolute coordinate (the slide's ref is the home position)
    if turns:
        for turn, axis in _TURNS:
            name = PLATFORM_JOINTS[turn] if turn in outputs else f"{OUTPUT_BODY}_{turn}"
            body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis))
            coordinates.append(0.0)
    # the output site: the site's frame at home (so that a weld holds at the home coordinates)
    body.add_site(name=OUTPUT_BODY, pos=[0.0, 0.0, 0.0], quat=_quat_of(data.site_xmat[sid]).tolist(),
                  size=[0.002, 0.002, 0.002])
    kind = mujoco.mjtEq.mjEQ_WELD if turns else mujoco.mjtEq.mjEQ_CONNECT
    spec.add_equality(name=OUTPUT_BODY, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, name1=site, name2=OUTPUT_BODY)
    return np.array(coordinates, dtype=float)


def _output_point(spec: mujoco.MjSpec, model: mujoco.MjModel, site: str | None) -> tuple[mujoco.MjsBody, list[float]]:
    """The body carrying the output point and the point in its frame: the output site's, or the
    origin of the platform joints' body."""
    if site is not None:
        s = spec.site(site)
        return s.parent, list(np.asarray(s.pos, dtype=float))
    body = platform_body(model)
    if body < 0:
        raise ModelError("no platform body (platform joints or an output site) to carry a payload")
    return spec.body(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)), [0.0, 0.0, 0.0]


#: The intervals of FilePerturbation's fields: numbers, then per-drive values (motor_mass and
#: motor_inertia are checked against the driven body too, where a motor is added).
FILE_NUMBERS = {"payload": Interval(0.0, unit="kg"), "platform_mass_scale": Interval(0.0, lo_open=True),
                "motor_mass": Interval(0.0, lo_open=True), "motor_inertia": Interval(0.0, lo_open=True)}
FILE_PER_DRIVE = {"viscous_friction": Interval(0.0), "coulomb_friction": Interval(0.0),
                  "backlash": Interval(0.0, MAX_BACKLASH)}


@dataclass(frozen=True)
class FilePerturbation:
    """How the plant of a user's file differs from the file (all zero: the file as it is).

    Parameters
    ----------
    payload : float
        Mass added at the output point [kg], >= 0 (a body of its own, 1e-4 kg m^2 per kg).
    platform_mass_scale : float
        Factor (> 0) on the mass and inertia of the body carrying the output point.
    viscous_friction, coulomb_friction : float or tuple of float
        Viscous friction [N s/m or N m s/rad] and Coulomb friction [N or N m] of each drive's
        joint (MuJoCo damping and frictionloss), >= 0: one value, or one per drive.
    backlash : float or tuple of float
        Total gap in each drive's transmission [m or rad], in [0, 0.01) (module docstring).
    motor_mass : float
        Reflected motor mass of a prismatic drive [kg], taken from its driven body (with backlash).
    motor_inertia : float
        Rotor inertia of a rotary drive about its axis [kg m^2], taken from its driven body.
    """

    payload: float = 0.0
    platform_mass_scale: float = 1.0
    viscous_friction: float | tuple[float, ...] = 0.0
    coulomb_friction: float | tuple[float, ...] = 0.0
    backlash: float | tuple[float, ...] = 0.0
    motor_mass: float = 0.5
    motor_inertia: float = 0.002

    def __post_init__(self) -> None:
        check_fields(self, FILE_NUMBERS, FILE_PER_DRIVE)  # the values as given (per_drive reads them)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """Its fields: the ``[plant]`` keys of a user's file that edit its MJCF."""
        return tuple(f.name for f in fields(cls))

    def per_drive(self, name: str, drives: int, source: str) -> np.ndarray:
        """The per-drive field ``name`` as ``drives`` values (one value broadcast)."""
        values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
        if values.size == 1:
            return np.full(drives, float(values[0]))
        if values.size != drives:
            raise ParameterError(f"{source}: perturbation {name} needs 1 or {drives} values (one per drive), "
                                 f"got {values.size}")
        return values


def _perturb(spec: mujoco.MjSpec, model: mujoco.MjModel, p: FilePerturbation, site: str | None, source: str) -> None:
    """Edit the spec by a perturbation: drive friction, the platform body's mass, the payload body."""
    viscous = p.per_drive("viscous_friction", model.nu, source)
    coulomb = p.per_drive("coulomb_friction", model.nu, source)
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue  # refused by the model's contract
        joint = spec.joint(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a, 0])))
        damping = np.zeros_like(np.asarray(joint.damping, dtype=float))
        damping[0] = viscous[a]
        joint.damping = damping
        joint.frictionloss = float(coulomb[a])
    body, point = _output_point(spec, model, site)
    if p.platform_mass_scale != 1.0:
        b = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body.name))
        body.mass = float(model.body_mass[b]) * p.platform_mass_scale
        body.inertia = (np.asarray(model.body_inertia[b]) * p.platform_mass_scale).tolist()
        body.ipos, body.iquat = model.body_ipos[b].tolist(), model.body_iquat[b].tolist()
        body.explicitinertial = True
    # The payload's body (no joint): its mass is the payload, changed by the plant's payload events.
    body.add_body(name=PAYLOAD_BODY, pos=point, mass=p.payload, inertia=[p.payload * 1e-4] * 3, explicitinertial=True)
    for a, gap in enumerate(p.per_drive("backlash", model.nu, source), start=1):
        if gap > 0.0:
            _add_motor(spec, model, a, float(gap), p, source)


def motor_name(drive: int) -> str:
    """Name of the motor body, joint and site of drive ``drive`` (1..nu) with backlash."""
    return f"sliding_star_motor{drive}"


def _add_motor(spec: mujoco.MjSpec, model: mujoco.MjModel, drive: int, gap: float, p: FilePerturbation,
               source: str) -> None:
    """The motor body of one drive in a dead zone of +-gap/2 (module docstring).

    Long: the checks and the mass taken from the driven body differ by the drive's kind.
    """
    a = drive - 1
    j = int(model.actuator_trnid[a, 0])
    jname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
    b = int(model.jnt_bodyid[j])
    where = f"{source}: backlash of actuator {drive} (joint '{jname}')"
    if int(model.body_jntadr[b]) != j:
        raise ParameterError(f"{where}: the drive's joint must be the first joint of its body")
    body, joint = spec.body(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)), spec.joint(jname)
    axis = np.asarray(model.jnt_axis[j], dtype=float)
    inertia = np.asarray(model.body_inertia[b], dtype=float).copy()
    body.mass, body.ipos, body.iquat = float(model.body_mass[b]), model.body_ipos[b].tolist(), model.body_iquat[b].tolist()
    body.explicitinertial = True
    gear = float(model.actuator_gear[a, 0])
    if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE):
        if p.motor_mass >= body.mass:
            raise ParameterError(f"{where}: motor_mass {p.motor_mass} kg must be below its body's mass {body.mass:g} kg")
        body.mass = body.mass - p.motor_mass
        kind, pos, mass, motor_inertia = mujoco.mjtJoint.mjJNT_SLIDE, model.body_ipos[b].tolist(), p.motor_mass, [MOTOR_SIDE_INERTIA] * 3
        transmission = list(gear * axis) + [0.0, 0.0, 0.0]
    else:
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.body_iquat[b])
        principal = rot.reshape(3, 3).T @ axis  # the axis in the body's principal frame
        k = int(np.argmax(np.abs(principal)))
        along = int(np.argmax(np.abs(axis)))
        if abs(abs(principal[k]) - 1.0) > 1e-9 or abs(abs(axis[along]) - 1.0) > 1e-9:
            raise ParameterError(f"{where}: the drive's axis must lie along a body axis and a principal axis of its "
                                 "body's inertia")
        dof = int(model.jnt_dofadr[j])
        if model.dof_armature[dof] >= p.motor_inertia:  # the reflected rotor inertia is the armature's
            joint.armature = float(model.dof_armature[dof]) - p.motor_inertia
        else:
            inertia[k] -= p.motor_inertia
            for i in (k + 1) % 3, (k + 2) % 3:  # a thin link (I_k + I_other < I_i): I_i down to a valid tensor
                inertia[i] = min(inertia[i], inertia[k] + inertia[3 - k - i])
            valid = all(inertia[i] + inertia[(i + 1) % 3] >= inertia[(i + 2) % 3] for i in range(3))
            if inertia[k] <= 0.0 or not valid:
                raise ParameterError(f"{where}: motor_inertia {p.motor_inertia:g} kg m^2 cannot be taken from its body's "
                                     f"inertia {model.body_inertia[b].round(8).tolist()} kg m^2 about the axis (what "
                                     "remains is no inertia): give the joint an armature of at least motor_inertia, "
                                     "or a smaller motor_inertia")
        kind, pos, mass = mujoco.mjtJoint.mjJNT_HINGE, model.jnt_pos[j].tolist(), ROTOR_MASS
        motor_inertia = [p.motor_inertia / 2.0] * 3  # a thin disk about the axis
        motor_inertia[along] = p.motor_inertia
        transmission = [0.0, 0.0, 0.0] + list(gear * axis)
    body.inertia = inertia.tolist()
    name = motor_name(drive)
    motor = body.add_body(name=name, pos=pos, mass=mass, inertia=motor_inertia, explicitinertial=True)
    motor.add_joint(name=name, type=kind, axis=axis.tolist(), range=[-gap / 2.0, gap / 2.0],
                    limited=mujoco.mjtLimited.mjLIMITED_TRUE, solref_limit=list(BACKLASH_SOLREF),
                    solimp_limit=list(BACKLASH_SOLIMP), damping=0.0, armature=0.0, frictionloss=0.0)
    motor.add_site(name=name, pos=[0.0, 0.0, 0.0], size=[0.005, 0.005, 0.005])
    act = spec.actuator(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a))
    act.trntype, act.target, act.gear = mujoco.mjtTrn.mjTRN_SITE, name, transmission


def _rigid_twin(spec: mujoco.MjSpec, model: mujoco.MjModel) -> None:
    """Weld every motor body to its driven body and put its actuator back on its joint."""
    for a in range(model.nu):
        name = motor_name(a + 1)
        if spec.body(name) is None:
            continue
        j = int(model.actuator_trnid[a, 0])
        act = spec.actuator(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a))
        act.trntype, act.target = mujoco.mjtTrn.mjTRN_JOINT, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        act.gear = [float(model.actuator_gear[a, 0]), 0.0, 0.0, 0.0, 0.0, 0.0]
        spec.add_equality(name=f"{name}_rigid", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                          name1=name, name2=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.jnt_bodyid[j])),
                          solref=[0.002, 1.0], solimp=[0.9999, 0.9999, 0.001, 0.5, 2.0])


@dataclass(frozen=True)
class FileModels:
    """A user's file compiled for the testbed.

    Attributes
    ----------
    model : mujoco.MjModel
        The file with its output body (if outputs come from a site), its payload body and the
        perturbation; its one keyframe is ``home``.
    home : ndarray, shape (nq,)
        The home configuration of ``model`` (the file's keyframe ``home`` or qpos0, with the
        output body's home coordinates; ``model``'s keyframe ``home``).
    outputs : tuple of str
        The outputs (names of ``OUTPUT_NAMES``), in the order of y.
    file_nq : int
        Joint coordinates of the file itself (those of the output body follow).
    """

    model: mujoco.MjModel
    home: np.ndarray
    outputs: tuple[str, ...]
    file_nq: int


def _by_name(before: mujoco.MjModel, qpos: np.ndarray, after: mujoco.MjModel) -> np.ndarray:
    """A configuration of ``before`` in the coordinates of ``after`` (joints matched by name; new
    joints, the motors, at 0)."""
    out = np.zeros(after.nq)
    for j in range(before.njnt):
        name = mujoco.mj_id2name(before, mujoco.mjtObj.mjOBJ_JOINT, j)
        out[after.jnt_qposadr[after.joint(name).id]] = qpos[before.jnt_qposadr[j]]
    return out


def _outputs(spec: mujoco.MjSpec, model: mujoco.MjModel, home: np.ndarray, output_site: str | None, outputs: object,
             source: str) -> tuple[tuple[str, ...], np.ndarray]:
    """The outputs (an output body added for a site) and the home with its coordinates."""
    if output_site is not None:
        if outputs is None:
            raise ModelError(f"{source}: output_site '{output_site}' needs outputs, the site's coordinates to "
                             "control (such as [\"x\", \"z\"])")
        names = check_output_names(outputs, source)
        return names, np.concatenate([home, _output_body(spec, model, home, output_site, names, source)])
    present = platform_outputs(model)
    names = present if outputs is None else check_output_names(outputs, source)
    missing = [n for n in names if n not in present]
    if missing or not names:
        have = ", ".join(PLATFORM_JOINTS[n] for n in present) or "none"
        raise ModelError(f"{source}: outputs: {'no platform joint' if not names else repr(missing[0])} - the file's "
                         f"platform joints are {have}; name its outputs by platform joints "
                         f"(platform_x, platform_y, platform_z, platform_phi) or give output_site")
    return names, home


def build(path: str | Path, output_site: str | None = None, outputs: object = None,
          perturbation: FilePerturbation | None = None, twin: bool = False) -> FileModels:
    """Compile a user's MJCF file with its outputs (module docstring), payload body and perturbation.

    Parameters
    ----------
    path : str or Path
        The MJCF file.
    output_site : str, optional
        The site whose coordinates are the outputs (default: the platform joints).
    outputs : sequence of str, optional
        The outputs, names of ``OUTPUT_NAMES`` (required with ``output_site``; default: every
        platform joint of the file).
    perturbation : FilePerturbation, optional
    twin : bool
        The plant's rigid twin (with backlash: the motors welded, the actuators on their joints).

    Raises
    ------
    ModelError
        A file MuJoCo cannot load, a bad home keyframe, a missing output site, outputs that are
        unknown or not platform joints of the file (one line naming the file and the element).
    ParameterError
        A perturbation the file cannot take (backlash on a drive whose body it does not fit).
    """
    source = str(path)
    spec = mjcf_files.read_spec(path)
    model, home, _ = mjcf_files.compile_with_home(spec, source)
    for name in (OUTPUT_BODY, PAYLOAD_BODY):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0:
            raise ModelError(f"{source}: body '{name}': the name is reserved for the testbed, rename it")
    names, home = _outputs(spec, model, home, output_site, outputs, source)
    for key in list(spec.keys):  # the keyframes no longer fit the coordinates: home alone is kept
        spec.delete(key)
    with_outputs = mjcf_files.compile_spec(spec, source)
    _perturb(spec, model, perturbation or FilePerturbation(), output_site, source)
    if twin:
        _rigid_twin(spec, model)
    compiled = mjcf_files.compile_spec(spec, source)
    full_home = _by_name(with_outputs, home, compiled)
    spec.add_key(name=mjcf_files.HOME_KEY, qpos=full_home.tolist())
    compiled = mjcf_files.compile_spec(spec, source)
    return FileModels(model=compiled, home=full_home, outputs=names, file_nq=int(model.nq))
