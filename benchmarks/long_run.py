"""Long run: continuous figure-eights for 10 simulated minutes (``scenarios/long_run.toml``).

Closes the loop like ``scenarios.runner.run_controller`` (the same plant, effects, events and
controller calls) but keeps no per-step log, so that what it measures is the plant and the
controller, not the size of the log (a 10-minute log is 300 000 rows, about 45 MB by itself).
It reports and checks:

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
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from sliding_star import controllers
from sliding_star.controllers.api import notify_fault
from sliding_star.scenarios import config, runner


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return float(line.split()[1]) / 1024.0
    return float("nan")


def long_run(minutes: float = 10.0, controller: str | None = None, scenario: str = "long_run") -> dict:
    """Run the long scenario for ``minutes`` simulated minutes; return the measurements."""
    scn = config.load(scenario)
    prep = runner.prepare(scn, only=[controller] if controller else None, duration=minutes * 60.0)
    entry = prep.controllers[0]
    ts, steps, traj = scn.timing["ts"], prep.steps, prep.trajectory
    plant = runner.new_plant(prep)
    ctrl = controllers.make(entry["name"], **entry["params"])
    ctrl.reset(prep.nominal, ts)
    plant.reset(traj.position[0])
    horizon = int(ctrl.horizon)
    last = len(traj.t) - 1
    per_s = int(round(1.0 / ts))
    per_min = int(round(60.0 / ts))
    first_second = last_second = 0.0
    rss_1s = rss_end = float("nan")
    err_sq = 0.0
    rms_per_minute = []
    nonfinite = 0
    digest = hashlib.sha256()
    t0 = time.perf_counter()
    for k in range(steps):
        for ev in plant.apply_events():
            if ev.kind == "fault":
                notify_fault(ctrl, ev.drive, ev.fault)
        meas = plant.measure()
        u = np.asarray(ctrl.control(k, meas, traj.window(k, horizon)), dtype=float)
        if not (np.isfinite(u).all() and np.isfinite(meas.y).all()):
            nonfinite += 1
            break
        digest.update(plant.step(u).tobytes())
        digest.update(plant.data.qpos.tobytes())
        digest.update(plant.data.qvel.tobytes())
        v = plant.step_loop_violation
        if k < per_s:
            first_second = max(first_second, v)
        if k >= steps - per_s:
            last_second = max(last_second, v)
        e = traj.position[min(k + 1, last)] - plant.platform_position()
        err_sq += float(e @ e)
        if (k + 1) % per_min == 0:
            rms_per_minute.append(float(np.sqrt(err_sq / per_min)))
            err_sq = 0.0
        if k + 1 == per_s:
            rss_1s = rss_mb()
    if not (np.isfinite(plant.data.qpos).all() and np.isfinite(plant.data.qvel).all()):
        nonfinite += 1
    rss_end = rss_mb()
    wall = time.perf_counter() - t0
    out = {
        "controller": entry["label"], "simulated_s": steps * ts, "steps": steps, "wall_s": wall,
        "loop_violation_first_second_m": first_second, "loop_violation_last_second_m": last_second,
        "rss_after_1s_MB": rss_1s, "rss_end_MB": rss_end, "rss_growth_MB": rss_end - rss_1s,
        "nonfinite": nonfinite, "rms_error_per_minute_m": rms_per_minute,
        "max_loop_violation_m": plant.max_loop_violation, "digest": digest.hexdigest(),
    }
    out["ok"] = bool(last_second <= first_second and out["rss_growth_MB"] <= 50.0 and nonfinite == 0)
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
