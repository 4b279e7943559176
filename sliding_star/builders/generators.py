"""A family of redundantly actuated parallel robots generated from parameters with MjSpec.

Every robot follows the naming contract of ``sliding_star.model.mjcf_model``: the loops are cut at
the platform and closed by ``<connect>`` equalities ``loop{i}``; the platform body ``platform``
sits on the slide joints ``platform_x``, ``platform_z`` (and ``platform_y`` when it moves in
space, the hinge ``platform_phi`` when it also turns); the drives are the actuated joints
``drive{i}`` with motors ``drive{i}`` (gear 1). The planar robots move in the plane x-z, z up,
every hinge axis -y (angles grow counter-clockwise from +x towards +z); SI units, joint ``ref``
values at the home configuration so that ``qpos0`` is home. The solver
settings are those of the shipped Sliding Star for tight loop closure (mjcf/README.md): RK4 at
dt = 0.5 ms, Newton with tolerance 1e-12, loop ``solref = (0.002, 1)``,
``solimp = (0.9999, 0.9999, 0.001, 0.5, 2)``; collisions off.

Robots:

- ``PrismaticStar``: n prismatic guides in a star, each carriage with an arm to the platform
  point (2-DOF platform). Its default is Sliding Star (three guides at 90, 210, 330 deg);
  ``STAR4`` has four guides (two drives redundant).
- ``RotaryPlatform``: a platform with position and orientation (x, z, phi: 3 DOF) on n legs of
  two links each, the first link turned by a rotary drive at the base, the second link's tip on
  a hinge at the platform's anchor point ``anchor{i}`` (joints ``drive{i}``, ``elbow{i}``).
- ``LinearDelta``: a platform that moves in space without turning (x, y, z: 3 DOF) under n
  vertical columns (a linear delta); on each column a carriage (prismatic drive ``drive{i}``
  along +z) carries an arm on a universal joint (hinges ``arm{i}_swing`` and ``arm{i}_tilt``)
  whose tip meets the platform's anchor ``anchor{i}`` in a spherical joint (the ``<connect>``).
  The platform sits on the three slides: it translates as a delta's parallelograms keep it,
  the parallelograms themselves not modelled. ``DELTA4`` has four columns (one drive redundant).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.errors import ModelError, ParameterError

#: Loop-closure impedance and reference of the shipped Sliding Star (mjcf/README.md).
LOOP_SOLREF = (0.002, 1.0)
LOOP_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Axis of every hinge (angles counter-clockwise from +x towards +z).
HINGE_AXIS = (0.0, -1.0, 0.0)
#: Extent of the written scenes' view (``<statistic extent>``) [m].
SCENE_EXTENT = 0.8

_SCENE = """<mujoco model="{name}_scene">
  <include file="{name}.xml"/>
  <statistic center="0 0 0" extent="{extent}"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="0" offwidth="1280" offheight="960"/>
  </visual>
  <worldbody>
    <light name="key" pos="0 -1.5 1.0" dir="0 1 -0.6" directional="true"/>
    <camera name="front" pos="0 -1.8 0" xyaxes="1 0 0  0 0 1" fovy="45"/>
  </worldbody>
</mujoco>
"""


@dataclass(frozen=True)
class PrismaticStar:
    """Parameters of a star of prismatic guides driving a platform point (x, z).

    Parameters
    ----------
    name : str
        Model name (and file stem of the written MJCF).
    guide_angles : tuple of float
        Direction of each guide in the x-z plane, from +x towards +z [deg]; one drive each.
    offset : float
        Sideways offset of each guide from the ray through the origin [m] (to its left).
    arm_length : float
        Arm length, carriage hinge to tip [m]; must exceed ``offset``.
    stroke : float
        Drive range either side of the home position [m].
    carriage_mass, arm_mass, platform_mass : float
        Masses [kg]; the arm is a uniform rod (I = m L^2 / 12 about its centre).
    force_limit : float
        Largest drive force magnitude [N].
    """

    name: str = "sliding_star"
    guide_angles: tuple[float, ...] = (90.0, 210.0, 330.0)
    offset: float = 0.20
    arm_length: float = 0.45
    stroke: float = 0.25
    carriage_mass: float = 1.5
    arm_mass: float = 0.6
    platform_mass: float = 0.8
    force_limit: float = 150.0

    def __post_init__(self) -> None:
        if len(self.guide_angles) < 3:
            raise ParameterError(f"guide_angles needs at least 3 guides, got {len(self.guide_angles)}")
        if not 0.0 <= self.offset < self.arm_length:
            raise ParameterError(f"offset must lie in [0, arm_length), got {self.offset}")
        for field in ("arm_length", "stroke", "carriage_mass", "arm_mass", "platform_mass", "force_limit"):
            if not getattr(self, field) > 0.0:
                raise ParameterError(f"{field} must be > 0, got {getattr(self, field)}")

    @property
    def home_drive(self) -> float:
        """Drive position at home, sqrt(L^2 - d^2) [m]."""
        return float(np.sqrt(self.arm_length**2 - self.offset**2))


@dataclass(frozen=True)
class RotaryPlatform:
    """Parameters of a platform (x, z, phi) on legs of two links with rotary drives at the base.

    Parameters
    ----------
    name : str
        Model name (and file stem of the written MJCF).
    leg_angles : tuple of float
        Direction of each leg's base point and platform anchor from the centre [deg].
    base_radius, anchor_radius : float
        Distance of the base hinges from the origin and of the anchors from the platform centre [m].
    upper_length, lower_length : float
        Lengths of the driven link and of the link to the platform [m].
    elbow_sign : float
        +1 or -1: the side to which every elbow bends (the assembly mode).
    upper_mass, lower_mass : float
        Link masses [kg] (uniform rods).
    platform_mass, platform_inertia : float
        Platform mass [kg] and moment of inertia about its hinge axis [kg m^2].
    torque_limit : float
        Largest drive torque magnitude [N m].
    """

    name: str = "rotary_platform"
    leg_angles: tuple[float, ...] = (45.0, 135.0, 225.0, 315.0)
    base_radius: float = 0.5
    anchor_radius: float = 0.08
    upper_length: float = 0.3
    lower_length: float = 0.35
    elbow_sign: float = 1.0
    upper_mass: float = 0.5
    lower_mass: float = 0.4
    platform_mass: float = 1.0
    platform_inertia: float = 0.005
    torque_limit: float = 40.0

    def __post_init__(self) -> None:
        if len(self.leg_angles) < 4:
            raise ParameterError(f"leg_angles needs at least 4 legs for 3 DOF with redundancy, got {len(self.leg_angles)}")
        reach = self.base_radius - self.anchor_radius
        if not abs(self.upper_length - self.lower_length) < reach < self.upper_length + self.lower_length:
            raise ParameterError(f"the links ({self.upper_length}, {self.lower_length}) m cannot span "
                                 f"base_radius - anchor_radius = {reach} m at home")
        if self.elbow_sign not in (1.0, -1.0):
            raise ParameterError(f"elbow_sign must be +1 or -1, got {self.elbow_sign}")
        for field in ("upper_mass", "lower_mass", "platform_mass", "platform_inertia", "torque_limit"):
            if not getattr(self, field) > 0.0:
                raise ParameterError(f"{field} must be > 0, got {getattr(self, field)}")


@dataclass(frozen=True)
class LinearDelta:
    """Parameters of a linear delta: a translating platform (x, y, z) under vertical columns.

    Parameters
    ----------
    name : str
        Model name (and file stem of the written MJCF).
    column_angles : tuple of float
        Direction of each column (and of the platform anchor below it) from the z axis, from +x
        towards +y [deg]; one drive each.
    column_radius, anchor_radius : float
        Distance of the columns from the z axis and of the anchors from the platform centre [m].
    arm_length : float
        Arm length, carriage joint to tip [m]; must exceed column_radius - anchor_radius.
    stroke : float
        Drive range either side of the home position [m].
    carriage_mass, arm_mass, platform_mass : float
        Masses [kg]; the arm is a uniform rod (I = m L^2 / 12 about its centre).
    force_limit : float
        Largest drive force magnitude [N].
    """

    name: str = "delta4"
    column_angles: tuple[float, ...] = (45.0, 135.0, 225.0, 315.0)
    column_radius: float = 0.38
    anchor_radius: float = 0.08
    arm_length: float = 0.45
    stroke: float = 0.2
    carriage_mass: float = 1.5
    arm_mass: float = 0.3
    platform_mass: float = 0.8
    force_limit: float = 150.0

    def __post_init__(self) -> None:
        if len(self.column_angles) < 4:
            raise ParameterError(f"column_angles needs at least 4 columns for 3 DOF with redundancy, "
                                 f"got {len(self.column_angles)}")
        if not 0.0 <= self.anchor_radius < self.column_radius:
            raise ParameterError(f"anchor_radius must lie in [0, column_radius), got {self.anchor_radius}")
        if not self.arm_length > self.column_radius - self.anchor_radius:
            raise ParameterError(f"arm_length must exceed column_radius - anchor_radius = "
                                 f"{self.column_radius - self.anchor_radius} m, got {self.arm_length}")
        for field in ("stroke", "carriage_mass", "arm_mass", "platform_mass", "force_limit"):
            if not getattr(self, field) > 0.0:
                raise ParameterError(f"{field} must be > 0, got {getattr(self, field)}")

    @property
    def home_drive(self) -> float:
        """Drive position (carriage height above the platform) at home, sqrt(L^2 - (R - r)^2) [m]."""
        return float(np.sqrt(self.arm_length**2 - (self.column_radius - self.anchor_radius)**2))


Parameters = PrismaticStar | RotaryPlatform | LinearDelta

#: The robots of the family by name.
ROBOTS: dict[str, Parameters] = {
    "sliding_star": PrismaticStar(),
    "star4": PrismaticStar(name="star4", guide_angles=(45.0, 135.0, 225.0, 315.0)),
    "rotary_platform": RotaryPlatform(),
    "delta4": LinearDelta(),
}


def output_names(params: Parameters) -> tuple[str, ...]:
    """The platform coordinates of a robot of the family: (x, z), (x, z, phi) or (x, y, z)."""
    if isinstance(params, RotaryPlatform):
        return ("x", "z", "phi")
    if isinstance(params, LinearDelta):
        return ("x", "y", "z")
    return ("x", "z")


def legs(params: Parameters) -> int:
    """Number of legs (= drives) of a robot of the family."""
    if isinstance(params, PrismaticStar):
        return len(params.guide_angles)
    return len(params.leg_angles if isinstance(params, RotaryPlatform) else params.column_angles)


def _xz(v) -> list[float]:
    return [float(v[0]), 0.0, float(v[1])]


def _unit(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


def _frame(angle: float) -> list[float]:
    """xyaxes of a frame turned by ``angle`` about -y (its x axis at ``angle`` in the x-z plane)."""
    return [np.cos(angle), 0.0, np.sin(angle), 0.0, 1.0, 0.0]


def _rod(body: mujoco.MjsBody, mass: float, length: float) -> None:
    """A uniform rod along the body's x axis: com at mid-length, I = m L^2 / 12."""
    body.mass = mass
    body.ipos = [length / 2.0, 0.0, 0.0]
    body.inertia = [1e-5, mass * length**2 / 12.0, mass * length**2 / 12.0]
    body.explicitinertial = True


def _new_spec(name: str) -> mujoco.MjSpec:
    """An empty spec with the conventions and solver settings of the family."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = 0.0005
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = 100
    spec.option.tolerance = 1e-12
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return spec


def _platform(spec: mujoco.MjSpec, mass: float, inertia: float, turns: bool, spatial: bool = False) -> mujoco.MjsBody:
    body = spec.worldbody.add_body(name="platform", pos=[0.0, 0.0, 0.0])
    body.mass = mass
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = [inertia, inertia, inertia]
    body.explicitinertial = True
    body.add_joint(name="platform_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0])
    if spatial:
        body.add_joint(name="platform_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 1.0, 0.0])
    body.add_joint(name="platform_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0])
    if turns:
        body.add_joint(name="platform_phi", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(HINGE_AXIS))
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.025, 0, 0], rgba=[0.8, 0.15, 0.15, 1],
                  contype=0, conaffinity=0)
    body.add_site(name="platform", pos=[0.0, 0.0, 0.0], size=[0.008, 0, 0])
    return body


def _loop(spec: mujoco.MjSpec, i: int, tip: str, anchor: str) -> None:
    spec.add_equality(name=f"loop{i}", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE,
                      name1=tip, name2=anchor, solref=list(LOOP_SOLREF), solimp=list(LOOP_SOLIMP))


def _motor(spec: mujoco.MjSpec, i: int, limit: float) -> None:
    spec.add_actuator(name=f"drive{i}", target=f"drive{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gear=[1.0, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                      ctrlrange=[-limit, limit])


def _star_spec(p: PrismaticStar) -> mujoco.MjSpec:
    """The spec of a prismatic star: carriage on guide i, arm from its hinge to the platform point."""
    spec = _new_spec(p.name)
    q0, home = p.home_drive, []
    for i, angle in enumerate(np.radians(p.guide_angles), start=1):
        e = _unit(angle)
        foot = p.offset * np.array([-e[1], e[0]])  # guide foot, to the left of the ray
        hinge = foot + q0 * e
        arm = float(np.arctan2(-hinge[1], -hinge[0]))  # arm points from the hinge to the origin
        spec.worldbody.add_geom(name=f"rail{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0, 0],
                                fromto=_xz(foot + 0.1 * e) + _xz(foot + 0.7 * e), contype=0, conaffinity=0,
                                rgba=[0.55, 0.57, 0.6, 1])
        carriage = spec.worldbody.add_body(name=f"carriage{i}", pos=_xz(hinge))
        carriage.mass, carriage.inertia, carriage.explicitinertial = p.carriage_mass, [0.001] * 3, True
        carriage.ipos = [0.0, 0.0, 0.0]
        carriage.add_joint(name=f"drive{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=_xz(e), ref=q0,
                           range=[q0 - p.stroke, q0 + p.stroke], limited=mujoco.mjtLimited.mjLIMITED_TRUE)
        carriage.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.03, 0.025], contype=0, conaffinity=0,
                          xyaxes=_frame(angle), rgba=[0.2, 0.35, 0.7, 1])
        body = carriage.add_body(name=f"arm{i}", xyaxes=_frame(arm))
        _rod(body, p.arm_mass, p.arm_length)
        body.add_joint(name=f"arm{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(HINGE_AXIS), ref=arm)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.01, 0, 0], contype=0, conaffinity=0,
                      fromto=[0, 0, 0, p.arm_length, 0, 0], rgba=[0.85, 0.55, 0.15, 1])
        body.add_site(name=f"arm{i}_tip", pos=[p.arm_length, 0.0, 0.0], size=[0.006, 0, 0])
        home += [q0, arm]
    _platform(spec, p.platform_mass, 0.001, turns=False)
    for i in range(1, len(p.guide_angles) + 1):
        _loop(spec, i, f"arm{i}_tip", "platform")
    for i in range(1, len(p.guide_angles) + 1):
        _motor(spec, i, p.force_limit)
    spec.add_key(name="home", qpos=home + [0.0, 0.0])
    return spec


def _rotary_spec(p: RotaryPlatform) -> mujoco.MjSpec:
    """The spec of a rotary platform: base hinge (drive), upper link, elbow, lower link to the anchor."""
    spec = _new_spec(p.name)
    platform = _platform(spec, p.platform_mass, p.platform_inertia, turns=True)
    home = []
    for i, angle in enumerate(np.radians(p.leg_angles), start=1):
        base, anchor = p.base_radius * _unit(angle), p.anchor_radius * _unit(angle)
        platform.add_site(name=f"anchor{i}", pos=_xz(anchor), size=[0.006, 0, 0])
        # Two-link inverse kinematics at home (law of cosines), elbow to the side elbow_sign.
        span = anchor - base
        dist, heading = float(np.linalg.norm(span)), float(np.arctan2(span[1], span[0]))
        cos_b = (p.upper_length**2 + dist**2 - p.lower_length**2) / (2.0 * p.upper_length * dist)
        upper = heading + p.elbow_sign * float(np.arccos(cos_b))
        elbow_point = base + p.upper_length * _unit(upper)
        lower = float(np.arctan2(*(anchor - elbow_point)[::-1]))
        body = spec.worldbody.add_body(name=f"upper{i}", pos=_xz(base), xyaxes=_frame(upper))
        _rod(body, p.upper_mass, p.upper_length)
        body.add_joint(name=f"drive{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(HINGE_AXIS), ref=upper)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0, 0], contype=0, conaffinity=0,
                      fromto=[0, 0, 0, p.upper_length, 0, 0], rgba=[0.2, 0.35, 0.7, 1])
        child = body.add_body(name=f"lower{i}", pos=[p.upper_length, 0.0, 0.0], xyaxes=_frame(lower - upper))
        _rod(child, p.lower_mass, p.lower_length)
        child.add_joint(name=f"elbow{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(HINGE_AXIS),
                        ref=lower - upper)
        child.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.01, 0, 0], contype=0, conaffinity=0,
                       fromto=[0, 0, 0, p.lower_length, 0, 0], rgba=[0.85, 0.55, 0.15, 1])
        child.add_site(name=f"leg{i}_tip", pos=[p.lower_length, 0.0, 0.0], size=[0.006, 0, 0])
        home += [upper, lower - upper]
    for i in range(1, len(p.leg_angles) + 1):
        _loop(spec, i, f"leg{i}_tip", f"anchor{i}")
    for i in range(1, len(p.leg_angles) + 1):
        _motor(spec, i, p.torque_limit)
    spec.add_key(name="home", qpos=[0.0, 0.0, 0.0] + home)
    return spec


def _delta_spec(p: LinearDelta) -> mujoco.MjSpec:
    """The spec of a linear delta: carriage on column i, arm on a universal joint to the anchor."""
    spec = _new_spec(p.name)
    platform = _platform(spec, p.platform_mass, 0.001, turns=False, spatial=True)
    q0, home = p.home_drive, []
    reach = p.column_radius - p.anchor_radius
    for i, angle in enumerate(np.radians(p.column_angles), start=1):
        e = np.array([np.cos(angle), np.sin(angle), 0.0])
        tangent = np.array([-np.sin(angle), np.cos(angle), 0.0])
        foot = p.column_radius * e
        platform.add_site(name=f"anchor{i}", pos=(p.anchor_radius * e).tolist(), size=[0.006, 0, 0])
        spec.worldbody.add_geom(name=f"rail{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0, 0],
                                fromto=(foot + [0, 0, q0 - p.stroke - 0.05]).tolist() + (foot + [0, 0, q0 + p.stroke + 0.05]).tolist(),
                                contype=0, conaffinity=0, rgba=[0.55, 0.57, 0.6, 1])
        carriage = spec.worldbody.add_body(name=f"carriage{i}", pos=foot.tolist())
        carriage.mass, carriage.inertia, carriage.explicitinertial = p.carriage_mass, [0.001] * 3, True
        carriage.ipos = [0.0, 0.0, 0.0]
        carriage.add_joint(name=f"drive{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0], ref=0.0,
                           range=[q0 - p.stroke, q0 + p.stroke], limited=mujoco.mjtLimited.mjLIMITED_TRUE)
        carriage.pos = (foot + [0.0, 0.0, q0]).tolist()
        spec.joint(f"drive{i}").ref = q0
        carriage.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.04], contype=0, conaffinity=0,
                          rgba=[0.2, 0.35, 0.7, 1])
        # the arm's frame: x from the carriage to the anchor, y along the column's tangent (the swing axis)
        u = (-reach * e - q0 * np.array([0.0, 0.0, 1.0])) / p.arm_length
        body = carriage.add_body(name=f"arm{i}", xyaxes=u.tolist() + tangent.tolist())
        _rod(body, p.arm_mass, p.arm_length)
        body.add_joint(name=f"arm{i}_swing", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
        body.add_joint(name=f"arm{i}_tilt", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.01, 0, 0], contype=0, conaffinity=0,
                      fromto=[0, 0, 0, p.arm_length, 0, 0], rgba=[0.85, 0.55, 0.15, 1])
        body.add_site(name=f"arm{i}_tip", pos=[p.arm_length, 0.0, 0.0], size=[0.006, 0, 0])
        home += [q0, 0.0, 0.0]
    for i in range(1, len(p.column_angles) + 1):
        _loop(spec, i, f"arm{i}_tip", f"anchor{i}")
    for i in range(1, len(p.column_angles) + 1):
        _motor(spec, i, p.force_limit)
    spec.add_key(name="home", qpos=[0.0, 0.0, 0.0] + home)
    return spec


def build_spec(params: Parameters) -> mujoco.MjSpec:
    """The MjSpec of a robot of the family from its parameters."""
    if isinstance(params, PrismaticStar):
        return _star_spec(params)
    if isinstance(params, RotaryPlatform):
        return _rotary_spec(params)
    if isinstance(params, LinearDelta):
        return _delta_spec(params)
    raise ParameterError(f"unknown robot parameters {type(params).__name__}")


def add_scene(spec: mujoco.MjSpec, extent: float = SCENE_EXTENT) -> mujoco.MjSpec:
    """Add to a robot's spec what its written scene ``<name>_scene.xml`` adds: the statistic,
    the headlight and view, the light ``key`` and the camera ``front`` looking along +y."""
    spec.stat.center = [0.0, 0.0, 0.0]
    spec.stat.extent = extent
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.global_.azimuth, spec.visual.global_.elevation = 90.0, 0.0
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    spec.worldbody.add_light(name="key", pos=[0.0, -1.5, 1.0], dir=[0.0, 1.0, -0.6],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    camera = spec.worldbody.add_camera(name="front", pos=[0.0, -1.8, 0.0], fovy=45.0)
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    return spec


def build_model(params: Parameters | str, scene: bool = False) -> mujoco.MjModel:
    """The compiled model of a robot of the family, from its parameters or its name in ``ROBOTS``;
    with ``scene`` the scene's light and camera added (``add_scene``), exact like the robot."""
    if isinstance(params, str):
        if params not in ROBOTS:
            raise ModelError(f"unknown robot '{params}', known: {', '.join(ROBOTS)}")
        params = ROBOTS[params]
    spec = build_spec(params)
    return (add_scene(spec) if scene else spec).compile()


def write_mjcf(params: Parameters, folder: str | Path) -> tuple[Path, Path]:
    """Write the robot's MJCF ``<name>.xml`` and its scene ``<name>_scene.xml`` into ``folder``.

    Returns
    -------
    robot, scene : Path
        The two files written; the scene includes the robot and adds a light and the camera
        ``front`` looking along +y at the plane of motion.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    spec = build_spec(params)
    spec.compile()
    robot = folder / f"{params.name}.xml"
    scene = folder / f"{params.name}_scene.xml"
    robot.write_text(spec.to_xml())
    scene.write_text(_SCENE.format(name=params.name, extent=SCENE_EXTENT))
    return robot, scene
