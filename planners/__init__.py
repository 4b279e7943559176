"""Trajectory planning (the paper's section 4): kinematic, curve-based and range-space design.

* ``Trajectory`` — the sampled desired motion shared with the controllers (``window(k, N,
  outputs)``; ``platform(outputs)``: the (n, k) arrays in a robot's platform coordinates).
* ``planners.paths`` — lines, arcs, circles, blended polylines, lemniscates, helices, tables.
* ``plan_kinematic`` — kinematically optimal time parameterisation, eqs. (20)-(24).
* ``plan_curve_based`` — dynamic design between two points in time T, eqs. (25)-(26), on any
  nominal model (a ``sliding_star.model.protocol.Model``: Sliding Star's closed form or a
  robot's generic model).
* ``plan_range_space`` — dynamic design through a corridor r_a <= y <= r_b, eqs. (27)-(28).
* ``planners.design_criterion`` — their GPC criterion built and solved on its penalised rows only.
* ``test_trajectory`` — the default figure-eight reference for experiments.
"""

from __future__ import annotations

from dataclasses import dataclass

from sliding_star.planners.curve_based import CurveBasedConfig, plan_curve_based
from sliding_star.planners.dynamic import inverse_dynamics
from sliding_star.planners.kinematic import KinematicConfig, TimeLaw, final_time, plan_kinematic
from sliding_star.planners.paths import (
    Arc,
    Circle,
    CompositePath,
    Helix,
    Lemniscate,
    Line,
    ParametricCurve,
    Path,
    TablePath,
    polyline,
)
from sliding_star.planners.range_space import (
    Corridor,
    RangeSpaceConfig,
    bending_corridor,
    l_shaped_corridor,
    plan_range_space,
)
from sliding_star.planners.trajectory import Trajectory, effort


@dataclass(frozen=True)
class TestTrajectoryConfig:
    """The default experiment trajectory (``test_trajectory``).

    Attributes
    ----------
    ts : float
        Sampling period [s].
    a : float
        Half-width of the figure-eight in x [m]; every point is within ``a`` of home.
    b : float
        Height of each loop in z [m] (z in [-b/2, b/2]), b <= a.
    laps : int
        Number of times the figure-eight is run.
    v_max : float
        Speed limit [m/s] (reached: the final time is time-optimal).
    a_max : float
        Acceleration limit [m/s^2] (normal part included).
    order : int
        Order of the acceleration polynomial (22).
    """

    __test__ = False  # not a pytest class

    ts: float = 0.002
    a: float = 0.095
    b: float = 0.06
    laps: int = 2
    v_max: float = 0.6
    a_max: float = 15.0
    order: int = 5


def test_trajectory(ts: float = 0.002, config: TestTrajectoryConfig | None = None) -> Trajectory:
    """The default reference for experiments: a figure-eight through home and back to rest.

    From rest at home (0, 0) along a lemniscate of Gerono ``x = a sin(theta)``,
    ``z = (b/2) sin(2 theta)`` centred at home (a = 0.095 m, b = 0.06 m: within 0.095 m of home),
    two laps (1.08 m), back to rest at home; kinematically planned (5th-order acceleration
    polynomial, one rest-to-rest time law over the whole path) with v_max = 0.6 m/s and
    a_max = 15 m/s^2 (normal part included; the loops' curvature reaches ~40 1/m): the speed limit
    binds, peak speed 0.6 m/s, final time about 3.5 s, drive forces below ~70 N.

    Parameters
    ----------
    ts : float
        Sampling period [s] (overrides ``config.ts``).
    config : TestTrajectoryConfig, optional
    """
    c = config if config is not None else TestTrajectoryConfig()
    path = Lemniscate((0.0, 0.0), c.a, c.b, laps=c.laps)
    traj = plan_kinematic(path, KinematicConfig(ts=ts, order=c.order, v_max=c.v_max, a_max=c.a_max))
    return traj.with_meta(name="test-trajectory", a=c.a, b=c.b, laps=c.laps)


test_trajectory.__test__ = False  # type: ignore[attr-defined]

__all__ = [
    "Arc",
    "Circle",
    "CompositePath",
    "Corridor",
    "CurveBasedConfig",
    "Helix",
    "KinematicConfig",
    "Lemniscate",
    "Line",
    "ParametricCurve",
    "Path",
    "RangeSpaceConfig",
    "TablePath",
    "TestTrajectoryConfig",
    "TimeLaw",
    "Trajectory",
    "bending_corridor",
    "effort",
    "final_time",
    "inverse_dynamics",
    "l_shaped_corridor",
    "plan_curve_based",
    "plan_kinematic",
    "plan_range_space",
    "polyline",
    "test_trajectory",
]
