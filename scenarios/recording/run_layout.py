"""The default layout (blueprint) of a run's recording, for any robot of the family.

Left: the robot in 3-D (camera looking along +y at the x-z plane; obliquely from above for a
platform that moves in space) above the event log. Right, all
on one time axis: the tracking errors (per controller [mm]; for a turning platform also the
orientation error [mrad]; every controller on one scale), the drive currents [A] (or the drive
torques [N m] of rotary drives) per controller, and tabs with the reference against the actual
coordinates, the internal force, the controller time, the loop closure and the summary. Titles are
short enough for a 1600-pixel-wide window.
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

from sliding_star.scenarios.recording.entities import (
    CONTROLLERS, ERROR_MM, ERROR_MRAD, REFERENCE, SUMMARY, TIMELINE_TIME, controller_path,
)
from sliding_star.scenarios.recording.run_robot import RobotDescription
from sliding_star.scenarios.runlog import RunResult

__all__ = ["blueprint"]

_LINKED = rrb.TimeAxis(link="LinkToGlobal")


def _series(labels: list[str], name: str, leaf: str) -> rrb.TimeSeriesView:
    """One plot of ``leaf`` of every controller."""
    return rrb.TimeSeriesView(name=name, origin=CONTROLLERS, axis_x=_LINKED,
                              contents=[controller_path(lab, *leaf.split("/")) for lab in labels] or "$origin/**",
                              plot_legend=rrb.PlotLegend(corner="RightTop"))


def _per_controller(labels: list[str], leaf: str, parts: tuple[str, ...]) -> list[rrb.TimeSeriesView]:
    """One plot per controller of the items ``parts`` under its ``leaf`` (legend on the last only)."""
    return [rrb.TimeSeriesView(name=lab, origin=controller_path(lab, leaf), axis_x=_LINKED,
                               contents=[controller_path(lab, leaf, *filter(None, p.split("/"))) for p in parts],
                               plot_legend=rrb.PlotLegend(corner="RightTop", visible=i == len(labels) - 1))
            for i, lab in enumerate(labels)]


def _errors(labels: list[str], robot: RobotDescription) -> rrb.Tabs:
    positions = tuple(["norm"] + [n for n, u in zip(robot.output_names, robot.output_units) if u == "m"])
    tabs = [rrb.Horizontal(*_per_controller(labels, ERROR_MM, positions), name="Error per controller [mm]")
            if labels else _series(labels, "Error [mm]", f"{ERROR_MM}/norm")]
    angles = [n for n, u in zip(robot.output_names, robot.output_units) if u == "rad"]
    if angles and labels:
        tabs.append(rrb.Horizontal(*_per_controller(labels, ERROR_MRAD, tuple(angles)),
                                   name="Orientation error per controller [mrad]"))
    every = [_series(labels, "|e| all [mm]", f"{ERROR_MM}/norm")]
    every += [_series(labels, f"e_{n} all [mrad]", f"{ERROR_MRAD}/{n}") for n in angles]
    tabs.append(every[0] if len(every) == 1 else rrb.Vertical(*every, name="All controllers [mm, mrad]"))
    return rrb.Tabs(*tabs, active_tab=0)


def _drives(labels: list[str], robot: RobotDescription) -> rrb.Tabs:
    leaf, name = "current", "Drive currents [A]"
    if not labels:
        return rrb.Tabs(rrb.TimeSeriesView(name=name, origin=CONTROLLERS))
    return rrb.Tabs(rrb.Horizontal(*_per_controller(labels, leaf, ("",)), name=name))


def _reference_vs_actual(labels: list[str], robot: RobotDescription) -> rrb.Horizontal:
    """One plot per platform coordinate: the reference and every controller's actual value."""
    views = [rrb.TimeSeriesView(name=f"{n} [{u}]", origin="/", axis_x=_LINKED,
                                contents=[f"{REFERENCE}/{n}"] + [controller_path(lab, "position", n) for lab in labels],
                                plot_legend=rrb.PlotLegend(corner="RightTop", visible=i == len(robot.output_names) - 1))
             for i, (n, u) in enumerate(zip(robot.output_names, robot.output_units))]
    return rrb.Horizontal(*views, name="Reference vs actual")


def blueprint(result: RunResult, robot: RobotDescription, include_timing: bool) -> rrb.Blueprint:
    """The default layout of the recording of ``result`` (its robot described by ``robot``)."""
    labels = [run.label for run in result.runs if run.steps > 0]
    spatial = "y" in robot.output_names  # a platform that moves in space: an oblique view over the floor grid
    view = rrb.Spatial3DView(
        name="Robot in space [m]" if spatial else "Robot, x–z plane [m]",
        origin="/",
        contents=["/robot/**"] + [controller_path(lab, "robot", "**") for lab in labels],
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.1,
                                 plane=rr.components.Plane3D.XY if spatial else rr.components.Plane3D.ZX),
        eye_controls=rrb.EyeControls3D(kind="Orbital", position=(0.9, -1.3, 0.7) if spatial else (0.0, -1.6, 0.15),
                                       look_target=(0.0, 0.0, 0.0), eye_up=(0.0, 0.0, 1.0)),
    )
    unit = "N" if robot.force_drives else robot.drive_unit
    extra = [_series(labels, f"Internal force [{unit}]", "internal_force")]
    if include_timing:
        extra.append(_series(labels, "Control time [s]", "controller_time"))
    extra.append(_series(labels, "Loop closure [m]", "loop_violation"))
    extra.append(_reference_vs_actual(labels, robot))
    extra.append(rrb.TextDocumentView(name="Summary", origin=SUMMARY))
    right = rrb.Vertical(_errors(labels, robot), _drives(labels, robot), rrb.Tabs(*extra, active_tab=0),
                         row_shares=[1.0, 1.0, 1.0])
    left = rrb.Vertical(view, rrb.TextLogView(name="Events", origin=CONTROLLERS), row_shares=[4.0, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2.0, 3.0]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE_TIME, state="collapsed"),
    )
