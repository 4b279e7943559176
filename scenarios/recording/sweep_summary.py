"""Write the summary of a sweep to one Rerun recording (``summary.rrd``), on the timeline ``run``
(the run index).

Entities: ``/sweep/metrics/{metric}/{label}`` (every deterministic metric of every controller
over the runs), ``/sweep/params/{key}`` (the numeric varied values; ``{key}[j]`` for the
components of a vector), ``/sweep/runs`` (one text line per run), ``/sweep/summary`` (a Markdown
document) and, when asked, ``/sweep/timing/{metric}/{label}``. Logged with ``send_columns``;
deterministic like run recordings (fixed id, no log time, no properties with a wall-clock time)
unless timing is in. What to show is given as a :class:`SweepSummary`; ``scenarios.sweep``
makes it from a sweep's results.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from sliding_star.scenarios.recording.entities import CONTROLLER_COLORS

__all__ = ["SWEEP_DOC", "SWEEP_METRICS", "SWEEP_PARAMS", "SWEEP_RUNS", "SWEEP_TIMING", "TIMELINE_RUN",
           "RunSeries", "SweepSummary", "sweep_path", "write_sweep_summary"]

#: Timeline of the summary recording: the run index.
TIMELINE_RUN = "run"
#: Static Markdown document: the axes, the seeds and the table of means over the seeds.
SWEEP_DOC = "/sweep/summary"
#: Text log, one line per run: its values, seed and status.
SWEEP_RUNS = "/sweep/runs"
#: Root of the metric series, ``/sweep/metrics/{metric}/{label}``.
SWEEP_METRICS = "/sweep/metrics"
#: Root of the varied values, ``/sweep/params/{key}``.
SWEEP_PARAMS = "/sweep/params"
#: Root of the wall-clock series, ``/sweep/timing/{metric}/{label}``.
SWEEP_TIMING = "/sweep/timing"


def sweep_path(root: str, key: str, label: str | None = None) -> str:
    """Entity path of a summary series, e.g. ``sweep_path(SWEEP_METRICS, "rms_error_mm", "gpc")``
    (parts escaped with :func:`rerun.escape_entity_path_part`)."""
    return "/".join([root, rr.escape_entity_path_part(key)] + ([rr.escape_entity_path_part(label)] if label else []))


@dataclass(frozen=True)
class RunSeries:
    """Values over the run index.

    Attributes
    ----------
    runs : ndarray, shape (K,)
        Run indices (int).
    values : ndarray, shape (K,) or (K, n)
        One value per run; (K, n): n components, each drawn as its own series.
    """

    runs: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class SweepSummary:
    """What the summary recording of a sweep shows.

    Attributes
    ----------
    recording_id, name : str
        Fixed recording id and the recording's name.
    markdown : str
        The document at :data:`SWEEP_DOC`.
    labels : tuple of str
        Controller labels; the i-th is drawn in the i-th controller colour.
    metrics : dict
        ``{metric: (view title, {label: RunSeries})}``, one view per metric, in order.
    timing : dict
        ``{metric: {label: RunSeries}}`` of the wall-clock metrics (empty: left out).
    params : dict
        ``{key: RunSeries}`` of the numeric varied values.
    run_index : ndarray, shape (R,)
        Run indices of the text lines.
    run_lines : tuple of str
        One line per run.
    run_ok : tuple of bool
        Whether every controller of that run finished (else the line is an error).
    """

    recording_id: str
    name: str
    markdown: str
    labels: tuple[str, ...]
    metrics: dict[str, tuple[str, dict[str, RunSeries]]]
    timing: dict[str, dict[str, RunSeries]]
    params: dict[str, RunSeries]
    run_index: np.ndarray
    run_lines: tuple[str, ...]
    run_ok: tuple[bool, ...]


def _blueprint(summary: SweepSummary) -> rrb.Blueprint:
    views = [rrb.TimeSeriesView(name=title, origin=f"{SWEEP_METRICS}/{k}") for k, (title, _) in summary.metrics.items()]
    if summary.params:
        views.append(rrb.TimeSeriesView(name="Varied values", origin=SWEEP_PARAMS))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.TextDocumentView(name="Sweep", origin=SWEEP_DOC),
                         rrb.TextLogView(name="Runs", origin=SWEEP_RUNS), row_shares=[2.0, 1.0]),
            rrb.Grid(*views),
            column_shares=[1.0, 3.0],
        ),
        rrb.TimePanel(timeline=TIMELINE_RUN, expanded=True),
        collapse_panels=False,
    )


def _run_index(runs: np.ndarray) -> list:
    return [rr.TimeColumn(TIMELINE_RUN, sequence=np.asarray(runs, dtype=np.int64))]


def _series(rec: rr.RecordingStream, entity: str, runs: np.ndarray, values: np.ndarray, name: str, color) -> None:
    rec.log(entity, rr.SeriesPoints(names=[name], colors=[color], markers=["circle"], marker_sizes=[4.0]),
            static=True, strict=True)
    rec.send_columns(entity, indexes=_run_index(runs), columns=rr.Scalars.columns(scalars=np.asarray(values, float)),
                     strict=True)


def _log_series(rec: rr.RecordingStream, summary: SweepSummary) -> None:
    """The metric, timing and varied-value series."""
    color = {lab: CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)] for i, lab in enumerate(summary.labels)}
    for k, (_, by_label) in summary.metrics.items():
        for lab, s in by_label.items():
            _series(rec, sweep_path(SWEEP_METRICS, k, lab), s.runs, s.values, lab, color[lab])
    for k, by_label in summary.timing.items():
        for lab, s in by_label.items():
            _series(rec, sweep_path(SWEEP_TIMING, k, lab), s.runs, s.values, lab, color[lab])
    for key, s in summary.params.items():
        vals = np.asarray(s.values, dtype=float).reshape(len(s.runs), -1)
        for j in range(vals.shape[1]):
            name = key if vals.shape[1] == 1 else f"{key}[{j}]"
            _series(rec, sweep_path(SWEEP_PARAMS, name), s.runs, vals[:, j], name,
                    CONTROLLER_COLORS[j % len(CONTROLLER_COLORS)])


def write_sweep_summary(summary: SweepSummary, path: Path) -> None:
    """Write the summary recording of a sweep at ``path`` (overwritten; removed again if writing
    fails)."""
    rec = rr.RecordingStream("sliding_star", recording_id=summary.recording_id, send_properties=False)
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(path, default_blueprint=_blueprint(summary))
        rec.send_recording_name(summary.name)
        rec.log(SWEEP_DOC, rr.TextDocument(summary.markdown, media_type="text/markdown"), static=True, strict=True)
        _log_series(rec, summary)
        levels = [rr.TextLogLevel.INFO if ok else rr.TextLogLevel.ERROR for ok in summary.run_ok]
        rec.send_columns(SWEEP_RUNS, indexes=_run_index(summary.run_index),
                         columns=rr.TextLog.columns(text=list(summary.run_lines), level=levels), strict=True)
        rec.flush(timeout_sec=60.0)
    except BaseException:
        rec.disconnect()
        Path(path).unlink(missing_ok=True)
        raise
    rec.disconnect()
