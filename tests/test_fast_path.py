"""The fast paths of issue 7 against the straightforward implementations kept as references.

Each fast path (one-pass model ``RobotModel.evaluate``, ``velocity_matrix_2``, closed-form
prediction ``SecondOrderPredictor``, fixed-structure criterion ``StackedCriterion``, scalar
forward kinematics, the plant's loop-violation measurement, the PSD on floats) is compared with
its reference on random states, then whole closed loops: the controllers in lockstep with their
reference route on the same measurements, and the stored closed-loop logs of the implementation
before the fast paths (``tests/data/fast_path_reference.npz``, see ``fast_path_cases.py``).
Tolerance 1e-9 relative everywhere (measured: about 1e-15 per evaluation, 5e-12 on the closed
loops). Also the bounded solver core of issue 6 against ``scipy.optimize.lsq_linear``.
No timing here: speed is measured by ``python -m benchmarks``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import controllers
from controllers import gpc
from controllers.linearization import difference_linearization, velocity_matrix_2
import fast_path_cases
from fast_path_cases import CASES, REFERENCE, TS, lockstep, run_case
from sliding_star import kinematics as kin
from sliding_star.effects import PlantEffects, SensorConfig
from sliding_star.errors import NumericalError, WorkspaceError
from sliding_star.mjcf import Perturbation
from sliding_star.model import RobotModel
from sliding_star.plant import Plant

MODEL = RobotModel.from_mjcf()
RTOL = 1e-9


def close(a, b, rtol: float = RTOL) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= rtol * max(float(np.abs(b).max(initial=0.0)), 1e-300)


def random_positions(seed: int, count: int) -> np.ndarray:
    return fast_path_cases.random_positions(seed, count, MODEL)


# ------------------------------------------------------------------------------------ model
@pytest.mark.parametrize("seed", range(4))
def test_one_pass_model_equals_public_methods(seed):
    rng = np.random.default_rng(seed)
    for y in random_positions(seed, 25):
        yd = rng.uniform(-1.5, 1.5, 2) * rng.choice([0.0, 1.0], 2)
        force = rng.normal(0.0, 60.0, 2)
        t = MODEL.evaluate(y)
        f, g = MODEL.dynamics(y, yd)
        assert close(t.f(*yd), f) if np.any(yd) else np.all(np.array(t.f(*yd)) == 0.0)
        assert close([[t.g[0], t.g[1]], [t.g[1], t.g[2]]], g)
        assert close([[t.mass[0], t.mass[1]], [t.mass[1], t.mass[2]]], MODEL.reduced_mass(y))
        assert close(t.fg, MODEL.gravity_force(y))
        assert close(t.jq, MODEL.drive_jacobian(y))
        assert close(t.jphi, MODEL.leg_terms(y).jphi)
        assert close(t.q, MODEL.inverse_kinematics(y))
        assert close(MODEL.inverse_kinematics_fast(y), MODEL.inverse_kinematics(y))
        assert close(t.distribute(*force), MODEL.distribute(y, force))
        u = rng.normal(0.0, 50.0, 3)
        assert close(t.project_range(*u), u - MODEL.internal_force(y, u))


def test_one_pass_model_raises_out_of_reach():
    with pytest.raises(WorkspaceError, match="out of reach"):
        MODEL.evaluate(np.array([2.0, 0.0]))
    with pytest.raises(WorkspaceError, match="out of reach"):
        MODEL.inverse_kinematics_fast(np.array([2.0, 0.0]))


@pytest.mark.parametrize("seed", range(3))
def test_velocity_matrix_equals_difference_linearization(seed):
    """Same differences on the same f: equal to rounding. (With the reference f instead, a
    column taken over [0, eps] amplifies the 1e-16 differences of f by |f| / (eps |a2|), up to
    1e-8 relative, which is why the model's f is compared on its own above.)"""
    rng = np.random.default_rng(seed)
    eps = 1e-8
    for y in random_positions(seed + 10, 20):
        t = MODEL.evaluate(y)
        for yd in (rng.uniform(-1, 1, 2), np.zeros(2), np.array([0.0, 0.7]), np.array([-0.4, 0.0]),
                   np.array([3e-9, 0.5]), np.array([0.2, -4e-9]), np.array([5e-9, 0.0])):
            ref = difference_linearization(lambda a, b: np.array(t.f(*b)), y, yd, eps=eps)
            a2 = velocity_matrix_2(t.f, float(yd[0]), float(yd[1]), t.f(*yd), eps)
            assert close(np.array(a2).reshape(2, 2), ref.a2, 1e-14), (y, yd)
            if np.all(np.abs(yd) >= eps):  # no eps column: also against the reference model
                ref = difference_linearization(lambda a, b: MODEL.dynamics(a, b)[0], y, yd, eps=eps)
                assert close(np.array(a2).reshape(2, 2), ref.a2), (y, yd)


# ------------------------------------------------------------------------------- GPC core
@pytest.mark.parametrize("incremental", [False, True])
@pytest.mark.parametrize("n", [1, 7, 20, 40])
def test_closed_form_prediction_equals_general_route(n, incremental):
    rng = np.random.default_rng(n + 100 * incremental)
    pred = gpc.SecondOrderPredictor(n, incremental)
    ts = 0.002
    for _ in range(20):
        a2 = rng.normal(0.0, 20.0 / n, 4)
        nu = int(rng.choice([2, 3]))
        bg = rng.normal(0.0, 0.5, (2, nu))
        d, y, d1 = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        out = pred.markov(tuple(a2), bg, ts, tuple(d), tuple(y), tuple(d1))
        assert out is not None
        free, h, h_sum = out
        h, h_sum = h.reshape(2 * n, nu), h_sum.reshape(2 * n, nu)
        a_c = np.zeros((4, 4))
        a_c[:2, 2:] = np.eye(2)
        a_c[2:, 2:] = a2.reshape(2, 2)
        b_c = np.vstack([np.zeros((2, nu)), bg])
        a, b = gpc.zoh_discretize(a_c, b_c, ts)
        if incremental:  # eq. (14), as gpc_incremental builds it
            a_t = np.zeros((6, 6))
            a_t[:2, :2] = np.eye(2)
            a_t[:2, 2:] = a[:2] * ts
            a_t[2:, 2:] = a
            f, g = gpc.prediction_matrices(a_t, np.vstack([b[:2], b / ts]), np.hstack([np.eye(2), np.zeros((2, 4))]), n)
            x = np.concatenate([y, d1, d])
        else:
            f, g = gpc.prediction_matrices(a, b, np.hstack([np.eye(2), np.zeros((2, 2))]), n)
            x = np.concatenate([y, d])
        assert close(free.reshape(-1), f @ x, 1e-12)
        assert close(h, g[:, :nu], 1e-12)
        assert close(h_sum, np.cumsum(g[:, :nu].reshape(n, 2, nu), axis=0).reshape(-1, nu), 1e-12)


@pytest.mark.parametrize("n, ts", [(1, 0.002), (20, 0.002), (40, 0.002), (5, 0.01)])
def test_closed_form_discretization_equals_expm(n, ts):
    """(A, B) of (10) from the series against ``zoh_discretize`` (expm of the augmented matrix)."""
    rng = np.random.default_rng(n)
    pred = gpc.SecondOrderPredictor(n, False)
    for _ in range(10):
        a2, bg = tuple(rng.normal(0.0, 5.0, 4)), rng.normal(0.0, 1.0, (2, 3))
        a_c = np.zeros((4, 4))
        a_c[:2, 2:] = np.eye(2)
        a_c[2:, 2:] = np.reshape(a2, (2, 2))
        a_ref, b_ref = gpc.zoh_discretize(a_c, np.vstack([np.zeros((2, 3)), bg]), ts)
        out = pred.discrete(a2, bg, ts)
        if out is None:
            assert pred.markov(a2, bg, ts, (0.0, 0.0)) is None  # the same radius rule
            continue
        assert close(out[0], a_ref, 1e-14) and close(out[1], b_ref, 1e-14)


def test_closed_form_prediction_declines_outside_its_radius():
    assert gpc.SecondOrderPredictor(20, False).markov((60.0, 0.0, 0.0, 0.0), np.eye(2), 0.002, (1.0, 0.0)) is None


@pytest.mark.parametrize("n, n_o, n_u, nu, qu", [
    (20, 0, 20, 2, 3e-5), (20, 0, 5, 2, 3e-5), (20, 3, 10, 3, 1e-6), (10, 0, 1, 2, 1e-4),
    (40, 0, 40, 2, 3e-6), (20, 0, 20, 3, 0.0), (15, 2, 6, 3, 0.0), (1, 0, 1, 2, 1e-5),
])
def test_fixed_structure_criterion_equals_solve(n, n_o, n_u, nu, qu):
    rng = np.random.default_rng(n * 7 + n_u)
    a = np.eye(4) + 0.002 * np.diag(np.ones(2), 2)
    b = rng.normal(0.0, 1e-6, (4, nu))
    c = np.hstack([np.eye(2), np.zeros((2, 2))])
    f, g = gpc.prediction_matrices(a + 1e-4 * rng.normal(size=(4, 4)), b, c, n)
    h = g[:, :nu]
    h_sum = np.cumsum(h.reshape(n, 2, nu), axis=0).reshape(-1, nu)
    qy = np.full(2 * n, 1.0)
    qu_v = np.full(n_u * nu, qu)
    crit = gpc.StackedCriterion(n, 2, nu, n_o, n_u, qy, qu_v)
    for _ in range(5):
        x, w = rng.normal(0.0, 0.01, 4), rng.normal(0.0, 0.01, 2 * n)
        ref = gpc._solve(f, g, x, w, qy, qu_v, n, 2, nu, n_o, n_u)
        assert close(crit.solve(h, h_sum, f @ x, w), ref), (n, n_o, n_u)


# ----------------------------------------------------------------------------- plant side
def test_scalar_forward_kinematics_equals_reference():
    rng = np.random.default_rng(5)
    geoms = [MODEL.geometry, Plant.from_mjcf(perturbation=Perturbation(arm_length_delta=(0.001, -0.0005, 0.0))).geometry]
    for geom in geoms:
        fk = kin.ForwardKinematics(geom)
        for y in random_positions(6, 40):
            q = kin.inverse_kinematics(geom, y) + rng.normal(0.0, 2e-4, 3) * rng.choice([0.0, 1.0])
            assert close(fk(q), kin.forward_kinematics(geom, q), 1e-12)
        with pytest.raises(NumericalError):
            fk(np.array([0.0, np.nan, 0.0]))


def test_loop_violation_measurement_equals_reference():
    plant = Plant.from_mjcf(ts=TS)
    plant.reset((0.03, -0.02))
    rng = np.random.default_rng(7)
    for _ in range(30):
        plant.step(MODEL.distribute(plant.platform_position(), np.zeros(2)) + rng.normal(0.0, 20.0, 3))
        v = plant.loop_violation()
        assert abs(plant._loop_violation_fast() - v) <= 1e-15 + 1e-12 * v


# ------------------------------------------------------------------------------ closed loops
LOCKSTEP = [
    ("gpc", {}), ("gpc", {"design": "drives"}), ("gpc", {"n": 10, "n_u": 4, "n_o": 1}),
    ("gpc", {"design": "drives", "qu": 0.0}), ("gpc-incremental", {}), ("gpc-incremental", {"design": "drives"}),
    ("gpc-incremental", {"n": 40, "n_u": 10}), ("psd", {}), ("psd", {"anti_windup": False, "omega": 300.0}),
    ("psd+gravity", {}), ("gpc+gravity", {"n": 5}),
    # A fixed delay d: the present state predicted from the designed inputs, (A, B) in closed form.
    ("gpc", {"delay": 1}), ("gpc", {"delay": 3, "design": "drives"}), ("gpc-incremental", {"delay": 2}),
    ("gpc-incremental", {"delay": 4, "design": "drives", "n_u": 5}),
]


def _inner(ctrl):
    return getattr(ctrl, "inner", ctrl)


def _lockstep(name: str, params: dict, steps: int, plant: Plant | None = None, fault_at: int | None = None):
    """The fast route and the reference route of one controller in lockstep (``lockstep``),
    compared at every step; with ``fault_at`` drive 2 fails then. Yields (k, fast, ref, u_fast)."""
    fast, ref = controllers.make(name, **params), controllers.make(name, **params)
    fast.reset(MODEL, TS)
    ref.reset(MODEL, TS)
    _inner(ref).use_fast_path = False
    fault = (fault_at, 2) if fault_at is not None else None
    for k, u_fast, u_ref in lockstep(fast, ref, steps, plant, fault):
        assert close(u_fast, u_ref), (k, u_fast, u_ref)
        yield k, fast, ref, u_fast


@pytest.mark.parametrize("name, params", LOCKSTEP)
def test_fast_controller_in_lockstep_with_its_reference(name, params):
    """Both routes see the same measurements (the plant driven by the fast one), per step."""
    for _ in _lockstep(name, params, 300):
        pass


@pytest.mark.parametrize("name, params", [("gpc", {}), ("gpc-incremental", {}), ("gpc", {"design": "drives"}),
                                          ("gpc-incremental", {"design": "drives"})])
def test_fast_controller_in_lockstep_with_its_reference_under_a_sensor_delay(name, params):
    """A plant whose encoders lag 2 samples; the age of each reading from its time stamp."""
    plant = Plant.from_mjcf(ts=TS, sensor_geometry=MODEL.geometry, effects=PlantEffects(sensors=SensorConfig(delay=2)))
    for k, fast, ref, _ in _lockstep(name, params, 200, plant):
        assert fast._age == ref._age == min(k, 2)


@pytest.mark.parametrize("name, params", [("gpc", {}), ("gpc", {"design": "drives"}), ("gpc-incremental", {}),
                                          ("gpc-incremental", {"design": "drives", "delay": 1})])
def test_fault_aware_controller_in_lockstep_with_its_reference(name, params):
    """Drive 2 fails (force zero) at step 80 and both are told: the rows of J of the lost drive
    zeroed on the fast path (``ModelTerms.restricted``) and on the reference route."""
    for k, fast, _, u_fast in _lockstep(name, {"fault_aware": True, **params}, 200, fault_at=80):
        if k >= 80:
            assert abs(u_fast[1]) < 1e-9  # nothing asked of the lost drive
    assert not fast.drives.all_active


@pytest.mark.parametrize("label", list(CASES))
def test_closed_loop_equals_stored_reference(label):
    """The closed loop with every fast path against the logs of the code before them."""
    stored = np.load(REFERENCE)
    run = run_case(label)
    assert close(run["u"], stored[f"{label}/u"]), label
    assert close(run["y"], stored[f"{label}/y"]), label


# ----------------------------------------------------------------- bounded criterion (issue 6)
def _bounded_problem(seed: int, n: int = 20, n_u: int = 20, nu: int = 2, n_o: int = 0):
    rng = np.random.default_rng(seed)
    nominal = controllers.make("gpc", n=n, n_u=n_u)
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
    assert np.all(v >= -bound) and np.all(v <= bound)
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
    assert u.shape == (40,) and np.all(np.abs(u.reshape(20, 2)[:, 0]) <= 10.0)
