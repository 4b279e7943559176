"""Every robot of the family in closed loop on its real MuJoCo plant: the claims of the README's
"Other robots" section, measured through the scenario API (plant, sensors, runner, metrics).

- incremental GPC at N = 20 tracks each robot's default scenario with RMS <= 0.05 mm and an
  internal force (true geometry) <= 0.05 N (N m on rotary drives);
- the 3-DOF platform's reference turns it by at least 0.3 rad, tracked with the orientation
  error in mrad;
- antagonism: with one arm (link) 1 mm longer than the controllers' model, PSD with gravity
  compensation builds >= 10 N (N m) of internal force, incremental GPC next to none.
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star.scenarios import api

#: Each robot's default scenario and its internal-force metric (N, or N m for rotary drives).
ROBOTS = {"star4": "internal_force_rms_N", "rotary_platform": "internal_torque_rms_Nm"}


@pytest.fixture(scope="module")
def runs():
    """Each robot's default scenario with gpc-incremental and psd+gravity, ideal plant (run once)."""
    return {name: api.run(name, controllers=["gpc-incremental", "psd+gravity"]) for name in ROBOTS}


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_incremental_gpc_tracks_every_robot(runs, name):
    result = runs[name]
    m = result.metrics["gpc-incremental"]
    assert result["gpc-incremental"].status == "ok"
    assert m["rms_error_mm"] <= 0.05, m["rms_error_mm"]
    assert m[ROBOTS[name]] <= 0.05, m[ROBOTS[name]]
    # PSD on the same plant tracks an order of magnitude worse (the baseline of the comparison).
    assert result.metrics["psd+gravity"]["rms_error_mm"] > 10 * m["rms_error_mm"]


def test_the_3dof_platform_turns_at_least_0_3_rad_with_the_orientation_error_in_mrad(runs):
    assert runs["star4"]["gpc-incremental"].reference.shape[1] == 2  # a 2-DOF robot has no orientation
    result = runs["rotary_platform"]
    series = result["gpc-incremental"]
    assert series.reference.shape[1] == 3
    turn = float(np.ptp(series.reference[:, 2]))
    assert turn >= 0.3, turn
    m = result.metrics["gpc-incremental"]
    # The metric in mrad is the series' RMS (rad) times 1000, within rounding.
    rms_mrad = 1e3 * float(np.sqrt(np.mean(series.error[:, 2] ** 2)))
    assert m["rms_error_phi_mrad"] == pytest.approx(rms_mrad, rel=1e-9)
    assert m["rms_error_phi_mrad"] <= 0.05


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_psd_is_antagonistic_with_a_1_mm_geometry_error(name):
    drives = 4
    delta = [0.001] + [0.0] * (drives - 1)  # leg 1's arm (link) 1 mm longer than the model's
    result = api.run(name, {"plant.arm_length_delta": delta}, controllers=["gpc-incremental", "psd+gravity"],
                     duration=1.0)
    key = ROBOTS[name]
    psd, gpc = result.metrics["psd+gravity"][key], result.metrics["gpc-incremental"][key]
    assert psd >= 10.0, psd
    # The miscalibrated encoders show a step at t = 0 that saturates the drives for the first
    # steps (clipped forces leave the range of (6): rotary platform 2.05 N m over the run);
    # after the first 50 ms GPC's drives do not fight.
    after = result["gpc-incremental"].internal_force[25:]
    assert float(np.sqrt(np.mean(after**2))) <= 0.05, after
    assert gpc <= 0.05 * psd, (gpc, psd)
