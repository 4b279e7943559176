"""The result of ``sliding-star run`` for people and for programs: a table, JSON or CSV.

The table has a two-line header (name, then unit) so that it stays narrow: by default it shows
the columns in :data:`DEFAULT_COLUMNS` and fits :data:`TABLE_WIDTH` characters for labels of up
to :data:`LABEL_WIDTH` characters (longer labels are shortened with an ellipsis); ``wide=True``
shows every metric of :data:`scenarios.metrics.COLUMNS` and full labels. A run that stopped
early is marked ``*`` and its reason is given below the table, wrapped to the same width; a run
that did not settle (``settled`` false in its metrics, :func:`scenarios.metrics.tail_statistics`)
is marked ``~`` and its tail is summarised below the table the same way.

Errors, forces and the loop closure are shown to four significant figures (as in the figure's
captions), so that a 20 nm RMS error reads ``2e-5`` mm and not ``0.0000``: :func:`significant`.

JSON output is ``metrics.json`` itself; CSV has one row per controller with the metric
keys (units in their names, e.g. ``rms_error_mm``) as the header, in full precision.
"""

from __future__ import annotations

import csv
import io
import math
import textwrap
from typing import Any

from sliding_star.scenarios.metrics import COLUMNS, ROBOT_COLUMNS, SETTLED_FLOOR, SETTLED_SPREAD, SIGNIFICANT, TAIL_WINDOW

__all__ = ["DEFAULT_COLUMNS", "FORMATS", "LABEL_WIDTH", "TABLE_WIDTH", "csv_text", "significant", "table"]

#: Output formats of ``sliding-star run --format``.
FORMATS = ("table", "json", "csv")
#: Width [characters] the default table keeps to (for labels up to ``LABEL_WIDTH``).
TABLE_WIDTH = 100
#: Longest label shown in full in the default table.
LABEL_WIDTH = 20
#: Metrics of the default table (``wide=True`` shows every one of ``metrics.COLUMNS``).
DEFAULT_COLUMNS = (
    "rms_error_mm", "max_error_mm", "final_error_um", "rms_current_A", "peak_current_A",
    "internal_force_rms_N", "controller_time_median_us", "real_time_factor",
)
_GAP = "  "


def significant(value: float, digits: int = 4) -> str:
    """``value`` to ``digits`` significant figures in at most ``digits + 4`` characters (for
    0 <= value < 1e10): ``f"{value:.4g}"``, or its scientific form with the exponent unpadded
    where that is shorter (``2.012e-5``, ``1.6e-4`` rather than ``0.00016``).

    Parameters
    ----------
    value : float
        Any number (NaN and inf as ``nan`` and ``inf``).
    digits : int
        Significant figures, >= 1.
    """
    plain = f"{value:.{digits}g}"
    if not math.isfinite(value) or value == 0:
        return plain
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    scientific = f"{mantissa}e{int(exponent)}"
    return scientific if len(scientific) < len(plain) else plain


def _cell(fmt: str, value: Any) -> str:
    """A table cell: the small quantities (format ``metrics.SIGNIFICANT``) by :func:`significant`."""
    return significant(float(value)) if fmt == SIGNIFICANT else fmt.format(value)


def _short(label: str, width: int) -> str:
    return label if len(label) <= width else label[: width - 1] + "…"


def _robot_keys(keys: list[str], metrics: dict[str, dict[str, Any]], wide: bool) -> list[str]:
    """The table's keys for the robot of the rows: on a 3-DOF platform the orientation error after
    the position's (its RMS in place of the final error in the default table, to keep its width;
    RMS and largest in the wide table), and the internal torque for the internal force with rotary
    drives."""
    present = {k for row in metrics.values() for k in row}
    if "internal_torque_rms_Nm" in present:
        keys = ["internal_torque_rms_Nm" if k == "internal_force_rms_N" else k for k in keys]
    if "rms_error_phi_mrad" in present and "final_error_um" in keys:
        at = keys.index("final_error_um")
        phi = ["rms_error_phi_mrad", "max_error_phi_mrad"] if wide else ["rms_error_phi_mrad"]
        keys = keys[:at + 1] + phi + keys[at + 1:] if wide else keys[:at] + phi + keys[at + 1:]
    return keys


def table(metrics: dict[str, dict[str, Any]], wide: bool = False) -> str:
    """A fixed-width comparison table, one row per controller.

    Parameters
    ----------
    metrics : dict
        ``{label: {metric: value}}`` as in ``metrics.json`` (``status`` ``"ok"`` or a reason).
    wide : bool
        Every metric and full labels, whatever the width; default: :data:`DEFAULT_COLUMNS`.

    Returns
    -------
    str
        Header (names, units), a rule, the rows, and a note per run that stopped early.
    """
    keys = _robot_keys(list(COLUMNS) if wide else [k for k in DEFAULT_COLUMNS if k in COLUMNS], metrics, wide)
    columns = {**COLUMNS, **ROBOT_COLUMNS}
    labels = [label if wide else _short(label, LABEL_WIDTH) for label in metrics]
    marks = [_mark(row) for row in metrics.values()]
    names = [label + mark for label, mark in zip(labels, marks)]
    first = max([len("controller")] + [len(n) for n in names])
    cells = [[_cell(columns[k][2], row.get(k, float("nan"))) for k in keys] for row in metrics.values()]
    widths = [max(len(columns[k][0]), len(columns[k][1]) + 2, *(len(c[i]) for c in cells))
              for i, k in enumerate(keys)]
    head = "controller".ljust(first) + "".join(_GAP + columns[k][0].rjust(w) for k, w in zip(keys, widths))
    unit = " " * first + "".join(_GAP + f"[{columns[k][1]}]".rjust(w) for k, w in zip(keys, widths))
    lines = [head, unit, "-" * len(head)]
    for name, row in zip(names, cells):
        lines.append(name.ljust(first) + "".join(_GAP + c.rjust(w) for c, w in zip(row, widths)))
    notes = [_note(label, row, mark) for (label, row), mark in zip(metrics.items(), marks) if mark]
    if notes:
        lines.append("")
        for note in notes:
            lines.extend(textwrap.wrap(note, width=max(len(head), TABLE_WIDTH), subsequent_indent="  "))
    return "\n".join(lines)


def _mark(row: dict[str, Any]) -> str:
    """``*`` for a run that stopped early, ``~`` for one that ran to the end but did not settle,
    else nothing."""
    if row.get("status", "ok") != "ok":
        return "*"
    return "~" if row.get("settled") is False else ""


def _note(label: str, row: dict[str, Any], mark: str) -> str:
    """The line below the table that explains a row's mark."""
    if mark == "*":
        return f"* {label}: {row['status']}"
    mean, std = row["tail_mean_error_um"], row["tail_std_error_um"]
    return (f"~ {label}: not settled: over the last {TAIL_WINDOW:g} s |e| averages {significant(mean)} µm "
            f"with a spread of {significant(std)} µm ({std / mean:.2f} of the mean > {SETTLED_SPREAD:g}) and "
            f"reaches {significant(row['tail_max_error_um'])} µm (> {SETTLED_FLOOR:g} µm); the final error is "
            "one sample of an error that still changes (tail statistics: --wide)")


def csv_text(metrics: dict[str, dict[str, Any]]) -> str:
    """One CSV row per controller: ``controller``, ``status``, ``steps``, ``settled``, then every
    metric key.

    Parameters
    ----------
    metrics : dict
        ``{label: {metric: value}}`` as in ``metrics.json``.
    """
    extra = sorted({k for row in metrics.values() for k in row} - set(COLUMNS) - {"status", "steps", "settled"})
    fields = ["controller", "status", "steps", "settled", *COLUMNS, *extra]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    for label, row in metrics.items():
        writer.writerow({"controller": label, **{k: _csv_value(v) for k, v in row.items()}})
    return buf.getvalue()


def _csv_value(value: Any) -> Any:
    """Floats in full precision (``repr``), everything else as it is."""
    return repr(value) if isinstance(value, float) else value
