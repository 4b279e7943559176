"""The PNG figure of a planned reference (``sliding-star plan``), after the paper's Figures 2, 4 and 6.

Left: the path in the x–z plane (equal scales), with the start, the end, the direction of motion
and a dot every ``TIME_MARK`` seconds (dense dots: slow, sparse: fast). Right, over time: the
speed |v| with v_x and v_z [m/s], the acceleration |a| with a_x and a_z [m/s²], for a reference
that turns the platform its rotation psi [rad] with its rate omega [rad/s] ((20)–(23)), and the
nominal drive forces u_1..u_nu [N] (or torques [N m]; the designed forces of a dynamic design,
else the inverse dynamics (5)–(6) of the nominal model), with the drive limits when a force
comes near them.

Drawn with matplotlib's Agg canvas (no display, no pyplot state); the same plan gives the same file.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sliding_star.planners.trajectory import Trajectory

__all__ = ["TIME_MARK", "build_plan_figure", "write_plan_figure"]

#: Interval [s] of the time dots along the path.
TIME_MARK = 0.1

_DRIVE_COLORS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02"]  # as in the run figure
_X_COLOR, _Z_COLOR, _NORM_COLOR = "#4c72b0", "#dd8452", "#222222"
_Y_COLOR = "#55a868"
_STYLE = {
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8, "xtick.labelsize": 8,
    "ytick.labelsize": 8, "axes.grid": True, "grid.alpha": 0.35, "grid.linewidth": 0.6,
    "axes.spines.top": False, "axes.spines.right": False,
}


def write_plan_figure(traj: Trajectory, drive_force: np.ndarray, force_limit: np.ndarray, title: str,
                      path: Path, drive_unit: str = "N") -> None:
    """Write the figure of a planned reference as a PNG at ``path``.

    Parameters
    ----------
    traj : Trajectory
        A planar reference (position (n, 2) [m], velocity [m/s], acceleration [m/s²]).
    drive_force : ndarray, shape (n, nu)
        Nominal drive forces [N] (or torques [N m]) along the reference.
    force_limit : ndarray, shape (nu,)
        Drive limits [N or N m].
    title : str
        The figure's title.
    path : Path
        The PNG file to write (overwritten).
    drive_unit : str
        Unit of the drive inputs for the axis label: ``"N"``, ``"N m"``.
    """
    with mpl.rc_context(_STYLE):
        fig = build_plan_figure(traj, drive_force, force_limit, title, drive_unit)
        fig.savefig(Path(path), format="png", metadata={"Software": None})


def build_plan_figure(traj: Trajectory, drive_force: np.ndarray, force_limit: np.ndarray, title: str,
                      drive_unit: str = "N") -> Figure:
    """The figure of :func:`write_plan_figure` (a matplotlib ``Figure`` on an Agg canvas)."""
    turns = traj.psi is not None
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(11.0, 8.0 if turns else 6.4), dpi=130, layout="constrained")
        FigureCanvasAgg(fig)
        rows = 4 if turns else 3
        grid = fig.add_gridspec(rows, 2, width_ratios=[1.0, 1.25])
        ax_path = fig.add_subplot(grid[:, 0], **({"projection": "3d"} if traj.dim == 3 else {}))
        ax_v = fig.add_subplot(grid[0, 1])
        ax_a = fig.add_subplot(grid[1, 1], sharex=ax_v)
        ax_u = fig.add_subplot(grid[rows - 1, 1], sharex=ax_v)
        if turns:
            _draw_rotation(fig.add_subplot(grid[2, 1], sharex=ax_v), traj)
        (_draw_path if traj.dim == 2 else _draw_path_in_space)(ax_path, traj)
        t = traj.t
        colors = (_X_COLOR, _Z_COLOR) if traj.dim == 2 else (_X_COLOR, _Y_COLOR, _Z_COLOR)
        for ax, values, name, unit in ((ax_v, traj.velocity, "v", "m/s"), (ax_a, traj.acceleration, "a", "m/s²")):
            for j, axis in enumerate(traj.axes):
                ax.plot(t, values[:, j], color=colors[j], lw=0.9, label=f"${name}_{axis}$")
            ax.plot(t, np.linalg.norm(values, axis=1), color=_NORM_COLOR, lw=1.3, label=f"$|{name}|$")
            ax.set_ylabel(f"{'velocity' if name == 'v' else 'acceleration'} [{unit}]")
            ax.axhline(0.0, color="#999999", lw=0.6)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)
            ax.tick_params(labelbottom=False)
        for i in range(drive_force.shape[1]):
            ax_u.plot(t, drive_force[:, i], color=_DRIVE_COLORS[i % len(_DRIVE_COLORS)], lw=1.0, label=f"$u_{i + 1}$")
        peak = float(np.max(np.abs(drive_force))) if drive_force.size else 0.0
        limit = float(np.min(force_limit))
        if peak > 0.6 * limit:
            for sign in (1, -1):
                ax_u.axhline(sign * limit, color="#888888", lw=0.8, ls="--")
            ax_u.text(t[0], limit, f" ±{limit:g} {drive_unit} limit", va="bottom", ha="left", fontsize=7,
                      color="#666666")
        ax_u.axhline(0.0, color="#999999", lw=0.6)
        ax_u.set_ylabel(f"drive {'force' if drive_unit == 'N' else 'torque'} [{drive_unit}]")
        ax_u.set_xlabel("time [s]")
        ax_u.set_xlim(float(t[0]), float(t[-1]))
        ax_u.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)
        fig.suptitle(title, fontsize=11)
    return fig


def _draw_rotation(ax, traj: Trajectory) -> None:
    """The platform's rotation psi [rad] and its rate omega [rad/s] over time (one axis, two units)."""
    ax.plot(traj.t, traj.psi, color=_NORM_COLOR, lw=1.3, label=r"$\psi$ [rad]")
    ax.plot(traj.t, traj.psi_rate, color=_X_COLOR, lw=0.9, label=r"$\omega$ [rad/s]")
    ax.axhline(0.0, color="#999999", lw=0.6)
    ax.set_ylabel("rotation [rad, rad/s]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)
    ax.tick_params(labelbottom=False)


def _draw_path_in_space(ax, traj: Trajectory) -> None:
    """A 3-D path [mm] in perspective (z up): line, time dots, start and end, its shadow on the
    floor of the box."""
    p = traj.position * 1e3
    every = max(1, int(round(TIME_MARK / traj.ts)))
    floor = float(p[:, 2].min()) - 0.1 * max(1e-9, float(np.ptp(p[:, 2])) or 1.0)
    ax.plot(p[:, 0], p[:, 1], np.full(p.shape[0], floor), color="#bbbbbb", lw=0.8)
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color=_NORM_COLOR, lw=1.2)
    ax.plot(p[::every, 0], p[::every, 1], p[::every, 2], ls="none", marker="o", ms=2.5, color="#4c72b0",
            label=f"every {TIME_MARK:g} s")
    ax.plot(*p[0], marker="o", ms=8, mfc="white", mec="#1a7f37", mew=2, ls="none", label="start")
    ax.plot(*p[-1], marker="s", ms=7, mfc="#b00000", mec="#b00000", ls="none", label="end")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]", labelpad=1)
    ax.set_box_aspect((float(np.ptp(p[:, 0])) or 1.0, float(np.ptp(p[:, 1])) or 1.0, float(np.ptp(p[:, 2])) or 1.0))
    ax.set_title(f"path: {traj.duration:.3f} s, peak speed {float(np.max(np.linalg.norm(traj.velocity, axis=1))):.3f} m/s")
    ax.legend(loc="upper left", frameon=True, framealpha=0.85)


def _draw_path(ax, traj: Trajectory) -> None:
    """The path in the x–z plane [mm]: line, time dots, start, end and the direction at the start."""
    p = traj.position[:, :2] * 1e3
    every = max(1, int(round(TIME_MARK / traj.ts)))
    ax.plot(p[:, 0], p[:, 1], color=_NORM_COLOR, lw=1.2, zorder=2)
    ax.plot(p[::every, 0], p[::every, 1], ls="none", marker="o", ms=2.5, color="#4c72b0", zorder=3,
            label=f"every {TIME_MARK:g} s")
    ax.plot(*p[0], marker="o", ms=8, mfc="white", mec="#1a7f37", mew=2, ls="none", zorder=4, label="start")
    ax.plot(*p[-1], marker="s", ms=7, mfc="#b00000", mec="#b00000", ls="none", zorder=4, label="end")
    moved = np.nonzero(np.linalg.norm(p - p[0], axis=1) > 0.04 * max(1e-9, float(np.ptp(p, axis=0).max())))[0]
    if moved.size:  # an arrow from the start along the first stretch of the path
        k = int(moved[0])
        ax.annotate("", xy=tuple(p[k]), xytext=tuple(p[0]), zorder=5,
                    arrowprops={"arrowstyle": "-|>", "color": "#1a7f37", "lw": 1.5})
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("z [mm] (up)")
    ax.set_title(f"path: {traj.duration:.3f} s, peak speed {float(np.max(np.linalg.norm(traj.velocity[:, :2], axis=1))):.3f} m/s")
    ax.legend(loc="best", frameon=True, framealpha=0.85)
