"""The plant's control period in C (``sliding_star.plant.compiled``) against the Python loop of
``Plant.step``: the same states, inputs applied and loop closure to the bit, on every robot of
the family, on a user's file whose output is a site (an output body) and on ones with a loop
closed by a weld or a joint equality, with saturated inputs and drive faults; the same one-line
errors for bad inputs; friction keeps the Python loop."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from sliding_star.errors import NumericalError
from sliding_star.plant import compiled
from sliding_star.plant.effects import HysteresisConfig, PlantEffects
from sliding_star.robots import registry as family
from sliding_star.scenarios import config, runner

sys.path.insert(0, str(Path(__file__).resolve().parent))
import own_robot  # noqa: E402  (the test robot, beside this file)

pytestmark = pytest.mark.skipif(compiled.kernels is None, reason=f"plant kernel not available: {compiled.missing}")

#: Periods stepped per comparison (0.2 s at Ts = 2 ms).
PERIODS = 100


def _prepared(scenario) -> runner.Prepared:
    scn = config.load(scenario)
    scn.output["record"] = scn.output["figure"] = False
    return runner.prepare(scn, only=[scn.controllers[0]["label"]])


def _twins(prep: runner.Prepared):
    """Two plants of one scenario, reset at its start: the compiled period and the Python loop."""
    fast, slow = runner.new_plant(prep), runner.new_plant(prep)
    slow.compiled = None  # reset then keeps the Python loop
    y0 = prep.reference[0][0]
    fast.reset(y0)
    slow.reset(y0)
    assert fast._period is not None and slow._period is None
    return fast, slow


def _inputs(prep: runner.Prepared) -> np.ndarray:
    """Drive inputs (PERIODS, nu) around the limits: a sine of 1.3 x the limit on each drive (so
    saturated half the time), phases apart."""
    limit = np.asarray(prep.nominal.force_limit, dtype=float)
    t = np.arange(PERIODS)[:, None] * 0.002
    phase = np.arange(limit.size)[None, :]
    return 1.3 * limit * np.sin(2 * np.pi * 3.0 * t + phase)


def _lockstep(fast, slow, inputs: np.ndarray, fault_at: int | None = None) -> None:
    for i, u in enumerate(inputs):
        if i == fault_at:
            fast.fail_drive(1, "stuck")
            slow.fail_drive(1, "stuck")
        np.testing.assert_array_equal(fast.step(u), slow.step(u))
        assert fast.step_loop_violation == slow.step_loop_violation
        np.testing.assert_array_equal(fast.data.qpos, slow.data.qpos)
        np.testing.assert_array_equal(fast.data.qvel, slow.data.qvel)
    assert fast.max_loop_violation == slow.max_loop_violation > 0.0
    assert fast.time == slow.time == pytest.approx(inputs.shape[0] * fast.ts)


@pytest.mark.parametrize("name", family.names())
def test_compiled_period_is_the_python_loop_on_every_robot(name):
    prep = _prepared(family.info(name).default_scenario)
    fast, slow = _twins(prep)
    _lockstep(fast, slow, _inputs(prep), fault_at=PERIODS // 2)


def test_compiled_period_with_an_output_body(tmp_path):
    """A user's 3-RR whose output is a site: the output body is synced after each period."""
    path = own_robot.write(tmp_path, site=True)
    prep = _prepared(own_robot.scenario(tmp_path, path, site=True))
    fast, slow = _twins(prep)
    assert fast._output.active
    _lockstep(fast, slow, 0.2 * _inputs(prep))


@pytest.mark.parametrize("variant", ["weld_loop_xml", "joint_coupled_xml"])
def test_compiled_period_with_a_weld_or_a_joint_equality(tmp_path, variant):
    """A user's 3-RR with a loop closed by a weld, or a joint equality: the loop closure from
    MuJoCo's equality rows, in C as in Python."""
    path = own_robot.write(tmp_path, name=f"{variant}.xml", text=getattr(own_robot, variant)())
    prep = _prepared(own_robot.scenario(tmp_path, path, site=True))
    fast, slow = _twins(prep)
    assert fast.loop_violation.pairs is None
    _lockstep(fast, slow, 0.2 * _inputs(prep))


def test_bad_inputs_raise_the_same_error_on_both_paths():
    prep = _prepared(family.info("star4").default_scenario)
    for plant in _twins(prep):
        for bad in ([1.0, 2.0], [np.nan, 0.0, 0.0, 0.0], np.zeros((1, 4)), [[0.0] * 4]):
            with pytest.raises(NumericalError, match="drive inputs must be 4 finite numbers"):
                plant.step(bad)
        assert plant.time == 0.0  # nothing stepped


def test_friction_keeps_the_python_loop():
    loaded = family.load("star4")
    plant = family.make_plant(loaded, effects=PlantEffects(hysteresis=HysteresisConfig(level=(1.0,) * 4)))
    assert plant.compiled is not None and plant._period is None


def test_a_fatal_error_of_mujoco_stops_the_run_with_its_message_on_both_paths():
    """A fatal error of MuJoCo inside the physics (``mju_error``; here an integrator it does not
    know, as an arena too small would be) is MuJoCo's message as a one-line NumericalError on
    both paths: the C period does not leave it to MuJoCo's default handler (print, log file and
    exit of the process)."""
    prep = _prepared(family.info("star4").default_scenario)
    for plant in _twins(prep):
        plant.model.opt.integrator = 99
        with pytest.raises(NumericalError, match=r"^MuJoCo stopped the physics at t = 0\.0000 s: .*integrator"):
            plant.step(np.zeros(4))
