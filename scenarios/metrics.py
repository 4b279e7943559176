"""Metrics of a run, per controller, computed from the logged samples.

Every metric is computed from the ``ControllerRun`` arrays that also go into the recording, so a
user can recompute each number from ``run.rrd``.

Any robot of the family: the tracking errors of the position are those of (x, z) [mm, µm], per
coordinate too (``rms_error_x_mm``, ...); on a 3-DOF platform the orientation error phi has its
own keys in mrad (``rms_error_phi_mrad``, ``max_error_phi_mrad``, ``final_error_phi_mrad``).
Drive currents are i = u / k with k the force constant k_F = 25 N/A of a prismatic drive
(``sliding_star.plant.plant.FORCE_CONSTANT``) or the torque constant k_T = 5 N m/A of a rotary one
(``sliding_star.plant.plant.TORQUE_CONSTANT``: a geared servo motor, so that the 40 N m limit of the
generated rotary platform is 8 A, near Sliding Star's 6 A at 150 N); the copper loss is
sum_i R i_i^2 Ts with the winding resistance R = 2 ohm of every drive. The internal
(antagonistic) force is computed with the plant's true geometry; with rotary drives it is a
torque and its key is ``internal_torque_rms_Nm`` instead of ``internal_force_rms_N``.

Where the error does not settle, its last sample (``final_error_um``, the figure the paper
reports) is one sample of a swinging signal and can change with the floating-point rounding of
the BLAS kernel or with the noise seed. The tail statistics summarise the norm |e| of the
position error over the last :data:`TAIL_WINDOW` = 0.5 s of the run (the whole run if it is
shorter): ``tail_mean_error_um``, ``tail_rms_error_um``, ``tail_max_error_um`` and its standard
deviation ``tail_std_error_um``, the spread. A run is *settled* (``"settled": true``) when that
spread is at most :data:`SETTLED_SPREAD` = 0.1 of the tail mean, or when |e| stays within
:data:`SETTLED_FLOOR` = 1 µm over the whole tail (an error still decaying at nanometres is
settled for every purpose of the tables). Measured on the comparison cases and the shipped
scenarios: settled errors above 1 µm spread by at most 0.033 of their mean (incremental GPC in
``backlash`` with motor encoders 4e-13, PSD there 0.005, full-action GPC under an unknown payload
and 1 µm encoder noise 0.033), the others by 0.23 or more (incremental GPC in ``backlash`` with a
1 mm gap and carriage encoders, a limit cycle, 0.54; the PSD and the incremental GPC under 1 µm
encoder noise 0.5; both runs of ``curve_based_planning`` 3 and 5, their errors still decaying
from 20 and 107 µm at the end of the motion through the 0.5 s hold). Claims and golden values
use a run's final error only where the run is settled, and the tail statistics otherwise.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from sliding_star.scenarios.runlog import ControllerRun
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.plant.plant import FORCE_CONSTANT, WINDING_RESISTANCE, drive_constants

#: Length [s] of the window at the end of a run the tail statistics cover.
TAIL_WINDOW = 0.5
#: Largest spread (standard deviation of |e| over the tail) / tail mean of a settled run.
SETTLED_SPREAD = 0.1
#: A run whose |e| stays within this over the whole tail is settled whatever its spread [µm].
SETTLED_FLOOR = 1.0
#: Format of the small quantities (errors, forces, loop closure): four significant figures, as the
#: figure's captions (the run table writes them with ``scenarios.report.significant``).
SIGNIFICANT = "{:.4g}"

#: Metric name -> (column header, unit, format) for tables.
COLUMNS: dict[str, tuple[str, str, str]] = {
    "rms_error_mm": ("RMS err", "mm", SIGNIFICANT),
    "max_error_mm": ("max err", "mm", SIGNIFICANT),
    "final_error_um": ("final err", "µm", SIGNIFICANT),
    "tail_mean_error_um": ("tail mean", "µm", SIGNIFICANT),
    "tail_rms_error_um": ("tail RMS", "µm", SIGNIFICANT),
    "tail_max_error_um": ("tail max", "µm", SIGNIFICANT),
    "tail_std_error_um": ("tail std", "µm", SIGNIFICANT),
    "rms_current_A": ("RMS I", "A", "{:.3f}"),
    "peak_current_A": ("peak I", "A", "{:.3f}"),
    "copper_loss_J": ("Cu loss", "J", "{:.2f}"),
    "internal_force_rms_N": ("int. F RMS", "N", SIGNIFICANT),
    "max_loop_violation_um": ("loop viol", "µm", SIGNIFICANT),
    "controller_time_median_us": ("ctrl med", "µs", "{:.0f}"),
    "controller_time_p99_us": ("ctrl p99", "µs", "{:.0f}"),
    "real_time_factor": ("RT factor", "×", "{:.1f}"),
}
#: Column of runs whose reference has a corridor (added to their metrics by the runner).
CORRIDOR_COLUMN = {"corridor_violation_um": ("corr viol", "µm", SIGNIFICANT)}
#: Columns of robots with a 3-DOF platform or rotary drives (their metrics have these keys).
ROBOT_COLUMNS: dict[str, tuple[str, str, str]] = {
    "rms_error_phi_mrad": ("φ RMS", "mrad", SIGNIFICANT),
    "max_error_phi_mrad": ("φ max", "mrad", SIGNIFICANT),
    "internal_torque_rms_Nm": ("int. τ RMS", "N m", SIGNIFICANT),
}


def _position_columns(run: ControllerRun) -> list[int]:
    """Columns of the platform coordinates in metres (x, z)."""
    return [i for i, unit in enumerate(run.output_units) if unit == "m"]


def rms_error(run: ControllerRun) -> float:
    """RMS of the position tracking error norm ``sqrt(mean |w(k) - y(k)|^2)`` over (x, z) [m]."""
    e = run.error
    if len(run.output_units) != 2:
        e = e[:, _position_columns(run)]
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def internal_force_series(model: GenericModel, qpos: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Norm of the internal (antagonistic) part of the drive inputs at each logged configuration.

    With B = R^T T (k, nu) at the plant's configuration s (R of (2) from the plant's own
    constraint Jacobian, T its transmission), the part of u that moves nothing is its projection
    on the null space of B, ``u - B^T (B B^T)^-1 B u``.

    Parameters
    ----------
    model : GenericModel
        The plant's own model (its true geometry).
    qpos : ndarray, shape (K, nq)
        Logged configurations s(k) [m, rad].
    force : ndarray, shape (K, nu)
        Applied drive inputs u(k) [N or N m].

    Returns
    -------
    ndarray, shape (K,)
        |u_internal(k)| [N or N m].
    """
    out = np.zeros(force.shape[0])
    t = model.transmission
    for k in range(force.shape[0]):
        b = model.null_space_at(qpos[k]).T @ t
        u = force[k]
        out[k] = np.linalg.norm(u - b.T @ np.linalg.solve(b @ b.T, b @ u))
    return out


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
        Keys of ``COLUMNS`` (SI prefixes as in the names; with rotary drives
        ``internal_torque_rms_Nm`` for ``internal_force_rms_N``), ``settled``
        (``tail_statistics``), the per-coordinate errors (``coordinate_errors``), ``steps`` and
        ``status``, and ``diagnostics`` (name ->
        ``diagnostic_summary``) when the controller reported any.
    """
    torque = all(unit == "N m" for unit in run.drive_units)
    if run.steps == 0:  # failed before its first step: nothing to measure
        out = {k: float("nan") for k in COLUMNS}
        if torque:
            out["internal_torque_rms_Nm"] = out.pop("internal_force_rms_N")
        return {**out, "settled": False, "steps": 0, "status": run.status,
                **({"diagnostics": {}} if run.diagnostics else {})}
    e = run.error if len(run.output_units) == 2 else run.error[:, _position_columns(run)]
    err = np.linalg.norm(e, axis=1)
    if all(unit == "N" for unit in run.drive_units):
        current = run.force / FORCE_CONSTANT
    else:
        current = run.force / drive_constants(run.drive_units)
    sim_time = run.steps * ts
    internal = float(np.sqrt(np.mean(run.internal_force**2)))
    out: dict[str, float] = {
        "rms_error_mm": rms_error(run) * 1e3,
        "max_error_mm": float(err.max()) * 1e3,
        "final_error_um": float(err[-1]) * 1e6,
        **tail_statistics(err, ts),
        "rms_current_A": float(np.sqrt(np.mean(current**2))),
        "peak_current_A": float(np.abs(current).max()),
        # Copper loss sum_i R i_i^2 over time (forces held over each period).
        "copper_loss_J": float(WINDING_RESISTANCE * np.sum(current**2) * ts),
        **({"internal_torque_rms_Nm": internal} if torque else {"internal_force_rms_N": internal}),
        "max_loop_violation_um": float(run.loop_violation.max()) * 1e6,
        "controller_time_median_us": float(np.median(run.controller_time)) * 1e6,
        "controller_time_p99_us": float(np.percentile(run.controller_time, 99)) * 1e6,
        "real_time_factor": sim_time / run.wall_time if run.wall_time > 0 else float("nan"),
        **coordinate_errors(run),
        "steps": run.steps,
        "status": run.status,
    }
    if run.diagnostics:
        out["diagnostics"] = {name: diagnostic_summary(v) for name, v in run.diagnostics.items()}
    return out


def tail_statistics(err: np.ndarray, ts: float) -> dict[str, Any]:
    """Statistics of the error norm over the last ``TAIL_WINDOW`` seconds, and whether it settled.

    Parameters
    ----------
    err : ndarray, shape (K,)
        |e(k)| = |w(k) - y(k)| of the position (x, z) at every logged step [m], K >= 1.
    ts : float
        Control period [s].

    Returns
    -------
    dict
        ``tail_mean_error_um``, ``tail_rms_error_um``, ``tail_max_error_um`` and
        ``tail_std_error_um`` (the standard deviation, the spread) of |e| over the last
        ``round(TAIL_WINDOW / ts)`` samples (all K if fewer) [µm]; ``settled``: the spread is at
        most ``SETTLED_SPREAD`` times the mean, or the largest |e| at most ``SETTLED_FLOOR``.
    """
    tail = err[-max(1, round(TAIL_WINDOW / ts)):] * 1e6
    mean, std, largest = float(tail.mean()), float(tail.std()), float(tail.max())
    return {
        "tail_mean_error_um": mean,
        "tail_rms_error_um": float(np.sqrt(np.mean(tail**2))),
        "tail_max_error_um": largest,
        "tail_std_error_um": std,
        "settled": bool(std <= SETTLED_SPREAD * mean or largest <= SETTLED_FLOOR),
    }


def coordinate_errors(run: ControllerRun) -> dict[str, float]:
    """RMS and largest tracking error of each platform coordinate: ``rms_error_x_mm``,
    ``max_error_x_mm`` (the same for z) and on a 3-DOF platform ``rms_error_phi_mrad``,
    ``max_error_phi_mrad``, ``final_error_phi_mrad`` (m as mm, rad as mrad)."""
    out: dict[str, float] = {}
    for i, (name, unit) in enumerate(zip(run.output_names, run.output_units)):
        e = np.abs(run.error[:, i]) * 1e3  # mm or mrad
        suffix = "mm" if unit == "m" else "mrad"
        out[f"rms_error_{name}_{suffix}"] = float(np.sqrt(np.mean(e**2)))
        out[f"max_error_{name}_{suffix}"] = float(e.max())
        if unit == "rad":
            out[f"final_error_{name}_{suffix}"] = float(e[-1])
    return out


def corridor_violation(run: ControllerRun, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest distance [m] by which the true platform left the corridor (0: never left).

    Parameters
    ----------
    run : ControllerRun
    lower, upper : ndarray, shape (n, k)
        The reference's corridor r_a, r_b per sample in the platform coordinates (the last held
        past the end) [m]; -inf, inf on an output the corridor does not bound.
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
