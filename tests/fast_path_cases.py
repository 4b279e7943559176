"""Shared by the fast-path tests: the closed-loop cases, the script that stored their reference, random states.

The reference file ``tests/data/fast_path_reference.npz`` was written by
``python tests/fast_path_cases.py`` with the reference implementation, before any compiled or
closed-form route existed: for every case the drive forces commanded at each step and the
measured platform positions. The test reruns the cases on each backend and compares within
the tolerance measured across BLAS kernels (``golden.py``; tests/data/README.md). (Rerunning
the script rewrites the file, on the reference backend: do that only on purpose, when the
controllers' defaults change the logged forces, then rerun ``python -m benchmarks.kernels
--write``.) An unstable closed loop (qu = 0 with the drive design) amplifies rounding
exponentially, so it is
compared step by step in lockstep instead.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

import numpy as np

from sliding_star import controllers
from sliding_star.errors import WorkspaceError
from sliding_star.builders.sliding_star_mjcf import Perturbation
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.effects import DriveFault, PlantEffects
from sliding_star.plant.plant import Plant
from sliding_star.scenarios.closed_loop import LoopOptions, close_loop

REFERENCE = Path(__file__).with_name("data") / "fast_path_reference.npz"
TS = 0.002
STEPS = 400

#: label -> (controller name, parameters, plant perturbation)
CASES: dict[str, tuple[str, dict, dict]] = {
    "gpc": ("gpc", {}, {}),
    "gpc-drives": ("gpc", {"design": "drives"}, {}),
    "gpc-n10-nu5-no2": ("gpc", {"n": 10, "n_u": 5, "n_o": 2}, {}),
    "gpc-incremental": ("gpc-incremental", {}, {}),
    "gpc-incremental-drives": ("gpc-incremental", {"design": "drives"}, {}),
    "gpc-incremental-nu5-payload": ("gpc-incremental", {"n_u": 5}, {"payload": 0.5, "coulomb_friction": 3.0}),
    "psd+gravity": ("psd+gravity", {}, {}),
    "psd-calibration": ("psd+gravity", {}, {"arm_length_delta": (0.001, 0.0, 0.0)}),
    "gravity": ("gravity", {}, {"payload": 0.2}),
}


def random_positions(seed: int, count: int, model: RobotModel | None = None) -> np.ndarray:
    """``count`` platform positions (count, 2) [m] drawn in the 0.13 m square, inside the workspace."""
    model = model if model is not None else RobotModel.from_mjcf()
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        y = rng.uniform(-0.13, 0.13, 2)
        try:
            model.check_workspace(y)
        except WorkspaceError:
            continue
        out.append(y)
    return np.array(out)


def reference_motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fast figure-eight from rest at home (1.2 s per lap, peak speed about 1.5 m/s)."""
    th = 2 * np.pi * np.clip(t / 0.8, 0.0, None) ** 2 / (1.0 + np.clip(t / 0.8, 0.0, None))
    p = np.stack([0.08 * np.sin(th), 0.06 * np.sin(2 * th)], axis=-1)
    return p, np.zeros_like(p), np.zeros_like(p)


def lockstep(first, second, steps: int, plant: Plant | None = None, fault: tuple[int, int] | None = None,
             strided: bool = False, check: Callable[[int, np.ndarray, np.ndarray], None] | None = None
             ) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Two reset controllers on the same measurements, the plant driven by the first.

    The runner's loop (``scenarios.closed_loop``) closes the loop with the first; the second
    observes the same measurements and windows through the loop's observer, before the plant
    steps, where ``check(k, u_first, u_second)`` is called (the controllers' state is that of
    step k then). Returns ``(k, u_first, u_second)`` of every step. ``fault = (k, drive)``: that
    drive fails then (force zero, a fault of the plant's effects) and both are told.
    ``strided``: the reference positions come as a non-contiguous view (as a user's trajectory
    may give them).
    """
    if fault is not None and plant is not None:
        raise ValueError("lockstep: give the fault in the plant's effects (DriveFault) when passing a plant")
    if plant is None:  # the nominal robot: sensor = own geometry
        faults = () if fault is None else (DriveFault(fault[1], fault[0] * TS, "zero"),)
        plant = Plant.from_mjcf(ts=TS, effects=PlantEffects(faults=faults))
    n = first.horizon
    w, v, a = reference_motion(np.arange(steps + n + 1) * TS)
    if strided:
        w = np.column_stack([w[:, 0], np.zeros(len(w)), w[:, 1]])[:, ::2]
        assert not w.flags.c_contiguous
    plant.reset(w[0])
    seen = []

    class Second:
        """The second controller as the loop's observer (told of faults as the first is)."""

        def __call__(self, k, measurement, window, u_first):
            u_second = second.control(k, measurement, window)
            seen.append((k, np.array(u_first, dtype=float), np.array(u_second, dtype=float)))
            if check is not None:
                check(k, u_first, u_second)

        def notify_fault(self, drive, kind):
            second.notify_fault(drive, kind)

    log = close_loop(plant, first, (w, v, a), steps, LoopOptions(observer=Second(), diagnostics=False))
    assert log.status == "ok", log.status
    return seen


def run_case(label: str, steps: int = STEPS, backend: str = "auto") -> dict[str, np.ndarray]:
    """Close the loop of one case on a backend; the commanded forces and the measurements per step."""
    name, params, pert = CASES[label]
    params = {**params, "backend": backend}
    nominal = RobotModel.from_mjcf()
    plant = Plant.from_mjcf(perturbation=Perturbation(**pert), ts=TS, sensor_geometry=nominal.geometry)
    ctrl = controllers.make(name, **params)
    ctrl.reset(nominal, TS)
    n = ctrl.horizon
    w, v, a = reference_motion(np.arange(steps + n + 1) * TS)
    plant.reset(w[0])
    log = close_loop(plant, ctrl, (w, v, a), steps, LoopOptions(diagnostics=False))
    assert log.status == "ok", log.status
    return {"u": log.command.copy(), "y": log.measured.copy()}


def main(path: Path = REFERENCE) -> None:
    """Write the reference file (run only with the reference implementation)."""
    out = {}
    for label in CASES:
        r = run_case(label, backend="reference")
        out[f"{label}/u"], out[f"{label}/y"] = r["u"], r["y"]
        print(label, float(np.abs(r["u"]).max()))
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **out)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REFERENCE)
