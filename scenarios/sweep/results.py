"""What a sweep gives back: one outcome per run, and the tables made of them.

The table (:meth:`SweepResult.rows`, ``sweep.csv``) is sorted by the grid order and holds no
wall-clock number, so it is the same whatever the engine or the number of workers; the
wall-clock numbers (:data:`TIMING_METRICS`, the run time, the worker) are in
:meth:`SweepResult.timing_rows` (``timing.csv``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sliding_star.scenarios import metrics
from sliding_star.scenarios.sweep.engines import EngineConfig
from sliding_star.scenarios.sweep.grid import Grid

#: Metrics that are wall-clock measurements: written to ``timing.csv``, never to ``sweep.csv``.
TIMING_METRICS = ("controller_time_median_us", "controller_time_p99_us", "real_time_factor")


def table_metrics(present: set[str] | None = None) -> list[str]:
    """Metric columns of ``sweep.csv``: every metric of :data:`metrics.COLUMNS` but the timing ones;
    with the keys ``present`` in the runs' metrics, the internal torque in place of the internal
    force where only rotary drives ran (the one a robot's metrics have, never a column of NaN)."""
    keys = [k for k in metrics.COLUMNS if k not in TIMING_METRICS]
    if present is not None and "internal_torque_rms_Nm" in present:
        at = keys.index("internal_force_rms_N")
        keys[at: at + 1] = ["internal_torque_rms_Nm"] if "internal_force_rms_N" not in present else \
            ["internal_force_rms_N", "internal_torque_rms_Nm"]
    return keys


@dataclass
class RunOutcome:
    """What a worker sends back for one run.

    Attributes
    ----------
    index : int
    labels, names : list of str
        Controller labels and registry names, in run order.
    metrics : dict
        ``{label: {metric: value}}`` as :func:`metrics.compute` gives them.
    files : dict
        ``{file name: bytes}`` of the run folder (``record`` only).
    wall_s : float
        Wall-clock time of the whole run in the worker [s].
    worker : str
        ``host:pid`` of the worker.
    error : str, optional
        A one-line input error from :func:`runner.prepare` (then nothing else is set).
    """

    index: int
    labels: list[str] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    wall_s: float = 0.0
    worker: str = ""
    error: str | None = None


@dataclass
class SweepResult:
    """The outcome of a sweep, in grid order.

    Attributes
    ----------
    grid : Grid
    outcomes : list of RunOutcome
        One per run, sorted by run index.
    wall_s : float
        Wall-clock time of the whole execution [s] (workers started to last result).
    engine : EngineConfig
    workers : int
        Worker processes (pool) or CPUs (Ray) actually used.
    out : Path, optional
        The sweep folder written, if any.
    """

    grid: Grid
    outcomes: list[RunOutcome]
    wall_s: float
    engine: EngineConfig
    workers: int
    out: Path | None = None

    def rows(self) -> list[dict[str, Any]]:
        """The deterministic table: one row per run × controller, in grid order."""
        rows = []
        metric_keys = table_metrics({k for oc in self.outcomes for m in oc.metrics.values() for k in m})
        value_keys = [a.key for a in self.grid.axes if not a.is_controller]
        for run, oc in zip(self.grid.runs, self.outcomes):
            vals = dict(run.values)
            for label, name in zip(oc.labels, oc.names):
                m = oc.metrics[label]
                row: dict[str, Any] = {"run": run.index, "seed": run.seed}
                row.update({k: vals[k] for k in value_keys})
                row.update({"controller": label, "name": name, "status": m["status"], "steps": m["steps"]})
                row.update({k: m.get(k, math.nan) for k in metric_keys})
                rows.append(row)
        return rows

    def timing_rows(self) -> list[dict[str, Any]]:
        """The wall-clock numbers: one row per run × controller, in grid order."""
        rows = []
        for run, oc in zip(self.grid.runs, self.outcomes):
            for label in oc.labels:
                m = oc.metrics[label]
                row: dict[str, Any] = {"run": run.index, "seed": run.seed, "controller": label}
                row.update({k: m.get(k, math.nan) for k in TIMING_METRICS})
                row.update({"run_wall_s": oc.wall_s, "worker": oc.worker})
                rows.append(row)
        return rows

    def failed(self) -> list[str]:
        """``"run 3 gpc: stopped: ..."`` for every controller run that stopped early; one line for
        the controllers of a run that failed alike (``"run 3 gpc, psd: failed: its worker ..."``)."""
        grouped: dict[tuple[int, str], list[str]] = {}
        for r in self.rows():
            if r["status"] != "ok":
                grouped.setdefault((r["run"], r["status"]), []).append(r["controller"])
        return [f"run {run} {', '.join(labels)}: {status}" for (run, status), labels in grouped.items()]
