"""The planners on any robot: the kinematic rotation (20)-(23) against its closed forms, platform
coordinates of trajectories, and the dynamic designs (25)-(28) on generic models with k outputs
and nu drives (Sliding Star's generic model against its closed form, star4, rotary_platform).

Closed forms of the rest-to-rest time laws (tau = t / T, psi the rotation (20)):

* order 3 (cubic acceleration (22), a(0) = a(T) = 0): psi(tau) = psi (10 tau^3 - 15 tau^4 + 6 tau^5),
  rate 30 psi / T tau^2 (1 - tau)^2 (peak 15 psi / (8 T)), acceleration
  60 psi / T^2 tau (1 - tau) (1 - 2 tau) (peak 10 psi / (sqrt(3) T^2));
* order 5 (also zero jerk at both ends): psi(tau) = psi (35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7),
  rate 140 psi / T tau^3 (1 - tau)^3 (peak 35 psi / (16 T)), acceleration
  420 psi / T^2 tau^2 (1 - tau)^2 (1 - 2 tau) (peak 84 sqrt(5) / 25 psi / T^2).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sliding_star.planners import (
    Corridor,
    CurveBasedConfig,
    KinematicConfig,
    Line,
    RangeSpaceConfig,
    Trajectory,
    inverse_dynamics,
    plan_curve_based,
    plan_kinematic,
    plan_range_space,
)
from sliding_star.planners.dynamic import check_point, linear_model, model_terms
from sliding_star import ParameterError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.model.closed_form import RobotModel

ROBOTS = Path(__file__).resolve().parents[1] / "mjcf" / "robots"


@pytest.fixture(scope="module")
def models() -> dict:
    """The generic models of the generated robots and Sliding Star's closed form of the same MJCF."""
    out = {name: GenericModel.from_mjcf(ROBOTS / f"{name}.xml") for name in ("sliding_star", "star4", "rotary_platform")}
    out["closed"] = RobotModel.from_mjcf(ROBOTS / "sliding_star.xml")
    return out


# ---------------------------------------------------------------- kinematic rotation (20)-(23)
def _closed_form(order: int, psi: float, T: float, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if order == 3:
        return (psi * (10 * tau**3 - 15 * tau**4 + 6 * tau**5), 30 * psi / T * tau**2 * (1 - tau) ** 2,
                60 * psi / T**2 * tau * (1 - tau) * (1 - 2 * tau))
    return (psi * (35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7), 140 * psi / T * tau**3 * (1 - tau) ** 3,
            420 * psi / T**2 * tau**2 * (1 - tau) ** 2 * (1 - 2 * tau))


PEAK_RATE = {3: 15.0 / 8.0, 5: 35.0 / 16.0}  # times psi / T
PEAK_ACCELERATION = {3: 10.0 / math.sqrt(3.0), 5: 84.0 * math.sqrt(5.0) / 25.0}  # times psi / T^2


@pytest.mark.parametrize("order", [3, 5])
@pytest.mark.parametrize("psi0, psi1", [(0.1, 0.5), (0.4, -0.3)])
def test_rotation_time_law_equals_its_closed_form(order, psi0, psi1):
    T = 0.8
    tr = plan_kinematic(Line((0.01, 0.02), (0.01, 0.02)),
                        KinematicConfig(ts=0.002, order=order, t_final=T, psi_initial=psi0, psi_final=psi1))
    psi = psi1 - psi0  # eq. (20)
    tau = (tr.t - tr.t[0]) / T
    ref = _closed_form(order, psi, T, tau)
    for got, want, scale in zip((tr.psi - psi0, tr.psi_rate, tr.psi_acceleration), ref,
                                (abs(psi), abs(psi) / T, abs(psi) / T**2)):
        assert np.abs(got - want).max() <= 1e-11 * scale  # rounding of the solved coefficients (22)
    # The peak rate at tau = 1/2 (a sample), the peak acceleration between samples.
    assert np.abs(tr.psi_rate).max() == pytest.approx(PEAK_RATE[order] * abs(psi) / T, rel=1e-12)
    assert np.abs(tr.psi_acceleration).max() <= PEAK_ACCELERATION[order] * abs(psi) / T**2 * (1 + 1e-12)
    # Boundary values exactly; the zero-length path holds its point.
    assert (tr.psi[0], tr.psi[-1]) == (psi0, psi1)
    assert (tr.psi_rate[0], tr.psi_rate[-1], tr.psi_acceleration[0], tr.psi_acceleration[-1]) == (0.0, 0.0, 0.0, 0.0)
    np.testing.assert_array_equal(tr.position, np.tile([0.01, 0.02], (len(tr), 1)))
    assert tr.meta["rotation"] == pytest.approx(psi, abs=1e-15)


@pytest.mark.parametrize("order", [3, 5])
def test_final_time_from_the_rotation_alone_is_time_optimal(order):
    """Rest to rest the peaks scale as psi / T and psi / T^2: T = max(c_w psi / omega_max,
    sqrt(c_a psi / alpha_max)) rounded up to Ts, one limit reached."""
    psi, ts = -0.7, 0.001
    for omega_max, alpha_max in ((1.3, 100.0), (100.0, 7.0)):
        cfg = KinematicConfig(ts=ts, order=order, psi_initial=0.2, psi_final=0.2 + psi, omega_max=omega_max,
                              alpha_max=alpha_max)
        tr = plan_kinematic(Line((0.0, 0.0), (0.0, 0.0)), cfg)
        exact = max(PEAK_RATE[order] * abs(psi) / omega_max, math.sqrt(PEAK_ACCELERATION[order] * abs(psi) / alpha_max))
        assert tr.duration == pytest.approx(math.ceil(exact / ts) * ts, abs=1e-12)
        assert tr.meta["final_time_from"] == "limits (time-optimal)"
        rate, acc = tr.meta["peak_rotation_rate"], tr.meta["peak_rotation_acceleration"]
        assert rate <= omega_max * (1 + 1e-9) and acc <= alpha_max * (1 + 1e-9)
        assert max(rate / omega_max, acc / alpha_max) >= 0.99


def test_path_and_rotation_share_the_higher_time():
    # A path without limits follows the rotation's time; a rotation without limits follows the path's.
    line = Line((-0.02, 0.0), (0.03, 0.01))
    by_rotation = plan_kinematic(line, KinematicConfig(ts=0.002, order=3, psi_final=0.5, omega_max=1.0))
    assert by_rotation.duration == pytest.approx(math.ceil(15 / 8 * 0.5 / 1.0 / 0.002) * 0.002, abs=1e-12)
    np.testing.assert_allclose(by_rotation.position[-1], line.end, atol=1e-15)
    by_path = plan_kinematic(line, KinematicConfig(ts=0.002, order=3, v_max=0.2, psi_final=0.5))
    assert by_path.duration == pytest.approx(math.ceil(15 / 8 * line.length / 0.2 / 0.002) * 0.002, abs=1e-12)
    assert by_path.psi[-1] == 0.5
    # Both limited: the higher time; the rotation's limit binds here.
    both = plan_kinematic(line, KinematicConfig(ts=0.002, order=3, v_max=0.2, psi_final=0.5, omega_max=1.0))
    assert both.duration == max(by_rotation.duration, by_path.duration) == by_rotation.duration


def test_negative_rotation_boundary_rates_eq21():
    # t2 = 2 psi / (omega_i + omega_f) (21) for a rotation in the negative sense; rates in its sense.
    tr = plan_kinematic(Line((0.0, 0.0), (0.0, 0.0)),
                        KinematicConfig(ts=0.001, order=3, psi_initial=0.3, psi_final=-0.5, omega_initial=1.0,
                                        omega_final=3.0, alpha_initial=2.0))
    assert tr.duration == pytest.approx(2 * 0.8 / 4.0, abs=1e-12)
    assert tr.meta["final_time_from"] == "boundary velocities (21)"
    assert (tr.psi[0], tr.psi[-1], tr.psi_rate[0], tr.psi_rate[-1]) == (0.3, -0.5, -1.0, -3.0)
    assert tr.psi_acceleration[0] == -2.0
    # The samples next to the ends continue the boundary values (the law meets them, not only the copy).
    assert abs(tr.psi_rate[1] - (-1.0 - 2.0 * 0.001)) < 1e-4
    assert abs(np.diff(tr.psi[:2])[0] / 0.001 - (-1.0)) < 2e-3


@pytest.mark.parametrize(
    "config, match",
    [
        (KinematicConfig(psi_final=0.5), "rotation speeds are both zero.*give omega_max and/or alpha_max"),
        (KinematicConfig(psi_final=0.5, omega_initial=2.0, omega_max=1.0), "boundary rotation speed 2 exceeds the limit 1"),
        (KinematicConfig(psi_final=-0.5, omega_final=2.0, omega_max=1.0), "boundary rotation speed 2 exceeds the limit 1"),
        (KinematicConfig(psi_final=0.5, omega_max=1.0, t_final=0.2), "too short or incompatible: peak rotation speed"),
        (KinematicConfig(psi_final=0.5, alpha_max=1.0, t_final=0.5), "too short or incompatible: peak rotation acceleration"),
    ],
)
def test_rotation_limits_one_clear_error(config, match):
    with pytest.raises(ParameterError, match=match) as exc:
        plan_kinematic(Line((0.0, 0.0), (0.0, 0.0)), config)
    assert "\n" not in str(exc.value)


# ------------------------------------------------------------------------ platform coordinates
def _turning() -> Trajectory:
    return plan_kinematic(Line((-0.02, 0.01), (0.03, -0.01)),
                          KinematicConfig(ts=0.01, t_final=0.2, psi_initial=0.1, psi_final=0.4))


def test_platform_coordinates_in_the_robot_order():
    tr = _turning()
    pos, vel, acc = tr.platform(("x", "z", "phi"))
    np.testing.assert_array_equal(pos, np.column_stack([tr.position, tr.psi]))
    np.testing.assert_array_equal(vel, np.column_stack([tr.velocity, tr.psi_rate]))
    np.testing.assert_array_equal(acc, np.column_stack([tr.acceleration, tr.psi_acceleration]))
    np.testing.assert_array_equal(tr.platform(("phi", "z", "x"))[0], pos[:, ::-1])
    back = Trajectory.from_platform(tr.t, ("phi", "z", "x"), pos[:, ::-1], vel[:, ::-1], acc[:, ::-1])
    for f in ("position", "velocity", "acceleration", "psi", "psi_rate", "psi_acceleration"):
        np.testing.assert_array_equal(getattr(back, f), getattr(tr, f))
    # The window a 3-DOF controller sees: (N, 3), the last sample held.
    n = len(tr)
    w = tr.window(n - 3, 5, ("x", "z", "phi"))
    assert w.position.shape == w.velocity.shape == w.acceleration.shape == (5, 3)
    np.testing.assert_array_equal(w.position[0], pos[n - 2])
    np.testing.assert_array_equal(w.position[1:], np.repeat(pos[-1:], 4, axis=0))
    np.testing.assert_array_equal(w.acceleration, acc[[n - 2] + [n - 1] * 4])
    # Without rotation the 2-D window is the old one.
    flat = plan_kinematic(Line((0, 0), (0.05, 0.02)), KinematicConfig(ts=0.01, t_final=0.1))
    np.testing.assert_array_equal(flat.window(2, 4).position, flat.window(2, 4, ("x", "z")).position)
    np.testing.assert_array_equal(flat.platform(("x", "z"))[1], flat.velocity)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: plan_kinematic(Line((0, 0, 0), (0.1, 0, 0.1)), KinematicConfig(ts=0.01, t_final=0.2)).platform(("x", "z")),
         "a 3-D trajectory \\(x, y, z\\) is a path in space, not platform coordinates \\(x, z\\)"),
        (lambda: plan_kinematic(Line((0, 0), (0.1, 0)), KinematicConfig(ts=0.01, t_final=0.2)).window(0, 3, ("x", "z", "phi")),
         "include the orientation phi, but the trajectory has no rotation psi"),
        (lambda: _turning().platform(("x", "z")), "turns the platform \\(psi up to 0.4 rad\\), but the platform coordinates \\(x, z\\)"),
        (lambda: _turning().platform(("x", "y")), "a 2-D trajectory \\(x, z\\) lies in a plane, the platform coordinates "
         "\\(x, y\\) are in space"),
        (lambda: _turning().platform(("x", "w")), "distinct names among"),
        (lambda: _turning().window(0, 2, ("x", "x")), "distinct names among"),
        (lambda: Trajectory.from_platform([0.0], ("x", "phi"), [[0, 0]], [[0, 0]], [[0, 0]]), "needs the platform coordinates x and z"),
        (lambda: Trajectory(t=[0.0], position=[[0, 0]], velocity=[[0, 0]], acceleration=[[0, 0]], force=[[0, 0, 0]]),
         "\\(1, 3\\) needs psi"),
    ],
)
def test_platform_mismatch_one_clear_error(make, match):
    with pytest.raises(ParameterError, match=match) as exc:
        make()
    assert "\n" not in str(exc.value)


# --------------------------------------------------------------------------- dynamic designs
def _reproduces_acceleration(model, traj: Trajectory) -> float:
    """Largest |model.acceleration(y, y', u) - y''| over the samples, relative to max |y''|."""
    pos, vel, acc = traj.platform(model.output_names)
    err = max(np.abs(model.acceleration(p, v, u) - a).max() for p, v, a, u in zip(pos, vel, acc, traj.drive_force))
    return float(err / np.abs(acc).max())


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_generic_designs_equal_the_closed_form(models):
    """On the same MJCF the generic model and the closed form agree to 1e-12 (an independent
    check of the inputs), and so the designs agree to 1e-8 relative (measured: ~3e-11)."""
    gm, closed = models["sliding_star"], models["closed"]
    y, yd = np.array([-0.02, 0.01]), np.array([0.2, -0.1])
    f, g = gm.dynamics(y, yd)
    f_ref, g_ref = closed.dynamics(y, yd)
    assert _relative(f, f_ref) <= 1e-12 and _relative(g, g_ref) <= 1e-12
    a, b = linear_model(gm, y, yd, 0.01), linear_model(closed, y, yd, 0.01)
    assert _relative(a[0], b[0]) <= 1e-12 and _relative(a[1], b[1]) <= 1e-12
    cfg = CurveBasedConfig(t_final=0.3, ts=0.01, ts_design=0.01)
    corridor = Corridor.along(Line((-0.03, -0.02), (0.03, 0.02)), 0.01, 0.3, 2.0)
    rcfg = RangeSpaceConfig(ts=0.01, settle=0.1)
    for make in (lambda m: plan_curve_based(m, (-0.02, -0.02), (0.03, 0.01), cfg),
                 lambda m: plan_range_space(m, (-0.03, -0.02), corridor, rcfg)):
        got, want = make(gm), make(closed)
        for field in ("position", "velocity", "acceleration", "force", "drive_force"):
            assert _relative(getattr(got, field), getattr(want, field)) <= 1e-8, field
        assert got.meta["drive_units"] == ["N", "N", "N"]


def test_curve_based_on_star4_and_the_rotary_platform(models):
    for name, start, end in (("star4", (-0.04, -0.03), (0.05, 0.04)),
                             ("rotary_platform", (-0.03, -0.02, -0.15), (0.04, 0.03, 0.2))):
        m = models[name]
        tr = plan_curve_based(m, start, end, CurveBasedConfig(t_final=0.4, ts=0.01, ts_design=0.01))
        assert tr.drive_force.shape == (len(tr), m.n_drives) and tr.force.shape == (len(tr), m.n_outputs)
        assert np.all(np.abs(tr.drive_force) <= m.force_limit[None, :])
        assert _reproduces_acceleration(m, tr) <= 1e-9
        pos = tr.platform(m.output_names)[0]
        np.testing.assert_allclose(pos[0], start, atol=0)
        np.testing.assert_allclose(pos[-1], end, atol=1e-4)  # the design's end accuracy (~1e-5)
        assert tr.meta["outputs"] == list(m.output_names)
    assert tr.meta["end_orientation_error"] <= 1e-4 and tr.meta["drive_units"] == ["N m"] * 4


def test_range_space_on_star4_and_its_refusal_on_a_turning_platform(models):
    corridor = Corridor.along(Line((-0.04, -0.03), (0.04, 0.02)), 0.01, 0.3, 2.0)
    m = models["star4"]
    tr = plan_range_space(m, (-0.04, -0.03), corridor, RangeSpaceConfig(ts=0.01, settle=0.1))
    assert tr.meta["corridor_margin"] >= 0.0 and np.all(corridor.contains(tr))
    assert np.all(np.abs(tr.drive_force) <= m.force_limit[None, :])
    assert _reproduces_acceleration(m, tr) <= 1e-9
    with pytest.raises(ParameterError, match="corridor bounds \\(x, z\\), but rotary_platform has the platform "
                                             "coordinates \\(x, z, phi\\)"):
        plan_range_space(models["rotary_platform"], (0.0, 0.0), corridor)


def test_inverse_dynamics_of_a_turning_trajectory(models):
    m = models["rotary_platform"]
    tr = plan_kinematic(Line((-0.03, -0.02), (0.04, 0.03)),
                        KinematicConfig(ts=0.02, v_max=0.3, a_max=3.0, psi_initial=-0.15, psi_final=0.2))
    force, drive = inverse_dynamics(m, tr)
    assert force.shape == (len(tr), 3) and drive.shape == (len(tr), 4)
    pos, vel, acc = tr.platform(m.output_names)
    err = max(np.abs(m.acceleration(p, v, u) - a).max() for p, v, a, u in zip(pos, vel, acc, drive))
    assert err <= 1e-9 * np.abs(acc).max()
    np.testing.assert_allclose(drive, [m.distribute(p, f) for p, f in zip(pos, force)], rtol=0, atol=1e-12)


def test_generic_design_errors_name_the_coordinates_and_units(models, tmp_path):
    m = models["rotary_platform"]
    with pytest.raises(ParameterError, match="must be a finite point \\(x, z, phi\\) in \\(m, m, rad\\)"):
        check_point(m, (0.0, 0.0), "curve-based start")
    with pytest.raises(ParameterError, match="too short for the drive limits: drive\\d would need .* N m at sample"):
        plan_curve_based(m, (-0.03, -0.02, -0.3), (0.04, 0.03, 0.3), CurveBasedConfig(t_final=0.06, ts=0.01, ts_design=0.01))
    terms = model_terms(m, np.array([0.01, 0.0, 0.1]))
    np.testing.assert_allclose(terms.distribute(np.zeros(3)), m.distribute(np.array([0.01, 0.0, 0.1]), np.zeros(3)),
                               rtol=0, atol=1e-12)  # gravity compensation, eq. (6)
    # A design of a turning platform saves and loads with its moment and four drive torques.
    tr = plan_curve_based(m, (0.0, 0.0, 0.0), (0.01, 0.0, 0.05), CurveBasedConfig(t_final=0.1, ts=0.01, ts_design=0.01))
    for suffix in (".csv", ".npz"):
        back = Trajectory.load(tr.save(tmp_path / f"design{suffix}"))
        for f in ("position", "psi", "force", "drive_force"):
            np.testing.assert_array_equal(getattr(back, f), getattr(tr, f))
    header = (tmp_path / "design.csv").read_text().splitlines()[2]
    assert "Mphi [N m]" in header and "u4 [N m]" in header
