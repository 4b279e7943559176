"""The compiled controllers against the reference implementations, in closed loops.

Every built-in controller runs on two backends (``backend="reference"``: the equations in
numpy/SciPy as the paper states them; ``"compiled"``: ``sliding_star.controllers._kernels``). Here the
compiled controllers run in lockstep with their reference on the same measurements (also with
a sensor delay and after a drive fault), and both backends are held to the stored closed-loop
logs of the reference implementation (``tests/data/fast_path_reference.npz``, see
``fast_path_cases.py``) within the tolerance set from the spread measured across BLAS kernels
(``golden.py``, tests/data/README.md); in lockstep to 1e-9 relative. Also the plant's
loop-violation measurement against numpy, and the bounded solver core against
``scipy.optimize.lsq_linear``. The kernels one by one:
``tests/test_kernels.py``. No timing here: speed is measured by ``python -m benchmarks``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from sliding_star import controllers
from sliding_star.controllers import gpc
import golden
from fast_path_cases import CASES, REFERENCE, TS, lockstep, random_positions, run_case
from sliding_star.controllers import compiled
from sliding_star.plant.effects import PlantEffects, SensorConfig
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Plant
from sliding_star.builders.sliding_star_mjcf import TIP_SITES

MODEL = RobotModel.from_mjcf()
RTOL = 1e-9


def close(a, b, rtol: float = RTOL) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= rtol * max(float(np.abs(b).max(initial=0.0)), 1e-300)


# ----------------------------------------------------------------------------- plant side
def test_loop_violation_measurement_equals_reference():
    plant = Plant.from_mjcf(ts=TS)
    plant.reset((0.03, -0.02))
    rng = np.random.default_rng(7)
    for _ in range(30):
        plant.step(MODEL.distribute(plant.platform_position(), np.zeros(2)) + rng.normal(0.0, 20.0, 3))
        xpos, site = plant.data.site_xpos, plant.model.site
        ref = max(np.linalg.norm(xpos[site(tip).id] - xpos[site("platform").id]) for tip in TIP_SITES)
        v = plant.loop_violation()
        assert abs(v - ref) <= 1e-15 + 1e-12 * ref


# ------------------------------------------------------------------------------ closed loops
LOCKSTEP = [
    ("gpc", {}), ("gpc", {"design": "drives"}), ("gpc", {"n": 10, "n_u": 4, "n_o": 1}),
    ("gpc", {"design": "drives", "qu": 0.0}), ("gpc-incremental", {}), ("gpc-incremental", {"design": "drives"}),
    ("gpc-incremental", {"n": 40, "n_u": 10}), ("psd", {}), ("psd", {"anti_windup": False, "omega": 300.0}),
    ("psd+gravity", {}), ("gpc+gravity", {"n": 5}), ("psd-ff", {}), ("psd-ff", {"omega": 300.0, "anti_windup": False}),
    # A fixed delay d: the present state predicted from the designed inputs, (A, B) in closed form.
    ("gpc", {"delay": 1}), ("gpc", {"delay": 3, "design": "drives"}), ("gpc-incremental", {"delay": 2}),
    ("gpc-incremental", {"delay": 4, "design": "drives", "n_u": 5}),
]


def _inner(ctrl):
    return getattr(ctrl, "inner", ctrl)


def _lockstep(name: str, params: dict, steps: int, plant: Plant | None = None, fault_at: int | None = None,
              each=None):
    """The default backend ("auto": compiled) and the reference of one controller in lockstep
    (``lockstep``), compared at every step; with ``fault_at`` drive 2 fails then;
    ``each(k, fast, ref, u_fast)`` at every step too. Returns the fast controller."""
    fast, ref = controllers.make(name, **params), controllers.make(name, **params, backend="reference")
    fast.reset(MODEL, TS)
    ref.reset(MODEL, TS)
    assert _inner(ref).backend == "reference"
    fault = (fault_at, 2) if fault_at is not None else None
    worst = [0.0]

    def check(k, u_fast, u_ref):
        worst[0] = max(worst[0], golden.relative_deviation(u_fast, u_ref))
        assert close(u_fast, u_ref), (k, u_fast, u_ref)
        if each is not None:
            each(k, fast, ref, u_fast)

    lockstep(fast, ref, steps, plant, fault, check=check)
    delayed = "" if plant is None else f" delay {plant.effects.sensors.delay}"
    golden.record(f"lockstep/{name} {params}{delayed}" + ("" if fault_at is None else f" fault at {fault_at}"), worst[0])
    return fast


@pytest.mark.parametrize("name, params", LOCKSTEP)
def test_fast_controller_in_lockstep_with_its_reference(name, params):
    """Both routes see the same measurements (the plant driven by the fast one), per step."""
    _lockstep(name, params, 300)


@pytest.mark.parametrize("name, params", [("gpc", {}), ("gpc-incremental", {}), ("gpc", {"design": "drives"}),
                                          ("gpc-incremental", {"design": "drives"})])
def test_fast_controller_in_lockstep_with_its_reference_under_a_sensor_delay(name, params):
    """A plant whose encoders lag 2 samples; the age of each reading from its time stamp.

    At qu = 3e-5: the reference's forces never reach the plant, so its own loop (the present
    state predicted from the inputs it designed, then the next input from it) runs open; at the
    default qu (3e-7, 7e-7) that loop amplifies its rounding by about 1.4 per step, the
    incremental one still at 3e-6 (measured), while the closed loop through the plant is stable
    (both track the test trajectory under a 2-sample delay to 0.3 and 0.9 µm RMS)."""
    plant = Plant.from_mjcf(ts=TS, sensor_geometry=MODEL.geometry, effects=PlantEffects(sensors=SensorConfig(delay=2)))
    def same_age(k, fast, ref, _):
        assert fast.delay.age == ref.delay.age == min(k, 2)

    _lockstep(name, {"qu": 3e-5, **params}, 200, plant, each=same_age)


@pytest.mark.parametrize("name, params", [("gpc", {}), ("gpc", {"design": "drives"}), ("gpc-incremental", {}),
                                          ("gpc-incremental", {"design": "drives", "delay": 1})])
def test_fault_aware_controller_in_lockstep_with_its_reference(name, params):
    """Drive 2 fails (force zero) at step 80 and both are told: the rows of J of the lost drive
    zeroed in the kernel and on the reference (``ActiveDrives.restrict``)."""
    def lost_drive_idle(k, fast, ref, u_fast):
        if k >= 80:
            assert abs(u_fast[1]) < 1e-9  # nothing asked of the lost drive

    fast = _lockstep(name, {"fault_aware": True, **params}, 200, fault_at=80, each=lost_drive_idle)
    assert not fast.drives.all_active


@pytest.mark.parametrize("backend", [pytest.param("compiled", marks=pytest.mark.skipif(
    compiled.kernels is None, reason="compiled kernels not built")), "reference"])
@pytest.mark.parametrize("label", list(CASES))
def test_closed_loop_equals_stored_reference(label, backend):
    """The closed loop on each backend against the stored logs of the reference."""
    with np.load(REFERENCE) as stored:
        want = {field: stored[f"{label}/{field}"] for field in ("u", "y")}
    golden.check(REFERENCE.name, f"{label}/{backend}", run_case(label, backend=backend), want)


# ---------------------------------------------------------------------- bounded criterion
def _bounded_problem(seed: int, n: int = 20, n_u: int = 20, nu: int = 2, n_o: int = 0):
    rng = np.random.default_rng(seed)
    nominal = controllers.make("gpc", n=n, n_u=n_u, backend="reference")
    nominal.reset(MODEL, TS)
    y, yd = random_positions(seed + 50, 1)[0], rng.uniform(-0.8, 0.8, 2)
    a, b, _ = nominal._discrete_model(y, yd)
    if nu == 3:
        b = b @ MODEL.drive_jacobian(y).T
    f, g = gpc.prediction_matrices(a, b, np.hstack([np.eye(2), np.zeros((2, 2))]), n)
    x = np.concatenate([y, yd])
    w = y + rng.normal(0.0, 0.004, (n, 2)) + 0.01 * rng.normal(size=2)
    return f, g, x, w


@pytest.mark.parametrize("seed, n, n_u, nu, n_o, qu, bound", [
    (0, 20, 20, 2, 0, 3e-6, 150.0), (1, 20, 5, 2, 0, 3e-6, 150.0), (2, 10, 10, 3, 0, 1e-5, 150.0),
    (3, 20, 20, 2, 2, 1e-6, 40.0), (4, 40, 10, 3, 0, 3e-6, 20.0), (5, 20, 20, 2, 0, 3e-6, 1e6),
])
def test_bounded_criterion_equals_lsq_linear(seed, n, n_u, nu, n_o, qu, bound):
    f, g, x, w = _bounded_problem(seed, n, n_u, nu, n_o)
    u = gpc.solve_criterion_bounded(f, g, x, w, 1.0, qu, n_o, n_u, -bound, bound)
    stacked, rhs = gpc._stacked_system(f, g, x, w.reshape(-1), np.ones(2 * n), np.full(n_u * nu, qu),
                                       n, 2, nu, n_o, n_u)
    ref = lsq_linear(stacked, rhs, bounds=(-bound, bound), method="bvls", tol=1e-14, lsmr_tol=None)
    v = u.reshape(n, nu)[:n_u].reshape(-1)
    slack = 1e-10 * (1.0 + bound)  # the QP's feasibility tolerance (qp.FEASIBILITY_TOL)
    assert np.all(v >= -bound - slack) and np.all(v <= bound + slack)
    scale = max(1.0, float(np.abs(ref.x).max()))
    assert float(np.abs(v - ref.x).max()) <= 1e-6 * scale, (np.abs(v - ref.x).max(), scale)
    if bound > 1e5:  # bounds inactive: the unbounded solution
        free = gpc.solve_criterion(f, g, x, w, 1.0, qu, n_o, n_u)
        assert float(np.abs(u - free).max()) <= 1e-6 * scale
    else:
        assert np.any(np.abs(np.abs(v) - bound) < 1e-9 * bound), "the test should have active bounds"


def test_bounded_criterion_parameters():
    f, g, x, w = _bounded_problem(0)
    with pytest.raises(gpc.ParameterError):
        gpc.solve_criterion_bounded(f, g, x, w, 1.0, 3e-6, 0, 20, 1.0, -1.0)
    with pytest.raises(gpc.ParameterError):
        gpc.solve_criterion_bounded(f, g, x, w, 1.0, 3e-6, 0, 20, [-1.0, -1.0, -1.0], 1.0)
    u = gpc.solve_criterion_bounded(f, g, x, w, 1.0, 3e-6, 0, 5, np.array([-10.0, -np.inf]), np.array([10.0, np.inf]))
    assert u.shape == (40,) and np.all(np.abs(u.reshape(20, 2)[:, 0]) <= 10.0 + 11e-10)
