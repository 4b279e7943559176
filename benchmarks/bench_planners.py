"""Design time of the dynamic planners against the duration of the motion.

    python benchmarks/bench_planners.py [--repeats R] [--json PATH]

* Curve-based design (25)-(26) of the shipped scenario's motion, (-0.06, -0.04) m to
  (0.06, 0.05) m, in T = 0.6, 1.2, 2.4 and 4.8 s (design period 10 ms, N_max = T / 10 ms,
  output period 2 ms). Every design step solves the criterion on its last k = 2 penalised
  outputs only, so a step costs O(N) and the design O(N_max^2) in flops, but the flops are few:
  the time should grow about linearly with T.
* Range-space design (27)-(28) through the shipped bending corridor, its box moving at 0.25,
  0.125 and 0.0625 m/s (the designed motion, the corridor and 0.5 s to settle, lasts 2.7, 4.9
  and 9.3 s; N = 25): the cost per design step is fixed, the time linear in the duration.

BLAS is pinned to one thread (environment before numpy loads, and threadpoolctl). The cases
alternate ``--repeats`` times (interleaved rounds) and the best time of each counts; the load
average of the machine is printed before and after. Target (a ratio of two times of this run;
the absolute times are printed with the machine's load, never a target): the curve-based design
at T = 4.8 s within 6x its time at T = 1.2 s.
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/bench_planners.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star.planners import CurveBasedConfig, RangeSpaceConfig, bending_corridor, plan_curve_based, plan_range_space  # noqa: E402
from sliding_star.model.closed_form import RobotModel  # noqa: E402

CURVE_TIMES = (0.6, 1.2, 2.4, 4.8)
CURVE_START, CURVE_END = (-0.06, -0.04), (0.06, 0.05)
CORRIDOR_SPEEDS = (0.25, 0.125, 0.0625)
RANGE_START = (-0.08, -0.08)
RATIO_TARGET = 6.0


def cases(model: RobotModel) -> dict[str, tuple[Callable[[], object], float]]:
    """label -> (design call, duration of the designed motion [s])."""
    out: dict[str, tuple[Callable[[], object], float]] = {}
    for t_final in CURVE_TIMES:
        cfg = CurveBasedConfig(t_final=t_final, ts=0.002, ts_design=0.01)
        out[f"curve-based T={t_final:g}s"] = (lambda c=cfg: plan_curve_based(model, CURVE_START, CURVE_END, c), t_final)
    cfg_r = RangeSpaceConfig(ts=0.002, ts_design=0.01)
    for v_max in CORRIDOR_SPEEDS:
        corridor = bending_corridor(v_max=v_max)
        out[f"range-space v={v_max:g}m/s"] = (
            lambda k=corridor: plan_range_space(model, RANGE_START, k, cfg_r), corridor.duration + cfg_r.settle
        )
    return out


def measure(repeats: int) -> dict[str, dict[str, float]]:
    """Best design time of every case over ``repeats`` interleaved rounds."""
    model = RobotModel.from_mjcf()
    table = cases(model)
    best = {label: float("inf") for label in table}
    for _ in range(repeats):
        for label, (run, _duration) in table.items():
            t0 = time.perf_counter()
            run()
            best[label] = min(best[label], time.perf_counter() - t0)
    return {label: {"duration_s": table[label][1], "design_s": best[label]} for label in table}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table and the targets; exit status 1 if a target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds; the best time counts")
    parser.add_argument("--json", type=Path, default=None, help="also write the results as JSON")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    with threadpool_limits(limits=1):
        results = measure(max(1, args.repeats))
    load_after = os.getloadavg()
    print(f"load average before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, "
          f"after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f} ({os.cpu_count()} cores); "
          f"best of {args.repeats} interleaved rounds, BLAS on one thread")
    print(f"{'case':26s} {'motion [s]':>10s} {'design [s]':>10s} {'design / motion':>15s}")
    for label, r in results.items():
        print(f"{label:26s} {r['duration_s']:10.2f} {r['design_s']:10.3f} {r['design_s'] / r['duration_s']:15.3f}")
    t12 = results["curve-based T=1.2s"]["design_s"]
    t48 = results["curve-based T=4.8s"]["design_s"]
    ratio = t48 / t12
    met_ratio = ratio <= RATIO_TARGET
    print(f"curve-based T=4.8s / T=1.2s = {ratio:.2f} (target <= {RATIO_TARGET:g}: {'met' if met_ratio else 'MISSED'}); "
          f"T=4.8s took {t48:.3f} s on this machine")
    if args.json is not None:
        args.json.write_text(json.dumps({"load_average_before": load_before, "load_average_after": load_after,
                                         "repeats": args.repeats, "results": results, "ratio_4.8_1.2": ratio}, indent=2))
    return 0 if met_ratio else 1


if __name__ == "__main__":
    raise SystemExit(main())
