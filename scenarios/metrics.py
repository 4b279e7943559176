"""Metrics of a run, per controller, computed from the logged samples.

Every metric is computed from the ``ControllerRun`` arrays that also go into the recording, so a
user can recompute each number from ``run.rrd``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from sliding_star.plant import FORCE_CONSTANT, WINDING_RESISTANCE
from scenarios.runlog import ControllerRun

#: Metric name -> (column header, unit, format) for tables.
COLUMNS: dict[str, tuple[str, str, str]] = {
    "rms_error_mm": ("RMS err", "mm", "{:.4f}"),
    "max_error_mm": ("max err", "mm", "{:.4f}"),
    "final_error_um": ("final err", "µm", "{:.2f}"),
    "rms_current_A": ("RMS I", "A", "{:.3f}"),
    "peak_current_A": ("peak I", "A", "{:.3f}"),
    "copper_loss_J": ("Cu loss", "J", "{:.2f}"),
    "internal_force_rms_N": ("int. F RMS", "N", "{:.3f}"),
    "max_loop_violation_um": ("loop viol", "µm", "{:.3f}"),
    "controller_time_median_us": ("ctrl med", "µs", "{:.0f}"),
    "controller_time_p99_us": ("ctrl p99", "µs", "{:.0f}"),
    "real_time_factor": ("RT factor", "×", "{:.1f}"),
}
#: Column of runs whose reference has a corridor (added to their metrics by the runner).
CORRIDOR_COLUMN = {"corridor_violation_um": ("corr viol", "µm", "{:.2f}")}


def rms_error(run: ControllerRun) -> float:
    """RMS of the tracking error norm ``sqrt(mean |w(k) - y(k)|^2)`` [m]."""
    e = run.error
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def compute(run: ControllerRun, ts: float) -> dict[str, float]:
    """All metrics of one controller run.

    Parameters
    ----------
    run : ControllerRun
    ts : float
        Control period [s].

    Returns
    -------
    dict
        Keys of ``COLUMNS`` (SI prefixes as in the names) plus ``steps`` and ``status``, and
        ``diagnostics`` (name -> ``diagnostic_summary``) when the controller reported any.
    """
    if run.steps == 0:  # failed before its first step: nothing to measure
        return {**{k: float("nan") for k in COLUMNS}, "steps": 0, "status": run.status,
                **({"diagnostics": {}} if run.diagnostics else {})}
    err = np.linalg.norm(run.error, axis=1)
    current = run.force / FORCE_CONSTANT
    sim_time = run.steps * ts
    out: dict[str, float] = {
        "rms_error_mm": rms_error(run) * 1e3,
        "max_error_mm": float(err.max()) * 1e3,
        "final_error_um": float(err[-1]) * 1e6,
        "rms_current_A": float(np.sqrt(np.mean(current**2))),
        "peak_current_A": float(np.abs(current).max()),
        # Copper loss sum_i R i_i^2 over time (forces held over each period).
        "copper_loss_J": float(WINDING_RESISTANCE * np.sum(current**2) * ts),
        "internal_force_rms_N": float(np.sqrt(np.mean(run.internal_force**2))),
        "max_loop_violation_um": float(run.loop_violation.max()) * 1e6,
        "controller_time_median_us": float(np.median(run.controller_time)) * 1e6,
        "controller_time_p99_us": float(np.percentile(run.controller_time, 99)) * 1e6,
        "real_time_factor": sim_time / run.wall_time if run.wall_time > 0 else float("nan"),
        "steps": run.steps,
        "status": run.status,
    }
    if run.diagnostics:
        out["diagnostics"] = {name: diagnostic_summary(v) for name, v in run.diagnostics.items()}
    return out


def corridor_violation(run: ControllerRun, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest distance [m] by which the true platform left the corridor (0: never left).

    Parameters
    ----------
    run : ControllerRun
    lower, upper : ndarray, shape (n, 2)
        The reference's corridor r_a, r_b per sample (the last held past the end) [m].
    """
    k = np.minimum(np.arange(run.steps), len(lower) - 1)
    outside = np.maximum(lower[k] - run.position, run.position - upper[k])
    return float(max(0.0, outside.max())) if run.steps else 0.0


def diagnostic_summary(values: np.ndarray) -> dict[str, float]:
    """Mean, minimum, maximum, last value and count of one diagnostic series over the steps it
    was reported at (NaN elsewhere); all NaN when never reported."""
    v = np.asarray(values, dtype=float)
    v = v[~np.isnan(v)]
    if v.size == 0:
        return {"mean": float("nan"), "min": float("nan"), "max": float("nan"), "last": float("nan"), "count": 0}
    return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()), "last": float(v[-1]),
            "count": int(v.size)}


def table(metrics: dict[str, dict[str, float]]) -> str:
    """A fixed-width comparison table, controllers x metrics (and the corridor violation if there is one)."""
    labels = list(metrics)
    with_corridor = any("corridor_violation_um" in row for row in metrics.values())
    columns = {**COLUMNS, **CORRIDOR_COLUMN} if with_corridor else COLUMNS
    width = max([10] + [len(label) for label in labels])
    heads = [f"{h} [{u}]" for h, u, _ in columns.values()]
    col_w = [max(len(h), 9) for h in heads]
    lines = ["controller".ljust(width) + "  " + "  ".join(h.rjust(w) for h, w in zip(heads, col_w))]
    lines.append("-" * len(lines[0]))
    for label in labels:
        row = metrics[label]
        cells = []
        for (key, (_, _, fmt)), w in zip(columns.items(), col_w):
            value = row.get(key, float("nan"))
            cells.append(fmt.format(value).rjust(w))
        line = label.ljust(width) + "  " + "  ".join(cells)
        if row.get("status", "ok") != "ok":
            line += f"   ({row['status']})"
        lines.append(line)
    return "\n".join(lines)


def strict_json(payload: Any) -> str:
    """``payload`` as strict JSON text (indented, with a final newline): a number that does not
    exist - NaN for a run stopped at its first step, a diagnostic never reported - is ``null``,
    so that every JSON reader accepts the file."""

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(payload), indent=2, allow_nan=False) + "\n"
