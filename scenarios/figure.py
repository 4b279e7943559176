"""The PNG figure of a run, after the paper's Figure 10: tracking errors and drive currents.

One column per controller (scenario order). Top row: the position tracking error [mm] over time;
for a robot whose platform turns, a second row with the orientation error e_phi [mrad]; bottom
row: the drive currents [A] of drives 1..nu over time (the drive torques [N m] for a robot with
rotary drives, whose currents the testbed does not model). Every axis is shared across the columns, so the
controllers compare at a glance: while the controllers' peak errors are within
``ERROR_SHARE_RATIO`` of each other the error row shows the components e_x, e_z and the magnitude
|e| on one linear scale; when they differ more (GPC against PSD: about 14x on the default run) it
shows |e| on one logarithmic scale spanning from a hundredth of the smallest peak to the largest,
with each controller's RMS error as a dashed line. Each title carries the controller label, its
registry name and its RMS error. Events are dotted vertical lines with a number at the top of
the error panel (events closer than ``EVENT_MERGE`` of the time axis share a number), listed with
their times under the column; an early stop is a red dashed line.

Drawn with matplotlib's Agg canvas (no display, no pyplot state); the same run gives the same
file.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sliding_star.scenarios.recording.run_robot import RobotDescription, describe
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.plant.plant import drive_constants

__all__ = ["ERROR_SHARE_RATIO", "EVENT_MERGE", "build_figure", "error_scale", "event_groups", "write_figure"]

#: Largest ratio of peak errors between controllers drawn on one linear scale (beyond: log scale).
ERROR_SHARE_RATIO = 10.0
#: Events closer than this fraction of the time axis share one mark and number.
EVENT_MERGE = 0.03
#: Decades below the smallest controller's peak error that the logarithmic scale shows.
_LOG_DECADES = 2.0
#: Events listed under a column (the rest are counted).
_MAX_EVENT_LINES = 6

# Same colours as the recording: drives in Dark2, error components in a neutral pair.
_DRIVE_COLORS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02"]
_EX_COLOR, _EZ_COLOR, _NORM_COLOR = "#4c72b0", "#dd8452", "#222222"
_EY_COLOR = "#55a868"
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


def _positions(run: ControllerRun) -> list[int]:
    """Columns of a run's platform coordinates in metres (x, z; x, y, z in space)."""
    return [i for i, unit in enumerate(run.output_units) if unit == "m"]


def _norm(e: np.ndarray) -> np.ndarray:
    """|e| of position errors (K, 2 or 3) (``np.hypot`` of the planar pair, as the metrics)."""
    return np.hypot(e[:, 0], e[:, 1]) if e.shape[1] == 2 else np.linalg.norm(e, axis=1)


def _rms_mm(err: np.ndarray) -> float:
    if err.shape[0] == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1)))) * 1e3


def _peak(values: np.ndarray) -> float:
    """Largest finite magnitude (0 if there is none)."""
    values = np.abs(np.asarray(values, dtype=float))
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else 0.0


def error_scale(runs: list[ControllerRun]) -> tuple[float, float] | None:
    """The error axis of the figure: ``None`` for one linear scale, or the limits (lo, hi) [mm] of
    one logarithmic scale when the largest and smallest peak errors differ by more than
    ``ERROR_SHARE_RATIO``."""
    peaks = [_peak(_norm(r.error[:, _positions(r)])) * 1e3 for r in runs if r.steps]
    peaks = [p for p in peaks if p > 0]
    if len(peaks) < 2 or max(peaks) <= ERROR_SHARE_RATIO * min(peaks):
        return None
    return min(peaks) * 10.0**-_LOG_DECADES, max(peaks) * 1.5


def event_groups(events: list[tuple[float, str]], t_end: float) -> list[tuple[float, list[tuple[float, str]]]]:
    """Events grouped for marking: consecutive events (by time) closer than ``EVENT_MERGE * t_end``
    to the first of their group share its mark; returns ``[(t_mark, [(t, text), ...]), ...]``."""
    groups: list[tuple[float, list[tuple[float, str]]]] = []
    for te, text in sorted(events, key=lambda e: e[0]):
        if groups and te - groups[-1][0] < EVENT_MERGE * t_end:
            groups[-1][1].append((te, text))
        else:
            groups.append((te, [(te, text)]))
    return groups


def write_figure(result: RunResult, path: Path) -> None:
    """Write the errors-and-currents figure of ``result`` as a PNG at ``path``.

    Parameters
    ----------
    result : RunResult
        The run to draw (all of ``result.runs``, in order).
    path : Path
        The PNG file to write (overwritten).
    """
    with mpl.rc_context(_STYLE):
        fig = build_figure(result)
        fig.savefig(Path(path), format="png", metadata={"Software": None})


def _drive_values(robot: RobotDescription, run: ControllerRun) -> np.ndarray:
    """What the drive row plots: the drive currents [A] (force / k_F, torque / k_T)."""
    return run.force / drive_constants(robot.drive_units)


def build_figure(result: RunResult) -> Figure:
    """The errors-and-currents figure of ``result`` (a matplotlib ``Figure`` on an Agg canvas)."""
    runs = result.runs
    robot = describe(result)
    phi = robot.output_names.index("phi") if robot.turns else None
    ncol, nrow = max(1, len(runs)), 3 if robot.turns else 2
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(3.9 * ncol + 0.8, 5.8 + 2.4 * (nrow - 2)), dpi=130, layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrow, ncol, sharex=True, sharey="row", squeeze=False)
        log_range = error_scale(runs)
        limits = robot.force_limit / drive_constants(robot.drive_units)
        limit = float(np.min(limits)) if limits.size else float("inf")
        peak = max((_peak(_drive_values(robot, r)) for r in runs if r.steps), default=0.0)
        shown = limit if np.isfinite(limit) and peak > 0.6 * limit else None
        t_end = max((float(r.t[-1]) for r in runs if r.steps), default=1.0)
        for j, run in enumerate(runs):
            _draw_column(axes[:, j], run, robot, shown, log_range, phi)
            _mark_events(axes[0, j], axes[-1, j], run.events, t_end)
        _label_axes(axes, log_range, t_end, robot)
        fig.suptitle(f"{result.scenario} — tracking errors and drive currents "
                     f"(seed {result.seed}, Ts = {result.ts * 1e3:g} ms)", fontsize=11)
    return fig


def _draw_column(axes, run: ControllerRun, robot: RobotDescription, limit: float | None,
                 log_range: tuple[float, float] | None, phi: int | None) -> None:
    """One controller's column: title, position errors (top), the orientation error (if ``phi``,
    its column in the error), drive currents or torques (bottom) and an early stop.

    ``limit`` is the drive limit [A or N m] drawn as dashed lines, or ``None`` to leave it out;
    ``log_range`` the limits of the logarithmic error scale, or ``None`` for the linear one.
    """
    ax_e, ax_i = axes[0], axes[-1]
    status = "" if run.status == "ok" else "  (stopped early)"
    positions = _positions(run)
    rms = _rms_mm(run.error[:, positions])
    rms_text = f"RMS error {rms:.4g} mm" if np.isfinite(rms) else "RMS error not finite"
    if phi is not None and run.steps:
        rms_text += f", {float(np.sqrt(np.mean(run.error[:, phi] ** 2))) * 1e3:.4g} mrad"
    name = f" ({run.name})" if run.name != run.label else ""
    ax_e.set_title(f"{run.label}{name}{status}\n{rms_text}", color="#b00000" if status else "black")
    if run.steps == 0:
        for ax in axes:
            ax.text(0.5, 0.5, "no steps logged", transform=ax.transAxes, ha="center", va="center",
                    color="#b00000")
        return
    t = run.t
    e = run.error[:, positions] * 1e3
    norm = _norm(e)
    if log_range is None:
        names = [run.output_names[i] for i in positions]
        colors = [_EX_COLOR, _EZ_COLOR] if len(names) == 2 else [_EX_COLOR, _EY_COLOR, _EZ_COLOR]
        for j, name in enumerate(names):
            ax_e.plot(t, e[:, j], color=colors[j % len(colors)], lw=0.9, label=f"$e_{name}$")
        ax_e.plot(t, norm, color=_NORM_COLOR, lw=1.3, label="$|e|$")
    else:  # values below the axis are drawn at its floor (zero has no logarithm)
        ax_e.plot(t, np.maximum(norm, log_range[0]), color=_NORM_COLOR, lw=1.2, label="$|e|$")
        if np.isfinite(rms) and rms > 0:
            ax_e.axhline(rms, color=_EX_COLOR, lw=1.0, ls="--", label="RMS $|e|$")
    if phi is not None:
        axes[1].plot(t, run.error[:, phi] * 1e3, color=_NORM_COLOR, lw=1.1, label=r"$e_\varphi$")
    values = _drive_values(robot, run)
    for i in range(values.shape[1]):
        ax_i.plot(t, values[:, i], color=_DRIVE_COLORS[i % len(_DRIVE_COLORS)], lw=1.0, label=f"drive {i + 1}")
    if limit is not None:
        unit = "A"
        for sign in (1, -1):
            ax_i.axhline(sign * limit, color="#888888", lw=0.8, ls="--")
        ax_i.text(t[0], limit, f" ±{limit:g} {unit} limit", va="bottom", ha="left", fontsize=7, color="#666666")
    if run.status != "ok":
        for ax in axes:
            ax.axvline(t[-1], color="#b00000", lw=1.0, ls="--")


def _mark_events(ax_e, ax_i, events: list[tuple[float, str]], t_end: float) -> None:
    """Dotted vertical lines at the events, a number per group (``event_groups``) at the top of the
    error panel, and the list of the events with their times under the column."""
    lines = []
    for n, (t_mark, group) in enumerate(event_groups(events, t_end), start=1):
        for ax in (ax_e, ax_i):
            ax.axvline(t_mark, color="#555555", lw=0.8, ls=":")
        ax_e.annotate(str(n), xy=(t_mark, 1.0), xycoords=("data", "axes fraction"), xytext=(0, -1),
                      textcoords="offset points", ha="center", va="top", fontsize=7, color="#333333",
                      bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "#888888", "lw": 0.6})
        for te, text in group:
            lines.append(f"{n}  t = {te:.3f} s  {text}")
    if not lines:
        ax_i.set_xlabel("time [s]")
        return
    if len(lines) > _MAX_EVENT_LINES:
        lines = lines[: _MAX_EVENT_LINES - 1] + [f"… and {len(lines) - _MAX_EVENT_LINES + 1} more (run.rrd, events)"]
    wrapped = [textwrap.fill(line, 62, subsequent_indent="      ") for line in lines]
    ax_i.set_xlabel("time [s]\n\n" + "\n".join(wrapped))
    ax_i.xaxis.label.set_multialignment("left")
    ax_i.xaxis.label.set_fontsize(7)


def _label_axes(axes: np.ndarray, log_range: tuple[float, float] | None, t_end: float,
                robot: RobotDescription) -> None:
    """Axis labels and scales, zero lines, the time range and the legends right of the last column."""
    nrow = axes.shape[0]
    for j in range(axes.shape[1]):
        for row in range(nrow):
            if row > 0 or log_range is None:
                axes[row, j].axhline(0.0, color="#999999", lw=0.6)
            if j > 0:
                axes[row, j].tick_params(labelleft=False)
    axes[0, 0].set_xlim(0.0, t_end)
    if log_range is None:
        axes[0, 0].set_ylabel("tracking error [mm]")
    else:
        axes[0, 0].set_yscale("log")
        axes[0, 0].set_ylim(*log_range)
        axes[0, 0].set_ylabel("tracking error |e| [mm], log scale")
        axes[0, 0].text(0.99, 0.02, f"below {log_range[0]:.2g} mm drawn at the axis", transform=axes[0, 0].transAxes,
                        ha="right", va="bottom", fontsize=7, color="#666666")
    if nrow == 3:
        axes[1, 0].set_ylabel("orientation error [mrad]")
    axes[-1, 0].set_ylabel("drive current [A]")
    for row in range(nrow):
        handles, labels = axes[row, 0].get_legend_handles_labels()
        if handles:
            axes[row, -1].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                                 frameon=False, borderaxespad=0.0)
