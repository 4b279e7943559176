"""The dynamic-design cases of the planner tests, and the script that stored their reference.

The reference file ``tests/data/planners_reference.npz`` was written by
``python tests/planner_cases.py`` with the first implementation of the dynamic designs (every
design step built the full prediction matrices (11)-(12) and solved the whole stacked system
(19) by QR; the nominal model was simulated with ``RobotModel.dynamics``), before the designs
were restructured to solve only the penalised rows and to simulate on the compiled model. For
every case it holds the designed forces F at the design period and the positions, velocities
and accelerations at the output period. ``tests/test_planners.py`` reruns the cases and compares
within each field's tolerance, measured across BLAS kernels (``golden.py``,
tests/data/README.md). (Rerunning the script now would rewrite the file with the current
implementation: do that only on purpose.)

The cases are the shipped planning scenarios (``scenarios/curve_based_planning.toml``,
``scenarios/range_space_planning.toml``, with their defaults written out), the L-shaped corridor,
and curve-based designs of T = 1.2 s and T = 2.4 s (the latter at the output period 10 ms).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

import numpy as np

from sliding_star.planners import (
    CurveBasedConfig,
    RangeSpaceConfig,
    Trajectory,
    bending_corridor,
    l_shaped_corridor,
    plan_curve_based,
    plan_range_space,
)
from sliding_star.model.closed_form import RobotModel

REFERENCE = Path(__file__).with_name("data") / "planners_reference.npz"

#: label -> function of the nominal model giving the designed trajectory
CASES: dict[str, Callable[[RobotModel], Trajectory]] = {
    "curve-based-scenario": lambda m: plan_curve_based(
        m, (-0.06, -0.04), (0.06, 0.05), CurveBasedConfig(t_final=0.6, ts=0.002, ts_design=0.01, qy=1e6, qu=1.0, k=2)
    ),
    "curve-based-1.2s": lambda m: plan_curve_based(
        m, (-0.06, -0.05), (0.07, 0.06), CurveBasedConfig(t_final=1.2, ts=0.002, ts_design=0.01)
    ),
    "curve-based-2.4s": lambda m: plan_curve_based(
        m, (-0.06, -0.05), (0.07, 0.06), CurveBasedConfig(t_final=2.4, ts=0.01, ts_design=0.01)
    ),
    "range-space-scenario": lambda m: plan_range_space(
        m, (-0.08, -0.08), bending_corridor(half_width=0.015, v_max=0.25, a_max=1.5),
        RangeSpaceConfig(ts=0.002, ts_design=0.01, n=25, qy=1e3, qu=1.0, gain=1.0),
    ),
    "range-space-l-shaped": lambda m: plan_range_space(m, (-0.07, -0.06), l_shaped_corridor(), RangeSpaceConfig()),
}

#: The arrays stored per case (``<label>/<field>``).
FIELDS = ("design_force", "position", "velocity", "acceleration")


def record(traj: Trajectory) -> dict[str, np.ndarray]:
    """The stored fields of one designed trajectory (design forces at the design period)."""
    step = int(round(traj.meta["config"]["ts_design"] / traj.ts))
    return {
        "design_force": traj.force[:-1:step],
        "position": traj.position,
        "velocity": traj.velocity,
        "acceleration": traj.acceleration,
    }


def main() -> None:
    """Run every case and write the reference file."""
    model = RobotModel.from_mjcf()
    arrays = {}
    for label, make in CASES.items():
        for field, value in record(make(model)).items():
            arrays[f"{label}/{field}"] = value
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes, {len(CASES)} cases)", file=sys.stderr)


if __name__ == "__main__":
    main()
