"""Controller comparisons on the shipped scenarios: the paper's claims as this project measures
them. Each scenario runs as shipped (in full: they are short) through the same runner as the
command line; the margins asserted are stated beside the numbers measured when they were set.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners import bending_corridor
from scenarios import config, runner


def run(name: str, **plant) -> dict:
    scn = config.load(name)
    scn.plant.update(plant)
    prep = runner.prepare(scn)
    result = runner.execute(prep)
    assert not runner.failed(result)
    return {"result": result, "metrics": result.metrics, "prep": prep}


@pytest.fixture(scope="module")
def paper():
    return run("paper_experiment")


def test_paper_experiment_gpc_tracks_better_than_psd(paper):
    """Measured: RMS gpc-full 0.0257 mm, gpc-incremental 0.0116 mm, psd+gravity 0.713 mm
    (PSD 28x and 62x worse). Asserted: both GPC <= 0.03 mm and PSD at least 10x worse."""
    m = paper["metrics"]
    for label in ("gpc-full", "gpc-incremental"):
        assert m[label]["rms_error_mm"] <= 0.03, (label, m[label]["rms_error_mm"])
        assert m["psd+gravity"]["rms_error_mm"] >= 10.0 * m[label]["rms_error_mm"]
    # Same drive effort: the energy figures differ by less than 10 % (GPC 16.3 J, PSD 17.1 J).
    cu = [m[label]["copper_loss_J"] for label in m]
    assert max(cu) <= 1.1 * min(cu)


def test_paper_experiment_only_psd_preloads_the_mechanism(paper):
    """The minimum-norm distribution (6) leaves no internal force; PSD's per-drive errors are not
    consistent with a rigid mechanism and load it (measured 7.1 N RMS, GPC < 1e-3 N)."""
    m = paper["metrics"]
    assert m["gpc-full"]["internal_force_rms_N"] <= 0.05
    assert m["gpc-incremental"]["internal_force_rms_N"] <= 0.05
    assert m["psd+gravity"]["internal_force_rms_N"] >= 1.0


def test_offset_free_incremental_against_full_action():
    """Stiction and an unknown payload: the incremental GPC removes the offset, the full-action
    GPC keeps one that grows with the payload (measured: 0.007 um against 33.1 um at 0.5 kg,
    48.1 um at 1.0 kg; 27.7 um with stiction alone, 21.2 / 42.4 um with the payload alone: the
    carriages stop where the controller's force falls below breakaway, so the shares do not add)."""
    half = run("offset_free")["metrics"]
    one = run("offset_free", payload=1.0)["metrics"]
    assert half["gpc-incremental"]["final_error_um"] <= 2.0
    assert one["gpc-incremental"]["final_error_um"] <= 2.0
    assert half["gpc-full"]["final_error_um"] >= 5.0 * max(half["gpc-incremental"]["final_error_um"], 1.0)
    assert one["gpc-full"]["final_error_um"] >= half["gpc-full"]["final_error_um"] + 5.0


def test_antagonism_under_calibration_error():
    """Arm 1 is 1 mm longer in the plant: PSD's integrators drive the drives against each other
    (measured 219 N RMS internal force, 315 J copper loss in 2 s, drives saturated); GPC shows
    0.031 N and 7 J. Internal force is measured with the plant's true geometry."""
    m = run("antagonism")["metrics"]
    assert m["psd+gravity"]["internal_force_rms_N"] >= 10.0
    for label in ("gpc-full", "gpc-incremental"):
        assert m[label]["internal_force_rms_N"] <= 0.05, (label, m[label]["internal_force_rms_N"])
        assert m[label]["copper_loss_J"] <= 0.1 * m["psd+gravity"]["copper_loss_J"]


def test_gravity_compensation_holds_the_platform():
    """Measured: max error 0.1 um over 2 s at (0.05, 0.05) m."""
    m = run("gravity_hold")["metrics"]["gravity"]
    assert m["max_error_mm"] <= 0.05


def test_curve_based_planning_is_reached_and_tracked():
    r = run("curve_based_planning")
    traj = r["prep"].trajectory
    scn = r["prep"].scenario
    end = np.array(scn.reference["end"])
    assert np.linalg.norm(traj.position[-1] - end) <= 1e-4
    assert traj.duration == pytest.approx(scn.reference["t_final"], abs=scn.timing["ts"])
    assert np.abs(traj.drive_force).max() <= 150.0
    m = r["metrics"]
    assert m["gpc-incremental"]["rms_error_mm"] <= 0.03
    assert m["gpc-incremental"]["final_error_um"] <= 2.0


def test_range_space_design_is_tracked_inside_its_corridor():
    r = run("range_space_planning")
    v = r["prep"].scenario.reference
    corridor = bending_corridor(half_width=v["half_width"], v_max=v["v_max"], a_max=v["a_max"])
    run_ = r["result"].runs[0]
    lower, upper = corridor.at(run_.t)
    inside = np.all((run_.position >= lower) & (run_.position <= upper))
    assert inside
    assert r["metrics"]["gpc-incremental"]["rms_error_mm"] <= 0.03
