"""Cost of one evaluation of the generic model in independent coordinates, per robot of the family.

    python benchmarks/bench_generic_model.py [--rounds R] [--repeats K] [--json PATH]

Per robot (``sliding_star.robots.ROBOTS``), at a moving state (y = 0.02 in every coordinate,
y' = 0.1 per second), the calls timed are ``GenericModel.terms(y, y', guess)`` with the loops
closed from the previous configuration (the controllers' case), ``terms`` from the home
configuration (Newton from qpos0) and ``terms_at(s, s')`` at a known configuration; and, on
Sliding Star, the closed form ``RobotModel.dynamics`` beside them. BLAS is pinned to one
thread, the calls alternate in ``--rounds`` interleaved rounds of ``--repeats`` calls each, and
the fastest round counts [us per call].
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/bench_generic_model.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star import robots  # noqa: E402
from sliding_star.generic_model import GenericModel  # noqa: E402
from sliding_star.model import RobotModel  # noqa: E402


def calls_of(name: str) -> dict:
    """The timed calls of one robot, as argument-free functions."""
    gm = GenericModel(robots.build_model(name), name)
    k = gm.platform_index.size
    y, yd = np.full(k, 0.02), np.full(k, 0.1)
    s = gm.joint_coordinates(y)
    sd = gm.null_space(s) @ yd
    calls = {
        "terms (warm start)": lambda: gm.terms(y, yd, s),
        "terms (from home)": lambda: gm.terms(y, yd),
        "terms_at (s, s' given)": lambda: gm.terms_at(s, sd),
    }
    if name == "sliding_star":
        closed = RobotModel.from_mjcf()
        calls["closed form dynamics"] = lambda: closed.dynamics(y, yd)
    return calls


def best_times(calls: dict, rounds: int, repeats: int) -> dict[str, float]:
    """Fastest round's time per call [us] of each call, the calls interleaved round by round."""
    best = {label: np.inf for label in calls}
    for _ in range(rounds):
        for label, call in calls.items():
            start = time.perf_counter()
            for _ in range(repeats):
                call()
            best[label] = min(best[label], (time.perf_counter() - start) / repeats * 1e6)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--json", type=Path, default=None, help="write the results to this file")
    args = parser.parse_args(argv)
    results = {}
    with threadpool_limits(limits=1):
        for name in robots.ROBOTS:
            results[name] = best_times(calls_of(name), args.rounds, args.repeats)
            print(name)
            for label, us in results[name].items():
                print(f"  {label:<26s} {us:8.1f} us")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
