"""Moves beyond the control horizon: held or zero, tracking error on the paper's test trajectory.

    python -m benchmarks.bench_tail [--json PATH]

Both GPCs (full control actions and increments, the shipped defaults otherwise: N = 20, force
design) track the paper's test trajectory on the ideal plant (the ``paper_experiment``
scenario) with N_u = 1, 5, 10 and ``tail = "hold"`` (the designed quantity held at its value at
k+N_u-1: for the incremental GPC the increment is held, so the force keeps ramping) or
``"zero"`` (zero beyond N_u: for the incremental GPC the force stays at u(k+N_u-1)). Prints
the RMS and largest tracking error [mm] of each run (N_u = N, where the tail does not exist,
for comparison). Not timed: a property of the controller, measured here because it takes a
few closed loops.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sliding_star.scenarios import config, metrics, runner

N_U = (1, 5, 10, 20)
NAMES = ("gpc", "gpc-incremental")


def measure() -> list[dict]:
    """One closed loop per (GPC, N_u, tail): RMS and largest tracking error [mm]."""
    scn = config.load("paper_experiment")
    prep = runner.prepare(scn, only=["gpc-full"])
    rows = []
    for name in NAMES:
        for n_u in N_U:
            for tail in ("hold", "zero") if n_u < 20 else ("hold",):
                entry = {"name": name, "label": f"{name}-{n_u}-{tail}", "params": {"n": 20, "n_u": n_u, "tail": tail}}
                m = metrics.compute(runner.run_controller(prep, entry), scn.timing["ts"])
                rows.append({"controller": name, "n_u": n_u, "tail": tail, "status": m["status"],
                             "rms_error_mm": m["rms_error_mm"], "max_error_mm": m["max_error_mm"]})
                print(f"{name:16s} N_u = {n_u:2d} {tail:4s}  RMS {m['rms_error_mm']:9.4f} mm  "
                      f"max {m['max_error_mm']:9.4f} mm  {m['status']}", flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bench_tail", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    rows = measure()
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
