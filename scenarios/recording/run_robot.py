"""The robot of a run as the recording and the figure see it: names, units and the 3-D drawing.

A run carries the plant's MuJoCo model (``RunResult.plant_model``) and each controller's joint
coordinates per step (``ControllerRun.qpos``, (K, nq)); from those any robot of the family is drawn
(:class:`~scenarios.recording.robot_drawing.RobotDrawing`). A Sliding Star result, which carries
its geometry (``RunResult.geometry``), is drawn from it in closed form, the same drawing at a
quarter of the cost: carriages at p0 + q e, arms from the carriage hinges to the platform point.
Without either, only the platform and its path are drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import rerun as rr

from sliding_star.scenarios.recording.entities import BASES, GUIDES, Writer, controller_path, strips, xyz
from sliding_star.scenarios.recording.robot_drawing import RobotDrawing, RobotFrames
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.model.kinematics import Geometry

__all__ = ["RobotDescription", "describe", "describe_model", "log_robot", "log_static_robot"]

#: Names and units of the platform coordinates by their number k (results without a plant model).
_OUTPUTS = {2: (("x", "z"), ("m", "m")), 3: (("x", "z", "phi"), ("m", "m", "rad"))}
_UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad"}

# Sizes in the 3-D view [m] and colours.
_GUIDE_RADIUS = 0.006
_BASE_RADIUS = 0.02
_ARM_RADIUS = 0.005
_OUTLINE_RADIUS = 0.004
_PATH_RADIUS = 0.0015
_PLATFORM_RADIUS = 0.015
_GUIDE_COLOR = (110, 110, 110)
#: Carriage boxes of a result drawn from Sliding Star's geometry: along the guide, across the plane (y), normal.
_CARRIAGE_HALF_SIZES = (0.04, 0.018, 0.022)


@dataclass(frozen=True)
class RobotDescription:
    """Names, units and limits of a run's robot, and its drawing.

    Attributes
    ----------
    name : str
        The robot's model name.
    output_names, output_units : tuple of str
        Platform coordinates y (``"x"``, ``"z"``[, ``"phi"``]; ``"x"``, ``"y"``, ``"z"`` in space)
        and their units (``"m"``, ``"rad"``).
    drive_units : tuple of str
        Unit of each drive input, ``"N"`` or ``"N m"``.
    force_limit : ndarray, shape (nu,)
        Largest drive input magnitude [N or N m] (inf where unlimited or unknown).
    drawing : RobotDrawing or None
        The drawing from the plant's model (None for a result without one).
    """

    name: str
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    drive_units: tuple[str, ...]
    force_limit: np.ndarray
    drawing: RobotDrawing | None = None

    @property
    def force_drives(self) -> bool:
        """Whether every drive is a force drive [N] (then its current is force / k_F)."""
        return all(u == "N" for u in self.drive_units)

    @property
    def drive_unit(self) -> str:
        """The drives' unit for titles: ``"N"``, ``"N m"`` or ``"N, N m"`` for a mixed set."""
        return ", ".join(dict.fromkeys(self.drive_units))

    @property
    def turns(self) -> bool:
        """Whether the platform has an orientation coordinate."""
        return "phi" in self.output_names


def _shape(result: RunResult, column: str, default: int) -> int:
    """Columns of a run array (the first run with steps), else ``default``."""
    for run in result.runs:
        values = np.asarray(getattr(run, column))
        if values.ndim == 2 and values.shape[0]:
            return int(values.shape[1])
    return default


def describe_model(model: mujoco.MjModel) -> RobotDescription:
    """The robot of a MuJoCo model of the family (names, units and limits from the model)."""
    d = RobotDrawing(model)
    return RobotDescription(d.name, d.output_names, d.output_units, d.drive_units, d.force_limit, d)


def describe(result: RunResult) -> RobotDescription:
    """The robot of ``result``: from its plant model when it carries one, else from the shapes of
    its logged arrays (k platform coordinates, nu force drives) and Sliding Star's geometry."""
    model = getattr(result, "plant_model", None)
    if model is not None:
        described = describe_model(model)
        names = next((tuple(r.output_names) for r in result.runs), described.output_names)
        if names != described.output_names and set(names) == set(described.output_names):
            described = RobotDescription(described.name, names, tuple(_UNITS[n] for n in names),
                                         described.drive_units, described.force_limit, described.drawing)
        return described
    ref = np.asarray(result.reference_position)
    k = _shape(result, "position", ref.shape[1] if ref.ndim == 2 else 2)
    nu = _shape(result, "force", 3)
    names, units = _OUTPUTS.get(k, (tuple(f"y{i + 1}" for i in range(k)), ("m",) * k))
    geometry = getattr(result, "geometry", None)
    limit = np.asarray(geometry.force_limit, dtype=float) if geometry is not None else np.full(nu, np.inf)
    return RobotDescription("sliding_star" if geometry is not None else "robot", names, units, ("N",) * nu,
                            limit if limit.shape == (nu,) else np.full(nu, np.inf))


def _star_frames(result: RunResult, run: ControllerRun) -> tuple[RobotFrames, np.ndarray]:
    """Sliding Star's carriages and arms from its geometry in closed form, and the box half sizes."""
    g = result.geometry
    carriages = xyz(run.carriage_positions(g))  # (K, 3, 3)
    platform = xyz(run.position)
    arms = np.stack([carriages, np.repeat(platform[:, None, :], carriages.shape[1], axis=1)], axis=2)
    angle = np.arctan2(-g.e[:, 1], g.e[:, 0])  # rotation about +y taking +x onto the guide
    quats = np.stack([np.zeros_like(angle), np.sin(angle / 2), np.zeros_like(angle), np.cos(angle / 2)], axis=-1)
    frames = RobotFrames(carriages, np.broadcast_to(quats, carriages.shape[:2] + (4,)), arms, None)
    return frames, np.tile(_CARRIAGE_HALF_SIZES, (carriages.shape[1], 1))


def log_static_robot(w: Writer, robot: RobotDescription, geometry: Geometry | None = None) -> None:
    """The guides of the prismatic drives and the bases of the rotary drives (*static*), from
    Sliding Star's ``geometry`` (its drive ranges p0 + q e, also with motor bodies behind a
    backlash), else from the robot's drawing."""
    if geometry is not None:
        g = geometry
        guides = np.stack([xyz(g.p0 + g.drive_range[:, :1] * g.e), xyz(g.p0 + g.drive_range[:, 1:] * g.e)], axis=1)
        bases = np.zeros((0, 3))
    elif robot.drawing is not None:
        guides, bases = robot.drawing.guides, robot.drawing.bases
    else:
        return
    if guides.shape[0]:
        w.static(GUIDES, rr.LineStrips3D(guides, radii=_GUIDE_RADIUS, colors=_GUIDE_COLOR, show_labels=False,
                                         labels=[f"guide {i + 1}" for i in range(guides.shape[0])]))
    if bases.shape[0]:
        w.static(BASES, rr.Points3D(bases, radii=_BASE_RADIUS, colors=_GUIDE_COLOR, show_labels=False,
                                    labels=[f"base {i + 1}" for i in range(bases.shape[0])]))


def _frames(robot: RobotDescription, result: RunResult, run: ControllerRun) -> tuple[RobotFrames, np.ndarray] | None:
    """The animated parts of one run and the box half sizes: Sliding Star's from its geometry in
    closed form (the same drawing as from its model, at a quarter of the cost), any other robot's
    from its joint coordinates with the model's drawing; None if there is nothing to draw them from."""
    qpos = getattr(run, "qpos", None)
    if getattr(result, "geometry", None) is not None:
        return _star_frames(result, run)
    if robot.drawing is not None and qpos is not None:
        return robot.drawing.frames(qpos), robot.drawing.box_half_sizes
    return None


def log_robot(w: Writer, robot: RobotDescription, result: RunResult, run: ControllerRun, index: list,
              color) -> None:
    """One controller's robot over its steps: carriages, arms, the platform (and its outline when it
    turns) and the static path of the platform."""
    base, k = controller_path(run.label, "robot"), run.steps
    platform = xyz(run.position, robot.output_names)
    drawn = _frames(robot, result, run)
    if drawn is not None:
        frames, half_sizes = drawn
        nb, nl = frames.box_centers.shape[1], frames.links.shape[1]
        if nb:
            fixed = RobotDrawing.constant_rotations(frames)
            w.static(f"{base}/carriages", rr.Boxes3D(half_sizes=half_sizes, colors=color, fill_mode="solid",
                                                     quaternions=frames.box_quaternions[0] if fixed else None))
            cols = rr.Boxes3D.columns(centers=frames.box_centers.reshape(-1, 3),
                                      quaternions=None if fixed else frames.box_quaternions.reshape(-1, 4))
            w.columns(f"{base}/carriages", index, cols.partition(np.full(k, nb, dtype=np.int64)))
        if nl:
            w.static(f"{base}/arms", rr.LineStrips3D.from_fields(radii=_ARM_RADIUS, colors=color))
            w.columns(f"{base}/arms", index, rr.LineStrips3D.columns(strips=strips(frames.links.reshape(-1, 2, 3)))
                      .partition(np.full(k, nl, dtype=np.int64)))
        if frames.outline is not None:  # the centre, a spoke to the first anchor, the outline through the anchors
            outline = np.concatenate([platform[:, None, :], frames.outline], axis=1)
            w.static(f"{base}/platform_outline", rr.LineStrips3D.from_fields(radii=_OUTLINE_RADIUS, colors=color))
            w.columns(f"{base}/platform_outline", index, rr.LineStrips3D.columns(strips=strips(outline)))
    w.static(f"{base}/platform", rr.Points3D.from_fields(radii=_PLATFORM_RADIUS, colors=color, labels=run.label,
                                                        show_labels=False))
    w.columns(f"{base}/platform", index, rr.Points3D.columns(positions=platform))
    if k >= 2:
        w.static(f"{base}/path", rr.LineStrips3D([platform], radii=_PATH_RADIUS, colors=color, labels=run.label,
                                                 show_labels=False))
