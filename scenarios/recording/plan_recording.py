"""Write a planned reference to one Rerun recording (``plan.rrd``, ``sliding-star plan``).

The guides (or the bases of rotary drives) and the reference path and point as in a run's
recording, and over the timelines ``time`` and ``step``: the velocity, speed, acceleration and its
magnitude of the reference, its rotation, rate and angular acceleration when it turns the platform
(psi, omega, alpha of (20)-(23)), and the nominal drive forces or torques (the paper's Figures 2, 4
and 6). SI units; entity paths in
``docs/recording.md`` (the constants below are their single source). Deterministic: the recording
id is derived from the scenario name and the seed, and no wall-clock data is written.
"""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios.recording.entities import (
    REFERENCE_PATH,
    REFERENCE_POINT,
    TIMELINE_TIME,
    Writer,
    drive_colors,
    indexes,
    recording_id,
    xyz,
)
from sliding_star.scenarios.recording.run_robot import RobotDescription, describe_model, log_static_robot
from sliding_star.model.kinematics import Geometry

__all__ = ["PLAN", "PLAN_ACCELERATION", "PLAN_ACCELERATION_NORM", "PLAN_ANGLE", "PLAN_ANGULAR_ACCELERATION",
           "PLAN_ANGULAR_VELOCITY", "PLAN_DRIVE_FORCE", "PLAN_SPEED", "PLAN_VELOCITY", "write_plan_recording"]

#: Root of the plan's time series.
PLAN = "/plan"
#: Scalars x2: v_x, v_z of the reference [m/s].
PLAN_VELOCITY = f"{PLAN}/velocity"
#: Scalars: the speed |v| [m/s].
PLAN_SPEED = f"{PLAN}/speed"
#: Scalars x2: a_x, a_z of the reference [m/s^2].
PLAN_ACCELERATION = f"{PLAN}/acceleration"
#: Scalars: |a| [m/s^2].
PLAN_ACCELERATION_NORM = f"{PLAN}/acceleration_norm"
#: Scalars x nu: the nominal drive forces (or torques) u_1..u_nu [N or N m].
PLAN_DRIVE_FORCE = f"{PLAN}/drive_force"
#: Scalars: the platform's rotation psi of a turning reference [rad].
PLAN_ANGLE = f"{PLAN}/angle"
#: Scalars: its rate omega [rad/s].
PLAN_ANGULAR_VELOCITY = f"{PLAN}/angular_velocity"
#: Scalars: its angular acceleration alpha [rad/s^2].
PLAN_ANGULAR_ACCELERATION = f"{PLAN}/angular_acceleration"

_X_COLOR, _Z_COLOR, _NORM_COLOR = (76, 114, 176), (221, 132, 82), (34, 34, 34)


def _blueprint(turns: bool, drive_unit: str) -> rrb.Blueprint:
    linked = rrb.TimeAxis(link="LinkToGlobal")
    robot = rrb.Spatial3DView(
        name="Reference, x–z plane [m]", origin="/", contents=["/robot/**"],
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.1, plane=rr.components.Plane3D.ZX),
        eye_controls=rrb.EyeControls3D(kind="Orbital", position=(0.0, -1.6, 0.15), look_target=(0.0, 0.0, 0.0),
                                       eye_up=(0.0, 0.0, 1.0)))
    series = [
        rrb.TimeSeriesView(name="Speed [m/s]", origin=PLAN, contents=[PLAN_SPEED, PLAN_VELOCITY], axis_x=linked),
        rrb.TimeSeriesView(name="Acceleration [m/s²]", origin=PLAN,
                           contents=[PLAN_ACCELERATION_NORM, PLAN_ACCELERATION], axis_x=linked),
        rrb.TimeSeriesView(name=f"Drive {'forces' if drive_unit == 'N' else 'inputs'} [{drive_unit}]",
                           origin=PLAN_DRIVE_FORCE, axis_x=linked),
    ]
    if turns:
        series.insert(2, rrb.TimeSeriesView(name="Rotation [rad, rad/s, rad/s²]", origin=PLAN, axis_x=linked,
                                            contents=[PLAN_ANGLE, PLAN_ANGULAR_VELOCITY, PLAN_ANGULAR_ACCELERATION]))
    return rrb.Blueprint(rrb.Horizontal(robot, rrb.Vertical(*series), column_shares=[2.0, 3.0]),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=TIMELINE_TIME, state="collapsed"))


def _robot(robot: mujoco.MjModel | Geometry, nu: int) -> tuple[RobotDescription | None, Geometry | None]:
    """The description of the plant's model, or Sliding Star's geometry (drawn in closed form)."""
    if isinstance(robot, mujoco.MjModel):
        return describe_model(robot), None
    return RobotDescription("sliding_star", ("x", "z"), ("m", "m"), ("N",) * nu, np.asarray(robot.force_limit)), robot


def write_plan_recording(name: str, seed: int, traj: Trajectory, drive_force: np.ndarray,
                         robot: mujoco.MjModel | Geometry, path: Path) -> float:
    """Write a planned reference to one Rerun recording at ``path``; return the seconds it took.

    Parameters
    ----------
    name : str
        Name of the plan (the scenario's name and ``-plan``).
    seed : int
        The scenario's seed (part of the fixed recording id).
    traj : Trajectory
        A reference: position (n, 2) (x, z) or (n, 3) (x, y, z) [m], velocity [m/s],
        acceleration [m/s²], and the rotation psi [rad] with its rate and acceleration when it
        turns the platform.
    drive_force : ndarray, shape (n, nu)
        Nominal drive forces [N] (or torques [N m]) along the reference.
    robot : mujoco.MjModel or Geometry
        The plant's model (for the guides or bases and the drive units), or Sliding Star's geometry.
    path : Path
        The ``.rrd`` file to write (overwritten; removed again if writing fails).
    """
    path = Path(path)
    start = time.perf_counter()
    drive_force = np.asarray(drive_force, dtype=float)
    description, geometry = _robot(robot, drive_force.shape[1])
    turns = traj.psi is not None
    rec = rr.RecordingStream("sliding_star", recording_id=recording_id(name, seed), send_properties=False)
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(path, default_blueprint=_blueprint(turns, description.drive_unit))
        rec.send_recording_name(f"{name} (seed {seed})")
        w = Writer(rec)
        w.static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        log_static_robot(w, description, geometry)
        position = np.asarray(traj.position, dtype=float) if traj.dim == 3 else xyz(np.asarray(traj.position[:, :2], dtype=float))
        idx = indexes(traj.t, traj.ts)
        if position.shape[0] >= 2:
            w.static(REFERENCE_PATH, rr.LineStrips3D([position], radii=0.0015, colors=(20, 20, 20),
                                                     labels="reference", show_labels=False))
        w.static(REFERENCE_POINT, rr.Points3D.from_fields(radii=-5.0, colors=(20, 20, 20)))
        w.columns(REFERENCE_POINT, idx, rr.Points3D.columns(positions=position))
        vel, acc = traj.velocity, traj.acceleration
        colors = [_X_COLOR, _Z_COLOR] if traj.dim == 2 else [_X_COLOR, _NORM_COLOR, _Z_COLOR]
        w.scalars(PLAN_VELOCITY, idx, vel, [f"v_{a}" for a in traj.axes], colors, widths=1.0)
        w.scalars(PLAN_SPEED, idx, np.linalg.norm(vel, axis=1), "|v|", [_NORM_COLOR])
        w.scalars(PLAN_ACCELERATION, idx, acc, [f"a_{a}" for a in traj.axes], colors, widths=1.0)
        w.scalars(PLAN_ACCELERATION_NORM, idx, np.linalg.norm(acc, axis=1), "|a|", [_NORM_COLOR])
        if turns:
            w.scalars(PLAN_ANGLE, idx, traj.psi, "psi", [_NORM_COLOR])
            w.scalars(PLAN_ANGULAR_VELOCITY, idx, traj.psi_rate, "omega", [_X_COLOR], widths=1.0)
            w.scalars(PLAN_ANGULAR_ACCELERATION, idx, traj.psi_acceleration, "alpha", [_Z_COLOR], widths=1.0)
        nu = drive_force.shape[1]
        w.scalars(PLAN_DRIVE_FORCE, idx, drive_force, [f"u_{i + 1}" for i in range(nu)], drive_colors(nu))
        rec.flush(timeout_sec=60.0)
    except BaseException:
        rec.disconnect()
        path.unlink(missing_ok=True)
        raise
    rec.disconnect()
    return time.perf_counter() - start
