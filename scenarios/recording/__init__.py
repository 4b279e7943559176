"""Rerun recordings (``.rrd``): a run (:mod:`~scenarios.recording.run_recording`), a planned
reference (:mod:`~scenarios.recording.plan_recording`), the summary of a sweep
(:mod:`~scenarios.recording.sweep_summary`), the drawing of any robot of the family
(:mod:`~scenarios.recording.robot_drawing`, :mod:`~scenarios.recording.run_robot`), reading a recording back
(:mod:`~scenarios.recording.reading`), and the live viewer (:mod:`~scenarios.recording.viewer`).

These modules are the single source of the entity paths documented in ``docs/recording.md``
and ``docs/sweeps.md``.
"""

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
    controller_path,
    recording_id,
)
from sliding_star.scenarios.recording.plan_recording import (
    PLAN,
    PLAN_ACCELERATION,
    PLAN_ACCELERATION_NORM,
    PLAN_ANGLE,
    PLAN_ANGULAR_ACCELERATION,
    PLAN_ANGULAR_VELOCITY,
    PLAN_DRIVE_FORCE,
    PLAN_SPEED,
    PLAN_VELOCITY,
    write_plan_recording,
)
from sliding_star.scenarios.recording.reading import entity_paths, read_component, read_properties, read_scalar_series
from sliding_star.scenarios.recording.robot_drawing import RobotDrawing
from sliding_star.scenarios.recording.run_recording import write_recording
from sliding_star.scenarios.recording.run_robot import RobotDescription, describe
from sliding_star.scenarios.recording.sweep_summary import (
    SWEEP_DOC,
    SWEEP_METRICS,
    SWEEP_PARAMS,
    SWEEP_RUNS,
    SWEEP_TIMING,
    TIMELINE_RUN,
    RunSeries,
    SweepSummary,
    sweep_path,
    write_sweep_summary,
)

__all__ = [
    "BASES", "CONTROLLERS", "CONTROLLER_COLORS", "DRIVE_COLORS", "ERROR_MM", "ERROR_MRAD", "GUIDES", "PLAN",
    "PLAN_ACCELERATION", "PLAN_ACCELERATION_NORM", "PLAN_ANGLE", "PLAN_ANGULAR_ACCELERATION", "PLAN_ANGULAR_VELOCITY",
    "PLAN_DRIVE_FORCE", "PLAN_SPEED", "PLAN_VELOCITY", "REFERENCE", "REFERENCE_PATH", "REFERENCE_POINT", "SUMMARY",
    "SWEEP_DOC", "SWEEP_METRICS", "SWEEP_PARAMS", "SWEEP_RUNS", "SWEEP_TIMING", "TIMELINE_RUN", "TIMELINE_STEP",
    "TIMELINE_TIME", "RobotDescription", "RobotDrawing", "RunSeries", "SweepSummary", "controller_path", "describe",
    "entity_paths", "read_component", "read_properties", "read_scalar_series", "recording_id", "sweep_path",
    "write_plan_recording", "write_recording", "write_sweep_summary",
]
