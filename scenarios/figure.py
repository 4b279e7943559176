"""The PNG figure of a run, after the paper's Figure 10: control errors and control actions.

One column per controller (scenario order). Top row: the tracking error components e_x, e_z and
its magnitude |e| [mm] over time; bottom row: the three drive currents [A] over time. The time
axes are shared by all panels and the current axes by all columns; the error axes are shared too
unless the controllers' peak errors differ by more than ``ERROR_SHARE_RATIO``, when each column
gets its own error scale (and says so), so that a small error is not drawn as a flat line. Each
title carries the controller label, its registry name and its RMS error. Events are marked by
dotted vertical lines, an early stop by a red one.

Drawn with matplotlib's Agg canvas (no display, no pyplot state); the same run gives the same
file.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sliding_star.plant import FORCE_CONSTANT

from scenarios.runlog import ControllerRun, RunResult

__all__ = ["ERROR_SHARE_RATIO", "write_figure"]

#: Largest ratio of peak errors between controllers for which the error axes are shared.
ERROR_SHARE_RATIO = 10.0

# Same colours as the recording: drives in Dark2, error components in a neutral pair.
_DRIVE_COLORS = ["#1b9e77", "#d95f02", "#7570b3"]
_EX_COLOR, _EZ_COLOR, _NORM_COLOR = "#4c72b0", "#dd8452", "#222222"
_MAX_EVENT_LABELS = 4
_STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "svg.hashsalt": "sliding-star",
}


def _rms_mm(err: np.ndarray) -> float:
    if err.shape[0] == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1)))) * 1e3


def _peak(values: np.ndarray) -> float:
    """Largest finite magnitude (0 if there is none)."""
    values = np.abs(np.asarray(values, dtype=float))
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else 0.0


def write_figure(result: RunResult, path: Path) -> None:
    """Write the errors-and-currents figure of ``result`` as a PNG at ``path``.

    Parameters
    ----------
    result : RunResult
        The run to draw (all of ``result.runs``, in order).
    path : Path
        The PNG file to write (overwritten).
    """
    path = Path(path)
    runs = result.runs
    ncol = max(1, len(runs))
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(3.9 * ncol + 0.8, 5.6), dpi=130, layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, ncol, sharex=True, squeeze=False)
        share_err = _share_axes(axes, runs)
        limit = float(np.min(result.geometry.force_limit)) / FORCE_CONSTANT
        peak_current = max((_peak(r.force) for r in runs if r.steps), default=0.0)
        peak_current /= FORCE_CONSTANT
        t_end = max((float(r.t[-1]) for r in runs if r.steps), default=1.0)
        for j, run in enumerate(runs):
            _draw_column(axes[0, j], axes[1, j], run, limit if peak_current > 0.6 * limit else None,
                         t_end, share_err)
        _label_axes(axes, share_err, t_end)
        fig.suptitle(f"{result.scenario} — control errors and control actions "
                     f"(seed {result.seed}, Ts = {result.ts * 1e3:g} ms)", fontsize=11)
        fig.savefig(path, format="png", metadata={"Software": None})


def _share_axes(axes: np.ndarray, runs: list[ControllerRun]) -> bool:
    """Share the current axes of all columns, and the error axes unless the controllers' peak
    errors differ by more than ``ERROR_SHARE_RATIO``; return whether the error axes are shared."""
    peaks = [_peak(r.error) for r in runs if r.steps]
    share_err = bool(peaks) and min(peaks) > 0 and max(peaks) / min(peaks) <= ERROR_SHARE_RATIO
    if share_err:
        for ax in axes[0, 1:]:
            ax.sharey(axes[0, 0])
    for ax in axes[1, 1:]:
        ax.sharey(axes[1, 0])
    return share_err


def _draw_column(ax_e, ax_i, run: ControllerRun, limit: float | None, t_end: float, share_err: bool) -> None:
    """One controller's column: title, errors (top), currents (bottom), events and an early stop.

    ``limit`` is the current limit [A] drawn as dashed lines, or ``None`` to leave it out.
    """
    status = "" if run.status == "ok" else "  (stopped early)"
    rms = _rms_mm(run.error)
    rms_text = f"RMS error {rms:.4g} mm" if np.isfinite(rms) else "RMS error not finite"
    name = f" ({run.name})" if run.name != run.label else ""
    ax_e.set_title(f"{run.label}{name}{status}\n{rms_text}", color="#b00000" if status else "black")
    if run.steps == 0:
        for ax in (ax_e, ax_i):
            ax.text(0.5, 0.5, "no steps logged", transform=ax.transAxes, ha="center", va="center",
                    color="#b00000")
        return
    t = run.t
    e = run.error * 1e3
    ax_e.plot(t, e[:, 0], color=_EX_COLOR, lw=0.9, label="$e_x$")
    ax_e.plot(t, e[:, 1], color=_EZ_COLOR, lw=0.9, label="$e_z$")
    ax_e.plot(t, np.hypot(e[:, 0], e[:, 1]), color=_NORM_COLOR, lw=1.3, label="$|e|$")
    current = run.force / FORCE_CONSTANT
    for i in range(current.shape[1]):
        ax_i.plot(t, current[:, i], color=_DRIVE_COLORS[i % 3], lw=1.0, label=f"drive {i + 1}")
    if limit is not None:
        for sign in (1, -1):
            ax_i.axhline(sign * limit, color="#888888", lw=0.8, ls="--")
        ax_i.text(t[0], limit, f" ±{limit:g} A limit", va="bottom", ha="left", fontsize=7, color="#666666")
    _mark_events(ax_e, ax_i, run.events, t_end)
    if run.status != "ok":
        for ax in (ax_e, ax_i):
            ax.axvline(t[-1], color="#b00000", lw=1.0, ls="--")
    if not share_err:
        ax_e.text(0.99, 0.02, "own scale", transform=ax_e.transAxes, ha="right", va="bottom", fontsize=7,
                  color="#666666")


def _mark_events(ax_e, ax_i, events: list[tuple[float, str]], t_end: float) -> None:
    """Dotted vertical lines at the events, the first ``_MAX_EVENT_LABELS`` labelled on the error axes."""
    for n, (te, text) in enumerate(events):
        for ax in (ax_e, ax_i):
            ax.axvline(te, color="#555555", lw=0.8, ls=":")
        if n < _MAX_EVENT_LABELS:
            short = text if len(text) <= 28 else text[:27] + "…"
            late = te > 0.85 * t_end  # put the label left of a line near the end
            ax_e.annotate(short, xy=(te, 1.0), xycoords=("data", "axes fraction"),
                          xytext=(-2 if late else 2, -2), textcoords="offset points",
                          ha="right", va="bottom" if late else "top", fontsize=7,
                          color="#555555", rotation=90, rotation_mode="anchor")


def _label_axes(axes: np.ndarray, share_err: bool, t_end: float) -> None:
    """Axis labels, zero lines, the time range and the legends right of the last column."""
    ncol = axes.shape[1]
    for j in range(ncol):
        axes[1, j].set_xlabel("time [s]")
        axes[0, j].axhline(0.0, color="#999999", lw=0.6)
        axes[1, j].axhline(0.0, color="#999999", lw=0.6)
        if j > 0 and share_err:
            axes[0, j].tick_params(labelleft=False)
        if j > 0:
            axes[1, j].tick_params(labelleft=False)
    axes[0, 0].set_xlim(0.0, t_end)
    axes[0, 0].set_ylabel("control error [mm]")
    axes[1, 0].set_ylabel("drive current [A]")
    if not share_err:
        for j in range(1, ncol):
            axes[0, j].set_ylabel("control error [mm]")
    for row in (0, 1):
        handles, labels = axes[row, 0].get_legend_handles_labels()
        if handles:
            axes[row, -1].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                                 frameon=False, borderaxespad=0.0)
