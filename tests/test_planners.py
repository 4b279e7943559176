"""Tests of the planners package: trajectory type, paths, kinematic and dynamic designs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sliding_star import planners
from sliding_star.controllers.gpc import prediction_matrices, solve_criterion
import golden
from planner_cases import CASES, FIELDS, REFERENCE, record
from sliding_star.planners.design_criterion import output_markov, penalised_rows, solve_penalised
from sliding_star.planners.dynamic import C_OUT, design_step, linear_model, model_terms, simulate
from sliding_star.planners import range_space
from sliding_star.planners.range_space import bound_weights, merged_bounds
from sliding_star.planners import (
    Circle,
    CurveBasedConfig,
    Corridor,
    Helix,
    KinematicConfig,
    Lemniscate,
    Line,
    RangeSpaceConfig,
    TablePath,
    Trajectory,
    bending_corridor,
    inverse_dynamics,
    l_shaped_corridor,
    plan_curve_based,
    plan_kinematic,
    plan_range_space,
    polyline,
)
from sliding_star import ParameterError, RobotModel, WorkspaceError


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.from_mjcf()


# ------------------------------------------------------------------------------- trajectory
def _small_traj() -> Trajectory:
    return plan_kinematic(Line((0, 0), (0.05, 0.02)), KinematicConfig(ts=0.01, t_final=0.1))


def test_window_holds_last_sample():
    tr = _small_traj()
    n = len(tr)
    w = tr.window(n - 3, 5)
    assert w.position.shape == (5, 2)
    np.testing.assert_array_equal(w.position[0], tr.position[n - 2])
    np.testing.assert_array_equal(w.position[1:], np.repeat(tr.position[-1:], 4, axis=0))
    np.testing.assert_array_equal(w.velocity[2:], np.repeat(tr.velocity[-1:], 3, axis=0))
    w0 = tr.window(0, 3)
    np.testing.assert_array_equal(w0.acceleration, tr.acceleration[1:4])


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_save_load_roundtrip(tmp_path, suffix):
    tr = plan_kinematic(Line((0, 0), (0.05, 0.02)), KinematicConfig(ts=0.01, t_final=0.1, psi_final=0.3))
    p = tr.save(tmp_path / f"traj{suffix}")
    back = Trajectory.load(p)
    for f in ("t", "position", "velocity", "acceleration", "psi", "psi_rate", "psi_acceleration"):
        np.testing.assert_array_equal(getattr(back, f), getattr(tr, f))
    assert back.meta["planner"] == "kinematic"
    assert back.ts == pytest.approx(0.01)
    if suffix == ".csv":
        assert "t [s],x [m],z [m],vx [m/s]" in p.read_text().splitlines()[2]


def test_trajectory_validation():
    with pytest.raises(ParameterError, match="strictly increasing"):
        Trajectory(t=[0, 0.1, 0.1], position=np.zeros((3, 2)), velocity=np.zeros((3, 2)), acceleration=np.zeros((3, 2)))
    with pytest.raises(ParameterError, match="finite"):
        Trajectory(t=[0, 0.1], position=[[0, 0], [np.nan, 0]], velocity=np.zeros((2, 2)), acceleration=np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="non-empty"):
        Trajectory(t=[], position=np.zeros((0, 2)), velocity=np.zeros((0, 2)), acceleration=np.zeros((0, 2)))


# ------------------------------------------------------------------------------------ paths
def test_lengths_by_fine_polylines():
    """Eq. (20): circle and helix lengths by fine polylines within 1e-6 of the analytic value."""
    c = Circle((0.0, 0.0), 0.05)
    analytic = 2 * np.pi * 0.05
    assert c.length == pytest.approx(analytic, rel=1e-15)
    assert abs(c.polyline_length(10_000) / analytic - 1) < 1e-6
    h = Helix((0, 0, 0), 0.05, 0.02, 3)
    analytic_h = 3 * np.hypot(2 * np.pi * 0.05, 0.02)
    assert h.length == pytest.approx(analytic_h, rel=1e-15)
    assert abs(h.polyline_length(30_000) / analytic_h - 1) < 1e-6
    lem = Lemniscate((0, 0), 0.1, 0.06)
    assert abs(lem.polyline_length(200_000) / lem.length - 1) < 1e-9


@pytest.mark.parametrize("path", [Lemniscate((0, 0), 0.1, 0.06), Helix((0, 0, 0), 0.05, 0.02, 1.5),
                                  polyline([[0, 0], [0.1, 0], [0.1, 0.1]], 0.02)])
def test_path_derivatives_match_differences(path):
    rho = np.linspace(0.05, 0.9, 7) * path.length
    e = 1e-5
    d1 = (path.position(rho + e) - path.position(rho - e)) / (2 * e)
    d2 = (path.position(rho + e) - 2 * path.position(rho) + path.position(rho - e)) / e**2
    np.testing.assert_allclose(path.tangent(rho), d1, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(path.tangent(rho), axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(path.curvature(rho), d2, atol=1e-3 * max(1.0, np.abs(d2).max()))


def test_blended_polyline_geometry():
    p = polyline([[0, 0], [0.1, 0], [0.1, 0.1]], 0.02)
    # Each 90-degree corner loses 2 r and gains pi r / 2.
    assert p.length == pytest.approx(0.2 - 2 * 0.02 + np.pi * 0.02 / 2, rel=1e-14)
    np.testing.assert_allclose(p.end, [0.1, 0.1], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p.position(np.linspace(0, p.length, 1001)) - [0.08, 0.02], axis=1)[
        (np.linspace(0, p.length, 1001) > 0.08) & (np.linspace(0, p.length, 1001) < 0.08 + np.pi * 0.01)], 0.02, atol=1e-12)


# ---------------------------------------------------------------------------------- kinematic
PATHS = {
    "line": Line((-0.05, -0.04), (0.06, 0.05)),
    "circle": Circle((0.0, 0.0), 0.06),
    "lemniscate": Lemniscate((0, 0), 0.1, 0.06),
    "helix": Helix((0, 0, 0), 0.05, 0.03, 2),
}


@pytest.mark.parametrize("name", sorted(PATHS))
@pytest.mark.parametrize("order", [3, 5])
def test_kinematic_boundaries_and_time_optimal_limits(name, order):
    path = PATHS[name]
    vmax, amax = 0.5, 4.0
    tr = plan_kinematic(path, KinematicConfig(ts=0.002, order=order, v_max=vmax, a_max=amax))
    # Boundary positions, velocities, accelerations to 1e-9.
    np.testing.assert_allclose(tr.position[0], path.start, atol=1e-9)
    np.testing.assert_allclose(tr.position[-1], path.end, atol=1e-9)
    np.testing.assert_allclose(tr.velocity[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.acceleration[[0, -1]], 0.0, atol=1e-9)
    speed, acc = tr.speed.max(), np.linalg.norm(tr.acceleration, axis=1).max()
    assert speed <= vmax * (1 + 1e-9) and acc <= amax * (1 + 1e-9)
    # Time-optimal: the binding limit is reached within 5 %.
    assert max(speed / vmax, acc / amax) >= 0.95
    assert tr.meta["final_time_from"] == "limits (time-optimal)"


def test_kinematic_boundary_velocities_eq21():
    path = Line((0, 0), (0.1, 0))
    tr = plan_kinematic(path, KinematicConfig(ts=0.001, v_initial=0.2, v_final=0.3))
    assert tr.duration == pytest.approx(2 * 0.1 / (0.2 + 0.3))  # eq. (21)
    np.testing.assert_allclose(tr.velocity[0], [0.2, 0], atol=1e-9)
    np.testing.assert_allclose(tr.velocity[-1], [0.3, 0], atol=1e-9)
    np.testing.assert_allclose(tr.position[-1], [0.1, 0], atol=1e-9)
    # The time (21) would break a tight acceleration limit: lengthened, and the limit is kept.
    # (21) gives T = 0.667 s with a peak of 0.843 m/s^2 for 0.3 -> 0 m/s over 0.1 m.
    tr2 = plan_kinematic(path, KinematicConfig(ts=0.001, v_initial=0.3, v_final=0.0, a_max=0.8))
    assert tr2.meta["final_time_from"] == "limits (lengthened from (21))"
    assert tr2.duration > 2 * 0.1 / 0.3
    peak = np.linalg.norm(tr2.acceleration, axis=1).max()
    assert 0.95 * 0.8 <= peak <= 0.8 * (1 + 1e-9)
    np.testing.assert_allclose(tr2.velocity[[0, -1]], [[0.3, 0], [0, 0]], atol=1e-9)
    np.testing.assert_allclose(tr2.position[-1], [0.1, 0], atol=1e-9)


def test_rotation_eq21_larger_time():
    tr = plan_kinematic(Line((0, 0), (0.2, 0)), KinematicConfig(ts=0.001, v_initial=0.5, v_final=0.5,
                                                                  psi_final=1.0, omega_initial=2.0, omega_final=2.0))
    assert tr.duration == pytest.approx(max(2 * 0.2 / 1.0, 2 * 1.0 / 4.0))  # the higher of t1, t2 (21)
    assert tr.psi[-1] == pytest.approx(1.0, abs=1e-12)
    assert tr.psi_rate[0] == pytest.approx(2.0, abs=1e-9) and tr.psi_rate[-1] == pytest.approx(2.0, abs=1e-9)


def test_polynomial_orders_continuity():
    """3rd order: acceleration continuous, jerk jumps at the ends; 5th: jerk zero at the ends too."""
    path = Line((0, 0), (0.1, 0))
    for order, jerk_end_zero in ((3, False), (5, True)):
        law = planners.TimeLaw.solve(0.1, 0.5, 0.0, 0.0, order=order)
        s, v, a, j = law.evaluate(np.array([0.0, 0.5]))
        assert abs(a).max() < 1e-12  # a(0) = a(T) = 0: continuous with rest
        assert (abs(j).max() < 1e-9) == jerk_end_zero
        tr = plan_kinematic(path, KinematicConfig(ts=0.001, t_final=0.5, order=order))
        jerk_max = np.abs(law.evaluate(np.linspace(0, 0.5, 5001))[3]).max()
        jump = np.abs(np.diff(tr.acceleration[:, 0])).max()
        assert jump <= jerk_max * 0.001 * (1 + 1e-6)  # no step in the sampled acceleration
        # The jerk at the ends: 60 l / T^3 = 48 m/s^3 for order 3 (a kink in a), 0 for order 5.
        assert abs(j[0]) == (pytest.approx(0.0, abs=1e-9) if jerk_end_zero else pytest.approx(48.0))


def test_table_agrees_with_parametric():
    """Same design from a parametric path and its densely sampled table (differences (24)).

    Tolerances: positions 1e-6 m (chord error h^2 kappa / 8 = 1.6e-9 m at h = 20 um, plus the
    shorter chord length); velocities a_max Ts / 2 + 1e-3 m/s (the backward difference lags
    half a sample); accelerations 0.1 a_max (the second difference of a piecewise linear table
    plus the one-sample lag of jerk, about jerk_max Ts).
    """
    lem = Lemniscate((0, 0), 0.1, 0.06)
    cfg = KinematicConfig(ts=0.002, v_max=0.4, a_max=4.0)
    ref = plan_kinematic(lem, cfg)
    tab = plan_kinematic(lem.table(int(lem.length / 2e-5)), cfg)
    assert tab.duration == pytest.approx(ref.duration, abs=2 * cfg.ts)
    n = min(len(ref), len(tab))
    assert np.abs(tab.position[:n] - ref.position[:n]).max() < 1e-6 + 0.4 * abs(tab.duration - ref.duration)
    assert np.abs(tab.velocity[:n] - ref.velocity[:n]).max() < 4.0 * cfg.ts / 2 + 1e-3
    assert np.abs(tab.acceleration[:n] - ref.acceleration[:n]).max() < 0.1 * 4.0


def test_default_test_trajectory():
    tr = planners.test_trajectory(ts=0.002)
    assert 3.0 <= tr.duration <= 5.0
    assert np.linalg.norm(tr.position, axis=1).max() <= 0.10
    np.testing.assert_allclose(tr.position[[0, -1]], 0.0, atol=1e-9)
    np.testing.assert_allclose(tr.velocity[[0, -1]], 0.0, atol=1e-9)
    assert 0.57 <= tr.speed.max() <= 0.6 * (1 + 1e-9)


# ---------------------------------------------------------------------------------- dynamic
def test_curve_based_reaches_end(model):
    a, b, T = (-0.06, -0.05), (0.07, 0.06), 1.0
    tr = plan_curve_based(model, a, b, CurveBasedConfig(t_final=T))
    assert tr.t[-1] == pytest.approx(T)
    assert np.linalg.norm(tr.position[-1] - b) < 1e-4  # 0.1 mm
    assert np.linalg.norm(tr.velocity[-1]) <= 1e-3  # 1 mm/s
    assert np.abs(tr.drive_force).max() <= 150.0
    np.testing.assert_allclose(tr.drive_force[5], model.distribute(tr.position[5], tr.force[5]), atol=1e-12)
    # Input energy: the dynamic design beats the kinematic one between the same points in T.
    kin = plan_kinematic(Line(a, b), KinematicConfig(ts=tr.ts, t_final=T, order=3))
    f_kin, _ = inverse_dynamics(model, kin)
    e_kin = float(np.sum(f_kin[:-1] ** 2) * kin.ts)
    assert tr.meta["effort"] < e_kin


def test_range_space_stays_in_corridors(model):
    for corridor, start in ((l_shaped_corridor(), (-0.07, -0.06)), (bending_corridor(), (-0.08, -0.08))):
        tr = plan_range_space(model, start, corridor, RangeSpaceConfig())
        assert corridor.contains(tr).all()
        assert tr.meta["corridor_margin"] > 0.0
        assert tr.meta["peak_acceleration"] < 5.0
        assert np.abs(tr.drive_force).max() <= 150.0


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("label", list(CASES))
def test_dynamic_designs_equal_the_stored_reference(model, reference, label):
    # The first implementation (full G, QR of the whole stacked system (19), numpy model) stored
    # these designs; solving only the penalised rows on the compiled model must give the same
    # trajectory within each field's tolerance relative to its scale, set from the spread measured
    # across BLAS kernels (golden.py, tests/data/README.md).
    got = record(CASES[label](model))
    assert set(got) == set(FIELDS)
    golden.check(REFERENCE.name, label, got, {field: reference[f"{label}/{field}"] for field in FIELDS})


def _linear_model_at(model, y, yd, ts=0.01):
    return linear_model(model, np.array(y), np.array(yd), ts)


def test_output_markov_equals_prediction_matrices(model):
    a, b = _linear_model_at(model, (0.02, -0.03), (0.3, -0.2))
    for n in (1, 2, 7, 64, 300):
        f, g = prediction_matrices(a, b, C_OUT, n)
        h, p = output_markov(a, b, C_OUT, n)
        np.testing.assert_allclose(p.reshape(-1, 4), f, rtol=0, atol=1e-13 * np.abs(f).max())
        rows = np.arange(n)
        np.testing.assert_allclose(penalised_rows(h, rows), g, rtol=0, atol=1e-13 * np.abs(g).max())
        last = np.arange(max(n - 2, 0), n)
        np.testing.assert_array_equal(penalised_rows(h, last), penalised_rows(h, rows)[-2 * last.size :])


@pytest.mark.parametrize("n, n_o", [(3, 1), (40, 38), (300, 298), (25, 0), (25, 5), (10, 9)])
def test_penalised_rows_solve_the_whole_criterion(model, n, n_o):
    # Against controllers.gpc.solve_criterion on the full G (QR of the whole stacked system (19)):
    # wide (few penalised rows: push-through by the SVD) and tall (every row: QR) alike.
    rng = np.random.default_rng(n + n_o)
    y, yd = np.array([-0.03, 0.01]), np.array([0.2, -0.1])
    a, b = _linear_model_at(model, y, yd)
    x = np.concatenate([y, yd])
    w = 0.05 * rng.standard_normal((n, 2))
    qy = rng.uniform(1e2, 1e4, (n, 2))
    f, g = prediction_matrices(a, b, C_OUT, n)
    want = solve_criterion(f, g, x, w, qy, np.array([1.0, 2.0]), n_o, n)
    h, p = output_markov(a, b, C_OUT, n)
    rows = np.arange(n_o, n)
    got = solve_penalised(h, p, x, rows, w[rows], qy[rows], np.array([1.0, 2.0]))
    assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max()


def test_merged_bounds_have_the_stacked_minimiser(model):
    # (28) with the outputs doubled, C -> [C; C], targets [r_a; r_b], weights [q_a; q_b], through
    # solve_criterion, against one row per output towards the weighted point.
    n = 12
    rng = np.random.default_rng(3)
    r_a = rng.uniform(-0.05, 0.0, (n, 2))
    r_b = r_a + rng.uniform(0.01, 0.03, (n, 2))
    q_a, q_b = rng.uniform(1e3, 2e3, (n, 2)), rng.uniform(1e3, 2e3, (n, 2))
    y, yd = np.array([-0.02, -0.01]), np.array([0.1, 0.05])
    a, b = _linear_model_at(model, y, yd)
    x = np.concatenate([y, yd])
    f2, g2 = prediction_matrices(a, b, np.vstack([C_OUT, C_OUT]), n)
    want = solve_criterion(f2, g2, x, np.hstack([r_a, r_b]), np.hstack([q_a, q_b]), 1.0, 0, n)
    r, q = merged_bounds(r_a, r_b, q_a, q_b)
    assert np.all((r >= r_a) & (r <= r_b))
    h, p = output_markov(a, b, C_OUT, n)
    got = solve_penalised(h, p, x, np.arange(n), r, q, 1.0)
    assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max()


def _rk4_numpy(model, x, force, h):
    def rhs(s):
        f, g = model.dynamics(s[:2], s[2:])  # eq. (5) on the numpy model
        return np.concatenate([s[2:], f + g @ force])

    k1 = rhs(x)
    k2 = rhs(x + 0.5 * h * k1)
    k3 = rhs(x + 0.5 * h * k2)
    k4 = rhs(x + h * k3)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_design_simulation_equals_rk4_on_the_numpy_model(model):
    rng = np.random.default_rng(5)
    forces = rng.uniform(-20.0, 20.0, (30, 2))
    y0, yd0 = np.array([0.01, -0.02]), np.array([0.05, 0.1])
    ys, yds, acc = simulate(model, y0, yd0, forces, 0.002, substeps=2)
    x = np.concatenate([y0, yd0])
    for k, fk in enumerate(forces):
        f, g = model.dynamics(x[:2], x[2:])
        np.testing.assert_allclose(acc[k], f + g @ fk, rtol=1e-12, atol=1e-12)
        x = _rk4_numpy(model, _rk4_numpy(model, x, fk, 0.001), fk, 0.001)
        np.testing.assert_allclose(ys[k + 1], x[:2], rtol=0, atol=1e-13)
        np.testing.assert_allclose(yds[k + 1], x[2:], rtol=0, atol=1e-12)
    y1, yd1 = design_step(model, y0, yd0, forces[0], 0.002, 2)
    np.testing.assert_array_equal(np.concatenate([y1, yd1]), np.concatenate([ys[1], yds[1]]))


def test_design_without_the_compiled_model_is_the_same(model):
    # model_terms falls back to the Python closed form when the kernel is missing.
    plain = RobotModel(model.geometry)
    plain.kernel = None
    cfg = CurveBasedConfig(t_final=0.3, ts=0.01, ts_design=0.01, check_limits=False)
    a = plan_curve_based(model, (-0.02, -0.02), (0.03, 0.01), cfg)
    b = plan_curve_based(plain, (-0.02, -0.02), (0.03, 0.01), cfg)
    np.testing.assert_allclose(b.position, a.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.force, a.force, rtol=0, atol=1e-9 * np.abs(a.force).max())
    terms = model_terms(plain, np.array([0.01, 0.02]))
    np.testing.assert_allclose(np.array(terms.g), np.array(model_terms(model, np.array([0.01, 0.02])).g), rtol=1e-12)
    for m in (model, plain):
        with pytest.raises(WorkspaceError):
            model_terms(m, np.array([2.0, 2.0]))


def test_bound_weights_follow_the_bounds():
    lo = np.array([[0.0, 0.0], [0.0, 0.01], [0.0, 0.02]])
    hi = lo + 0.1
    hi[:, 0] = [0.1, 0.1, 0.1]
    qa, qb = bound_weights(lo, hi, 1.0, 1.0)
    assert qa[2, 1] == pytest.approx(2.0) and qa[2, 0] == pytest.approx(1.0)
    const = bound_weights(np.zeros((3, 2)), np.ones((3, 2)), 5.0, 1.0)
    np.testing.assert_array_equal(const[0], const[1])


# -------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: TablePath(np.zeros((0, 2))), "m >= 1"),
        (lambda: TablePath([[0, 0], [np.inf, 0]]), "finite"),
        (lambda: plan_kinematic(TablePath([[0.0, 0.0]]), KinematicConfig()), "zero length and no rotation: give t_final"),
        (lambda: plan_kinematic(Line((0, 0), (0.1, 0)), KinematicConfig()), "give v_max and/or a_max"),
        (lambda: KinematicConfig(v_max=0.0), "v_max must be in \\(0.0, inf\\)"),
        (lambda: KinematicConfig(a_max=-1.0), "a_max must be in"),
        (lambda: KinematicConfig(order=4), "order must be 3 or 5"),
        (lambda: plan_kinematic(Line((0, 0), (0.1, 0)), KinematicConfig(v_max=0.1, t_final=0.5)), "too short"),
        (lambda: plan_kinematic(Line((0, 0), (0.1, 0)), KinematicConfig(v_initial=0.5, v_max=0.3)), "exceeds the limit"),
        (lambda: Corridor([[0.0, 0.1]], [[0.1, 0.0]], 0.01), "r_a is above r_b at sample 0, coordinate z"),
        (lambda: Line((0, 0), (np.nan, 0)), "finite"),
    ],
)
def test_bad_input_one_clear_error(make, match):
    with pytest.raises(ParameterError, match=match) as exc:
        make()
    assert "\n" not in str(exc.value)


def test_curve_based_time_too_short(model):
    with pytest.raises(ParameterError, match="too short for the drive limits"):
        plan_curve_based(model, (-0.06, -0.05), (0.07, 0.06), CurveBasedConfig(t_final=0.1))


# ------------------------------------------------------------------ user corridors (27)-(28)
CORRIDOR_TABLE = Path(__file__).parent / "data" / "corridor_table.csv"


def test_one_sided_bend_weights_differ_and_the_design_keeps_a_margin(model):
    corridor = range_space.one_sided_bend_corridor()
    q_a, q_b = bound_weights(corridor.lower, corridor.upper, 1e3, 1.0)
    # Only the floor (z lower bound) changes: in x both bounds move together, so q_a = q_b there.
    assert np.max(np.abs(q_a[:, 0] - q_b[:, 0])) < 1e-9 * 1e3
    assert np.max(q_a[:, 1]) == pytest.approx(2e3, rel=1e-12)  # qy (1 + gain) where the floor changes fastest
    assert np.all(q_b[:, 1] == 1e3)  # the ceiling is constant: qy
    traj = plan_range_space(model, (-0.08, -0.04), corridor)
    assert traj.meta["max_weight_difference"] == pytest.approx(1e3, rel=1e-12)
    assert traj.meta["corridor_margin"] > 0.005  # 8.7 mm measured, half width 15 mm
    assert traj.meta.get("qy_auto") is None


def test_shipped_bending_corridor_weights_are_equal(model):
    traj = plan_range_space(model, (-0.08, -0.08), bending_corridor(), RangeSpaceConfig(settle=0.1))
    assert traj.meta["max_weight_difference"] < 1e-9 * 1e3  # both bounds move together: q_a = q_b


def test_user_corridor_from_a_table_file(model):
    corridor = Corridor.load(CORRIDOR_TABLE)
    assert corridor.ts == 0.01 and corridor.lower.shape == (201, 2)
    lo, hi = corridor.at(np.array([0.25, 0.75]))  # linear between the rows of the file
    np.testing.assert_allclose(lo, [[-0.0575, -0.02], [-0.0325, -0.0125]], atol=1e-12)
    np.testing.assert_allclose(hi[:, 1], [0.035, 0.035], atol=1e-12)
    traj = plan_range_space(model, 0.5 * (corridor.lower[0] + corridor.upper[0]), corridor)
    assert traj.meta["max_weight_difference"] > 100.0  # the floor rises under a fixed ceiling
    assert traj.meta["corridor_margin"] > 0.005  # 12.1 mm measured


def test_corridor_table_round_trip(tmp_path):
    corridor = range_space.one_sided_bend_corridor()
    again = Corridor.load(corridor.save(tmp_path / "c.csv"))
    np.testing.assert_allclose(again.lower, corridor.lower, atol=1e-10)
    np.testing.assert_allclose(again.upper, corridor.upper, atol=1e-10)


@pytest.mark.parametrize("text, message", [
    ("t,x_lower,z_lower,x_upper\n0,0,0,1\n1,0,0,1\n", "no column 'z_upper'"),
    ("t,x_lower,z_lower,x_upper,z_upper\n0,0,0,1,1\n0,0,0,1,1\n", "times must increase strictly"),
    ("t,x_lower,z_lower,x_upper,z_upper\n0.5,0,0,1,1\n1,0,0,1,1\n", "first time must be 0 s"),
    ("t,x_lower,z_lower,x_upper,z_upper\n0,0,0,1,1\n1,0,2,1,1\n", "r_a is above r_b at sample 1, coordinate z"),
    ("t,x_lower,z_lower,x_upper,z_upper\n0,0,0,1,1\n1,0,a,1,1\n", "non-numeric"),
    ("t,x_lower,z_lower,x_upper,z_upper\n0,0,0,1,1\n", "at least 2 rows"),
])
def test_bad_corridor_tables_are_one_clear_error(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=message):
        Corridor.load(path)
    with pytest.raises(ParameterError, match="does not exist"):
        Corridor.load(tmp_path / "missing.csv")


def test_corridor_around_a_centre_with_a_width_on_each_side():
    center = plan_kinematic(polyline(np.array([(-0.05, 0.0), (0.05, 0.0)])), KinematicConfig(ts=0.01, v_max=0.2, a_max=2.0))
    corridor = Corridor.around(center, (0.01, 0.004), (0.02, 0.03))
    np.testing.assert_allclose(center.position - corridor.lower, np.tile([0.01, 0.004], (len(center), 1)), atol=1e-15)
    np.testing.assert_allclose(corridor.upper - center.position, np.tile([0.02, 0.03], (len(center), 1)), atol=1e-15)
    with pytest.raises(ParameterError, match="above must be > 0"):
        Corridor.around(center, 0.01, (0.0, 0.01))


def test_tight_fast_corridor_gets_a_larger_qy_or_an_error_naming_it(model):
    # Half width 1 mm at 0.5 m/s: qy = 1e3 leaves the corridor; 2e3 (one doubling) keeps it.
    corridor = bending_corridor(half_width=0.001, v_max=0.5)
    cfg = RangeSpaceConfig(settle=0.1)
    with pytest.raises(ParameterError, match=r"with qy = 1000 1/m: qy = 2000 keeps it inside"):
        plan_range_space(model, (-0.08, -0.08), corridor, RangeSpaceConfig(settle=0.1, auto_qy=False))
    traj = plan_range_space(model, (-0.08, -0.08), corridor, cfg)
    assert traj.meta["qy"] == 2e3 and traj.meta["qy_auto"] is True
    assert traj.meta["corridor_margin"] >= 0.0
    inside = plan_range_space(model, (-0.08, -0.08), corridor, RangeSpaceConfig(settle=0.1, qy=2e3))
    np.testing.assert_allclose(inside.position, traj.position, atol=1e-12)  # the same design as asking for qy = 2000
