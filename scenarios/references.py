"""The ``[reference]`` table: which planner makes the reference, with its keys, and building it.

Each planner declares its keys (``Key``) and a builder ``(values, model, ts) -> Trajectory``.
Every reference is checked sample by sample against the workspace of the nominal model before
anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

import planners
from planners import kinematic, paths, range_space
from planners.trajectory import Trajectory
from scenarios.schema import Key, ScenarioError, Table, check_table, markdown_rows
from sliding_star.errors import SlidingStarError
from sliding_star.model import RobotModel

Builder = Callable[[dict[str, Any], RobotModel, float], Trajectory]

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


def _kinematic(path: paths.Path, v: dict[str, Any], ts: float) -> Trajectory:
    if v["order"] not in (3, 5):
        raise SlidingStarError(f"order: expected 3 or 5, got {v['order']}")
    cfg = kinematic.KinematicConfig(ts=ts, order=v["order"], v_max=v["v_max"], a_max=v["a_max"],
                                    t_final=v["t_final"] or None)
    return kinematic.plan_kinematic(path, cfg)


def _point_to_point(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    return _kinematic(paths.Line(v["start"], v["end"]), v, ts)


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
    return _kinematic(path, v, ts)


def _hold(v: dict[str, Any], model: RobotModel, ts: float) -> Trajectory:
    n = int(round(v["duration"] / ts)) + 1
    pos = np.tile(np.asarray(v["position"], dtype=float), (n, 1))
    zeros = np.zeros_like(pos)
    return Trajectory(t=np.arange(n) * ts, position=pos, velocity=zeros, acceleration=zeros.copy())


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
    return planners.test_trajectory(ts, cfg)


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
    path = _corridor_path(v)
    if path is None:
        return _bounds_corridor(v, ts).reference(ts)
    center = kinematic.plan_kinematic(path, kinematic.KinematicConfig(ts=ts, v_max=v["v_max"], a_max=v["a_max"]))
    return range_space.with_corridor(center, range_space.Corridor.around(center, *_widths(v)))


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
        ), _test_trajectory),
        Planner("curve_based", "Dynamic curve-based design (25)-(26): GPC on the nominal model reaches `end` at "
                "`t_final`, only the last k outputs penalised, the horizon shrinking.", (
            Key("start", "vec2", (-0.06, -0.05), "m", "Start point (at rest).", lo=-1.0, hi=1.0),
            Key("end", "vec2", (0.07, 0.06), "m", "End point.", lo=-1.0, hi=1.0),
            Key("t_final", "float", 1.0, "s", "Time T of the motion.", lo=0.0, positive=True, hi=60.0),
            Key("qy", "float", 1e6, "1/m", "Square-root penalization of the last k outputs.", lo=0.0, positive=True, hi=1e12),
            Key("qu", "float", 1.0, "1/N", "Square-root penalization of the forces.", lo=0.0, positive=True, hi=1e6),
            Key("k", "int", 2, "", "Model order: number of penalised outputs at the end.", lo=1, hi=10),
            _DESIGN_GRID,
        ), _curve_based),
        Planner("range_space", "Dynamic range-space design (27)-(28): GPC on the nominal model keeps inside a "
                "corridor r_a <= y <= r_b, penalizations changing with the bounds.", (
            Key("start", "vec2", None, "m", "Start point (at rest); default the centre of the corridor's first box.",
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
            Key("start", "vec2", (0.0, 0.0), "m", "Start point (x, z).", lo=-1.0, hi=1.0),
            Key("end", "vec2", (0.05, 0.05), "m", "End point (x, z).", lo=-1.0, hi=1.0),
        ) + _LIMITS, _point_to_point),
        Planner("path", "Kinematic design (20)-(24) along a circle, a figure-eight or a polyline, rest to rest.", (
            Key("shape", "str", "circle", "", "Path shape.", choices=("circle", "lemniscate", "polyline")),
            Key("center", "vec2", (0.0, 0.0), "m", "Centre of the circle or the figure-eight.", lo=-1.0, hi=1.0),
            Key("radius", "float", 0.05, "m", "Circle radius.", lo=0.0, positive=True, hi=0.2),
            Key("a", "float", 0.08, "m", "Figure-eight half width.", lo=0.0, positive=True, hi=0.2),
            Key("b", "float", 0.05, "m", "Figure-eight half height.", lo=0.0, positive=True, hi=0.2),
            Key("points", "points", None, "m", "Polyline corner points [[x, z], ...].", lo=-1.0, hi=1.0),
            Key("blend_radius", "float", 0.0, "m", "Polyline corner blend radius.", lo=0.0, hi=0.1),
        ) + _LIMITS, _path),
        Planner("hold", "Hold one position (for example against gravity).", (
            Key("position", "vec2", (0.0, 0.0), "m", "Position held (x, z).", lo=-1.0, hi=1.0),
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


def check(raw: Any, where: str) -> dict[str, Any]:
    """Validate the ``[reference]`` table: the planner's name, then its keys."""
    raw = {} if raw is None else raw
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: expected a table, got {raw!r}")
    planner_key = Key("planner", "str", "test_trajectory", "", "", choices=tuple(PLANNERS))
    name = planner_key.check(raw.get("planner", "test_trajectory"), f"{where}.planner")
    planner = PLANNERS[name]
    table = Table("reference", "", (planner_key, REPEAT))
    values = check_table(table, raw, where, extra=planner.keys)
    return values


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
    pos = np.asarray(traj.position)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ScenarioError(f"{where}: the reference must be planar (x, z), got shape {pos.shape}")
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
    return Trajectory(t=np.arange(n) * traj.ts, position=tile(pos), velocity=tile(vel), acceleration=tile(acc))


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
