"""Cost of the generic model in independent coordinates and of the plant, per robot of the family.

    python benchmarks/bench_generic_model.py [--rounds R] [--repeats K] [--long] [--json PATH]

Per robot (``sliding_star.robots.registry.names()``), at a moving state (y = 0.02 in every coordinate,
y' = 0.1 per second), the calls timed [us per call] are:

- ``terms(y, y')`` and ``evaluate(y, V)`` with the k + 1 velocities V of a difference
  linearization (y' and y' + 1e-3 e_i) at the same y as the call before (the terms of y reused);
- the same with y moving 0.1 mm (and 0.1 mrad) per call, the controllers' case (loop closure
  warm-started from the last configuration);
- ``check_workspace(y)`` with y moving the same way, alone and after each ``evaluate(y, V, s)`` of a
  controller step (the evaluation warm-started from the last one's s, the check 20 samples of
  the path ahead: what a GPC step calls);
- ``evaluate`` cycling through six positions 0.04 m apart (beyond ``WARM_RADIUS``, more than
  ``WARM_CONFIGURATIONS``): the loops closed by Newton from qpos0 every call (a cold start);
- ``terms_at(s, s')`` at a known configuration; on Sliding Star the closed form
  ``RobotModel.dynamics`` beside them;
- the plant: one control period Ts = 2 ms (4 physics steps with the loop closure measured at
  each) and one ``measure()`` (forward kinematics of the encoders with the nominal model).

BLAS is pinned to one thread, the calls alternate in ``--rounds`` interleaved rounds of
``--repeats`` calls each, and the fastest round counts. ``--long`` also prints the loop closure
of 10 s of a fast drive-PD circle on each plant (what tests/test_robot_plants.py asserts).
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/bench_generic_model.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from sliding_star.robots import registry as family  # noqa: E402
from sliding_star.scenarios import closed_loop  # noqa: E402
from sliding_star.builders import generators as robots  # noqa: E402
from sliding_star.model.mjcf_model import GenericModel  # noqa: E402
from sliding_star.model.closed_form import RobotModel  # noqa: E402

#: Platform step per call of the moving cases [m, rad].
STEP = 1e-4


def calls_of(name: str) -> dict:
    """The timed calls of one robot, as argument-free functions."""
    gm = GenericModel(robots.build_model(name), name)
    k = gm.n_outputs
    y, yd = np.full(k, 0.02), np.full(k, 0.1)
    velocities = np.vstack([yd, yd + 1e-3 * np.eye(k)])
    s = gm.joint_coordinates(y)
    sd = gm.null_space_at(s) @ yd
    path = [y + STEP * np.sin(2 * np.pi * i / 100) * np.arange(1, k + 1) for i in range(100)]  # back and forth
    count = iter(range(10**12))
    # Six positions 0.04 m apart, more than the warm starts keep: each closes its loops by Newton from qpos0.
    far = [np.concatenate([0.04 * np.array([np.cos(a), np.sin(a)]), np.zeros(k - 2)])
           for a in np.arange(6) * np.pi / 3]
    last = [None]

    def controller_step(i: int) -> None:
        last[0] = gm.evaluate(path[i % 100], velocities, last[0]).s
        gm.check_workspace(path[(i + 20) % 100], "reference")

    loaded = family.load(name)
    plant = family.make_plant(loaded, sensor_model=loaded.nominal)
    plant.reset(y)
    hold = loaded.nominal.distribute(y, np.zeros(k))
    calls = {
        "terms (same y)": lambda: gm.terms(y, yd),
        f"evaluate, {k + 1} vel. (same y)": lambda: gm.evaluate(y, velocities),
        "terms (y moving)": lambda: gm.terms(path[next(count) % 100], yd),
        f"evaluate, {k + 1} vel. (y moving)": lambda: gm.evaluate(path[next(count) % 100], velocities),
        "check_workspace (y moving)": lambda: gm.check_workspace(path[next(count) % 100]),
        f"evaluate {k + 1} vel. + check ahead": lambda: controller_step(next(count)),
        f"evaluate, {k + 1} vel. (cold start)": lambda: gm.evaluate(far[next(count) % 6], velocities),
        "terms_at (s, s' given)": lambda: gm.terms_at(s, sd),
        "plant step (Ts = 2 ms)": lambda: plant.step(hold),
        "plant measure": plant.measure,
    }
    if name == "sliding_star":
        closed = RobotModel.from_mjcf()
        calls["closed form dynamics"] = lambda: closed.dynamics(y, yd)
    return calls


class _DrivePD:
    """A PD on the drive joints' true positions and velocities (the plant's state, not its
    sensors) along the drive path ``q`` (samples, nu) of a circle, ramped in over the first
    second, on top of the gravity-holding inputs: a controller of the runner's loop whose
    observer also keeps the platform's peak speed."""

    horizon = 1

    def __init__(self, plant: Any, model: GenericModel, q: np.ndarray, period: float, gains: tuple[float, float]) -> None:
        k, samples = model.n_outputs, len(q)
        self.plant, self.q, self.sample, (self.kp, self.kd) = plant, q, period / samples, gains
        self.qd = (np.roll(q, -1, 0) - np.roll(q, 1, 0)) / (2 * period / samples)
        self.hold, self.drive = model.distribute(np.zeros(k), np.zeros(k)), model.drive_index
        self.home = model.model.qpos0[self.drive]
        self.speed = 0.0

    def reset(self, model: Any, ts: float) -> None:
        """Made ready in ``__init__``."""

    def control(self, k: int, measurement: Any, window: Any) -> np.ndarray:
        plant, drive, home = self.plant, self.drive, self.home
        ramp, j = min(1.0, plant.time), int(round(plant.time / self.sample)) % len(self.q)
        u = self.hold + self.kp * (home + ramp * (self.q[j] - home) - plant.data.qpos[drive])
        return u + self.kd * (ramp * self.qd[j] - plant.data.qvel[drive])

    def observe(self, k: int, measurement: Any, window: Any, u: np.ndarray) -> None:
        """Before step k: the platform's speed after step k-1."""
        if k > 0:
            self.speed = max(self.speed, float(np.linalg.norm(self.plant.platform_velocity()[:2])))


def loop_closure_of_motion(name: str, duration: float) -> tuple[float, float]:
    """Largest loop closure [m] and platform speed [m/s] of a drive-PD tracking of a fast circle
    on the plant (Ts = dt = 0.5 ms, 1 s ramp from home): 0.1 m radius in 0.52 s (14.6 m/s^2)
    for a 2-DOF robot, 0.05 m in 0.45 s (9.7 m/s^2) with +-0.3 rad of turn for the 3-DOF one.
    The runner's loop (``scenarios.closed_loop``) closes it."""
    loaded = family.load(name)
    gm = GenericModel(loaded.plant_model, name)
    k, samples = gm.n_outputs, 400
    radius, period = (0.1, 0.52) if k == 2 else (0.05, 0.45)
    w, t = 2 * np.pi / period, np.arange(samples) * period / samples
    q, guess = [], None
    for i in range(samples):
        y = np.zeros(k)
        y[:2] = radius * (np.cos(w * t[i]) - 1), radius * np.sin(w * t[i])
        if k == 3:
            y[2] = 0.3 * np.sin(w * t[i])
        guess = gm.joint_coordinates(y, guess)
        q.append(guess[gm.drive_index])
    plant = family.make_plant(loaded, ts=0.0005)
    pd = _DrivePD(plant, gm, np.array(q), period, (2e4, 300.0) if k == 2 else (2e3, 30.0))
    home = (np.zeros((1, k)),) * 3  # the window is not used
    log = closed_loop.close_loop(plant, pd, home, int(round(duration / plant.ts)),
                                 closed_loop.LoopOptions(label="drive PD", observer=pd.observe, diagnostics=False))
    if log.status != "ok":
        raise RuntimeError(log.status)
    pd.observe(log.done, None, None, None)
    return plant.max_loop_violation, pd.speed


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
    parser.add_argument("--long", action="store_true", help="also the 10 s loop closure of a fast motion")
    parser.add_argument("--json", type=Path, default=None, help="write the results to this file")
    args = parser.parse_args(argv)
    results = {}
    with threadpool_limits(limits=1):
        for name in family.names():
            results[name] = best_times(calls_of(name), args.rounds, args.repeats)
            print(name)
            for label, us in results[name].items():
                print(f"  {label:<34s} {us:8.1f} us")
            if args.long:
                closure, speed = loop_closure_of_motion(name, 10.0)
                results[name]["loop closure 10 s [um]"] = closure * 1e6
                print(f"  {'loop closure, 10 s fast circle':<34s} {closure * 1e6:8.3f} um (peak speed {speed:.2f} m/s)")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
