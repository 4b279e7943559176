"""Write a run to one Rerun recording (``.rrd``).

The recording shows the robot animated in 3-D (guides or bases, carriages, arms or links, the
platform and, when it turns, its outline), the reference path and each controller's actual path,
and per controller the tracking error per platform coordinate, the reference and actual
coordinates, drive forces (or torques) and currents, internal force, loop-closure violation,
controller time and events, on two timelines: ``time`` (a duration, seconds of simulated time)
and ``step`` (the control step index k). A default blueprint puts the 3-D view beside the
time-series panels. Any robot of the family is recorded: k = 2 or 3 platform coordinates
(x, z[, phi]) and any number of drives.

Every entity path is documented in ``docs/recording.md``; the constants and :func:`controller_path`
(:mod:`~scenarios.recording.entities`) are the single source of those paths. Values are in SI
units (m, rad, N, N m, A, s) exactly as in :class:`~scenarios.runlog.ControllerRun`; the 2-D points
(x, z) of the vertical plane are drawn in 3-D at y = 0 with z up.

Logging is columnar (``send_columns``, one call per entity), so it costs a few microseconds per
control step. The file is deterministic: the recording id is derived from the scenario name and
the seed, no ``log_time`` timeline and no wall-clock start time are written, and the only
wall-clock data, the controller time per step, is left out with ``include_timing=False``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import rerun as rr

from sliding_star.scenarios.recording.entities import (
    BASES,
    CONTROLLER_COLORS,
    CONTROLLERS,
    DRIVE_COLORS,
    ERROR_MM,
    ERROR_MRAD,
    GUIDES,
    REFERENCE,
    REFERENCE_PATH,
    REFERENCE_POINT,
    SUMMARY,
    TIMELINE_STEP,
    TIMELINE_TIME,
    Writer,
    controller_path,
    drive_colors,
    error_norm,
    indexes,
    recording_id,
    xyz,
)
from sliding_star.scenarios.recording.run_layout import blueprint
from sliding_star.scenarios.recording.run_robot import RobotDescription, describe, log_robot, log_static_robot
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.plant.plant import drive_constants

__all__ = [
    "BASES",
    "CONTROLLERS",
    "CONTROLLER_COLORS",
    "DRIVE_COLORS",
    "ERROR_MM",
    "ERROR_MRAD",
    "GUIDES",
    "REFERENCE",
    "REFERENCE_PATH",
    "REFERENCE_POINT",
    "SUMMARY",
    "TIMELINE_STEP",
    "TIMELINE_TIME",
    "controller_path",
    "recording_id",
    "write_recording",
]

_EX_COLOR, _EZ_COLOR = (95, 95, 95), (175, 175, 175)  # error components: greys beside the controller colour
_EY_COLOR = (135, 135, 135)
_REFERENCE_COLOR = (20, 20, 20)
_PATH_RADIUS = 0.0015
# The reference point in UI points (a negative radius in Rerun): the same size at any zoom.
_REFERENCE_POINT_UI_RADIUS = -5.0


def _rms(values: np.ndarray) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _log_reference(w: Writer, robot: RobotDescription, result: RunResult) -> None:
    """The reference path (*static*), the animated reference point and its coordinates over time."""
    ref = np.asarray(result.reference_position, dtype=float)
    if ref.shape[0] >= 2:
        w.static(REFERENCE_PATH, rr.LineStrips3D([xyz(ref, robot.output_names)], radii=_PATH_RADIUS, colors=_REFERENCE_COLOR,
                                                 labels="reference", show_labels=False))
    if ref.shape[0] >= 1:
        index = indexes(result.reference_t, result.ts)
        w.static(REFERENCE_POINT, rr.Points3D.from_fields(radii=_REFERENCE_POINT_UI_RADIUS, colors=_REFERENCE_COLOR))
        w.columns(REFERENCE_POINT, index, rr.Points3D.columns(positions=xyz(ref, robot.output_names)))
        for i, name in enumerate(robot.output_names[: ref.shape[1]]):
            w.scalars(f"{REFERENCE}/{name}", index, ref[:, i], f"reference {name}", [_REFERENCE_COLOR], widths=2.0)


def _log_errors(w: Writer, robot: RobotDescription, run: ControllerRun, index: list, color) -> None:
    """Errors per coordinate in SI units and, for the plots, in mm (x, (y,) z, |e|) and mrad (phi)."""
    label, err = run.label, run.error
    norm = error_norm(err, robot.output_units)
    for i, name in enumerate(robot.output_names):
        w.scalars(controller_path(label, "error", name), index, err[:, i], f"{label} e_{name}", [color])
    w.scalars(controller_path(label, "error", "norm"), index, norm, f"{label} |e|", [color])
    # The same errors in mm and mrad for the plots (Rerun's plots have no unit scaling).
    greys = [_EX_COLOR, _EZ_COLOR] if robot.output_units.count("m") == 2 else [_EX_COLOR, _EY_COLOR, _EZ_COLOR]
    metre = 0
    for i, name in enumerate(robot.output_names):
        if robot.output_units[i] == "m":
            w.scalars(controller_path(label, ERROR_MM, name), index, err[:, i] * 1e3, f"e_{name}",
                      [greys[metre % len(greys)]], widths=1.0)
            metre += 1
        else:
            w.scalars(controller_path(label, ERROR_MRAD, name), index, err[:, i] * 1e3, label, [color], widths=2.0)
    w.scalars(controller_path(label, ERROR_MM, "norm"), index, norm * 1e3, label, [color], widths=2.0)
    for i, name in enumerate(robot.output_names):
        w.scalars(controller_path(label, "position", name), index, run.position[:, i], label, [color])


def _log_drives(w: Writer, robot: RobotDescription, run: ControllerRun, index: list) -> None:
    """Drive forces (or torques) applied and commanded, their currents, drive positions."""
    label, nu = run.label, run.force.shape[1]
    names, colors = [f"drive {i + 1}" for i in range(nu)], drive_colors(nu)
    w.scalars(controller_path(label, "force"), index, run.force, names, colors)
    w.scalars(controller_path(label, "force_command"), index, run.force_command,
              [f"{n} (command)" for n in names], colors, widths=1.0)
    w.scalars(controller_path(label, "current"), index, np.asarray(run.force) / drive_constants(robot.drive_units),
              names, colors)
    w.scalars(controller_path(label, "drive_position"), index, run.drive_position, names, colors)


def _log_controller(w: Writer, robot: RobotDescription, result: RunResult, run: ControllerRun, color,
                    include_timing: bool) -> None:
    label = run.label
    if run.steps == 0:
        w.static(controller_path(label, "events"),
                 rr.TextLog(f"{label}: no steps logged ({run.status})", level=rr.TextLogLevel.ERROR))
        return
    index = indexes(run.t, result.ts)
    log_robot(w, robot, result, run, index, color)
    _log_errors(w, robot, run, index, color)
    _log_drives(w, robot, run, index)
    w.scalars(controller_path(label, "internal_force"), index, run.internal_force, label, [color])
    w.scalars(controller_path(label, "loop_violation"), index, run.loop_violation, label, [color])
    if include_timing:
        w.scalars(controller_path(label, "controller_time"), index, run.controller_time, label, [color])
    for name, values in run.diagnostics.items():  # the controller's own named scalars
        w.scalars(controller_path(label, "diagnostics", name), index, values, f"{label} {name}", [color])
    _log_events(w, result, run)


def _log_events(w: Writer, result: RunResult, run: ControllerRun) -> None:
    """The run's events at their times (WARN) and a last entry: finished (INFO) or stopped (ERROR)."""
    label, k = run.label, run.steps
    ev_t = [float(t) for t, _ in run.events]
    ev_text = [f"{label}: {text}" for _, text in run.events]
    ev_level = [rr.TextLogLevel.WARN] * len(ev_t)
    ev_t.append(float(run.t[-1]))
    if run.status == "ok":
        ev_text.append(f"{label} ({run.name}): finished, {k} steps")
        ev_level.append(rr.TextLogLevel.INFO)
    else:
        ev_text.append(f"{label} ({run.name}): stopped after {k} steps: {run.status}")
        ev_level.append(rr.TextLogLevel.ERROR)
    order = np.argsort(np.asarray(ev_t), kind="stable")
    w.columns(controller_path(label, "events"), indexes(np.asarray(ev_t)[order], result.ts),
              rr.TextLog.columns(text=[ev_text[i] for i in order], level=[ev_level[i] for i in order]))


def _summary(result: RunResult, robot: RobotDescription) -> str:
    turns = robot.turns
    phi = robot.output_names.index("phi") if turns else -1
    lines = [
        f"# Sliding Star testbed run: `{result.scenario}`",
        "",
        f"robot `{robot.name}` (outputs {', '.join(robot.output_names)}; {len(robot.drive_units)} drives), "
        f"seed {result.seed}, Ts = {result.ts * 1e3:g} ms",
        "",
        "| controller | name | steps | status | RMS error [mm] | max error [mm] |" + (" RMS e_phi [mrad] |" if turns else ""),
        "|---|---|---:|---|---:|---:|" + ("---:|" if turns else ""),
    ]
    for run in result.runs:
        e = error_norm(run.error, robot.output_units) if run.steps else np.zeros(0)
        emax = float(np.max(e)) * 1e3 if e.size else float("nan")
        row = f"| {run.label} | {run.name} | {run.steps} | {run.status} | {_rms(e) * 1e3:.4g} | {emax:.4g} |"
        if turns:
            row += f" {_rms(run.error[:, phi]) * 1e3 if run.steps else float('nan'):.4g} |"
        lines.append(row)
    lines += ["", "Entity paths and units: see `docs/recording.md`."]
    return "\n".join(lines)


def write_recording(
    result: RunResult,
    path: Path,
    *,
    include_timing: bool = True,
    application_id: str = "sliding_star",
    stream_to: str | None = None,
) -> float:
    """Write ``result`` to one Rerun recording at ``path`` and return the seconds it took.

    Parameters
    ----------
    result : RunResult
        The run to record.
    path : Path
        The ``.rrd`` file to write (overwritten; removed again if writing fails).
    include_timing : bool
        Log each controller's wall-clock time per step (``/controllers/{label}/controller_time``).
        It is the only non-deterministic series: leave it out for byte-for-byte comparable
        recordings (``rerun rrd compare``).
    application_id : str
        Rerun application id.
    stream_to : str, optional
        gRPC proxy URL of a Rerun viewer (:func:`~scenarios.recording.viewer.viewer_url`) that gets
        the recording too, as it is written.

    Returns
    -------
    float
        Wall-clock seconds spent building, logging, flushing and writing the recording.
    """
    path = Path(path)
    start = time.perf_counter()
    rec = rr.RecordingStream(
        application_id,
        recording_id=recording_id(result.scenario, result.seed, [run.label for run in result.runs]),
        send_properties=False,  # the default properties carry a wall-clock start time
    )
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        robot = describe(result)
        layout = blueprint(result, robot, include_timing)
        if stream_to is None:
            rec.save(path, default_blueprint=layout)
        else:
            rec.set_sinks(rr.FileSink(path), rr.GrpcSink(stream_to), default_blueprint=layout)
        rec.send_recording_name(f"{result.scenario} (seed {result.seed})")
        rec.send_property(
            "run",
            rr.AnyValues(scenario=result.scenario, seed=int(result.seed), ts_s=float(result.ts),
                         controllers=[run.label for run in result.runs], robot=robot.name,
                         outputs=list(robot.output_names), output_units=list(robot.output_units),
                         drive_units=list(robot.drive_units)),
        )
        w = Writer(rec)
        w.static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        w.static(SUMMARY, rr.TextDocument(_summary(result, robot), media_type="text/markdown"))
        log_static_robot(w, robot, getattr(result, "geometry", None))
        _log_reference(w, robot, result)
        for i, run in enumerate(result.runs):
            color = CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)]
            _log_controller(w, robot, result, run, color, include_timing)
        rec.flush(timeout_sec=60.0)
    except BaseException:
        rec.disconnect()
        path.unlink(missing_ok=True)
        raise
    rec.disconnect()
    return time.perf_counter() - start
