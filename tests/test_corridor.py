"""On-line range-space control (``gpc-corridor``) and corridors carried by references.

Stated tolerances:
* ``corridor_control`` shortened to 1.4 s (the 200 N push of 0.25 s from t = 1 s included): the
  corridor controller never leaves the corridor by more than 1 um; the same controller tracking
  the centre (same model, criterion and drive limits) leaves it by more than 5 mm;
* without output bounds and drive limits the corridor controller is the incremental GPC (13)-(16)
  with N_u = N: the same drive forces as ``gpc-incremental`` (reference backend, both designs)
  to 1e-9 N;
* a reference window carries the trajectory's corridor sample by sample; bad input raises one
  clear error.
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.controllers.api import ReferenceWindow
from sliding_star.controllers.corridor import CorridorConfig
from sliding_star.planners import KinematicConfig, Trajectory, plan_kinematic, polyline
from sliding_star.planners.range_space import Corridor, with_corridor
from sliding_star.scenarios import config, runner
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement

TS = 0.002
MODEL = RobotModel.from_mjcf()


def centre_line() -> Trajectory:
    return plan_kinematic(polyline(np.array([(-0.04, 0.0), (0.04, 0.01)])), KinematicConfig(ts=TS, v_max=0.2, a_max=2.0))


def test_corridor_kept_under_a_push_that_throws_centre_tracking_out():
    scn = config.load("corridor_control")
    scn.controllers = [c for c in scn.controllers if c["label"] in ("gpc-corridor", "gpc-centre")]
    result = runner.execute(runner.prepare(scn, duration=1.4))
    m = result.metrics
    print(f"\n[measured] corridor violation: corridor {m['gpc-corridor']['corridor_violation_um']:.3f} um, "
          f"centre {m['gpc-centre']['corridor_violation_um']:.0f} um")
    assert all(r.status == "ok" for r in result.runs)
    assert m["gpc-corridor"]["corridor_violation_um"] <= 1.0
    assert m["gpc-centre"]["corridor_violation_um"] > 5000.0


@pytest.mark.parametrize("design", ["drives", "force"])
def test_without_bounds_it_is_the_incremental_gpc(design):
    traj = centre_line()
    corridor = with_corridor(traj, Corridor.around(traj, 0.01))
    free = controllers.make("gpc-corridor", qu=3e-5, keep_corridor=False, force_limits=False, design=design)
    inc = controllers.make("gpc-incremental", qu=3e-5, backend="reference", design=design, velocity="difference")
    for c in (free, inc):
        c.reset(MODEL, TS)
    rng = np.random.default_rng(3)
    for k in range(30):  # measurements near the reference, as a closed loop would give
        y = traj.position[k] + rng.normal(scale=2e-5, size=2)
        meas = Measurement(t=k * TS, q=MODEL.inverse_kinematics(y), y=y)
        u_free = free.control(k, meas, corridor.window(k, 20))
        u_inc = inc.control(k, meas, traj.window(k, 20))
        np.testing.assert_allclose(u_free, u_inc, rtol=0, atol=1e-9)


def test_window_carries_the_corridor():
    traj = centre_line()
    with_bounds = with_corridor(traj, Corridor.around(traj, (0.01, 0.02), (0.03, 0.04)))
    w = with_bounds.window(len(traj) - 3, 5)  # past the end: the last bounds held
    np.testing.assert_allclose(w.lower, np.tile(traj.position[-1] - (0.01, 0.02), (5, 1)), atol=1e-6)
    np.testing.assert_allclose(w.upper[0], traj.position[-2] + (0.03, 0.04), atol=1e-6)
    assert traj.window(0, 3).lower is None


def test_corridor_trajectory_round_trip(tmp_path):
    traj = centre_line()
    with_bounds = with_corridor(traj, Corridor.around(traj, 0.01))
    again = Trajectory.load(with_bounds.save(tmp_path / "c.csv"))
    np.testing.assert_allclose(again.lower, with_bounds.lower, atol=1e-15)
    np.testing.assert_allclose(again.upper, with_bounds.upper, atol=1e-15)


def test_bad_corridor_input_is_one_clear_error():
    traj = centre_line()
    with pytest.raises(ParameterError, match="lower and upper must be given together"):
        Trajectory(t=traj.t, position=traj.position, velocity=traj.velocity, acceleration=traj.acceleration,
                   lower=traj.position)
    with pytest.raises(ParameterError, match="lower is above upper at sample 0"):
        Trajectory(t=traj.t, position=traj.position, velocity=traj.velocity, acceleration=traj.acceleration,
                   lower=traj.position + 1e-3, upper=traj.position)
    ctrl = controllers.make("gpc-corridor")
    ctrl.reset(MODEL, TS)
    meas = Measurement(t=0.0, q=MODEL.inverse_kinematics(traj.position[0]), y=traj.position[0])
    with pytest.raises(ParameterError, match="needs a reference with a corridor"):
        ctrl.control(0, meas, traj.window(0, 20))
    narrow = controllers.make("gpc-corridor", margin=0.006)
    narrow.reset(MODEL, TS)
    with pytest.raises(ParameterError, match="narrower than 2 margin"):
        narrow.control(0, meas, with_corridor(traj, Corridor.around(traj, 0.005)).window(0, 20))
    for bad in ({"qu": 0.0}, {"qy": -1.0}, {"margin": float("nan")}, {"keep_corridor": 1}, {"n": 0},
                {"design": "torque"}):
        with pytest.raises(ParameterError):
            CorridorConfig(**bad)


def test_scenario_corridor_keys(tmp_path):
    base = {"reference": {"planner": "corridor", "corridor": "polyline", "points": [[-0.04, 0.0], [0.04, 0.0]],
                          "width_lower": [0.01, 0.002], "width_upper": [0.02, 0.03]},
            "controllers": [{"name": "gpc-corridor"}]}
    scn = config.from_raw(base, tmp_path / "s.toml")
    traj = runner.prepare(scn).trajectory
    np.testing.assert_allclose(traj.position - traj.lower, np.tile([0.01, 0.002], (len(traj), 1)), atol=1e-15)
    np.testing.assert_allclose(traj.upper - traj.position, np.tile([0.02, 0.03], (len(traj), 1)), atol=1e-15)
    (tmp_path / "c.csv").write_text("t,x_lower,z_lower,x_upper,z_upper\n0,-0.01,-0.01,0.01,0.01\n1,0,-0.01,0.02,0.01\n")
    scn = config.from_raw({"reference": {"planner": "corridor", "corridor": "file", "corridor_file": "c.csv"},
                           "controllers": [{"name": "gpc-corridor"}]}, tmp_path / "s.toml")
    traj = runner.prepare(scn).trajectory
    np.testing.assert_allclose(traj.position[-1], [0.01, 0.0], atol=1e-15)  # the middle of the last box
    scn = config.from_raw({"reference": {"planner": "corridor", "corridor": "file"},
                           "controllers": [{"name": "gpc-corridor"}]}, tmp_path / "s.toml")
    with pytest.raises(config.ScenarioError, match="corridor_file: corridor = \"file\" needs a CSV"):
        runner.prepare(scn)
    scn = config.from_raw({"reference": {"planner": "corridor", "corridor": "polyline"},
                           "controllers": [{"name": "gpc-corridor"}]}, tmp_path / "s.toml")
    with pytest.raises(config.ScenarioError, match="points: a polyline corridor needs"):
        runner.prepare(scn)


def test_range_space_error_names_the_qy_that_works(tmp_path):
    scn = config.from_raw({"reference": {"planner": "range_space", "half_width": 0.001, "v_max": 0.5,
                                         "auto_qy": False}, "controllers": [{"name": "gpc-incremental"}]},
                          tmp_path / "s.toml")
    with pytest.raises(config.ScenarioError, match=r"\[reference\] \(planner 'range_space'\).*qy = 2000 keeps it inside"):
        runner.prepare(scn)


def test_range_space_error_when_no_qy_keeps_the_corridor(tmp_path):
    # An L of half width 2 mm at 0.8 m/s: the design leaves by 12 mm, and the qy that would follow
    # the corner more tightly needs more than the drives' 150 N.
    scn = config.from_raw({"reference": {"planner": "range_space", "corridor": "l_shaped", "half_width": 0.002,
                                         "v_max": 0.8, "a_max": 10.0}, "controllers": [{"name": "gpc-incremental"}]},
                          tmp_path / "s.toml")
    with pytest.raises(config.ScenarioError, match=r"by 12\.\d\d mm with qy = 1000 1/m, and qy = 32000 already needs "
                                                   r"more than the drive limits: widen the corridor or slow it down"):
        runner.prepare(scn)
