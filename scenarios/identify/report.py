"""What ``sliding-star identify`` writes and prints: ``identified.toml``, ``metrics.json``, the
validation figure ``figure.png``, the recording ``run.rrd`` and the table on the terminal.

``figure.png`` shows, per drive, the measured drive force against those the nominal and the
identified model predict (``estimate.predicted_drive_forces``) on the held-out end of the
experiment, drawn with matplotlib's Agg canvas as the run figure is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sliding_star.scenarios import metrics as metrics_mod
from sliding_star.scenarios import recording, toml_writer
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.identify.core import Identification
from sliding_star.scenarios.identify.model import units

#: The files of an identification folder, in the order they are listed.
FILES = ("identified.toml", "metrics.json", "figure.png", "run.rrd")
_COLORS = {"measured": "#222222", "nominal": "#d95f02", "identified": "#1b9e77"}


def _rounded(value: Any) -> Any:
    """Floats to 12 significant digits (a TOML file a person reads), lists element-wise."""
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return float(f"{float(value):.12g}")


def identified_toml(scn: Scenario, ident: Identification) -> str:
    """``identified.toml``: ``[parameters]``, ``[std]`` and ``[excitation]`` (``scenarios.identified``)."""
    exc, est = ident.excitation, ident.estimate
    excitation = {
        "robot": ident.robot, "scenario": scn.name, "controller": ident.experiment.controller,
        "trajectory": exc.description, "duration": float(ident.experiment.t[-1] - ident.experiment.t[0]),
        "ts": float(scn.timing["ts"]), "condition_number": _rounded(est.condition_number),
        "design_condition_number": _rounded(exc.condition_number), "equations": int(est.rows),
        "seed": int(scn.seed),
    }
    if scn.robot.source is not None:  # a user's file: the file it was made for
        excitation["file"] = str(scn.robot.source)
    if ident.calibration is not None:
        excitation["calibration_condition_number"] = _rounded(ident.calibration.condition_number)
    document = {"parameters": {k: _rounded(v) for k, v in ident.parameters.items()},
                "std": {k: _rounded(v) for k, v in ident.std.items()}, "excitation": excitation}
    comment = (f"Plant parameters of {scn.name} ({ident.robot}) identified by sliding-star identify; "
               "use with [model] identified = \"<this file>\"")
    return toml_writer.dumps(document, comment)


def metrics(scn: Scenario, ident: Identification) -> dict[str, Any]:
    """Everything ``metrics.json`` holds: estimates, deviations, the plant's values (the truth of
    a simulation), the excitation, the validation and the timing."""
    plant = {k: (list(scn.plant[k]) if isinstance(scn.plant[k], tuple) else scn.plant[k]) for k in ident.keys}
    error = {k: (np.asarray(ident.parameters[k]) - np.asarray(plant[k])).tolist() for k in ident.keys}
    val = ident.validation
    out = {
        "scenario": scn.name, "robot": ident.robot, "seed": int(scn.seed), "keys": list(ident.keys),
        "parameters": ident.parameters, "std": ident.std, "plant": plant, "error": error,
        "units": {k: units(ident.record or ident.robot)[k] for k in ident.keys},
        "condition_number": ident.estimate.condition_number, "design_condition_number": ident.excitation.condition_number,
        "equations": ident.estimate.rows, "residual_std": ident.estimate.sigma.tolist(),
        "at_bound": [ident.columns[j].label for j in ident.estimate.at_bound],
        "excitation": {"trajectory": ident.excitation.description, "controller": ident.experiment.controller,
                       "duration_s": float(ident.experiment.t[-1]), "peak_force_fraction": ident.excitation.peak_force,
                       "tracking": ident.experiment.result.metrics.get(ident.experiment.controller, {})},
        "validation": {"samples": val["samples"], "rms_force_error_nominal": val["rms_nominal"],
                       "rms_force_error_identified": val["rms_identified"]},
        "timing": ident.timing,
    }
    if ident.calibration is not None:
        cal = ident.calibration
        out["calibration"] = {"condition_number": cal.condition_number, "rms_residual": cal.rms_residual,
                              "readings": cal.samples, "iterations": cal.iterations}
    return out


def write_figure(ident: Identification, path: Path, title: str) -> None:
    """Measured against predicted drive forces on the held-out samples, one panel per drive."""
    val = ident.validation
    nu = val["measured"].shape[1] if val["samples"] else 0
    unit = "N m" if "N m" in units(ident.record or ident.robot)["coulomb_friction"] else "N"
    with mpl.rc_context({"font.size": 9, "axes.grid": True, "grid.alpha": 0.35, "axes.spines.top": False,
                         "axes.spines.right": False, "svg.hashsalt": "sliding-star"}):
        fig = Figure(figsize=(8.0, 1.9 * max(nu, 1) + 0.8), dpi=110)
        FigureCanvasAgg(fig)
        axes = fig.subplots(max(nu, 1), 1, sharex=True, squeeze=False)[:, 0]
        for i in range(nu):
            ax = axes[i]
            for name in ("measured", "nominal", "identified"):
                rms = "" if name == "measured" else \
                    f" (RMS error {np.sqrt(np.mean((val[name][:, i] - val['measured'][:, i]) ** 2)):.3g} {unit})"
                ax.plot(val["t"], val[name][:, i], color=_COLORS[name], lw=1.4 if name == "measured" else 1.0,
                        ls="-" if name != "nominal" else "--", label=f"{name}{rms}")
            ax.set_ylabel(f"u{i + 1} [{unit}]")
            ax.legend(loc="upper right", frameon=False)
        axes[-1].set_xlabel("time [s] (held-out end of the experiment)")
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(path, metadata={"Software": None})


def write_all(scn: Scenario, ident: Identification, folder: Path, record: bool = True) -> None:
    """All the files into ``folder`` (the claimed staging folder)."""
    (folder / "identified.toml").write_text(identified_toml(scn, ident), encoding="utf-8")
    payload = metrics(scn, ident)
    (folder / "metrics.json").write_text(metrics_mod.strict_json(payload), encoding="utf-8")
    title = f"{scn.name} ({ident.robot}): measured and predicted drive forces on the held-out samples"
    write_figure(ident, folder / "figure.png", title)
    if record:
        recording.write_recording(ident.experiment.result, folder / "run.rrd", include_timing=False)


def _fmt(value: Any, digits: int = 5) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v, digits) for v in value) + "]"
    return f"{float(value):.{digits}g}"


def table(scn: Scenario, ident: Identification) -> str:
    """The terminal table: each key's estimate, standard deviation and the plant's value."""
    unit = units(ident.record or ident.robot)
    rows = [("parameter", "estimate", "std", "plant")]
    for k in ident.keys:
        name = f"{k} [{unit[k]}]" if unit[k] else k
        rows.append((name, _fmt(ident.parameters[k]), _fmt(ident.std[k], 2), _fmt(scn.plant[k])))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    val = ident.validation
    drive_unit = "N m" if "N m" in unit["coulomb_friction"] else "N"
    lines.append("")
    lines.append(f"held-out drive forces ({val['samples']} samples): RMS error {val['rms_nominal']:.4g} {drive_unit} "
                 f"with the nominal model, {val['rms_identified']:.4g} {drive_unit} identified")
    return "\n".join(lines)
