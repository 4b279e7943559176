"""The dual active-set QP (``controllers.qp``) and its C transcription (``sliding_star.controllers._qp``).

Every answer is held to conditions computed here independently from S and r: the KKT
conditions (primal feasibility to 1e-9, multipliers >= 0, active constraints holding with
equality, stationarity ``S^T (S x - r) = sum_j u_j a_j`` to 1e-8 relative to ``|S^T r|``) and
the multipliers recovered by least squares from the gradient; and to other solvers: scipy's
``lsq_linear`` (box only, also for ``gpc.solve_criterion_bounded`` which runs on this QP), and
DAQP / quadprog where installed (the ``bench`` extra), all to 1e-6 relative. The C code must
give the Python reference's active sets and iteration counts exactly and its minimisers to 1e-12.
Problems: seeded random ones and the saturation problems of the bounded GPC (drive design,
N = N_u = 20 and 40, total drive forces within +-150 N, the reference shifted by 5 mm).
No timing here (``python -m benchmarks.bench_qp``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from sliding_star import controllers
from sliding_star.controllers import gpc, qp
from sliding_star.controllers.qp import Constraints, QPStatus
from fast_path_cases import TS, random_positions
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.closed_form import RobotModel

_qp = pytest.importorskip("sliding_star.controllers._qp", reason="the C extension is built by pip install -e .")
MODEL = RobotModel.from_mjcf()


# -------------------------------------------------------------------------------- problems
def random_problem(seed: int, rows: int = 0):
    """A least-squares QP with a box (some sides infinite) and ``rows`` general constraints."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 25))
    m = n + int(rng.integers(0, 20))
    s = rng.standard_normal((m, n)) * rng.uniform(0.5, 2.0, n)
    r = 3.0 * rng.standard_normal(m)
    lb, ub = -rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 1.0, n)
    lb[rng.random(n) < 0.2] = -np.inf
    ub[rng.random(n) < 0.2] = np.inf
    d = rng.standard_normal((rows, n))
    lo, hi = -rng.uniform(0.1, 1.0, rows), rng.uniform(0.1, 1.0, rows)  # v = 0 is feasible
    return s, r, Constraints.make(n, lb, ub, d, lo, hi)


def saturation_problem(n: int, shift: float = 0.005, y=(0.03, -0.02), yd=(0.3, 0.2)):
    """The bounded full-action GPC with the drive design at one state: (f, g, x, w, lo, hi) of
    ``solve_criterion_bounded`` (box on the drive forces beyond gravity compensation, +-150 N in
    total) and the stacked system (19) with its box."""
    ctrl = controllers.make("gpc", n=n, n_u=n, design="drives", qu=3e-6)
    ctrl.reset(MODEL, TS)
    y, yd = np.array(y), np.array(yd)
    a, b, _ = ctrl._discrete_model(y, yd)
    f, g = gpc.prediction_matrices(a, b, np.hstack([np.eye(2), np.zeros((2, 2))]), n)  # C of (10)
    x = np.concatenate([y, yd])
    w = y + TS * np.arange(1, n + 1)[:, None] * yd + np.array([0.0, shift])
    u_g = MODEL.distribute(y, np.zeros(2))  # gravity compensation, eq. (6)
    lo, hi = -150.0 - u_g, 150.0 - u_g
    s, r = gpc._stacked_system(f, g, x, w.reshape(-1), ctrl._qy, ctrl._qu, n, 2, 3, 0, n)
    return (f, g, x, w, lo, hi), (s, r, Constraints.make(3 * n, np.tile(lo, n), np.tile(hi, n)))


def normals(cons: Constraints, res: qp.QPResult) -> np.ndarray:
    """The inward normals of the active constraints (n, q), built here from the constraint data."""
    n = cons.lb.size
    cols = []
    for k, up in zip(res.active.tolist(), res.upper.tolist()):
        a = np.eye(n)[k] if k < n else cons.d[k - n]
        cols.append(-a if up else a)
    return np.array(cols).reshape(-1, n).T


def assert_kkt(s, r, cons: Constraints, res: qp.QPResult) -> None:
    """KKT conditions of min 1/2 ||S v - r||^2 under cons, checked from the data."""
    x, u = res.x, res.multipliers
    scale = max(1.0, float(np.abs(x).max()))
    dx = cons.d @ x
    # Primal feasibility.
    assert np.all(x >= cons.lb - 1e-9 * scale) and np.all(x <= cons.ub + 1e-9 * scale)
    assert np.all(dx >= cons.lo - 1e-9 * scale) and np.all(dx <= cons.hi + 1e-9 * scale)
    # Dual feasibility and complementarity: the active constraints hold with equality.
    assert np.all(u >= 0.0)
    n = x.size
    for k, up in zip(res.active.tolist(), res.upper.tolist()):
        value = x[k] if k < n else dx[k - n]
        bound = (cons.ub if up else cons.lb)[k] if k < n else (cons.hi if up else cons.lo)[k - n]
        assert abs(value - bound) <= 1e-9 * max(1.0, abs(bound)), (k, up, value, bound)
    # Stationarity: the gradient is the multipliers' combination of the active normals.
    grad = s.T @ (s @ x - r)
    nn = normals(cons, res)
    g_scale = max(float(np.abs(s.T @ r).max()), 1e-300)
    assert float(np.abs(grad - nn @ u).max()) <= 1e-8 * g_scale
    if u.size:  # the multipliers are those of the gradient (independent least squares)
        u_ls = np.linalg.lstsq(nn, grad, rcond=None)[0]
        assert float(np.abs(u_ls - u).max()) <= 1e-6 * max(1.0, float(np.abs(u).max()))


def py_qp(*args, **kw) -> qp.QPResult:
    """``qp.solve_least_squares_qp`` on its Python reference (the public function runs the C)."""
    return qp.solve_least_squares_qp(*args, **kw, backend="reference")


def py_tri(*args, **kw) -> qp.QPResult:
    """``qp.solve_triangular_qp`` on its Python reference."""
    return qp.solve_triangular_qp(*args, **kw, backend="reference")


def c_solve(s, r, cons: Constraints, **kw):
    return _qp.solve_least_squares(s, r, cons.lb, cons.ub, cons.d if cons.lo.size else None,
                                   cons.lo if cons.lo.size else None, cons.hi if cons.lo.size else None, **kw)


# ------------------------------------------------------------------------------- solutions
@pytest.mark.parametrize("seed", range(40))
def test_random_problems_kkt_and_c_equals_python(seed):
    s, r, cons = random_problem(seed, rows=seed % 5)
    res = py_qp(s, r, cons)
    assert res.status == QPStatus.OPTIMAL
    assert_kkt(s, r, cons, res)
    x, active, upper, u, iters, status = c_solve(s, r, cons)
    assert status == 0 and iters == res.iterations
    assert active.tolist() == res.active.tolist() and upper.tolist() == res.upper.tolist()
    assert float(np.abs(x - res.x).max()) <= 1e-12 * max(1.0, float(np.abs(res.x).max()))
    assert float(np.abs(u - res.multipliers).max()) <= 1e-9 * max(1.0, float(np.abs(u).max(initial=0.0)))


@pytest.mark.parametrize("seed", range(10))
def test_box_problems_equal_lsq_linear(seed):
    s, r, cons = random_problem(100 + seed)
    res = py_qp(s, r, cons)
    ref = lsq_linear(s, r, bounds=(cons.lb, cons.ub), method="bvls", tol=1e-14, lsmr_tol=None)
    assert float(np.abs(res.x - ref.x).max()) <= 1e-6 * max(1.0, float(np.abs(ref.x).max()))
    assert np.array_equal(qp.bounded_least_squares(s, r, cons.lb, cons.ub, backend="reference"), res.x)


@pytest.mark.parametrize("n", [20, 40])
def test_gpc_saturation_problems(n):
    """About 10 bounds active: KKT, gpc.solve_criterion_bounded, C."""
    args, (s, r, cons) = saturation_problem(n)
    res = py_qp(s, r, cons)
    assert res.status == QPStatus.OPTIMAL and 8 <= res.active.size <= 20
    assert_kkt(s, r, cons, res)
    scale = float(np.abs(res.x).max())
    new = gpc.solve_criterion_bounded(*args[:4], 1.0, 3e-6, 0, n, *args[4:])
    assert float(np.abs(new - res.x).max()) <= 1e-12 * scale
    x, active, _, _, iters, status = c_solve(s, r, cons)
    assert status == 0 and iters == res.iterations and active.tolist() == res.active.tolist()
    assert float(np.abs(x - res.x).max()) <= 1e-12 * scale


@pytest.mark.parametrize("n", [20, 40])
def test_gpc_saturation_against_daqp_and_quadprog(n):
    daqp = pytest.importorskip("daqp")
    quadprog = pytest.importorskip("quadprog")
    _, (s, r, cons) = saturation_problem(n)
    x = c_solve(s, r, cons)[0]
    h = s.T @ s
    scale = 1.0 / np.abs(h).max()  # the same minimiser; the peers' tolerances are absolute
    xd, _, flag, _ = daqp.solve(h * scale, -(s.T @ r) * scale, np.zeros((0, x.size)), cons.ub, cons.lb)
    xq = quadprog.solve_qp(h * scale, (s.T @ r) * scale, np.vstack([np.eye(x.size), -np.eye(x.size)]).T,
                           np.concatenate([cons.lb, -cons.ub]))[0]
    assert flag == 1
    for peer in (xd, xq):
        assert float(np.abs(peer - x).max()) <= 1e-6 * float(np.abs(x).max())


def test_general_constraints_against_quadprog():
    quadprog = pytest.importorskip("quadprog")
    for seed in range(10):
        s, r, cons = random_problem(200 + seed, rows=6)
        fin = np.isfinite
        c = np.hstack([np.eye(cons.lb.size)[:, fin(cons.lb)], -np.eye(cons.lb.size)[:, fin(cons.ub)],
                       cons.d.T, -cons.d.T])
        b = np.concatenate([cons.lb[fin(cons.lb)], -cons.ub[fin(cons.ub)], cons.lo, -cons.hi])
        xq = quadprog.solve_qp(s.T @ s, s.T @ r, c, b)[0]
        x = py_qp(s, r, cons).x
        assert float(np.abs(x - xq).max()) <= 1e-6 * max(1.0, float(np.abs(xq).max()))


def test_unconstrained_minimiser_feasible_is_returned_at_once():
    _, (s, r, cons) = saturation_problem(20, shift=0.0)
    res = py_qp(s, r, cons)
    assert res.iterations == 0 and res.active.size == 0
    assert float(np.abs(res.x - np.linalg.lstsq(s, r, rcond=None)[0]).max()) <= 1e-9 * float(np.abs(res.x).max())


def test_triangular_entry_equals_least_squares_entry():
    _, (s, r, cons) = saturation_problem(20)
    rr = np.linalg.qr(s, mode="r")
    v0 = np.linalg.lstsq(s, r, rcond=None)[0]
    a = py_qp(s, r, cons)
    b = py_tri(rr, v0, cons)
    c = _qp.solve_triangular(rr, v0, cons.lb, cons.ub)
    scale = float(np.abs(a.x).max())
    assert float(np.abs(a.x - b.x).max()) <= 1e-9 * scale and float(np.abs(c[0] - b.x).max()) <= 1e-12 * scale
    assert b.active.tolist() == c[1].tolist()


# ----------------------------------------------------------------------------- warm start
@pytest.mark.parametrize("seed", range(15))
def test_warm_start_any_set_reaches_the_same_minimiser(seed):
    s, r, cons = random_problem(300 + seed, rows=seed % 4)
    cold = py_qp(s, r, cons)
    rng = np.random.default_rng(seed)
    k = rng.choice(cons.count, size=min(cons.lb.size, int(rng.integers(0, cons.count + 1))), replace=False)
    up = rng.random(k.size) < 0.5
    warm = py_qp(s, r, cons, warm_start=(k, up))
    assert warm.status == QPStatus.OPTIMAL
    assert_kkt(s, r, cons, warm)
    assert float(np.abs(warm.x - cold.x).max()) <= 1e-9 * max(1.0, float(np.abs(cold.x).max()))
    x, *_, iters, status = c_solve(s, r, cons, active=k, upper=up)
    assert status == 0 and iters == warm.iterations and float(np.abs(x - warm.x).max()) <= 1e-12 * max(
        1.0, float(np.abs(x).max()))


def test_warm_start_with_the_optimal_set_adds_only_it():
    _, (s, r, cons) = saturation_problem(20)
    cold = py_qp(s, r, cons)
    warm = py_qp(s, r, cons, warm_start=(cold.active, cold.upper))
    assert warm.iterations == cold.active.size
    assert sorted(warm.active.tolist()) == sorted(cold.active.tolist())
    assert float(np.abs(warm.x - cold.x).max()) <= 1e-9 * float(np.abs(cold.x).max())


def test_shifted_active_set():
    act, up = qp.shifted_active_set(np.array([0, 4, 7, 61]), np.array([True, False, True, False]), 3, 60)
    assert act.tolist() == [1, 4] and up.tolist() == [False, True]
    c_act, c_up = _qp.shift_active(np.array([0, 4, 7, 61]), np.array([True, False, True, False]), 3, 60)
    assert c_act.tolist() == [1, 4] and c_up.tolist() == [False, True]


# ---------------------------------------------------------------------- status and errors
def test_infeasible_rows_are_reported():
    s, r = np.eye(2), np.array([0.0, 0.0])
    cons = Constraints.make(2, [0.0, 0.0], [1.0, 1.0], [[1.0, 1.0]], [3.0], [4.0])  # v1 + v2 <= 2 < 3
    res = py_qp(s, r, cons)
    assert res.status == QPStatus.INFEASIBLE
    assert c_solve(s, r, cons)[5] == QPStatus.INFEASIBLE


def test_iteration_limit_is_reported_and_raised():
    args, (s, r, cons) = saturation_problem(20)
    res = py_qp(s, r, cons, max_iter=3)
    assert res.status == QPStatus.ITERATION_LIMIT and res.iterations == 3
    assert c_solve(s, r, cons, max_iter=3)[5] == QPStatus.ITERATION_LIMIT
    with pytest.raises(NumericalError, match="ITERATION_LIMIT"):
        gpc.solve_criterion_bounded(*args[:4], 1.0, 3e-6, 0, 20, *args[4:], max_iter=3)


def test_rank_deficient_system_is_reported_and_raised():
    s = np.ones((5, 2))
    res = py_qp(s, np.ones(5), Constraints.make(2, -1.0, 1.0))
    assert res.status == QPStatus.SINGULAR
    assert _qp.solve_least_squares(s, np.ones(5), -np.ones(2), np.ones(2))[5] == QPStatus.SINGULAR
    with pytest.raises(NumericalError, match="SINGULAR"):
        qp.bounded_least_squares(s, np.ones(5), -1.0, 1.0)
    r_singular = np.array([[1.0, 1.0], [0.0, 0.0]])
    v0 = np.array([2.0, 2.0])  # outside the box: the solver needs R
    assert py_tri(r_singular, v0, Constraints.make(2, -1.0, 1.0)).status == QPStatus.SINGULAR
    assert _qp.solve_triangular(r_singular, v0, -np.ones(2), np.ones(2))[5] == QPStatus.SINGULAR


def test_bad_input():
    with pytest.raises(ParameterError, match="above"):
        Constraints.make(2, [1.0, 0.0], [0.0, 1.0])
    with pytest.raises(ParameterError, match="shape"):
        Constraints.make(2, [0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="NaN"):
        Constraints.make(2, [np.nan, 0.0])
    with pytest.raises(ParameterError, match="zero row"):
        Constraints.make(2, d=[[0.0, 0.0]], lo=[0.0], hi=[1.0])
    s, r, cons = random_problem(0)
    with pytest.raises(ParameterError, match="warm start"):
        py_qp(s, r, cons, warm_start=([0, 0], [False, True]))
    with pytest.raises(ValueError, match="warm start"):
        c_solve(s, r, cons, active=[0, 0], upper=[0, 1])
    with pytest.raises(ValueError, match="box"):
        _qp.solve_least_squares(np.eye(2), np.ones(2), np.ones(2), np.zeros(2))
    args, _ = saturation_problem(20)
    with pytest.raises(ParameterError, match="horizon N_u"):
        gpc.solve_criterion_bounded(*args[:4], 1.0, 3e-6, 0, 21, *args[4:])
    with pytest.raises(ParameterError, match="qu"):
        gpc.solve_criterion_bounded(*args[:4], 1.0, -1.0, 0, 20, *args[4:])


# --------------------------------------------------------------- the criterion's constraints
@pytest.mark.parametrize("n, n_u, n_o", [(20, 20, 0), (20, 5, 0), (10, 10, 2), (40, 10, 0)])
def test_bounded_criterion_equals_lsq_linear(n, n_u, n_o):
    """Per-step weights, short control horizons and N_o: the minimiser of scipy's lsq_linear."""
    rng = np.random.default_rng(n + n_u + n_o)
    ctrl = controllers.make("gpc", n=n, design="drives")
    ctrl.reset(MODEL, TS)
    y = random_positions(n_o + 7, 1)[0]
    a, b, _ = ctrl._discrete_model(y, rng.uniform(-0.5, 0.5, 2))
    f, g = gpc.prediction_matrices(a, b, np.hstack([np.eye(2), np.zeros((2, 2))]), n)  # C of (10)
    x = np.concatenate([y, rng.uniform(-0.5, 0.5, 2)])
    w = y + 0.01 * rng.standard_normal((n, 2))
    qy, qu = rng.uniform(0.5, 1.5, (n, 2)), rng.uniform(1e-6, 1e-5, (n_u, 3))
    lo, hi = -rng.uniform(20.0, 60.0, 3), rng.uniform(20.0, 60.0, 3)
    new = gpc.solve_criterion_bounded(f, g, x, w, qy, qu, n_o, n_u, lo, hi)
    s, r = gpc._stacked_system(f, g, x, w.reshape(-1), qy.reshape(-1), qu.reshape(-1), n, 2, 3, n_o, n_u)
    old = lsq_linear(s, r, bounds=(np.tile(lo, n_u), np.tile(hi, n_u)), method="bvls", tol=1e-14, lsmr_tol=None).x
    v = new.reshape(n, 3)
    assert np.any(np.isclose(v, lo) | np.isclose(v, hi)), "the test should have active bounds"
    assert float(np.abs(new[: n_u * 3] - old).max()) <= 1e-6 * float(np.abs(old).max())


def test_increment_and_output_constraints():
    rng = np.random.default_rng(3)
    n, n_u, nu = 10, 4, 3
    v = rng.standard_normal(n_u * nu)
    u_prev = rng.standard_normal(nu)
    d, lo, hi = qp.increment_constraints(n_u, nu, u_prev, -1.0, 2.0)
    moves = np.vstack([u_prev, v.reshape(n_u, nu)])
    assert np.allclose(d @ v - (lo + 1.0), np.diff(moves, axis=0).reshape(-1), atol=1e-14)
    assert np.allclose(hi - lo, 3.0)
    ctrl = controllers.make("gpc", n=n, design="drives")
    ctrl.reset(MODEL, TS)
    am, bm, _ = ctrl._discrete_model(np.array([0.02, 0.01]), np.array([0.1, -0.2]))
    f, g = gpc.prediction_matrices(am, bm, np.hstack([np.eye(2), np.zeros((2, 2))]), n)  # C of (10)
    x = rng.standard_normal(4)
    d, lo, hi = qp.output_constraints(f, g, x, n_u, nu, [-0.1, -0.2], [0.1, 0.2])
    y_pred = f @ x + g @ gpc.hold_inputs(v, n, nu)  # eq. (12) with the held inputs
    assert float(np.abs((d @ v - lo) - (y_pred - np.tile([-0.1, -0.2], n))).max()) <= 1e-12
    assert float(np.abs((hi - d @ v) - (np.tile([0.1, 0.2], n) - y_pred)).max()) <= 1e-12


# ------------------------------------------------------------------------ the public solvers
@pytest.mark.parametrize("seed", range(12))
def test_public_solvers_run_the_compiled_qp_and_equal_the_reference(seed):
    """``solve_least_squares_qp``, ``solve_triangular_qp`` (also warm-started),
    ``bounded_least_squares`` and ``gpc.solve_criterion_bounded`` run the compiled QP by default:
    the reference's active sets and iterations, its minimisers to 1e-12 (random problems with
    general rows, the GPC's saturation problems)."""
    if seed < 10:
        s, r, cons = random_problem(500 + seed, rows=seed % 4)
    else:
        args, (s, r, cons) = saturation_problem((20, 40)[seed - 10])
    scale = lambda x: max(1.0, float(np.abs(x).max()))  # noqa: E731
    rr = np.linalg.qr(s, mode="r")
    v0 = np.linalg.lstsq(s, r, rcond=None)[0]
    pairs = [(qp.solve_least_squares_qp(s, r, cons), py_qp(s, r, cons)),
             (qp.solve_triangular_qp(rr, v0, cons), py_tri(rr, v0, cons))]
    warm = (pairs[0][1].active[: len(pairs[0][1].active) // 2], pairs[0][1].upper[: len(pairs[0][1].active) // 2])
    pairs.append((qp.solve_least_squares_qp(s, r, cons, warm_start=warm), py_qp(s, r, cons, warm_start=warm)))
    for fast, ref in pairs:
        assert fast.status == ref.status == QPStatus.OPTIMAL and fast.iterations == ref.iterations
        assert fast.active.tolist() == ref.active.tolist() and fast.upper.tolist() == ref.upper.tolist()
        assert float(np.abs(fast.x - ref.x).max()) <= 1e-12 * scale(ref.x)
    if seed >= 10:
        n = (20, 40)[seed - 10]
        fast = gpc.solve_criterion_bounded(*args[:4], 1.0, 3e-6, 0, n, *args[4:])
        ref = gpc.solve_criterion_bounded(*args[:4], 1.0, 3e-6, 0, n, *args[4:], backend="reference")
        assert float(np.abs(fast - ref).max()) <= 1e-12 * scale(ref)
        lb, ub = cons.lb, cons.ub
        assert float(np.abs(qp.bounded_least_squares(s, r, lb, ub) - qp.bounded_least_squares(
            s, r, lb, ub, backend="reference")).max()) <= 1e-12 * scale(ref)


def test_public_solvers_name_a_bad_backend_and_bad_warm_start():
    s, r, cons = random_problem(0)
    with pytest.raises(ParameterError, match="above its upper bound"):
        qp.bounded_least_squares(s, r, 1.0, -1.0)
    with pytest.raises(ParameterError, match="backend must be one of"):
        qp.solve_least_squares_qp(s, r, cons, backend="fast")
    with pytest.raises(ParameterError, match="warm start"):
        qp.solve_least_squares_qp(s, r, cons, warm_start=([0, 0], [False, True]))
    with pytest.raises(ParameterError, match="need r"):
        qp.solve_triangular_qp(np.eye(3), np.zeros(2), Constraints.make(2))
