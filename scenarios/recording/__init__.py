"""Rerun recordings (``.rrd``): a run (:mod:`~scenarios.recording.run_recording`), a planned
reference (:mod:`~scenarios.recording.plan_recording`), the summary of a sweep
(:mod:`~scenarios.recording.sweep_summary`), reading a recording back
(:mod:`~scenarios.recording.reading`), and the live viewer (:mod:`~scenarios.recording.viewer`).

These modules are the single source of the entity paths documented in ``docs/recording.md``
and ``docs/sweeps.md``.
"""

from scenarios.recording.plan_recording import (
    PLAN,
    PLAN_ACCELERATION,
    PLAN_ACCELERATION_NORM,
    PLAN_DRIVE_FORCE,
    PLAN_SPEED,
    PLAN_VELOCITY,
    write_plan_recording,
)
from scenarios.recording.reading import entity_paths, read_scalar_series
from scenarios.recording.run_recording import (
    CONTROLLER_COLORS,
    CONTROLLERS,
    DRIVE_COLORS,
    ERROR_MM,
    GUIDES,
    REFERENCE_PATH,
    REFERENCE_POINT,
    SUMMARY,
    TIMELINE_STEP,
    TIMELINE_TIME,
    controller_path,
    recording_id,
    write_recording,
)
from scenarios.recording.sweep_summary import (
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
    "CONTROLLERS", "CONTROLLER_COLORS", "DRIVE_COLORS", "ERROR_MM", "GUIDES", "PLAN", "PLAN_ACCELERATION",
    "PLAN_ACCELERATION_NORM", "PLAN_DRIVE_FORCE", "PLAN_SPEED", "PLAN_VELOCITY", "REFERENCE_PATH", "REFERENCE_POINT", "SUMMARY",
    "SWEEP_DOC", "SWEEP_METRICS", "SWEEP_PARAMS", "SWEEP_RUNS", "SWEEP_TIMING", "TIMELINE_RUN", "TIMELINE_STEP",
    "TIMELINE_TIME", "RunSeries", "SweepSummary", "controller_path", "entity_paths", "read_scalar_series",
    "recording_id", "sweep_path", "write_plan_recording", "write_recording", "write_sweep_summary",
]
