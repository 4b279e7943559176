"""The ``[reference]`` table: which planner makes the reference, with its keys, and building it.

Each planner declares its keys (``Key``) and a builder ``(values, model, ts) -> Trajectory``.
Every reference is checked sample by sample against the workspace of the nominal model before
anything runs.

Platform positions (``start``, ``end``, ``position``) have as many coordinates as the robot's
platform, in the order of its outputs: (x, z) [m], (x, z, phi) with the orientation phi [rad]
on a 3-DOF planar platform, (x, y, z) [m] on a platform that moves in space. A trajectory
carries the orientation as its rotation psi (``Trajectory.psi``, planned by (20)-(23) with the
path); ``platform_columns`` maps it to the controllers' window columns (x, z, phi). The planar
paths lie in the plane x-z; on a robot that moves in space they run at y = 0 (``helix`` and
``point_to_point`` plan in space).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sliding_star import planners
from sliding_star.planners import kinematic, paths, range_space
from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios.schema import Key, ScenarioError, Table, check_table, markdown_rows
from sliding_star.errors import SlidingStarError
from sliding_star.model.closed_form import RobotModel

Builder = Callable[[dict[str, Any], RobotModel, float], Trajectory]

#: Planners that plan a rotation of a 3-DOF platform (the others plan (x, z) only).
ROTATING_PLANNERS = ("test_trajectory", "curve_based", "point_to_point", "path", "hold", "file", "corridor")
#: Planners that plan for a platform that moves in space (outputs with y).
SPATIAL_PLANNERS = ("test_trajectory", "point_to_point", "path", "hold", "file", "helix", "corridor")
#: Planners of the plane (x, z) that plan no rotation.
PLANAR_PLANNERS = ("range_space",)
_UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad"}


def coordinates(outputs: tuple[str, ...]) -> str:
    """The outputs with their units, grouped: ``x, z [m], phi [rad]``."""
    groups: list[list[str]] = []
    for name in outputs:
        if groups and _UNITS[groups[-1][-1]] == _UNITS[name]:
            groups[-1].append(name)
        else:
            groups.append([name])
    return ", ".join(f"{', '.join(g)} [{_UNITS[g[0]]}]" for g in groups)


def _point(position: tuple[float, ...], model: RobotModel) -> tuple[tuple[float, ...], float | None]:
    """A platform position in the robot's outputs as a path point ((x, z), or (x, y, z) in space)
    and its orientation phi (None without phi)."""
    named = dict(zip(model.output_names, position))
    axes = ("x", "y", "z") if "y" in named else ("x", "z")
    return tuple(float(named.get(a, 0.0)) for a in axes), named.get("phi")

_ROTATION_LIMITS = (
    Key("omega_max", "float", 2.0, "rad/s", "3-DOF platform: limit of the rotation rate (only with a rotation).",
        lo=0.0, positive=True, hi=50.0),
    Key("alpha_max", "float", 20.0, "rad/s^2", "3-DOF platform: limit of the rotation's acceleration (only with a "
        "rotation).", lo=0.0, positive=True, hi=1000.0),
)
_ORIENTATION = (
    Key("phi_start", "float", 0.0, "rad", "3-DOF platform: orientation at the start; the rotation to `phi_end` is "
        "planned with the path (20)-(23).", lo=-3.141592653589793, hi=3.141592653589793),
    Key("phi_end", "float", 0.0, "rad", "3-DOF platform: orientation at the end.", lo=-3.141592653589793,
        hi=3.141592653589793),
) + _ROTATION_LIMITS

_LIMITS = (
    Key("v_max", "float", 0.5, "m/s", "Speed limit of the kinematic design.", lo=0.0, positive=True, hi=5.0),
    Key("a_max", "float", 5.0, "m/s^2", "Acceleration limit of the kinematic design.", lo=0.0, positive=True, hi=100.0),
    Key("order", "int", 5, "", "Order of the acceleration polynomial (22): 3 or 5.", lo=3, hi=5),
    Key("t_final", "float", 0.0, "s", "Final time; 0: the shortest time within the limits (21).", lo=0.0, hi=3600.0),
)


@dataclass(frozen=True)
class Planner:
    """A reference planner usable from a scenario file."""

    name: str
    doc: str
    keys: tuple[Key, ...]
    build: Builder


def _rotation(v: dict[str, Any], model: RobotModel, phi: tuple[float, float] | None = None) -> dict[str, Any]:
    """The rotation keywords of ``KinematicConfig`` for a turning platform from phi_start to
    phi_end [rad] (or ``phi``), none for one without the orientation phi."""
    if "phi" not in model.output_names:
        return {}
    start, end = phi if phi is not None else (v["phi_start"], v["phi_end"])
    return {"psi_initial": start, "psi_final": end, "omega_max": v["omega_max"], "alpha_max": v["alpha_max"]}


def _kinematic(path: paths.Path, v: dict[str, Any], ts: float, rotation: dict[str, Any] | None = None) -> Trajectory:
    if v["order"] not in (3, 5):
        raise SlidingStarError(f"order: expected 3 or 5, got {v['order']}")
    cfg = kinematic.KinematicConfig(ts=ts, order=v["order"], v_max=v["v_max"], a_max=v["a_max"],
                                    t_final=v["t_final"] or None, **(rotation or {}))
    return kinematic.plan_kinematic(path, cfg)


def _point_to_point(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    (start, phi0), (end, phi1) = _point(v["start"], model), _point(v["end"], model)
    phi = (phi0, phi1) if phi0 is not None else None
    return _kinematic(paths.Line(start, end), v, ts, _rotation(v, model, phi))


def _helix(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    path = paths.Helix(v["center"], v["radius"], v["pitch"], v["turns"])
    return _kinematic(path, v, ts)


def _path(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    shape = v["shape"]
    if shape == "circle":
        path: paths.Path = paths.Circle(v["center"], v["radius"])
    elif shape == "lemniscate":
        path = paths.Lemniscate(v["center"], a=v["a"], b=v["b"])
    else:
        if v["points"] is None:
            raise SlidingStarError("points: a polyline needs its corner points [[x, z], ...]")
        path = paths.polyline(np.array(v["points"]), blend_radius=v["blend_radius"])
    return _kinematic(path, v, ts, _rotation(v, model))


def _hold(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    n = int(round(v["duration"] / ts)) + 1
    point, phi = _point(v["position"], model)
    pos = np.tile(np.asarray(point, dtype=float), (n, 1))
    zeros = np.zeros_like(pos)
    rotation = {}
    if phi is not None:  # the orientation held too
        rotation = {"psi": np.full(n, float(phi)), "psi_rate": np.zeros(n), "psi_acceleration": np.zeros(n)}
    return Trajectory(t=np.arange(n) * ts, position=pos, velocity=zeros, acceleration=zeros.copy(), **rotation)


def _file(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    traj = Trajectory.load(Path(v["file"]))
    if abs(traj.ts - ts) > 1e-9 * ts:
        raise SlidingStarError(f"file: sampled at {traj.ts:g} s, but [timing].ts is {ts:g} s")
    return traj


def _test_trajectory(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    if v["order"] not in (3, 5):
        raise SlidingStarError(f"order: expected 3 or 5, got {v['order']}")
    cfg = planners.TestTrajectoryConfig(ts=ts, a=v["a"], b=v["b"], laps=v["laps"], v_max=v["v_max"],
                                        a_max=v["a_max"], order=v["order"])
    rotation = _rotation(v, model)
    if not rotation:
        return planners.test_trajectory(ts, cfg)
    # The same figure-eight, the platform turning from phi_start to phi_end with it (20)-(23).
    path = paths.Lemniscate((0.0, 0.0), cfg.a, cfg.b, laps=cfg.laps)
    traj = kinematic.plan_kinematic(path, kinematic.KinematicConfig(ts=ts, order=cfg.order, v_max=cfg.v_max,
                                                                    a_max=cfg.a_max, **rotation))
    return traj.with_meta(name="test-trajectory", a=cfg.a, b=cfg.b, laps=cfg.laps)


def _curve_based(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    cfg = planners.CurveBasedConfig(t_final=v["t_final"], ts=ts, ts_design=v["ts_design"], qy=v["qy"],
                                    qu=v["qu"], k=v["k"])
    return planners.plan_curve_based(model, v["start"], v["end"], cfg)


def _corridor_path(v: dict[str, Any]) -> paths.Path | None:
    """The centre line of a shipped or polyline corridor (None: one given by its bounds)."""
    if v["corridor"] == "bending":
        return paths.Arc((0.0, -0.08), 0.08, np.pi, -np.pi)
    if v["corridor"] == "l_shaped":
        return paths.polyline(np.array([(-0.07, -0.06), (0.06, -0.06), (0.06, 0.07)]))
    if v["corridor"] == "polyline":
        if v["points"] is None:
            raise SlidingStarError("points: a polyline corridor needs its centre line's corner points [[x, z], ...]")
        return paths.polyline(np.array(v["points"]), blend_radius=v["blend_radius"])
    return None


def _widths(v: dict[str, Any]) -> tuple[tuple[float, float], tuple[float, float]]:
    """Distances (x, z) from the centre line down to r_a and up to r_b [m] (0: half_width)."""
    h = v["half_width"]
    return tuple(tuple(w if w > 0 else h for w in v[k]) for k in ("width_lower", "width_upper"))  # type: ignore[return-value]


def _bounds_corridor(v: dict[str, Any], ts: float) -> range_space.Corridor:
    """A corridor given by its bounds: the one-sided bend or a table file."""
    if v["corridor"] == "one_sided":
        return range_space.one_sided_bend_corridor(half_width=v["half_width"], v_max=v["v_max"], a_max=v["a_max"], ts=ts)
    if v["corridor_file"] is None:
        raise SlidingStarError('corridor_file: corridor = "file" needs a CSV of t, x_lower, z_lower, x_upper, z_upper')
    return range_space.Corridor.load(v["corridor_file"], ts)


def _range_space(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    path = _corridor_path(v)
    if path is not None:
        lower, upper = _widths(v)
        center = kinematic.plan_kinematic(path, kinematic.KinematicConfig(ts=0.01, v_max=v["v_max"], a_max=v["a_max"]))
        corridor = range_space.Corridor.around(center, lower, upper)
        start = center.position[0]
    else:
        corridor = _bounds_corridor(v, 0.01)
        start = 0.5 * (corridor.lower[0] + corridor.upper[0])
    if v["start"] is not None:
        start = v["start"]
    cfg = planners.RangeSpaceConfig(ts=ts, ts_design=v["ts_design"], n=v["n"], qy=v["qy"], qu=v["qu"], gain=v["gain"],
                                    auto_qy=v["auto_qy"])
    return planners.plan_range_space(model, start, corridor, cfg)


def _corridor_reference(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    """The corridor's centre carrying its bounds on x and z; on a turning platform phi = 0 is held
    (unbounded by the corridor), in space the centre runs at y = 0 (``build``)."""
    path = _corridor_path(v)
    if path is None:
        traj = _bounds_corridor(v, ts).reference(ts)
    else:
        center = kinematic.plan_kinematic(path, kinematic.KinematicConfig(ts=ts, v_max=v["v_max"], a_max=v["a_max"]))
        traj = range_space.with_corridor(center, range_space.Corridor.around(center, *_widths(v)))
    if "phi" in model.output_names:
        zeros = np.zeros(len(traj))
        traj = replace(traj, psi=zeros, psi_rate=zeros.copy(), psi_acceleration=zeros.copy())
    return traj


_CORRIDOR_KEYS = (
    Key("corridor", "str", "bending", "", "The corridor: shipped shapes (a half circle over the top, an L, a floor "
        "that bends up under a straight ceiling), a centre polyline (`points`) with a width on each side, or a "
        "table of bounds (`corridor_file`).", choices=("bending", "l_shaped", "one_sided", "polyline", "file")),
    Key("half_width", "float", 0.015, "m", "Half width of the corridor's box.", lo=0.0, positive=True, hi=0.05),
    Key("width_lower", "vec2", (0.0, 0.0), "m", "Shapes and polyline: distance (x, z) from the centre line down to "
        "the lower bound r_a; 0: `half_width`.", lo=0.0, hi=0.1),
    Key("width_upper", "vec2", (0.0, 0.0), "m", "Shapes and polyline: distance (x, z) from the centre line up to "
        "the upper bound r_b; 0: `half_width`.", lo=0.0, hi=0.1),
    Key("points", "points", None, "m", "corridor = \"polyline\": corner points [[x, z], ...] of the centre line.",
        lo=-1.0, hi=1.0),
    Key("blend_radius", "float", 0.0, "m", "corridor = \"polyline\": corner blend radius.", lo=0.0, hi=0.1),
    Key("corridor_file", "path", None, "", "corridor = \"file\": CSV with a header row `t, x_lower, z_lower, "
        "x_upper, z_upper` (s, m; times from 0, increasing), relative to the scenario file."),
    Key("v_max", "float", 0.25, "m/s", "Speed at which the corridor's box moves along its centre line.", lo=0.0, positive=True, hi=2.0),
    Key("a_max", "float", 1.5, "m/s^2", "Acceleration limit of the box's motion.", lo=0.0, positive=True, hi=50.0),
)


_DESIGN_GRID = Key("ts_design", "float", 0.01, "s", "Design period of the planning GPC, a whole multiple of [timing].ts.",
                   lo=0.0, positive=True, hi=0.1)

PLANNERS: dict[str, Planner] = {
    p.name: p
    for p in (
        Planner("test_trajectory", "The default experiment: a figure-eight (lemniscate of Gerono) through home, "
                "from rest at home back to rest at home, kinematically planned (20)-(24).", (
            Key("a", "float", 0.095, "m", "Half width in x (every point within `a` of home).", lo=0.0, positive=True, hi=0.12),
            Key("b", "float", 0.06, "m", "Height of each loop in z (z in [-b/2, b/2]).", lo=0.0, positive=True, hi=0.12),
            Key("laps", "int", 2, "", "Times the figure-eight is run.", lo=1, hi=100),
            Key("v_max", "float", 0.6, "m/s", "Speed limit (reached: time-optimal).", lo=0.0, positive=True, hi=5.0),
            Key("a_max", "float", 15.0, "m/s^2", "Acceleration limit (normal part included).", lo=0.0, positive=True, hi=100.0),
            Key("order", "int", 5, "", "Order of the acceleration polynomial (22): 3 or 5.", lo=3, hi=5),
        ) + _ORIENTATION, _test_trajectory),
        Planner("curve_based", "Dynamic curve-based design (25)-(26): GPC on the nominal model reaches `end` at "
                "`t_final`, only the last k outputs penalised, the horizon shrinking.", (
            Key("start", "position", (-0.06, -0.05), "m", "Start point (at rest).", lo=-1.0, hi=1.0),
            Key("end", "position", (0.07, 0.06), "m", "End point.", lo=-1.0, hi=1.0),
            Key("t_final", "float", 1.0, "s", "Time T of the motion.", lo=0.0, positive=True, hi=60.0),
            Key("qy", "float", 1e6, "1/m", "Square-root penalization of the last k outputs.", lo=0.0, positive=True, hi=1e12),
            Key("qu", "float", 1.0, "1/N", "Square-root penalization of the forces.", lo=0.0, positive=True, hi=1e6),
            Key("k", "int", 2, "", "Model order: number of penalised outputs at the end.", lo=1, hi=10),
            _DESIGN_GRID,
        ), _curve_based),
        Planner("range_space", "Dynamic range-space design (27)-(28): GPC on the nominal model keeps inside a "
                "corridor r_a <= y <= r_b, penalizations changing with the bounds.", (
            Key("start", "position", None, "m", "Start point (at rest); default the centre of the corridor's first box.",
                lo=-1.0, hi=1.0),
        ) + _CORRIDOR_KEYS + (
            Key("n", "int", 25, "", "Prediction horizon N [design periods].", lo=1, hi=500),
            Key("qy", "float", 1e3, "1/m", "Base square-root penalization of the bounds.", lo=0.0, positive=True, hi=1e12),
            Key("qu", "float", 1.0, "1/N", "Square-root penalization of the forces.", lo=0.0, positive=True, hi=1e6),
            Key("gain", "float", 1.0, "", "How much more a changing bound weighs.", lo=0.0, hi=100.0),
            Key("auto_qy", "bool", True, "", "Where `qy` would leave the corridor, use the smallest larger qy (doubling) "
                "that keeps it inside within the drive limits; false: stop with an error naming that qy."),
            _DESIGN_GRID,
        ), _range_space),
        Planner("corridor", "A corridor for on-line range-space control (`gpc-corridor`): its centre as the "
                "reference, kinematically timed (or the middle of a table's bounds), with the bounds r_a, r_b "
                "carried in every reference window.", _CORRIDOR_KEYS, _corridor_reference),
        Planner("point_to_point", "Kinematic design (20)-(24) along a straight line, rest to rest.", (
            Key("start", "position", (0.0, 0.0), "m", "Start position (x, z; and phi on a 3-DOF platform).",
                lo=-1.0, hi=1.0),
            Key("end", "position", (0.05, 0.05), "m", "End position (x, z; and phi on a 3-DOF platform).",
                lo=-1.0, hi=1.0),
        ) + _LIMITS + _ROTATION_LIMITS, _point_to_point),
        Planner("path", "Kinematic design (20)-(24) along a circle, a figure-eight or a polyline, rest to rest.", (
            Key("shape", "str", "circle", "", "Path shape.", choices=("circle", "lemniscate", "polyline")),
            Key("center", "vec2", (0.0, 0.0), "m", "Centre of the circle or the figure-eight.", lo=-1.0, hi=1.0),
            Key("radius", "float", 0.05, "m", "Circle radius.", lo=0.0, positive=True, hi=0.2),
            Key("a", "float", 0.08, "m", "Figure-eight half width.", lo=0.0, positive=True, hi=0.2),
            Key("b", "float", 0.05, "m", "Figure-eight half height.", lo=0.0, positive=True, hi=0.2),
            Key("points", "points", None, "m", "Polyline corner points [[x, z], ...].", lo=-1.0, hi=1.0),
            Key("blend_radius", "float", 0.0, "m", "Polyline corner blend radius.", lo=0.0, hi=0.1),
        ) + _LIMITS + _ORIENTATION, _path),
        Planner("helix", "Kinematic design (20)-(24) along a helix about the vertical through `center` (a path in "
                "space, for a platform that moves in x, y, z), rest to rest, from its point at angle 0 (centre + "
                "(radius, 0, 0)) up by `pitch` per turn.", (
            Key("center", "vec3", (0.0, 0.0, -0.04), "m", "Centre (x, y, z) of the helix's first turn.", lo=-1.0, hi=1.0),
            Key("radius", "float", 0.04, "m", "Helix radius.", lo=0.0, positive=True, hi=0.2),
            Key("pitch", "float", 0.03, "m", "Rise per turn (negative: down).", lo=-0.2, hi=0.2),
            Key("turns", "float", 2.0, "", "Number of turns.", lo=0.0, positive=True, hi=50.0),
        ) + _LIMITS, _helix),
        Planner("hold", "Hold one position (for example against gravity).", (
            Key("position", "position", (0.0, 0.0), "m", "Position held (x, z; and phi on a 3-DOF platform).",
                lo=-1.0, hi=1.0),
            Key("duration", "float", 2.0, "s", "How long.", lo=0.0, positive=True, hi=3600.0),
        ), _hold),
        Planner("file", "A trajectory saved by `sliding-star plan` or `Trajectory.save` (CSV or NPZ).", (
            Key("file", "path", None, "", "The file, relative to the scenario file.", required=True),
        ), _file),
    )
}

REFERENCE_DOC = ("The desired trajectory: `planner` selects one of the planners below; "
                 "the keys of that planner go in the same table.")


def register(planner: Planner) -> None:
    """Add a planner to the table of those usable in scenario files."""
    PLANNERS[planner.name] = planner


#: Key common to every planner: run the designed reference several times in a row.
REPEAT = Key("repeat", "int", 1, "", "Run the planned reference this many times in a row (long runs); it must end "
             "where it starts, at rest (position, velocity and acceleration), so the repeats join smoothly.",
             lo=1, hi=100000)


def check(raw: Any, where: str, outputs: tuple[str, ...] | int = ("x", "z"), robot: str = "sliding_star"
          ) -> dict[str, Any]:
    """Validate the ``[reference]`` table: the planner's name, then its keys, the platform
    positions against the robot's outputs (``fit_positions``; an int k: the family's k-DOF planar
    outputs)."""
    if isinstance(outputs, int):
        outputs = ("x", "z", "phi")[:outputs]
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: expected a table, got {raw!r}")
    planner_key = Key("planner", "str", "test_trajectory", "", "", choices=tuple(PLANNERS))
    name = planner_key.check(raw.get("planner", "test_trajectory"), f"{where}.planner")
    planner = PLANNERS[name]
    table = Table("reference", "", (planner_key, REPEAT))
    values = check_table(table, raw, where, extra=planner.keys)
    return fit_positions(values, raw, planner, tuple(outputs), robot, where)


def fit_positions(values: dict[str, Any], raw: dict[str, Any], planner: Planner, outputs: tuple[str, ...],
                  robot: str, where: str) -> dict[str, Any]:
    """The platform positions of a planner's values in the robot's ``outputs``.

    A position given with another count is refused; a default (x, z) gets the robot's other
    coordinates 0 (phi = 0, y = 0). Without phi the orientation keys must stay 0; with phi only
    the planners of ``ROTATING_PLANNERS`` apply, with y only those of ``SPATIAL_PLANNERS``.

    Raises
    ------
    ScenarioError
        One line naming the key, the robot and the coordinates it expects.
    """
    out, n = dict(values), len(outputs)
    expected = f"{n} coordinates ({coordinates(outputs)})"
    dof = f"a {n}-DOF platform" + (f" ({', '.join(outputs)})" if "y" in outputs else "")
    if "phi" in outputs and planner.name not in ROTATING_PLANNERS:
        raise ScenarioError(f"{where}.planner: {planner.name!r} plans (x, z) only; robot {robot!r} has a 3-DOF platform "
                            f"(use one of {', '.join(ROTATING_PLANNERS)})")
    if "y" not in outputs and planner.name not in ROTATING_PLANNERS + PLANAR_PLANNERS:
        raise ScenarioError(f"{where}.planner: {planner.name!r} plans in space (x, y, z); robot {robot!r} moves in "
                            f"the plane ({', '.join(outputs)})")
    if "y" in outputs and planner.name not in SPATIAL_PLANNERS:
        raise ScenarioError(f"{where}.planner: {planner.name!r} plans in the plane (x, z) only; robot {robot!r} moves "
                            f"in space ({', '.join(outputs)}) (use one of {', '.join(SPATIAL_PLANNERS)})")
    for key in planner.keys:
        value = out.get(key.name)
        if key.kind == "position" and value is not None and len(value) != n:
            if key.name in raw or len(value) > n:
                raise ScenarioError(f"{where}.{key.name}: robot {robot!r} has {dof}: expected "
                                    f"{expected}, got {len(value)}")
            named = dict(zip(("x", "z", "phi"), value))  # a default (x, z): the other coordinates 0
            out[key.name] = tuple(float(named.get(o, 0.0)) for o in outputs)
        elif key.kind == "position" and value is not None and "y" in outputs:
            for name, v in zip(outputs, value):  # the schema read a third number as phi: here it is z [m]
                if _UNITS[name] == "m" and not key.lo <= v <= key.hi:
                    raise ScenarioError(f"{where}.{key.name}: {name} = {v:g} m is out of range [{key.lo:g}, {key.hi:g}]")
        if "phi" not in outputs and key.name in ("phi_start", "phi_end") and value:
            raise ScenarioError(f"{where}.{key.name}: robot {robot!r} has a {n}-DOF platform ({', '.join(outputs)}): "
                                "it does not turn")
    return out


def platform_columns(traj: Trajectory, outputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference in the controllers' window columns: position, velocity, acceleration (n, k).

    ``outputs`` are the robot's platform coordinates (``model.output_names``): on a 2-DOF
    platform (x, z) the trajectory's position columns; on a 3-DOF platform (x, z, phi) with phi,
    phi', phi'' the trajectory's rotation psi, psi_rate, psi_acceleration
    (``Trajectory.platform``).

    Raises
    ------
    ScenarioError
        A trajectory that does not fit the platform: not planar, a rotation on a 2-DOF platform or
        none on a 3-DOF one.
    """
    try:
        return traj.platform(tuple(outputs))
    except SlidingStarError as exc:
        raise ScenarioError(f"the reference does not fit the platform: {exc}") from None


def build(values: dict[str, Any], model: RobotModel, ts: float, where: str, base: Path | None = None) -> Trajectory:
    """Build the reference and check every sample against the nominal workspace.

    Raises
    ------
    ScenarioError
        Naming the table and the planner's complaint, or the first sample outside the workspace.
    """
    planner = PLANNERS[values["planner"]]
    vals = {k: v for k, v in values.items() if k != "repeat"}
    for key in planner.keys:  # file references are relative to the scenario file
        if key.kind == "path" and base is not None and vals.get(key.name) is not None:
            vals[key.name] = str(base / vals[key.name]) if not Path(vals[key.name]).is_absolute() else vals[key.name]
    try:
        traj = planner.build(vals, model, ts)
    except SlidingStarError as exc:
        raise ScenarioError(f"{where} (planner {planner.name!r}): {exc}") from None
    if "y" in model.output_names and traj.dim == 2 and planner.name != "file":
        traj = traj.in_space()  # a planar path at y = 0
    try:
        pos = platform_columns(traj, model.output_names)[0]
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    for k in range(0, len(pos)):
        try:
            model.check_workspace(pos[k], f"sample {k} (t = {traj.t[k]:.3f} s)")
        except SlidingStarError as exc:
            raise ScenarioError(f"{where}: reference {exc}") from None
    return repeat(traj, int(values.get("repeat", 1)), f"{where}.repeat")


def repeat(traj: Trajectory, times: int, where: str = "repeat") -> Trajectory:
    """The trajectory run ``times`` times in a row (the joining samples are shared).

    Raises
    ------
    ScenarioError
        If the trajectory does not end where it starts, at rest, within 1e-9 m, m/s, m/s^2.
    """
    if times == 1:
        return traj
    pos, vel, acc = (np.asarray(a, dtype=float) for a in (traj.position, traj.velocity, traj.acceleration))
    gaps = [float(np.max(np.abs(a[-1] - a[0]))) for a in (pos, vel, acc)]
    if len(traj) < 2 or max(gaps) > 1e-9:
        raise ScenarioError(f"{where}: the reference must end where it starts (position, velocity, acceleration) "
                            f"to be repeated; its ends differ by {gaps[0]:.3g} m, {gaps[1]:.3g} m/s, {gaps[2]:.3g} m/s^2")
    body = slice(0, len(traj) - 1)
    n = (len(traj) - 1) * times + 1
    tile = lambda a: np.vstack([np.tile(a[body], (times, 1)), a[-1:]])  # noqa: E731
    rotation = {}
    if traj.psi is not None:  # the orientation repeats with the path
        psi = [np.asarray(a, dtype=float)[:, None] for a in (traj.psi, traj.psi_rate, traj.psi_acceleration)]
        if max(float(abs(a[-1, 0] - a[0, 0])) for a in psi) > 1e-9:
            raise ScenarioError(f"{where}: the reference must end with the orientation it starts with to be repeated")
        rotation = dict(zip(("psi", "psi_rate", "psi_acceleration"), (tile(a)[:, 0] for a in psi)))
    return Trajectory(t=np.arange(n) * traj.ts, position=tile(pos), velocity=tile(vel), acceleration=tile(acc),
                      **rotation)


def schema_markdown_lines() -> list[str]:
    """Markdown reference of ``[reference]`` and every planner's keys."""
    lines = ["## [reference]", "", REFERENCE_DOC, "",
             "| key | type | unit | default | range | meaning |", "|---|---|---|---|---|---|",
             "| `planner` | str | — | `\"test_trajectory\"` | " + " \\| ".join(f"`{n}`" for n in PLANNERS)
             + " | Which planner makes the reference. |",
             ] + markdown_rows((REPEAT,))[2:] + [""]
    for p in PLANNERS.values():
        lines.extend([f"### planner = \"{p.name}\"", "", p.doc, ""])
        lines.extend(markdown_rows(p.keys) if p.keys else ["No further keys."])
        lines.append("")
    return lines
