"""Long run: continuous figure-eights for 10 simulated minutes (``scenarios/long_run.toml``).

Closes the runner's loop (``scenarios.closed_loop``, with the options of
``scenarios.runner.run_controller``: the same plant effects, events, abort error and windows) but
keeps no per-step log, so that what it measures is the plant and the controller, not the size of
the log (a 10-minute log is 300 000 rows, about 45 MB by itself); what it measures per step, the
loop's observer measures. It reports and checks:

- loop-closure violation: the largest in the first second and in the last second [m]; the
  last must not exceed the first (no drift of the closed loops);
- resident memory (VmRSS) after the first simulated second and at the end [MB]: growth <= 50 MB;
- no non-finite value in measurements, forces or the state;
- the tracking error (RMS per minute) [m], to show that it does not drift either;
- a SHA-256 digest of every drive force applied and every physics state (qpos, qvel) at the
  sampling instants: two runs of the same scenario and seed must give the same digest
  (``--repeat`` runs it twice and checks that).

Run: ``python benchmarks/long_run.py [--minutes 10] [--controller gpc-incremental] [--repeat]``
(exit status 1 if a check fails), or ``pytest -m slow`` (tests/test_long_run.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from sliding_star.scenarios import closed_loop, config, runner


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return float(line.split()[1]) / 1024.0
    return float("nan")


class _Meter:
    """What the long run measures after every step, without a per-step log: the loop's observer
    (at step k the plant is where step k-1 left it), and once more after the last step."""

    def __init__(self, plant, traj, ts: float, steps: int) -> None:
        self.plant, self.position, self.steps = plant, traj.position, steps
        self.last = len(traj.t) - 1
        self.per_s, self.per_min = int(round(1.0 / ts)), int(round(60.0 / ts))
        self.first_second = self.last_second = self.err_sq = 0.0
        self.rss_1s = float("nan")
        self.rms_per_minute: list[float] = []
        self.nonfinite = 0
        self.digest = hashlib.sha256()

    def __call__(self, k: int, meas, window, u) -> None:
        if not np.isfinite(meas.y).all():
            self.nonfinite += 1
        if k > 0:
            self.after_step(k - 1)

    def after_step(self, k: int) -> None:
        """Step k done: its applied forces and the physics state into the digest, the loop
        closure, the tracking error against w(k+1), the memory after the first second."""
        plant = self.plant
        self.digest.update(plant.last_u.tobytes())
        self.digest.update(plant.data.qpos.tobytes())
        self.digest.update(plant.data.qvel.tobytes())
        v = plant.step_loop_violation
        if k < self.per_s:
            self.first_second = max(self.first_second, v)
        if k >= self.steps - self.per_s:
            self.last_second = max(self.last_second, v)
        e = self.position[min(k + 1, self.last)] - plant.platform_position()
        self.err_sq += float(e @ e)
        if (k + 1) % self.per_min == 0:
            self.rms_per_minute.append(float(np.sqrt(self.err_sq / self.per_min)))
            self.err_sq = 0.0
        if k + 1 == self.per_s:
            self.rss_1s = rss_mb()


def long_run(minutes: float = 10.0, controller: str | None = None, scenario: str = "long_run") -> dict:
    """Run the long scenario for ``minutes`` simulated minutes; return the measurements."""
    scn = config.load(scenario)
    prep = runner.prepare(scn, only=[controller] if controller else None, duration=minutes * 60.0)
    entry = prep.controllers[0]
    ts, steps, traj = scn.timing["ts"], prep.steps, prep.trajectory
    plant = runner.new_plant(prep)
    ctrl = prep.built.pop(entry["label"])
    plant.reset(traj.position[0])
    meter = _Meter(plant, traj, ts, steps)
    options = dataclasses.replace(runner.loop_options(prep, entry["label"]), observer=meter, log=False,
                                  diagnostics=False)
    t0 = time.perf_counter()
    log = closed_loop.close_loop(plant, ctrl, prep.reference, steps, options)
    if log.done > 0:
        meter.after_step(log.done - 1)
    nonfinite = meter.nonfinite + (log.status != "ok")
    if not (np.isfinite(plant.data.qpos).all() and np.isfinite(plant.data.qvel).all()):
        nonfinite += 1
    rss_end = rss_mb()
    wall = time.perf_counter() - t0
    out = {
        "controller": entry["label"], "simulated_s": steps * ts, "steps": steps, "wall_s": wall, "status": log.status,
        "loop_violation_first_second_m": meter.first_second, "loop_violation_last_second_m": meter.last_second,
        "rss_after_1s_MB": meter.rss_1s, "rss_end_MB": rss_end, "rss_growth_MB": rss_end - meter.rss_1s,
        "nonfinite": nonfinite, "rms_error_per_minute_m": meter.rms_per_minute,
        "max_loop_violation_m": plant.max_loop_violation, "digest": meter.digest.hexdigest(),
    }
    out["ok"] = bool(meter.last_second <= meter.first_second and out["rss_growth_MB"] <= 50.0 and nonfinite == 0)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--controller", default=None)
    ap.add_argument("--repeat", action="store_true", help="run twice and check the digests are equal")
    args = ap.parse_args(argv)
    out = long_run(args.minutes, args.controller)
    if args.repeat:
        again = long_run(args.minutes, args.controller)
        out["repeat_digest"] = again["digest"]
        out["repeat_identical"] = again["digest"] == out["digest"]
        out["ok"] = out["ok"] and out["repeat_identical"]
    print(json.dumps(out, indent=2))
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
