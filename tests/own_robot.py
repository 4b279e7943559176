"""A user's own robot, written for the tests: a planar 3-RR mechanism in the plane x-z (three legs
of two links, a rotary drive at each base, the legs' tips meeting at the tool point), not one of
the shipped robots.

``three_rr_xml`` writes it from scratch as a user would (loops closed by ``<connect>``
equalities): its tool point given by a site ``tool`` on a tool body that leg 1 carries (outputs
``output_site = "tool"``, ``outputs = ["x", "z"]``), or by a platform body on the joints
``platform_x`` and ``platform_z`` that all three legs meet. Its home is where the two-link
inverse kinematics put each leg (elbows to one side), the tool point at ``tool``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Geometry of the test robot: base radius and angles, link lengths [m], masses [kg], torque limit [N m].
BASE_RADIUS, BASE_ANGLES = 0.33, (80.0, 205.0, 335.0)
UPPER, LOWER = 0.22, 0.27
UPPER_MASS, LOWER_MASS, TOOL_MASS = 0.45, 0.32, 0.6
TORQUE_LIMIT = 30.0


def _f(v: float) -> str:
    return f"{float(v):.17g}"


def leg_angles(tool: tuple[float, float] = (0.0, 0.0), elbow: float = 1.0) -> list[tuple[np.ndarray, float, float]]:
    """Per leg: its base (x, z), the upper link's absolute angle and the elbow's relative angle [rad]
    that put its tip at ``tool`` (law of cosines)."""
    out, target = [], np.asarray(tool, dtype=float)
    for a in np.radians(BASE_ANGLES):
        base = BASE_RADIUS * np.array([np.cos(a), np.sin(a)])
        span = target - base
        d, heading = float(np.linalg.norm(span)), float(np.arctan2(span[1], span[0]))
        upper = heading + elbow * float(np.arccos((UPPER**2 + d**2 - LOWER**2) / (2 * UPPER * d)))
        knee = base + UPPER * np.array([np.cos(upper), np.sin(upper)])
        lower = float(np.arctan2(*(target - knee)[::-1]))
        out.append((base, upper, lower - upper))
    return out


def three_rr_xml(site: bool = True, tool: tuple[float, float] = (0.0, 0.0), keyframe: bool = True) -> str:
    """The MJCF text of the test robot (module docstring); ``keyframe``: a keyframe ``home``."""
    legs = leg_angles(tool)
    rod = lambda m, length: (f'<inertial pos="{_f(length / 2)} 0 0" mass="{_f(m)}" '  # noqa: E731
                             f'diaginertia="1e-4 {_f(m * length**2 / 12)} {_f(m * length**2 / 12)}"/>')
    lines = ['<mujoco model="three_rr">', '  <compiler angle="radian" autolimits="true"/>',
             '  <option timestep="0.0005" integrator="RK4" solver="Newton" tolerance="1e-12" iterations="100">',
             '    <flag contact="disable"/>', '  </option>', '  <default>',
             '    <joint axis="0 -1 0"/>', '    <geom contype="0" conaffinity="0"/>',
             '    <equality solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>', '  </default>', '  <worldbody>']
    for i, (base, upper, elbow) in enumerate(legs, start=1):
        lines += [f'    <body name="upper{i}" pos="{_f(base[0])} 0 {_f(base[1])}" euler="0 {_f(-upper)} 0">',
                  f'      <joint name="drive{i}"/>', f"      {rod(UPPER_MASS, UPPER)}",
                  f'      <geom type="capsule" fromto="0 0 0 {_f(UPPER)} 0 0" size="0.01"/>',
                  f'      <body name="lower{i}" pos="{_f(UPPER)} 0 0" euler="0 {_f(-elbow)} 0">',
                  f'        <joint name="elbow{i}"/>', f"        {rod(LOWER_MASS, LOWER)}",
                  f'        <geom type="capsule" fromto="0 0 0 {_f(LOWER)} 0 0" size="0.008"/>',
                  f'        <site name="tip{i}" pos="{_f(LOWER)} 0 0"/>']
        if i == 1 and site:
            lines += [f'        <body name="tool_body" pos="{_f(LOWER)} 0 0">',
                      f'          <inertial pos="0 0 0" mass="{_f(TOOL_MASS)}" diaginertia="1e-4 1e-4 1e-4"/>',
                      '          <geom type="sphere" size="0.02"/>', '          <site name="tool"/>', '        </body>']
        lines += ['      </body>', '    </body>']
    if not site:
        lines += [f'    <body name="platform" pos="{_f(tool[0])} 0 {_f(tool[1])}">',
                  '      <joint name="platform_x" type="slide" axis="1 0 0"/>',
                  '      <joint name="platform_z" type="slide" axis="0 0 1"/>',
                  f'      <inertial pos="0 0 0" mass="{_f(TOOL_MASS)}" diaginertia="1e-4 1e-4 1e-4"/>',
                  '      <geom type="sphere" size="0.02"/>', '      <site name="tool"/>', '    </body>']
    lines += ['  </worldbody>', '  <equality>']
    lines += [f'    <connect name="loop{i}" site1="tip{i}" site2="tool"/>' for i in range(2 if site else 1, 4)]
    lines += ['  </equality>', '  <actuator>']
    lines += [f'    <motor name="drive{i}" joint="drive{i}" ctrlrange="-{_f(TORQUE_LIMIT)} {_f(TORQUE_LIMIT)}"/>'
              for i in range(1, 4)]
    lines += ['  </actuator>']
    if keyframe:
        qpos = [0.0] * (6 if site else 8)  # the bodies' frames are home (the platform slides measure from the tool)
        lines += ['  <keyframe>', f'    <key name="home" qpos="{" ".join(_f(v) for v in qpos)}"/>', '  </keyframe>']
    return "\n".join(lines + ["</mujoco>"]) + "\n"


def flipped_home_xml() -> str:
    """The test 3-RR with a keyframe ``home`` in the other assembly mode (every elbow flipped)."""
    legs, flipped = leg_angles(), leg_angles(elbow=-1.0)
    qpos = [v for (_, u, e), (_, u2, e2) in zip(legs, flipped) for v in (u2 - u, e2 - e)]
    return three_rr_xml().replace('qpos="0 0 0 0 0 0"', 'qpos="' + " ".join(f"{v:.17g}" for v in qpos) + '"')


def weld_loop_xml() -> str:
    """The test 3-RR with leg 3's loop closed by a weld: a link on a hinge at its tip welded to
    the tool body (the hinge takes the turn the connect left free)."""
    tip = '        <site name="tip3" pos="0.27000000000000002 0 0"/>'
    link = ('        <body name="tip3_link" pos="0.27000000000000002 0 0"><joint name="tip3_turn"/>'
            '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/></body>')
    text = three_rr_xml().replace(tip, tip + "\n" + link).replace('qpos="0 0 0 0 0 0"', 'qpos="0 0 0 0 0 0 0"')
    return text.replace('<connect name="loop3" site1="tip3" site2="tool"/>',
                        '<weld name="loop3" body1="tip3_link" body2="tool_body"/>')


def joint_coupled_xml() -> str:
    """The test 3-RR with the tool on a hinge of its own that a joint equality holds at 0 (the
    same mechanism, its loop rows one more)."""
    body = '<body name="tool_body" pos="0.27000000000000002 0 0">'
    text = three_rr_xml(keyframe=False).replace(body, body + '<joint name="tool_turn"/>')
    return text.replace("  </equality>", '    <joint name="couple" joint1="tool_turn"/>\n  </equality>')


def write(folder: Path, site: bool = True, name: str | None = None, text: str | None = None) -> Path:
    """Write the test robot (or ``text``) to ``folder`` as ``three_rr_site.xml`` / ``three_rr_joints.xml``."""
    path = Path(folder) / (name or f"three_rr_{'site' if site else 'joints'}.xml")
    path.write_text(text if text is not None else three_rr_xml(site))
    return path


def scenario(folder: Path, mjcf: Path, site: bool = True, extra: str = "", controllers: tuple[str, ...] = (
        "gpc-incremental",), reference: str | None = None, name: str | None = None) -> Path:
    """A scenario of the test robot (``name``, default the file's stem + .toml): a point-to-point
    move of 25 mm from home ((0, 0) to (20, 15) mm); ``extra`` follows the ``[plant]`` keys."""
    outputs = 'output_site = "tool"\noutputs = ["x", "z"]\n' if site else ""
    ref = reference or '[reference]\nplanner = "point_to_point"\nstart = [0.0, 0.0]\nend = [0.02, 0.015]\n'
    text = (f'[plant]\nmjcf = "{Path(mjcf).name}"\n{outputs}{extra}\n{ref}\n'
            + "".join(f'[[controllers]]\nname = "{c}"\n' for c in controllers))
    path = Path(folder) / (name or f"{Path(mjcf).stem}.toml")
    path.write_text(text)
    return path


#: A turning platform for the tests: four legs of two links (the rotary platform's geometry) whose
#: platform hangs on a hinge at the tip of leg 1, its centre a site: outputs x, z, phi of the site.
PLATFORM_BASE, PLATFORM_ANCHOR, PLATFORM_ANGLES = 0.5, 0.08, (45.0, 135.0, 225.0, 315.0)
PLATFORM_UPPER, PLATFORM_LOWER = 0.3, 0.35


def turning_platform_xml() -> str:
    """The MJCF text of the turning platform (home: the platform at the origin, not turned)."""
    lines = ['<mujoco model="turning_platform">', '  <compiler angle="radian" autolimits="true"/>',
             '  <option timestep="0.0005" integrator="RK4" solver="Newton" tolerance="1e-12" iterations="100">',
             '    <flag contact="disable"/>', '  </option>', '  <default>', '    <joint axis="0 -1 0"/>',
             '    <geom contype="0" conaffinity="0"/>',
             '    <equality solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>', '  </default>', '  <worldbody>']
    anchors = [PLATFORM_ANCHOR * np.array([np.cos(a), np.sin(a)]) for a in np.radians(PLATFORM_ANGLES)]
    for i, a in enumerate(np.radians(PLATFORM_ANGLES), start=1):
        base, anchor = PLATFORM_BASE * np.array([np.cos(a), np.sin(a)]), anchors[i - 1]
        span = anchor - base
        d, heading = float(np.linalg.norm(span)), float(np.arctan2(span[1], span[0]))
        c = (PLATFORM_UPPER**2 + d**2 - PLATFORM_LOWER**2) / (2 * PLATFORM_UPPER * d)
        upper = heading + float(np.arccos(c))
        knee = base + PLATFORM_UPPER * np.array([np.cos(upper), np.sin(upper)])
        lower = float(np.arctan2(*(anchor - knee)[::-1]))
        lines += [f'    <body name="upper{i}" pos="{_f(base[0])} 0 {_f(base[1])}" euler="0 {_f(-upper)} 0">',
                  f'      <joint name="drive{i}"/>',
                  f'      <inertial pos="{_f(PLATFORM_UPPER / 2)} 0 0" mass="0.5" diaginertia="1e-4 0.00375 0.00375"/>',
                  f'      <geom type="capsule" fromto="0 0 0 {_f(PLATFORM_UPPER)} 0 0" size="0.012"/>',
                  f'      <body name="lower{i}" pos="{_f(PLATFORM_UPPER)} 0 0" euler="0 {_f(-(lower - upper))} 0">',
                  f'        <joint name="elbow{i}"/>',
                  f'        <inertial pos="{_f(PLATFORM_LOWER / 2)} 0 0" mass="0.4" '
                  f'diaginertia="1e-4 {_f(0.4 * PLATFORM_LOWER**2 / 12)} {_f(0.4 * PLATFORM_LOWER**2 / 12)}"/>',
                  f'        <geom type="capsule" fromto="0 0 0 {_f(PLATFORM_LOWER)} 0 0" size="0.01"/>',
                  f'        <site name="tip{i}" pos="{_f(PLATFORM_LOWER)} 0 0"/>']
        if i == 1:  # the platform on a hinge at leg 1's tip, its frame the world's at home
            lines += [f'        <body name="platform_body" pos="{_f(PLATFORM_LOWER)} 0 0" euler="0 {_f(lower)} 0">',
                      '          <joint name="carry"/>',
                      f'          <inertial pos="{_f(-anchor[0])} 0 {_f(-anchor[1])}" mass="1.0" diaginertia="0.005 0.005 0.005"/>',
                      f'          <site name="center" pos="{_f(-anchor[0])} 0 {_f(-anchor[1])}"/>']
            lines += [f'          <site name="anchor{j}" pos="{_f(anchors[j - 1][0] - anchor[0])} 0 '
                      f'{_f(anchors[j - 1][1] - anchor[1])}"/>' for j in range(2, len(PLATFORM_ANGLES) + 1)]
            lines += ['        </body>']
        lines += ['      </body>', '    </body>']
    lines += ['  </worldbody>', '  <equality>']
    lines += [f'    <connect name="loop{i}" site1="tip{i}" site2="anchor{i}"/>' for i in range(2, len(PLATFORM_ANGLES) + 1)]
    lines += ['  </equality>', '  <actuator>']
    lines += [f'    <motor name="drive{i}" joint="drive{i}" ctrlrange="-40 40"/>' for i in range(1, len(PLATFORM_ANGLES) + 1)]
    return "\n".join(lines + ['  </actuator>', "</mujoco>"]) + "\n"
