"""The files of a sweep folder: ``sweep.csv``, ``timing.csv``, ``sweep.json`` and, on request,
``summary.rrd``; and the fixed-width table the command prints.

CSV cells are exact: floats with ``repr``, integers, strings as they are, lists as one-line
TOML arrays.
"""

from __future__ import annotations

import csv
import io
import statistics
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from sliding_star.scenarios import metrics, recording
from sliding_star.scenarios.sweep.grammar import value_text
from sliding_star.scenarios.sweep.grid import Grid
from sliding_star.scenarios.sweep.results import TIMING_METRICS, SweepResult, table_metrics

#: The columns a sweep's table can show: the metrics', and the internal torque of rotary drives.
_COLUMNS = {**metrics.COLUMNS, **metrics.ROBOT_COLUMNS}


def cell(value: Any) -> str:
    """A CSV cell: exact floats (``repr``), integers, strings, lists as TOML arrays."""
    return value_text(value)


def csv_text(rows: list[dict[str, Any]]) -> str:
    """Rows (dicts with the same keys) as CSV text."""
    buf = io.StringIO()
    if rows:
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(list(rows[0]))
        for row in rows:
            writer.writerow([cell(v) for v in row.values()])
    return buf.getvalue()


def manifest(result: SweepResult) -> dict[str, Any]:
    """``sweep.json``: the scenario, the axes, the seeds, every run's values and the engine's timing."""
    grid = result.grid
    return {
        "scenario": grid.base.name,
        "scenario_file": str(grid.base.path),
        "axes": {a.key: [value_text(v) for v in a.values] for a in grid.axes},
        "seeds": list(grid.seeds),
        "duration": grid.spec.duration,
        "runs": len(grid.runs),
        "points": [dict((k, value_text(v)) for k, v in r.values) | {"run": r.index, "seed": r.seed}
                   for r in grid.runs],
        "timing": {"engine": result.engine.engine, "address": result.engine.address, "workers": result.workers,
                   "wall_s": result.wall_s, "runs_per_s": len(grid.runs) / result.wall_s if result.wall_s else None},
    }


def write_outputs(result: SweepResult, folder: Path, *, summary: bool = False) -> None:
    """Write ``sweep.csv``, ``timing.csv``, ``sweep.json`` (and ``summary.rrd``) into ``folder``."""
    (folder / "sweep.csv").write_text(csv_text(result.rows()), encoding="utf-8")
    (folder / "timing.csv").write_text(csv_text(result.timing_rows()), encoding="utf-8")
    (folder / "sweep.json").write_text(metrics.strict_json(manifest(result)), encoding="utf-8")
    if summary:
        write_summary_recording(result, folder / "summary.rrd")


def summary_table(result: SweepResult) -> str:
    """Fixed-width table of the sweep: per grid point and controller, the mean over seeds of
    every deterministic metric (and how many runs stopped early)."""
    keys = [a.key for a in result.grid.axes if not a.is_controller]
    rows = result.rows()
    metric_keys = table_metrics({k for row in rows for k in row})
    point_of = {r.index: r.point for r in result.grid.runs}
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((point_of[row["run"]], row["controller"]), []).append(row)
    heads = keys + ["controller", "seeds"] + [f"{_COLUMNS[k][0]} [{_COLUMNS[k][1]}]" for k in metric_keys]
    body = []
    for (_, label), rows in groups.items():
        cells = [value_text(rows[0][k]) for k in keys] + [label, str(len(rows))]
        for k in metric_keys:
            vals = [float(r[k]) for r in rows]
            cells.append(_COLUMNS[k][2].format(statistics.fmean(vals)))
        stopped = sum(r["status"] != "ok" for r in rows)
        body.append((cells, f"   ({stopped} stopped)" if stopped else ""))
    widths = [max([len(h)] + [len(c[0][i]) for c in body]) for i, h in enumerate(heads)]
    n_text = len(keys) + 1
    fmt = lambda cells: "  ".join(c.ljust(w) if i < n_text else c.rjust(w)  # noqa: E731
                                  for i, (c, w) in enumerate(zip(cells, widths)))
    lines = [fmt(heads), "-" * len(fmt(heads))]
    lines.extend(fmt(c) + note for c, note in body)
    return "\n".join(lines)


def summary_markdown(result: SweepResult) -> str:
    """The document of the summary recording: the axes, the seeds and :func:`summary_table`."""
    grid = result.grid
    lines = [f"# Sweep of `{grid.base.name}`", "", f"{len(grid.runs)} runs: {grid.shape}; seeds "
             + ", ".join(str(s) for s in grid.seeds), ""]
    for a in grid.axes:
        lines.append(f"- `{a.key}`: " + ", ".join(f"`{value_text(v)}`" for v in a.values))
    lines += ["", "Mean over seeds:", "", "```text", summary_table(result), "```", "",
              "Every row: `sweep.csv` beside this file; entity paths: `docs/sweeps.md`."]
    return "\n".join(lines)


def summary_recording_id(grid: Grid) -> str:
    """Fixed recording id of a sweep's summary: a UUID-5 of the scenario, the axes and the seeds."""
    axes = ";".join(f"{a.key}={','.join(value_text(v) for v in a.values)}" for a in grid.axes)
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"sliding-star-sweep:{grid.base.name}:{axes}:{list(grid.seeds)}"))


def _numeric(v: Any) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return True
    return isinstance(v, tuple) and bool(v) and all(_numeric(x) and not isinstance(x, tuple) for x in v)


def _by_label(rows: list[dict[str, Any]], key: str, labels: list[str]) -> dict[str, recording.RunSeries]:
    out = {}
    for lab in labels:
        sel = [r for r in rows if r["controller"] == lab]
        out[lab] = recording.RunSeries(np.asarray([r["run"] for r in sel], dtype=np.int64),
                                       np.asarray([float(r[key]) for r in sel], dtype=float))
    return out


def sweep_summary(result: SweepResult) -> recording.SweepSummary:
    """What the summary recording of a sweep shows (:func:`recording.write_sweep_summary`): every
    deterministic metric of every controller over the runs, the numeric varied values, a line per
    run and, when the scenario's ``output.timing`` is on, the wall-clock metrics."""
    grid = result.grid
    rows = result.rows()
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    run_index = np.asarray([r.index for r in grid.runs], dtype=np.int64)
    timing: dict[str, dict[str, recording.RunSeries]] = {}
    if bool(grid.base.output.get("timing", True)):
        timing_rows = result.timing_rows()
        timing = {k: _by_label(timing_rows, k, labels) for k in TIMING_METRICS}
    params = {a.key: recording.RunSeries(run_index, np.array([dict(r.values)[a.key] for r in grid.runs], dtype=float))
              for a in grid.axes if not a.is_controller and all(_numeric(v) for v in a.values)}
    status: dict[int, list[str]] = {}
    for r in rows:
        status.setdefault(r["run"], []).append(f"{r['controller']} {r['status']}")
    lines = tuple(f"run {r.index}: {r.describe() + ', ' if r.values else ''}seed {r.seed}: {'; '.join(status[r.index])}"
                  for r in grid.runs)
    ok = tuple(all(s.endswith(" ok") for s in status[r.index]) for r in grid.runs)
    return recording.SweepSummary(
        recording_id=summary_recording_id(grid), name=f"{grid.base.name} sweep ({len(grid.runs)} runs)",
        markdown=summary_markdown(result), labels=tuple(labels),
        metrics={k: (f"{_COLUMNS[k][0]} [{_COLUMNS[k][1]}]", _by_label(rows, k, labels))
                 for k in table_metrics({k for row in rows for k in row})},
        timing=timing, params=params, run_index=run_index, run_lines=lines, run_ok=ok)


def write_summary_recording(result: SweepResult, path: Path) -> None:
    """The summary recording of a sweep (``summary.rrd``): :func:`sweep_summary` written by
    :func:`recording.write_sweep_summary`."""
    recording.write_sweep_summary(sweep_summary(result), path)
