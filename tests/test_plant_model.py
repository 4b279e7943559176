"""The MJCF plant, the kinematics and the model in independent coordinates, checked against
MuJoCo's own computation of the same quantities."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from sliding_star import Geometry, ModelError, Perturbation, RobotModel, WorkspaceError, load_model
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.kinematics import leg_state, null_directions
from sliding_star.builders.sliding_star_mjcf import DEFAULT_MJCF, MJCF_DIR
from sliding_star.plant.plant import Plant

RNG_SEED = 20261212


@pytest.fixture(scope="module")
def mj() -> mujoco.MjModel:
    return load_model()


@pytest.fixture(scope="module")
def model(mj: mujoco.MjModel) -> RobotModel:
    return RobotModel(Geometry.from_model(mj))


def disk_grid(radius: float = 0.12, n: int = 25) -> np.ndarray:
    xs = np.linspace(-radius, radius, n)
    pts = np.array([(x, z) for x in xs for z in xs if x * x + z * z <= radius * radius])
    return pts


def random_disk(rng: np.random.Generator, count: int, radius: float = 0.12) -> np.ndarray:
    r = radius * np.sqrt(rng.uniform(0, 1, count))
    a = rng.uniform(0, 2 * np.pi, count)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def mujoco_state(mj: mujoco.MjModel, model: RobotModel, y, yd, u=(0.0, 0.0, 0.0)) -> mujoco.MjData:
    """MjData at the closed-loop state (y, yd) with controls u, after mj_forward."""
    d = mujoco.MjData(mj)
    d.qpos[:] = model.joint_coordinates(y)
    d.qvel[:] = model.null_space(y) @ np.asarray(yd)
    d.ctrl[:] = u
    mujoco.mj_forward(mj, d)
    return d


def equality_jacobian(mj: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """Phi_s from MuJoCo: the equality rows of efc_J without the identically zero y rows."""
    jac = np.asarray(d.efc_J).reshape(-1, mj.nv)[: d.ne]
    return jac[np.abs(jac).max(axis=1) > 0]


# ------------------------------------------------------------------------------------ structure
def test_two_degrees_of_freedom_and_three_drives(mj, model):
    assert mj.nu == 3
    rng = np.random.default_rng(RNG_SEED)
    for y in [np.zeros(2), *random_disk(rng, 5)]:
        d = mujoco_state(mj, model, y, np.zeros(2))
        phi_s = equality_jacobian(mj, d)
        assert phi_s.shape == (6, 8)  # 3 connects x 3 rows, minus the 3 zero y rows
        assert mj.nv - np.linalg.matrix_rank(phi_s, tol=1e-9) == 2
        # The closed-form Phi_s equals MuJoCo's (rows ordered loop by loop, x then z).
        np.testing.assert_allclose(model.constraint_jacobian(y), phi_s, atol=1e-12)
        # R spans its null space and has identity platform rows.
        r = model.null_space(y)
        assert np.abs(phi_s @ r).max() < 1e-12
        np.testing.assert_array_equal(r[model.geometry.qadr_platform], np.eye(2))


def test_geometry_matches_the_documented_design(model):
    g = model.geometry
    np.testing.assert_allclose(g.length, 0.45, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(np.arctan2(g.e[:, 1], g.e[:, 0])) % 360, [90, 210, 330], atol=1e-7)
    # Offset 0.20 m from the ray through the origin; arm at about 26 deg to its guide at home.
    np.testing.assert_allclose(np.abs(g.e[:, 0] * g.p0[:, 1] - g.e[:, 1] * g.p0[:, 0]), 0.20, atol=1e-9)
    u = leg_state(g, np.zeros(2)).u
    angle = np.degrees(np.arccos(np.abs(np.einsum("ij,ij->i", u, g.e))))
    np.testing.assert_allclose(angle, 26.39, atol=0.01)
    np.testing.assert_allclose(g.m_carriage, 1.5)
    np.testing.assert_allclose(g.m_arm, 0.6)
    assert g.m_platform == pytest.approx(0.8)
    np.testing.assert_allclose(g.force_limit, 150.0)


# ----------------------------------------------------------------------------------- kinematics
def test_inverse_forward_round_trip_over_the_workspace_disk(model):
    worst = 0.0
    for y in disk_grid():
        model.check_workspace(y)
        y_back = model.forward_kinematics(model.inverse_kinematics(y))
        worst = max(worst, float(np.linalg.norm(y_back - y)))
    assert worst <= 1e-9, worst


def test_inverse_kinematics_closes_mujocos_loops(mj, model):
    for y in disk_grid(n=7):
        d = mujoco_state(mj, model, y, np.zeros(2))
        p = d.site("platform").xpos
        for i in (1, 2, 3):
            assert np.linalg.norm(d.site(f"arm{i}_tip").xpos - p) < 1e-12


def test_drive_jacobian_matches_finite_differences(model):
    y = np.array([0.03, -0.05])
    h = 1e-6
    fd = np.stack(
        [(model.inverse_kinematics(y + h * e) - model.inverse_kinematics(y - h * e)) / (2 * h) for e in np.eye(2)],
        axis=1,
    )
    np.testing.assert_allclose(model.drive_jacobian(y), fd, rtol=1e-8, atol=1e-8)


def test_batch_null_directions_match_the_model(model):
    ys = disk_grid(n=9)
    batch = null_directions(model.geometry, ys)
    for y, n in zip(ys, batch):
        np.testing.assert_allclose(n, model.null_direction(y), atol=1e-14)
        assert np.abs(model.drive_jacobian(y).T @ n).max() < 1e-13


def test_workspace_check_rejects_unreachable_and_singular_targets(model):
    with pytest.raises(WorkspaceError, match="outside the workspace"):
        model.check_workspace(np.array([0.6, 0.0]))
    with pytest.raises(WorkspaceError, match=r"drive2 would be at .* beyond its range"):
        model.check_workspace(np.array([0.0, 0.22]))
    # Arm 1 perpendicular to its guide (tip at the edge of its reach): the measure tends to 0.
    edge = np.array([0.25 - 1e-9, 0.0])
    assert model.conditioning(edge) < 1e-3
    with pytest.raises(WorkspaceError, match="outside the workspace"):
        model.check_workspace(edge)
    with pytest.raises(WorkspaceError, match="finite"):
        model.check_workspace(np.array([np.nan, 0.0]))
    assert model.conditioning(np.zeros(2)) == pytest.approx(1.0, abs=1e-6)  # isotropic at home
    # The usable disk of radius 0.12 m keeps well away from singularities.
    assert min(model.conditioning(y) for y in disk_grid()) > 0.6


# --------------------------------------------------------------------------------------- model
def test_model_matches_mujoco_exact_constrained_dynamics(mj, model):
    """Against MuJoCo's M(s), bias and gravity with the loops as hard constraints (KKT), the
    closed-form reduced model agrees to round-off."""
    rng = np.random.default_rng(RNG_SEED + 1)
    for y, yd, u in zip(random_disk(rng, 50), rng.uniform(-1, 1, (50, 2)), rng.uniform(-150, 150, (50, 3))):
        d = mujoco_state(mj, model, y, yd, u)
        m_full = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, d, m_full)
        np.testing.assert_allclose(model.mass_matrix(y), m_full, atol=1e-12)
        phi_s = equality_jacobian(mj, d)
        # Hard loops: Phi_s s'' = -Phi_s' s' = Phi_s R' y' (from d/dt (Phi_s R) = 0), with R'
        # by central differences of the closed-form R.
        h = 1e-6
        rd = (model.null_space(y + h * yd) - model.null_space(y - h * yd)) / (2 * h)
        tau = d.qfrc_actuator - d.qfrc_bias
        kkt = np.block([[m_full, phi_s.T], [phi_s, np.zeros((6, 6))]])
        rhs = np.concatenate([tau, phi_s @ (rd @ yd)])
        ydd_kkt = np.linalg.solve(kkt, rhs)[model.geometry.qadr_platform]
        ydd = model.acceleration(y, yd, u)
        assert np.linalg.norm(ydd - ydd_kkt) <= 1e-6 * (1 + np.linalg.norm(ydd)), (ydd, ydd_kkt)


def test_model_matches_mujoco_simulated_acceleration(mj, model):
    """MuJoCo's platform acceleration with its soft loops agrees to 1e-3 relative over 200
    random states and random drive forces.

    What remains is the constraint softness: at a consistent state MuJoCo lets a fraction
    1 - d = 1e-4 of the constraint-space acceleration through (impedance d = solimp dmin =
    0.9999, MuJoCo's upper bound), and random drive forces carry large internal (antagonistic)
    parts that load the loops without moving the platform. The absolute leak is therefore about
    1e-4 of the forces' scale, whatever the resulting acceleration; the relative error is taken
    with a floor of 1 m/s^2 on the denominator (measured: median 1.1e-4, worst 9.0e-4).
    """
    rng = np.random.default_rng(RNG_SEED + 2)
    worst = 0.0
    for y, yd, u in zip(random_disk(rng, 200), rng.uniform(-1, 1, (200, 2)), rng.uniform(-150, 150, (200, 3))):
        d = mujoco_state(mj, model, y, yd, u)
        ydd_mj = d.qacc[model.geometry.qadr_platform]
        ydd = model.acceleration(y, yd, u)
        worst = max(worst, float(np.linalg.norm(ydd - ydd_mj) / max(np.linalg.norm(ydd), 1.0)))
    assert worst <= 1e-3, worst


def test_f_vanishes_at_zero_velocity(model):
    rng = np.random.default_rng(RNG_SEED + 3)
    for y in random_disk(rng, 20):
        f, g = model.dynamics(y, np.zeros(2))
        assert np.all(f == 0.0)
        np.testing.assert_allclose(g, np.linalg.inv(model.reduced_mass(y)), rtol=1e-12)


# -------------------------------------------------------------------------- gravity compensation
GRAVITY_POINTS = np.array([[0.0, 0.0], [0.1, 0.0], [-0.08, 0.06], [0.0, -0.1], [0.05, 0.09]])


@pytest.mark.parametrize("y0", GRAVITY_POINTS.tolist())
def test_gravity_compensation_holds_the_platform(mj, model, y0):
    y0 = np.array(y0)
    u = model.distribute(y0, np.zeros(2))
    # Internal part zero, and equal to the minimum-norm solution computed independently from
    # MuJoCo: R from the null space of MuJoCo's Phi_s, gravity from qfrc_bias at rest.
    assert np.linalg.norm(model.internal_force(y0, u)) <= 1e-9
    d = mujoco_state(mj, model, y0, np.zeros(2))
    phi_s = equality_jacobian(mj, d)
    _, _, vt = np.linalg.svd(phi_s)
    basis = vt[-2:].T  # any null-space basis: the min-norm u does not depend on the choice
    rtt = basis[model.geometry.qadr_drive].T  # (R^T T), 2 x 3
    fg = basis.T @ (-d.qfrc_bias)
    u_ref = np.linalg.lstsq(rtt, -fg, rcond=None)[0]
    np.testing.assert_allclose(u, u_ref, atol=1e-9)
    # Held constant (open loop) for 2 s from rest, the platform drifts <= 0.05 mm.
    plant = Plant(mj, ts=0.002)
    plant.reset(y0)
    drift = 0.0
    for _ in range(1000):
        plant.step(u)
        drift = max(drift, float(np.linalg.norm(plant.platform_position() - y0)))
    assert drift <= 0.05e-3, drift


# ---------------------------------------------------------------------------------------- plant
def test_loop_closure_under_aggressive_motion(model):
    """10 s of a circle at 14.4 m/s^2 centripetal acceleration, computed-torque tracking on the
    true state: the largest loop-closure distance stays <= 1 um and the simulation is stable."""
    plant = Plant.from_mjcf(ts=0.002)
    assert plant.dt == 0.0005
    w, r = 12.0, 0.1

    def ref(t):
        c, s = np.cos(w * t), np.sin(w * t)
        return (np.array([r * s, r * (1 - c) - 0.05]), np.array([r * w * c, r * w * s]),
                np.array([-r * w * w * s, r * w * w * c]))

    y0, v0, _ = ref(0.0)
    plant.reset(y0, v0)
    peak_acc = 0.0
    yd_prev = plant.platform_velocity()
    for _ in range(5000):
        yr, vr, ar = ref(plant.time)
        y, yd = plant.platform_position(), plant.platform_velocity()
        f, g = model.dynamics(y, yd)
        force = np.linalg.solve(g, ar + 400.0 * (yr - y) + 40.0 * (vr - yd) - f)
        plant.step(model.distribute(y, force))
        yd_new = plant.platform_velocity()
        peak_acc = max(peak_acc, float(np.linalg.norm(yd_new - yd_prev) / plant.ts))
        yd_prev = yd_new
    assert peak_acc > 10.0
    assert plant.time == pytest.approx(10.0)
    assert plant.max_loop_violation <= 1e-6, plant.max_loop_violation
    assert np.linalg.norm(plant.platform_position() - ref(plant.time)[0]) < 1e-3


def test_forward_kinematics_agrees_with_mujoco_platform_during_simulation(model):
    plant = Plant.from_mjcf(ts=0.002)
    plant.reset([0.02, -0.03])
    rng = np.random.default_rng(RNG_SEED + 4)
    u0 = model.distribute(np.array([0.02, -0.03]), np.zeros(2))
    worst = 0.0
    for k in range(500):
        plant.step(u0 + rng.normal(0, 20, 3))
        meas = plant.measure()
        # MuJoCo's own platform point (the site), not the joint coordinates.
        site = plant.data.site("platform").xpos[[0, 2]]
        worst = max(worst, float(np.linalg.norm(meas.y - site)))
    # What is left is the loop softness (the FK closes the loops exactly, MuJoCo nearly).
    assert worst <= 2.0 * max(plant.max_loop_violation, 1e-9), (worst, plant.max_loop_violation)


def test_perturbed_plant_loads_and_the_nominal_model_is_unchanged(model):
    before = Geometry.from_model(load_model())
    p = Perturbation(payload=0.5, arm_length_delta=(0.001, 0.0, 0.0))
    plant = Plant.from_mjcf(perturbation=p, ts=0.002)
    assert plant.geometry.m_platform == pytest.approx(1.3)
    np.testing.assert_allclose(plant.geometry.length, [0.451, 0.45, 0.45], rtol=1e-12)
    plant.reset([0.0, 0.0])
    assert plant.loop_violation() < 1e-12  # started with the plant's own (true) geometry
    u = RobotModel(plant.geometry).distribute(np.zeros(2), np.zeros(2))
    for _ in range(500):
        plant.step(u)
    assert np.linalg.norm(plant.platform_position()) < 1e-4
    after = Geometry.from_model(load_model())
    for field in ("length", "m_arm", "p0"):
        np.testing.assert_array_equal(getattr(after, field), getattr(before, field))
    assert after.m_platform == before.m_platform == model.geometry.m_platform


def test_drive_saturation_and_bad_forces():
    plant = Plant.from_mjcf(ts=0.002)
    applied = plant.step(np.array([400.0, -400.0, 10.0]))
    np.testing.assert_array_equal(applied, [150.0, -150.0, 10.0])
    with pytest.raises(NumericalError, match="finite"):
        plant.step(np.array([np.nan, 0.0, 0.0]))


def test_sampling_period_must_be_a_multiple_of_the_physics_step():
    with pytest.raises(ParameterError, match="multiple"):
        Plant.from_mjcf(ts=0.0012)
    assert Plant.from_mjcf(ts=0.002).n_sub == 4


# ------------------------------------------------------------------------------------- contract
def _variant(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    text = (MJCF_DIR / "sliding_star.xml").read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "robot.xml"
    path.write_text(text)
    return path


def test_mjcf_missing_a_contracted_name_fails_with_one_clear_message(tmp_path):
    path = _variant(
        tmp_path,
        ('joint name="drive2"', 'joint name="slider2"'),
        ('joint="drive2"', 'joint="slider2"'),
        ('connect name="loop3"', 'connect name="closure3"'),
    )
    with pytest.raises(ModelError) as err:
        load_model(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert str(path) in msg and "joint 'drive2'" in msg and "equality 'loop3'" in msg


def test_mjcf_with_the_wrong_number_of_drives_fails(tmp_path):
    path = _variant(tmp_path, ('<motor name="drive3" class="drive" joint="drive3"/>', ""))
    with pytest.raises(ModelError, match="actuator 'drive3'.*exactly 3 drives"):
        load_model(path)


def test_missing_and_broken_mjcf_files(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "nope.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="cannot parse"):
        load_model(bad)


def test_scene_includes_the_robot():
    assert DEFAULT_MJCF.name == "scene.xml"
    m = load_model(DEFAULT_MJCF)
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0
    assert load_model(MJCF_DIR / "sliding_star.xml").nv == m.nv
