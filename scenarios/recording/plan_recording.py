"""Write a planned reference to one Rerun recording (``plan.rrd``, ``sliding-star plan``).

The guides and the reference path and point as in a run's recording, and over the timelines
``time`` and ``step``: the velocity, speed, acceleration and its magnitude of the reference and
the nominal drive forces (the paper's Figures 2, 4 and 6). SI units; entity paths in
``docs/recording.md`` (the constants below are their single source). Deterministic: the recording
id is derived from the scenario name and the seed, and no wall-clock data is written.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from planners.trajectory import Trajectory
from scenarios.recording.run_recording import (
    DRIVE_COLORS,
    TIMELINE_TIME,
    _indexes,
    _log_geometry,
    _Writer,
    recording_id,
)
from scenarios.runlog import RunResult
from sliding_star.kinematics import Geometry

__all__ = ["PLAN", "PLAN_ACCELERATION", "PLAN_ACCELERATION_NORM", "PLAN_DRIVE_FORCE", "PLAN_SPEED", "PLAN_VELOCITY",
           "write_plan_recording"]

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
#: Scalars x3: the nominal drive forces u_1..u_3 [N].
PLAN_DRIVE_FORCE = f"{PLAN}/drive_force"

_X_COLOR, _Z_COLOR, _NORM_COLOR = (76, 114, 176), (221, 132, 82), (34, 34, 34)


def _blueprint() -> rrb.Blueprint:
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
        rrb.TimeSeriesView(name="Drive forces [N]", origin=PLAN_DRIVE_FORCE, axis_x=linked),
    ]
    return rrb.Blueprint(rrb.Horizontal(robot, rrb.Vertical(*series), column_shares=[2.0, 3.0]),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=TIMELINE_TIME, state="collapsed"))


def write_plan_recording(name: str, seed: int, traj: Trajectory, drive_force: np.ndarray, geometry: Geometry,
                         path: Path) -> float:
    """Write a planned reference to one Rerun recording at ``path``; return the seconds it took.

    Parameters
    ----------
    name : str
        Name of the plan (the scenario's name and ``-plan``).
    seed : int
        The scenario's seed (part of the fixed recording id).
    traj : Trajectory
        A planar reference: position (n, 2) [m], velocity [m/s], acceleration [m/s²].
    drive_force : ndarray, shape (n, 3)
        Nominal drive forces [N] along the reference.
    geometry : Geometry
        The plant's geometry (for the guides).
    path : Path
        The ``.rrd`` file to write (overwritten; removed again if writing fails).
    """
    path = Path(path)
    start = time.perf_counter()
    rec = rr.RecordingStream("sliding_star", recording_id=recording_id(name, seed), send_properties=False)
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(path, default_blueprint=_blueprint())
        rec.send_recording_name(f"{name} (seed {seed})")
        w = _Writer(rec)
        w.static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        position = np.asarray(traj.position[:, :2], dtype=float)
        _log_geometry(w, RunResult(scenario=name, seed=seed, ts=traj.ts, geometry=geometry, reference_t=traj.t,
                                   reference_position=position, runs=[]))
        idx = _indexes(traj.t, traj.ts)
        vel, acc = traj.velocity[:, :2], traj.acceleration[:, :2]
        w.scalars(PLAN_VELOCITY, idx, vel, ["v_x", "v_z"], [_X_COLOR, _Z_COLOR], widths=1.0)
        w.scalars(PLAN_SPEED, idx, np.linalg.norm(vel, axis=1), "|v|", [_NORM_COLOR])
        w.scalars(PLAN_ACCELERATION, idx, acc, ["a_x", "a_z"], [_X_COLOR, _Z_COLOR], widths=1.0)
        w.scalars(PLAN_ACCELERATION_NORM, idx, np.linalg.norm(acc, axis=1), "|a|", [_NORM_COLOR])
        w.scalars(PLAN_DRIVE_FORCE, idx, drive_force, ["u_1", "u_2", "u_3"], DRIVE_COLORS)
        rec.flush(timeout_sec=60.0)
    except BaseException:
        rec.disconnect()
        path.unlink(missing_ok=True)
        raise
    rec.disconnect()
    return time.perf_counter() - start
