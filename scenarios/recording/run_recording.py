"""Write a run to one Rerun recording (``.rrd``).

The recording shows the robot animated in 3-D (guides, carriages, arms, platform point), the
reference path and each controller's actual path, and per controller the tracking error, drive
forces and currents, internal force, loop-closure violation, controller time and events, on two
timelines: ``time`` (a duration, seconds of simulated time) and ``step`` (the control step index
k). A default blueprint puts the 3-D view beside the time-series panels.

Every entity path is documented in ``docs/recording.md``; the constants and :func:`controller_path`
below are the single source of those paths. Values are in SI units (m, N, A, s) exactly as in
:class:`~scenarios.runlog.ControllerRun`; the 2-D points (x, z) of the vertical plane are drawn in
3-D at y = 0 with z up.

Logging is columnar (``send_columns``, one call per entity), so it costs a few microseconds per
control step. The file is deterministic: the recording id is derived from the scenario name and
the seed, no ``log_time`` timeline and no wall-clock start time are written, and the only
wall-clock data, the controller time per step, is left out with ``include_timing=False``.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from scenarios.runlog import ControllerRun, RunResult
from sliding_star.plant import FORCE_CONSTANT

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_COLORS",
    "DRIVE_COLORS",
    "ERROR_MM",
    "GUIDES",
    "REFERENCE_PATH",
    "REFERENCE_POINT",
    "SUMMARY",
    "TIMELINE_STEP",
    "TIMELINE_TIME",
    "controller_path",
    "recording_id",
    "write_recording",
]

#: Timeline of simulated time (a duration; the viewer shows seconds).
TIMELINE_TIME = "time"
#: Timeline of control steps k = round(t / Ts).
TIMELINE_STEP = "step"

#: Static line strips: the three linear guides over their drive range [m].
GUIDES = "/robot/guides"
#: Static line strip: the whole planned reference path w [m].
REFERENCE_PATH = "/robot/reference/path"
#: Animated point: the reference w(k) [m].
REFERENCE_POINT = "/robot/reference/point"
#: Static markdown document: scenario, seed, Ts, controllers and their RMS errors.
SUMMARY = "/summary"
#: Root of the per-controller entity trees, ``/controllers/{label}/...``.
CONTROLLERS = "/controllers"
#: Per-controller subtree of the tracking error in mm (``x``, ``z``, ``norm``) that the plots show.
ERROR_MM = "error_mm"

# Colours (RGB). Controllers follow matplotlib's tab10, drives Dark2 (as in the figure).
CONTROLLER_COLORS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
]
DRIVE_COLORS = [(27, 158, 119), (217, 95, 2), (117, 112, 179)]
_EX_COLOR, _EZ_COLOR = (95, 95, 95), (175, 175, 175)  # error components: greys beside the controller colour
_GUIDE_COLOR = (110, 110, 110)
_REFERENCE_COLOR = (20, 20, 20)
_DRIVES = ("drive 1", "drive 2", "drive 3")

# Sizes in the 3-D view [m].
_GUIDE_RADIUS = 0.006
_ARM_RADIUS = 0.005
_PATH_RADIUS = 0.0015
_PLATFORM_RADIUS = 0.015
# The reference point in UI points (a negative radius in Rerun): the same size at any zoom.
_REFERENCE_POINT_UI_RADIUS = -5.0
_CARRIAGE_HALF_SIZES = (0.04, 0.018, 0.022)  # along the guide, across the plane (y), normal


def controller_path(label: str, *parts: str) -> str:
    """Entity path of a controller's item, e.g. ``controller_path("gpc", "error", "norm")``.

    The label is escaped with :func:`rerun.escape_entity_path_part`, so any label is safe.
    """
    return "/".join([CONTROLLERS, rr.escape_entity_path_part(label), *parts])


def recording_id(scenario: str, seed: int, labels: Sequence[str] = ()) -> str:
    """The fixed recording id of a run: a UUID-5 of the scenario name, the seed and the labels of
    the controllers run (so that runs of other controllers open as other recordings in one viewer)."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"sliding-star:{scenario}:{int(seed)}:{','.join(labels)}"))


def _xyz(points: np.ndarray) -> np.ndarray:
    """(..., 2) points (x, z) of the vertical plane → (..., 3) points (x, 0, z)."""
    points = np.asarray(points, dtype=float)
    out = np.zeros(points.shape[:-1] + (3,))
    out[..., 0] = points[..., 0]
    out[..., 2] = points[..., 1]
    return out


def _rms(values: np.ndarray) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


class _Writer:
    """One recording being written (holds the stream; no global Rerun state)."""

    def __init__(self, rec: rr.RecordingStream):
        self.rec = rec

    def columns(self, entity: str, indexes: list, columns) -> None:
        self.rec.send_columns(entity, indexes=indexes, columns=columns, strict=True)

    def static(self, entity: str, archetype) -> None:
        self.rec.log(entity, archetype, static=True, strict=True)

    def scalars(self, entity: str, indexes: list, values: np.ndarray, names, colors, widths=1.5):
        """A scalar series; ``values`` (K,) gives one line, (K, n) gives n lines."""
        values = np.asarray(values, dtype=np.float64)
        k = values.shape[0]
        n = 1 if values.ndim == 1 else values.shape[1]
        names = [names] if isinstance(names, str) else list(names)
        self.static(entity, rr.SeriesLines(names=names, colors=colors, widths=[widths] * n))
        cols = rr.Scalars.columns(scalars=values.reshape(-1))
        if n > 1:
            cols = cols.partition(np.full(k, n, dtype=np.int64))
        self.columns(entity, indexes, cols)


def _indexes(t: np.ndarray, ts: float) -> list:
    t = np.asarray(t, dtype=float)
    step = np.rint(t / ts).astype(np.int64)
    return [
        # Rounded to whole nanoseconds here: rerun truncates float seconds (0.006 s → 5999999 ns).
        rr.TimeColumn(TIMELINE_TIME, duration=np.rint(t * 1e9).astype("timedelta64[ns]")),
        rr.TimeColumn(TIMELINE_STEP, sequence=step),
    ]


def _log_geometry(w: _Writer, result: RunResult) -> None:
    g = result.geometry
    lo = g.p0 + g.drive_range[:, :1] * g.e
    hi = g.p0 + g.drive_range[:, 1:] * g.e
    w.static(
        GUIDES,
        rr.LineStrips3D(
            np.stack([_xyz(lo), _xyz(hi)], axis=1),
            radii=_GUIDE_RADIUS,
            colors=_GUIDE_COLOR,
            labels=[f"guide {i + 1}" for i in range(3)],
            show_labels=False,
        ),
    )
    ref = np.asarray(result.reference_position, dtype=float)
    if ref.shape[0] >= 2:
        w.static(
            REFERENCE_PATH,
            rr.LineStrips3D([_xyz(ref)], radii=_PATH_RADIUS, colors=_REFERENCE_COLOR,
                            labels="reference", show_labels=False),
        )
    if ref.shape[0] >= 1:
        w.static(REFERENCE_POINT, rr.Points3D.from_fields(radii=_REFERENCE_POINT_UI_RADIUS,
                                                          colors=_REFERENCE_COLOR))
        w.columns(
            REFERENCE_POINT,
            _indexes(result.reference_t, result.ts),
            rr.Points3D.columns(positions=_xyz(ref)),
        )


def _log_controller(w: _Writer, result: RunResult, run: ControllerRun, color, include_timing):
    g = result.geometry
    label = run.label
    k = run.steps
    robot = controller_path(label, "robot")
    if k == 0:
        w.static(controller_path(label, "events"),
                 rr.TextLog(f"{label}: no steps logged ({run.status})", level=rr.TextLogLevel.ERROR))
        return
    idx = _indexes(run.t, result.ts)
    per_step3 = np.full(k, 3, dtype=np.int64)

    # --- 3-D robot ---------------------------------------------------------------------------
    carriages = _xyz(run.carriage_positions(g))  # (K, 3, 3)
    platform = _xyz(run.position)  # (K, 3)
    angle = np.arctan2(-g.e[:, 1], g.e[:, 0])  # rotation about +y taking +x onto the guide
    quats = [rr.Quaternion(xyzw=[0.0, math.sin(a / 2), 0.0, math.cos(a / 2)]) for a in angle]
    w.static(f"{robot}/carriages",
             rr.Boxes3D(half_sizes=[_CARRIAGE_HALF_SIZES] * 3, quaternions=quats, colors=color,
                        fill_mode="solid"))
    w.columns(f"{robot}/carriages", idx,
              rr.Boxes3D.columns(centers=carriages.reshape(-1, 3)).partition(per_step3))
    arms = np.stack([carriages, np.repeat(platform[:, None, :], 3, axis=1)], axis=2)  # (K,3,2,3)
    w.static(f"{robot}/arms", rr.LineStrips3D.from_fields(radii=_ARM_RADIUS, colors=color))
    w.columns(f"{robot}/arms", idx,
              rr.LineStrips3D.columns(strips=arms.reshape(-1, 2, 3)).partition(per_step3))
    w.static(f"{robot}/platform", rr.Points3D.from_fields(radii=_PLATFORM_RADIUS, colors=color,
                                                         labels=label, show_labels=False))
    w.columns(f"{robot}/platform", idx, rr.Points3D.columns(positions=platform))
    if k >= 2:
        w.static(f"{robot}/path", rr.LineStrips3D([platform], radii=_PATH_RADIUS, colors=color,
                                                  labels=label, show_labels=False))

    # --- time series ---------------------------------------------------------------------------
    err = run.error
    norm = np.hypot(err[:, 0], err[:, 1])
    w.scalars(controller_path(label, "error", "x"), idx, err[:, 0], f"{label} e_x", [color])
    w.scalars(controller_path(label, "error", "z"), idx, err[:, 1], f"{label} e_z", [color])
    w.scalars(controller_path(label, "error", "norm"), idx, norm, f"{label} |e|", [color])
    # The same errors in mm for the plots (Rerun's plots have no unit scaling).
    w.scalars(controller_path(label, ERROR_MM, "x"), idx, err[:, 0] * 1e3, "e_x", [_EX_COLOR], widths=1.0)
    w.scalars(controller_path(label, ERROR_MM, "z"), idx, err[:, 1] * 1e3, "e_z", [_EZ_COLOR], widths=1.0)
    w.scalars(controller_path(label, ERROR_MM, "norm"), idx, norm * 1e3, label, [color], widths=2.0)
    names = list(_DRIVES)
    w.scalars(controller_path(label, "force"), idx, run.force, names, DRIVE_COLORS)
    w.scalars(controller_path(label, "force_command"), idx, run.force_command,
              [f"{n} (command)" for n in names], DRIVE_COLORS, widths=1.0)
    w.scalars(controller_path(label, "current"), idx, np.asarray(run.force) / FORCE_CONSTANT,
              names, DRIVE_COLORS)
    w.scalars(controller_path(label, "drive_position"), idx, run.drive_position, names,
              DRIVE_COLORS)
    w.scalars(controller_path(label, "internal_force"), idx, run.internal_force, label, [color])
    w.scalars(controller_path(label, "loop_violation"), idx, run.loop_violation, label, [color])
    if include_timing:
        w.scalars(controller_path(label, "controller_time"), idx, run.controller_time, label,
                  [color])
    for name, values in run.diagnostics.items():  # the controller's own named scalars
        w.scalars(controller_path(label, "diagnostics", name), idx, values, f"{label} {name}", [color])

    # --- events --------------------------------------------------------------------------------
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
    ev_t = np.asarray(ev_t)[order]
    w.columns(
        controller_path(label, "events"),
        _indexes(ev_t, result.ts),
        rr.TextLog.columns(text=[ev_text[i] for i in order], level=[ev_level[i] for i in order]),
    )


def _summary(result: RunResult) -> str:
    lines = [
        f"# Sliding Star run: `{result.scenario}`",
        "",
        f"seed {result.seed}, Ts = {result.ts * 1e3:g} ms",
        "",
        "| controller | name | steps | status | RMS error [mm] | max error [mm] |",
        "|---|---|---:|---|---:|---:|",
    ]
    for run in result.runs:
        e = np.hypot(run.error[:, 0], run.error[:, 1]) if run.steps else np.zeros(0)
        emax = float(np.max(e)) * 1e3 if e.size else float("nan")
        lines.append(
            f"| {run.label} | {run.name} | {run.steps} | {run.status} | "
            f"{_rms(e) * 1e3:.4g} | {emax:.4g} |"
        )
    lines += ["", "Entity paths and units: see `docs/recording.md`."]
    return "\n".join(lines)


def _blueprint(result: RunResult, include_timing: bool) -> rrb.Blueprint:
    """The default layout: the robot and the events on the left; on the right the tracking errors
    (per controller, each on its own scale, in mm), the drive currents per controller and tabs with
    the other series. Titles are short enough for a 1600-pixel-wide window."""
    labels = [run.label for run in result.runs if run.steps > 0]
    linked = rrb.TimeAxis(link="LinkToGlobal")

    def series(name: str, leaf: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=CONTROLLERS, axis_x=linked,
                                  contents=[controller_path(lab, leaf) for lab in labels] or "$origin/**",
                                  plot_legend=rrb.PlotLegend(corner="RightTop"))

    def per_controller(leaf: str, parts: tuple[str, ...]) -> list[rrb.TimeSeriesView]:
        return [rrb.TimeSeriesView(name=lab, origin=controller_path(lab, leaf), axis_x=linked,
                                   contents=[controller_path(lab, leaf, *filter(None, p.split("/"))) for p in parts],
                                   plot_legend=rrb.PlotLegend(corner="RightTop", visible=i == len(labels) - 1))
                for i, lab in enumerate(labels)]

    robot = rrb.Spatial3DView(
        name="Robot, x–z plane [m]",
        origin="/",
        contents=["/robot/**"] + [controller_path(lab, "robot", "**") for lab in labels],
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.1, plane=rr.components.Plane3D.ZX),
        eye_controls=rrb.EyeControls3D(
            kind="Orbital", position=(0.0, -1.6, 0.15), look_target=(0.0, 0.0, 0.0),
            eye_up=(0.0, 0.0, 1.0)),
    )
    errors = rrb.Tabs(
        rrb.Horizontal(*per_controller(ERROR_MM, ("norm", "x", "z")), name="Error per controller [mm]")
        if labels else series("Error [mm]", f"{ERROR_MM}/norm"),
        series("|e| all [mm]", f"{ERROR_MM}/norm"),
        active_tab=0,
    )
    currents = rrb.Tabs(
        rrb.Horizontal(*per_controller("current", ("",)), name="Drive currents [A]")
        if labels else rrb.TimeSeriesView(name="Drive currents [A]", origin=CONTROLLERS),
    )
    extra = [series("Internal force [N]", "internal_force")]
    if include_timing:
        extra.append(series("Control time [s]", "controller_time"))
    extra.append(series("Loop closure [m]", "loop_violation"))
    extra.append(rrb.TextDocumentView(name="Summary", origin=SUMMARY))
    lower = rrb.Tabs(*extra, active_tab=0)
    right = rrb.Vertical(errors, currents, lower, row_shares=[1.0, 1.0, 1.0])
    left = rrb.Vertical(robot, rrb.TextLogView(name="Events", origin=CONTROLLERS),
                        row_shares=[4.0, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2.0, 3.0]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE_TIME, state="collapsed"),
    )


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
        blueprint = _blueprint(result, include_timing)
        if stream_to is None:
            rec.save(path, default_blueprint=blueprint)
        else:
            rec.set_sinks(rr.FileSink(path), rr.GrpcSink(stream_to), default_blueprint=blueprint)
        rec.send_recording_name(f"{result.scenario} (seed {result.seed})")
        rec.send_property(
            "run",
            rr.AnyValues(scenario=result.scenario, seed=int(result.seed), ts_s=float(result.ts),
                         controllers=[run.label for run in result.runs]),
        )
        w = _Writer(rec)
        w.static("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        w.static(SUMMARY, rr.TextDocument(_summary(result), media_type="text/markdown"))
        _log_geometry(w, result)
        for i, run in enumerate(result.runs):
            color = CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)]
            _log_controller(w, result, run, color, include_timing)
        rec.flush(timeout_sec=60.0)
    except BaseException:
        rec.disconnect()
        path.unlink(missing_ok=True)
        raise
    rec.disconnect()
    return time.perf_counter() - start
