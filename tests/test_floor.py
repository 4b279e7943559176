"""The settled floor (``scenarios.floor``): set by the soft loop closures under gravity.

At rest a MuJoCo soft equality row stretches by r = -R f / k (R its regulariser, f its force,
k = 1 / (d^2 tau^2 zeta^2) the stiffness of its reference acceleration), so the gap between the
drives' forward kinematics and the true platform grows with tau^2 and with the load, and is zero
without gravity; the solver's tolerance and the integration step do not move it. Measured on
``paper_experiment``'s goal: 5.8916 nm; tau 1 ms 1.4729 nm (ratio 0.25 to 1e-8), g / 2 2.9458 nm
(0.5 to 1e-8), no gravity 0.0000 nm, tolerance 1e-8 or dt 0.25 ms 5.8916 nm (ratio 1 to 1e-8).
docs/realism.md, "The settled floor".
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star.scenarios import config, floor, runner
from sliding_star.errors import ParameterError


def _prep(name: str, only: list[str] | None = None, **timing) -> runner.Prepared:
    scn = config.load(name)
    scn.timing.update(timing)
    scn.output["record"] = scn.output["figure"] = False
    return runner.prepare(scn, only=only)


@pytest.fixture(scope="module")
def nominal() -> float:
    return floor.settled_floor(_prep("paper_experiment"))


def test_floor_is_the_stretch_of_the_loops_under_gravity(nominal):
    """The floor follows tau^2 and g (ratios to 1e-6; measured 1e-8) and vanishes without gravity."""
    assert 5e-9 <= nominal <= 7e-9  # measured 5.8916 nm
    prep = _prep("paper_experiment")
    prep.plant_model.eq_solref[:, 0] = 0.001  # tau 2 ms -> 1 ms
    assert floor.settled_floor(prep) / nominal == pytest.approx(0.25, rel=1e-6)
    prep = _prep("paper_experiment")
    prep.plant_model.opt.gravity[2] *= 0.5
    assert floor.settled_floor(prep) / nominal == pytest.approx(0.5, rel=1e-6)
    prep = _prep("paper_experiment")
    prep.plant_model.opt.gravity[:] = 0.0
    assert floor.settled_floor(prep) <= 1e-12


def test_floor_is_not_the_solver_or_the_step(nominal):
    """The Newton tolerance 1e-12 -> 1e-8 and dt 0.5 -> 0.25 ms leave it (to 1e-6; measured 1e-8)."""
    prep = _prep("paper_experiment")
    prep.plant_model.opt.tolerance = 1e-8
    assert floor.settled_floor(prep) / nominal == pytest.approx(1.0, rel=1e-6)
    assert floor.settled_floor(_prep("paper_experiment", dt=0.00025)) / nominal == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("name, rel", [("paper_experiment", 1e-3), ("offset_free", 0.03)])
def test_a_settled_controller_ends_on_the_floor(name, rel):
    """Incremental GPC ends at the floor of its goal: what remains of its error is the loops'
    stretch. Ideal plant (``paper_experiment``): measured 5.892 nm against a floor of 5.892 nm.
    ``offset_free`` (LuGre friction and an unknown payload): 6.666 nm against 6.783 nm, 0.983 of
    it (the guides' friction takes a little of the load the floor's hold puts on the loops)."""
    prep = _prep(name, only=["gpc-incremental"])
    expected = floor.settled_floor(prep)
    run = runner.execute(prep).runs[0]
    final = float(np.linalg.norm(run.reference[-1] - run.position[-1]))
    assert final == pytest.approx(expected, rel=rel)


def test_floor_of_another_robot():
    """Any robot has its floor (the loops' stretch under gravity, over its coordinates in
    metres): star4 4.9 nm at the end of its figure-eight (home), delta4 6.1 nm at the end of its
    helix."""
    assert 3.0 <= floor.settled_floor(_prep("star4")) * 1e9 <= 8.0
    assert 3.0 <= floor.settled_floor(_prep("delta4")) * 1e9 <= 10.0


def test_floor_config_is_checked():
    with pytest.raises(ParameterError, match="hold"):
        floor.FloorConfig(hold=0.0)
    with pytest.raises(ParameterError, match="kp"):
        floor.FloorConfig(kp=float("nan"))
