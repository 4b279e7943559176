"""``sliding-star robots check FILE``: what a user runs on their own MJCF first.

It reports the contract found in the file (``sliding_star.model.contract``: drives, outputs, loop
closures, DOF nv - rank Phi_s, redundancy, the loop residual at home) and, when the contract
holds, three measurements on the model and the plant made from the file:

- gravity hold: the platform held at home for ``HOLD_TIME`` = 1 s by gravity compensation alone
  (the ``gravity`` controller: the distribution (6) of F = 0 at the measured position, no
  feedback), its largest drift from home; more than ``HOLD_LIMIT`` fails;
- the condition number of the force distribution (6), cond J_q, over the reachable workspace:
  a grid of the outputs around home (``MAP_SPAN`` m either side in each position output,
  ``MAP_SPAN_ANGLE`` rad in phi), reached from home by neighbours (the assembly mode of home),
  a pose reachable when its loops close and its drives stay in their joint ranges; written as a
  PNG map (slices through home for three outputs) with its worst value and where;
- the singular poses found there: reachable poses whose conditioning 1/cond J_q is below
  ``sliding_star.model.mjcf_model.MIN_CONDITIONING`` (the workspace check refuses them).

Every failed point says what to change in the file; the file is usable when there is none.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sliding_star import controllers
from sliding_star.errors import SlidingStarError
from sliding_star.model import contract as contract_mod
from sliding_star.model.mjcf_model import MIN_CONDITIONING
from sliding_star.plant.plant import Plant
from sliding_star.robots import registry
from sliding_star.scenarios import closed_loop

__all__ = ["HOLD_LIMIT", "HOLD_TIME", "MAP_SPAN", "CheckReport", "check_file", "report_text"]

#: Length of the gravity-hold test [s] and the largest drift of a usable file [m].
HOLD_TIME = 1.0
HOLD_LIMIT = 1e-4
#: Half width of the workspace map in each position output [m] and in phi [rad]; grid points per side.
MAP_SPAN, MAP_SPAN_ANGLE = 0.15, 0.6
MAP_POINTS = {1: 61, 2: 31, 3: 13}
#: Singular poses reported at most (the worst first).
MAX_SINGULAR = 10


@dataclass
class CheckReport:
    """What ``check_file`` found.

    Attributes
    ----------
    contract : Contract
        The static contract (``sliding_star.model.contract``).
    hold_drift : float or None
        Largest distance of the platform from home over the gravity-hold test [m] (None: not run).
    poses : int
        Reachable grid poses of the workspace map.
    best, worst : float
        Smallest and largest condition number of J_q over them.
    worst_at : tuple of float
        Where the worst is (the outputs' values).
    singular : list of (tuple of float, float)
        Singular poses (outputs, condition number), the worst first.
    map_path : Path or None
        The PNG map written.
    """

    contract: contract_mod.Contract
    hold_drift: float | None = None
    poses: int = 0
    best: float = math.nan
    worst: float = math.nan
    worst_at: tuple[float, ...] = ()
    singular: list[tuple[tuple[float, ...], float]] = field(default_factory=list)
    map_path: Path | None = None

    @property
    def usable(self) -> bool:
        return self.contract.usable

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {**self.contract.as_dict(), "gravity_hold": {"time_s": HOLD_TIME, "drift_m": self.hold_drift,
                                                              "limit_m": HOLD_LIMIT},
                "force_distribution": {"poses": self.poses, "condition_best": _finite(self.best),
                                       "condition_worst": _finite(self.worst), "worst_at": list(self.worst_at),
                                       "span_m": MAP_SPAN, "span_rad": MAP_SPAN_ANGLE,
                                       "map": str(self.map_path) if self.map_path else None},
                "singular_poses": [{"at": list(at), "condition": c} for at, c in self.singular],
                "min_conditioning": MIN_CONDITIONING}


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _hold_drift(robot: registry.Robot, nominal: Any) -> float:
    """The gravity-hold test: the largest distance [m] of the platform from home in ``HOLD_TIME``."""
    plant_model, own = robot.plant_models({})
    ts = 0.002
    plant = Plant(plant_model, ts=ts, sensor_model=nominal, true_model=robot.true_model(own))
    y0 = nominal.home[nominal.platform_index]
    plant.reset(y0)
    ctrl = controllers.make("gravity")
    ctrl.reset(nominal, ts)
    steps = int(round(HOLD_TIME / ts))
    hold = np.tile(y0, (steps + 1, 1))
    log = closed_loop.close_loop(plant, ctrl, (hold, 0 * hold, 0 * hold), steps,
                                 closed_loop.LoopOptions(label="gravity", diagnostics=False))
    metre = [i for i, u in enumerate(nominal.output_units) if u == "m"]
    drift = log.qpos[:, plant.platform_index][:, metre] - y0[metre]
    final = plant.platform_position()[metre] - y0[metre]
    return float(max(np.linalg.norm(drift, axis=1).max(initial=0.0), np.linalg.norm(final)))


def _axes(nominal: Any) -> list[np.ndarray]:
    """The grid of each output around home."""
    y0 = nominal.home[nominal.platform_index]
    n = MAP_POINTS.get(nominal.n_outputs, 9)
    return [y0[i] + np.linspace(-1.0, 1.0, n) * (MAP_SPAN_ANGLE if unit == "rad" else MAP_SPAN)
            for i, unit in enumerate(nominal.output_units)]


def _condition_map(nominal: Any) -> tuple[list[np.ndarray], np.ndarray]:
    """cond J_q on the grid (NaN where not reachable from home by neighbours).

    Long: the flood fill from home with its three tests (loops, drive ranges, singularity) in one place.
    """
    axes = _axes(nominal)
    shape = tuple(a.size for a in axes)
    cond = np.full(shape, np.nan)
    start = tuple(s // 2 for s in shape)
    seen, queue = {start}, deque([(start, None)])
    ranges = nominal.drive_ranges
    while queue:
        index, guess = queue.popleft()
        y = np.array([a[i] for a, i in zip(axes, index)])
        try:
            s = nominal.joint_coordinates(y, guess)
            jac = nominal.drive_jacobian(y)
        except SlidingStarError:
            continue  # the loops do not close here (out of reach)
        q = s[nominal.drive_index]
        if any(r is not None and not r[0] <= v <= r[1] for v, r in zip(q.tolist(), ranges)):
            continue  # a drive beyond its joint range
        sv = np.linalg.svd(jac, compute_uv=False)
        cond[index] = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
        if sv[-1] < MIN_CONDITIONING * sv[0]:
            continue  # a singular pose: the assembly mode may change beyond it
        for d, step in itertools.product(range(len(shape)), (-1, 1)):
            nxt = list(index)
            nxt[d] += step
            nxt = tuple(nxt)
            if 0 <= nxt[d] < shape[d] and nxt not in seen:
                seen.add(nxt)
                queue.append((nxt, s))
    return axes, cond


def _draw_map(axes: list[np.ndarray], cond: np.ndarray, names: tuple[str, ...], units: tuple[str, ...],
              title: str, path: Path) -> None:
    """The condition number map: one panel for 1 or 2 outputs (home a circle, the singular poses
    crosses), slices through home for more.

    Long: the three layouts (a line, a map, three slices) share their labels and colour scale.
    """
    scale = [1e3 if u == "m" else 1.0 for u in units]
    label = [f"{n} [{'mm' if u == 'm' else 'rad'}]" for n, u in zip(names, units)]
    with mpl.rc_context({"font.size": 9}):
        if cond.ndim == 1:
            fig = Figure(figsize=(6.4, 3.6), dpi=120, layout="constrained")
            FigureCanvasAgg(fig)
            ax = fig.subplots()
            ax.semilogy(axes[0] * scale[0], cond, color="#222222")
            ax.set_xlabel(label[0])
            ax.set_ylabel("cond J_q")
        else:
            slices = [slice(None), slice(None)] + [s // 2 for s in cond.shape[2:]]
            rows = [cond[tuple(slices)]] if cond.ndim == 2 else \
                [cond[(slice(None), slice(None), j) + tuple(s // 2 for s in cond.shape[3:])]
                 for j in (0, cond.shape[2] // 2, cond.shape[2] - 1)]
            fig = Figure(figsize=(4.2 * len(rows) + 1.0, 4.2), dpi=120, layout="constrained")
            FigureCanvasAgg(fig)
            panels = np.atleast_1d(fig.subplots(1, len(rows), squeeze=False)[0])
            finite = cond[np.isfinite(cond)]
            vmax = float(np.log10(max(finite.max(), 1.0))) if finite.size else 1.0
            extent = [axes[0][0] * scale[0], axes[0][-1] * scale[0], axes[1][0] * scale[1], axes[1][-1] * scale[1]]
            for j, (ax, values) in enumerate(zip(panels, rows)):
                image = ax.imshow(np.log10(values).T, origin="lower", extent=extent, aspect="auto", cmap="viridis",
                                  vmin=0.0, vmax=max(vmax, 0.1))
                if cond.ndim == 2:
                    centre = [a[a.size // 2] * f for a, f in zip(axes, scale)]
                    ax.plot(*centre, marker="o", ms=7, mfc="none", mec="white", mew=1.5, ls="none", label="home")
                    bad = np.argwhere(np.isfinite(values) & (values > 1.0 / MIN_CONDITIONING))
                    if bad.size:
                        ax.plot(axes[0][bad[:, 0]] * scale[0], axes[1][bad[:, 1]] * scale[1], marker="x", ms=6,
                                color="#d62728", ls="none", label="singular")
                    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
                ax.set_xlabel(label[0])
                ax.set_ylabel(label[1])
                if cond.ndim > 2:
                    at = axes[2][(0, cond.shape[2] // 2, cond.shape[2] - 1)[j]] * scale[2]
                    ax.set_title(f"{label[2].split(' ')[0]} = {at:.4g} {label[2].split(' ')[1][1:-1]}")
            fig.colorbar(image, ax=list(panels), label="log10 cond J_q (white: not reachable)")
        fig.suptitle(title, fontsize=10)
        fig.savefig(path, format="png", metadata={"Software": None})


def check_file(path: str | Path, output_site: str | None = None, outputs: Any = None,
               map_path: str | Path | None = None) -> CheckReport:
    """Check a user's MJCF file (module docstring); the map is written to ``map_path`` if given.

    Raises
    ------
    SlidingStarError
        Only for a failure outside the file (the map cannot be written); every problem of the
        file is in the report.
    """
    found = contract_mod.inspect_file(path, output_site, outputs)
    report = CheckReport(found)
    if not found.usable:
        return report
    robot = registry.from_file(path, output_site, outputs)
    nominal = robot.nominal_model()
    try:
        report.hold_drift = _hold_drift(robot, nominal)
    except SlidingStarError as exc:
        found.problems.append(contract_mod.Problem("gravity hold", f"the plant could not hold home ({exc})",
                                                   "check the loops' solref/solimp and the timestep"))
    if report.hold_drift is not None and report.hold_drift > HOLD_LIMIT:
        found.problems.append(contract_mod.Problem(
            "gravity hold", f"the platform drifts by {report.hold_drift * 1e3:.3g} mm in {HOLD_TIME:g} s under gravity "
            f"compensation alone (more than {HOLD_LIMIT * 1e3:g} mm)",
            "stiffen the loop closures (equality solref=\"0.002 1\" solimp=\"0.9999 0.9999 0.001 0.5 2\"), a "
            "Newton solver with tolerance 1e-12, RK4 at a 0.5 ms timestep, no contacts between the links"))
    axes, cond = _condition_map(nominal)
    finite = np.isfinite(cond)
    report.poses = int(finite.sum())
    if report.poses:
        report.best, report.worst = float(cond[finite].min()), float(cond[finite].max())
        worst = np.unravel_index(int(np.nanargmax(np.where(finite, cond, -np.inf))), cond.shape)
        report.worst_at = tuple(float(a[i]) for a, i in zip(axes, worst))
    limit = 1.0 / MIN_CONDITIONING
    singular = np.argwhere(finite & (cond > limit))
    ranked = sorted(((tuple(float(a[i]) for a, i in zip(axes, idx)), float(cond[tuple(idx)])) for idx in singular),
                    key=lambda item: -item[1])
    report.singular = ranked[:MAX_SINGULAR]
    if map_path is not None:
        report.map_path = Path(map_path)
        _draw_map(axes, cond, tuple(nominal.output_names), tuple(nominal.output_units),
                  f"{Path(path).name}: condition number of the force distribution (6)", report.map_path)
    return report


def _at(names: tuple[str, ...], values: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{n} {v if abs(v) > 1e-9 else 0.0:.4g}" for n, v in zip(names, values)) + ")"


def report_text(report: CheckReport) -> str:
    """The report for people (one fact a line, the problems last with what to change).

    Long: one line per point of the contract and of the measurements.
    """
    c = report.contract
    lines = [f"{c.source}: {'usable' if report.usable else 'NOT usable'}"]
    if c.drives:
        lines.append(f"  drives ({len(c.drives)}): " + ", ".join(
            f"{d.actuator} on joint {d.joint} ({d.kind}, ±{d.limit:g} {'N m' if d.kind == 'rotary' else 'N'})"
            for d in c.drives))
        lines.append(f"  outputs: {', '.join(f'{n} [{u}]' for n, u in zip(c.outputs, c.output_units))} of {c.output_from}")
    if c.measured:
        lines.append(f"  loop closures ({len(c.loops)}): " + ", ".join(
            f"{r.name} ({r.kind}, {r.worst:.2g} {'m' if r.kind != 'joint' else 'm or rad'} at home)" for r in c.loops))
        lines.append(f"  home: {c.home_from}; largest loop residual there {c.home_residual:.3g} (tolerance "
                     f"{contract_mod.HOME_TOLERANCE:g} m or rad)")
        rank = c.nv - c.dof
        lines.append(f"  degrees of freedom: nv - rank Phi_s = {c.nv} - {rank} = {c.dof}; {len(c.drives)} drives: "
                     f"redundancy {c.redundancy}")
    if report.hold_drift is not None:
        lines.append(f"  gravity hold: the platform drifts {report.hold_drift:.3g} m from home in {HOLD_TIME:g} s under "
                     f"gravity compensation alone (at most {HOLD_LIMIT:g} m)")
    if report.poses:
        names = c.outputs
        lines.append(f"  force distribution (6): cond J_q over {report.poses} reachable poses within "
                     f"±{MAP_SPAN:g} m (±{MAP_SPAN_ANGLE:g} rad) of home: best {report.best:.3g}, worst "
                     f"{report.worst:.3g} at {_at(names, report.worst_at)}"
                     + (f"; map: {report.map_path}" if report.map_path else ""))
        if report.singular:
            lines.append(f"  singular poses (cond J_q > {1 / MIN_CONDITIONING:g}): " + "; ".join(
                f"{_at(names, at)} cond {value:.3g}" for at, value in report.singular))
        else:
            lines.append(f"  singular poses: none in the map (cond J_q <= {1 / MIN_CONDITIONING:g} wherever reachable)")
    if c.problems:
        lines.append("  problems (what to change in the file):")
        lines += [f"    {p.line()}" for p in c.problems]
    return "\n".join(lines)
