"""Both GPCs' tracking error against the effort weight qu, for each velocity estimate.

    python -m benchmarks.effort_sweep [--out docs/gpc_effort.png] [--csv PATH] [--workers W]
    python -m benchmarks.effort_sweep --replot docs/gpc_effort.csv    # the figure from a CSV

Runs ``paper_experiment`` (the test trajectory, 4.01 s simulated) for gpc-full and
gpc-incremental at every qu of ``QU`` with each velocity estimate of ``controllers.velocity``,
on two plants: the ideal plant, and the plant with an unknown 0.5 kg payload and 1 µm encoder
noise (seed 0). ``psd-ff`` runs once per plant as the line to beat. Per run it writes a CSV row
(plant, controller, estimate, qu, RMS and largest error [µm], the ringing measure, status) and
draws the figure: RMS error [µm] against qu, log-log, one panel per plant and GPC, psd-ff's RMS
as a horizontal line; runs that ring are drawn hollow, runs stopped by divergence at the top.

Ringing: the loop's drive forces alternate from sample to sample. Measured as the RMS of the
second difference of the applied drive forces, ``u(k) - 2 u(k-1) + u(k-2)``, over the run [N]
(``force_ringing_N``); on the ideal plant a run rings when it exceeds ``RING_N`` (the smooth runs
of the experiment stay below 0.04 N, ringing ones reach 80-200 N). With encoder noise the same
measure is the noise the loop passes into the forces (psd-ff 0.76 N, the GPCs 1-300 N): reported,
not judged (``rings`` empty).

About 3.5 minutes on 2 workers of a loaded 2-core machine (162 closed loops of 2007 steps). BLAS
pinned to one thread.
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import csv  # noqa: E402
import sys  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/effort_sweep.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from sliding_star.controllers.velocity import ESTIMATES  # noqa: E402
from sliding_star.scenarios import config, runner  # noqa: E402

#: The effort weights swept [1/N] (square-root weight on F or its increments).
QU = (1e-8, 3e-8, 1e-7, 3e-7, 7e-7, 1e-6, 3e-6, 1e-5, 3e-5, 1e-4)
GPCS = ("gpc-full", "gpc-incremental")
#: The plants: name -> (plant keys, sensor keys) changed from the scenario.
PLANTS = {"ideal": ({}, {}), "payload 0.5 kg, noise 1 µm": ({"payload": 0.5}, {"noise": 1e-6})}
#: A run rings above this RMS second difference of its drive forces [N].
RING_N = 0.5
FIELDS = ("plant", "controller", "velocity", "qu", "rms_error_um", "max_error_um", "force_ringing_N", "rings",
          "status")


def _run(plant: str, controllers: list[tuple[str, str, dict]]) -> list[dict]:
    """One scenario run with these (name, label, params); a row per controller."""
    keys, sensors = PLANTS[plant]
    scn = config.load("paper_experiment")
    scn.output["record"] = False
    scn.output["figure"] = False
    scn.plant.update(keys)
    scn.sensors.update(sensors)
    scn.controllers = [dict(name=n, label=lab, params=p) for n, lab, p in controllers]
    result = runner.execute(runner.prepare(scn))
    rows = []
    for (name, label, params), run in zip(controllers, result.runs):
        m = result.metrics[label]
        force = np.asarray(run.force)
        ringing = float(np.sqrt(np.mean(np.diff(force, 2, axis=0) ** 2))) if len(force) > 2 else 0.0
        rows.append(dict(plant=plant, controller=name, velocity=params.get("velocity", ""), qu=params.get("qu", ""),
                         rms_error_um=1e3 * m["rms_error_mm"], max_error_um=1e3 * m["max_error_mm"],
                         force_ringing_N=ringing, rings=(ringing > RING_N) if not sensors else "",
                         status=run.status))
    return rows


def jobs() -> list[tuple[str, list[tuple[str, str, dict]]]]:
    """The runs: per plant, psd-ff alone, then one scenario run per GPC and estimate (every qu)."""
    out = []
    for plant in PLANTS:
        out.append((plant, [("psd-ff", "psd-ff", {})]))
        for name in GPCS:
            for vel in ESTIMATES:
                out.append((plant, [(name, f"{name} {vel} {qu:g}", {"velocity": vel, "qu": qu}) for qu in QU]))
    return out


def sweep(workers: int) -> list[dict]:
    """Every row of the sweep, in the order of ``jobs``."""
    todo = jobs()
    if workers <= 1:
        return [row for plant, ctrls in todo for row in _run(plant, ctrls)]
    with ProcessPoolExecutor(workers) as pool:
        parts = list(pool.map(_run, [p for p, _ in todo], [c for _, c in todo]))
    return [row for part in parts for row in part]


def figure(rows: list[dict], path: Path) -> None:
    """RMS error against qu per plant (rows) and GPC (columns), psd-ff across."""
    fig = Figure(figsize=(10, 7.5))
    FigureCanvasAgg(fig)  # no display, no pyplot state
    axes = fig.subplots(len(PLANTS), len(GPCS), sharex=True, squeeze=False)
    colors = dict(zip(ESTIMATES, ("tab:gray", "tab:blue", "tab:green", "tab:red")))
    for i, plant in enumerate(PLANTS):
        ff = next(r for r in rows if r["plant"] == plant and r["controller"] == "psd-ff")
        mine = [r for r in rows if r["plant"] == plant and r["controller"] != "psd-ff"]
        top = 10 * max(r["rms_error_um"] for r in mine if r["status"] == "ok")
        for j, name in enumerate(GPCS):
            ax = axes[i][j]
            for vel in ESTIMATES:
                pts = [r for r in mine if r["controller"] == name and r["velocity"] == vel]
                qu = np.array([r["qu"] for r in pts])
                rms = np.array([r["rms_error_um"] if r["status"] == "ok" else top for r in pts])
                ax.plot(qu, rms, "-", color=colors[vel], label=vel)
                smooth = np.array([r["rings"] is not True and r["status"] == "ok" for r in pts])
                ax.plot(qu[smooth], rms[smooth], "o", color=colors[vel], ms=4)
                ax.plot(qu[~smooth], rms[~smooth], "o", mfc="none", color=colors[vel], ms=6)
            ax.axhline(ff["rms_error_um"], color="k", ls="--", lw=1, label=f"psd-ff {ff['rms_error_um']:.3g} µm")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"{name}, {plant}", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
            if j == 0:
                ax.set_ylabel("RMS tracking error [µm]")
            if i == len(PLANTS) - 1:
                ax.set_xlabel("effort weight qu [1/N]")
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("paper_experiment (4.01 s): RMS error against qu (hollow: the drive forces ring, judged on the "
                 "ideal plant; at the top: diverged)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def read_csv(path: Path) -> list[dict]:
    """The rows of a CSV this module wrote, with numbers and flags as ``_run`` gives them."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            for key in ("rms_error_um", "max_error_um", "force_ringing_N"):
                r[key] = float(r[key])
            r["qu"] = float(r["qu"]) if r["qu"] else ""
            r["rings"] = {"True": True, "False": False}.get(r["rings"], "")
            rows.append(r)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the sweep, write the CSV and the figure (or only the figure, from a CSV)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/gpc_effort.png"), help="the figure (PNG)")
    parser.add_argument("--csv", type=Path, default=None, help="the rows (default: the figure's path with .csv)")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes (default 2)")
    parser.add_argument("--replot", type=Path, default=None, help="draw the figure from this CSV, run nothing")
    args = parser.parse_args(argv)
    if args.replot is not None:
        if not args.replot.is_file():
            print(f"effort_sweep: --replot: no such file {args.replot}", file=sys.stderr)
            return 2
        figure(read_csv(args.replot), args.out)
        print(f"wrote {args.out}")
        return 0
    if args.workers < 1:
        print(f"effort_sweep: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    rows = sweep(args.workers)
    path_csv = args.csv or args.out.with_suffix(".csv")
    with open(path_csv, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})
    figure(rows, args.out)
    print(f"wrote {path_csv} and {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
