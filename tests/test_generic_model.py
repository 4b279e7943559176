"""The generic model in independent coordinates against MuJoCo and against Sliding Star's closed form,
on every robot of the generated family."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from sliding_star.builders import generators as robots
from sliding_star.errors import ModelError, NumericalError, ParameterError, WorkspaceError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.builders.sliding_star_mjcf import MJCF_DIR, load_model
from sliding_star.model.closed_form import RobotModel

RNG_SEED = 16
#: Platform coordinates of each robot.
DOF = {"sliding_star": 2, "star4": 2, "rotary_platform": 3, "delta4": 3}
#: Impedances at which MuJoCo's soft loops are evaluated to extrapolate to rigid loops.
IMPEDANCES = (0.9999, 0.9998, 0.9997)


@pytest.fixture(scope="module", params=list(robots.ROBOTS))
def robot(request):
    model = robots.build_model(request.param)
    return request.param, model, GenericModel(model, request.param)


@pytest.fixture(scope="module")
def shipped():
    model = load_model()
    return model, GenericModel(model), RobotModel.from_mjcf()


def random_states(gm: GenericModel, rng, count: int):
    """Platform positions in a disk of 0.06 m (orientation within +-0.2 rad; in space: a ball of
    0.06 m), velocities, drive inputs."""
    k = gm.platform_index.size
    for _ in range(count):
        y = np.zeros(k)
        angle, radius = rng.uniform(0, 2 * np.pi), 0.06 * np.sqrt(rng.uniform())
        y[:2] = radius * np.array([np.cos(angle), np.sin(angle)])
        yd = rng.uniform(-0.5, 0.5, k)
        if "phi" in gm.output_names:
            y[2] = rng.uniform(-0.2, 0.2)
        elif k == 3:  # in space
            direction = rng.normal(size=3)
            y[:] = 0.06 * rng.uniform() ** (1 / 3) * direction / np.linalg.norm(direction)
        u = rng.uniform(-1, 1, gm.model.nu) * gm.model.actuator_ctrlrange[:, 1]
        yield y, yd, u


def rigid_mujoco_acceleration(models, s, sd, u, platform_index) -> np.ndarray:
    """MuJoCo's platform acceleration (mj_forward) extrapolated to rigid loops.

    MuJoCo's loops are soft: with impedance d it lets a fraction of order eps = (1 - d) / d of
    the constraint-space acceleration through (1e-4 at d = 0.9999, MuJoCo's upper bound). The
    acceleration is a smooth (rational) function of eps; a quadratic through three impedances
    evaluated at eps = 0 leaves an error of order eps^3 ~ 1e-12.
    """
    eps = np.array([(1 - d) / d for d in IMPEDANCES])
    acc = []
    for m in models:
        data = mujoco.MjData(m)
        data.qpos[:], data.qvel[:], data.ctrl[:] = s, sd, u
        mujoco.mj_forward(m, data)
        acc.append(data.qacc[platform_index].copy())
    return np.linalg.solve(np.vander(eps, 3, increasing=True), np.array(acc))[0]


def with_impedance(model: mujoco.MjModel, d: float) -> mujoco.MjModel:
    """A copy of the model whose loops have impedance d (solimp dmin = dmax = d)."""
    other = copy.copy(model)
    other.eq_solimp[:, 0:2] = d
    return other


# ------------------------------------------------------------------------------------ structure
def test_degrees_of_freedom_from_mujoco_equal_the_platform_coordinates(robot):
    name, model, gm = robot
    rng = np.random.default_rng(RNG_SEED)
    assert len(gm.platform_names) == DOF[name]
    for y, _, _ in random_states(gm, rng, 5):
        s = gm.joint_coordinates(y)
        assert np.abs(gm.loop_residual(s)).max() <= 1e-13
        assert gm.degrees_of_freedom(s) == DOF[name]  # nv - rank Phi_s
        r = gm.null_space_at(s)
        assert np.abs(gm.constraint_jacobian_at(s) @ r).max() <= 1e-12
        np.testing.assert_array_equal(r[gm.platform_index], np.eye(DOF[name]))
        # Redundancy: the drives span the platform's forces (rank R^T T = DOF < nu).
        assert np.linalg.matrix_rank(gm.terms_at(s, np.zeros(model.nv)).drive_map, tol=1e-6) == DOF[name]
    assert model.nu > DOF[name]


def test_generated_sliding_star_is_the_shipped_one(shipped):
    ref = shipped[0]
    gen = robots.build_model("sliding_star")
    for field in ("body_pos", "body_quat", "body_mass", "body_inertia", "body_ipos", "body_iquat",
                  "jnt_axis", "jnt_pos", "qpos0", "jnt_range", "actuator_gear", "actuator_ctrlrange",
                  "site_pos", "eq_solref", "eq_solimp"):
        np.testing.assert_allclose(getattr(gen, field), getattr(ref, field), atol=1e-8, err_msg=field)
    for field in ("timestep", "integrator", "solver", "tolerance", "iterations", "disableflags"):
        assert getattr(gen.opt, field) == getattr(ref.opt, field), field


def test_written_mjcf_files_load_with_the_contract(tmp_path):
    for params in robots.ROBOTS.values():
        _, scene = robots.write_mjcf(params, tmp_path)
        gm = GenericModel.from_mjcf(scene)
        assert gm.degrees_of_freedom() == DOF[params.name]
        shipped = GenericModel.from_mjcf(MJCF_DIR / "robots" / f"{params.name}_scene.xml")
        np.testing.assert_allclose(shipped.model.qpos0, gm.model.qpos0, atol=1e-6)


def test_contract_and_parameters_are_checked(tmp_path):
    bad = tmp_path / "open.xml"
    bad.write_text('<mujoco><worldbody><body><joint name="a" type="slide"/><geom size="0.1"/></body>'
                   "</worldbody></mujoco>")
    with pytest.raises(ModelError, match="no platform joint.*no actuator.*connect, weld or joint"):
        GenericModel.from_mjcf(bad)
    with pytest.raises(ModelError, match="not found"):
        GenericModel.from_mjcf(tmp_path / "missing.xml")
    with pytest.raises(ParameterError, match="offset"):
        robots.PrismaticStar(offset=0.5)
    with pytest.raises(ParameterError, match="cannot span"):
        robots.RotaryPlatform(upper_length=0.1, lower_length=0.1)
    with pytest.raises(ModelError, match="unknown robot"):
        robots.build_model("hexapod")


def test_kinematics_round_trip(robot):
    _, _, gm = robot
    rng = np.random.default_rng(RNG_SEED + 1)
    for y, _, _ in random_states(gm, rng, 5):
        q = gm.inverse_kinematics(y)
        np.testing.assert_allclose(gm.forward_kinematics(q), y, atol=1e-12)


# ------------------------------------------------------------------------------------- dynamics
def test_rdot_term_against_a_difference_of_r(robot):
    """R' y' against a central difference of R along the motion (an independent computation)."""
    _, _, gm = robot
    rng = np.random.default_rng(RNG_SEED + 2)
    h = 1e-5
    for y, yd, _ in random_states(gm, rng, 3):
        t = gm.terms(y, yd)
        r_plus = gm.null_space_at(gm.joint_coordinates(y + h * yd, t.s))
        r_minus = gm.null_space_at(gm.joint_coordinates(y - h * yd, t.s))
        ref = (r_plus - r_minus) / (2 * h) @ yd
        assert np.abs(t.rdot_yd - ref).max() <= 1e-6 * max(1.0, np.abs(ref).max())


def test_generic_model_matches_mujoco_constrained_dynamics(robot):
    """y'' of the model (5) against MuJoCo's mj_forward with the same drive inputs, 1e-6 relative
    (denominator floored at 1 m/s^2 [or rad/s^2]) at 200 random states."""
    _, model, gm = robot
    models = [with_impedance(model, d) for d in IMPEDANCES]
    rng = np.random.default_rng(RNG_SEED + 3)
    worst = 0.0
    for y, yd, u in random_states(gm, rng, 200):
        t = gm.terms(y, yd)
        ydd = gm.acceleration_of(t, u)
        ref = rigid_mujoco_acceleration(models, t.s, t.sd, u, gm.platform_index)
        worst = max(worst, float(np.linalg.norm(ydd - ref) / max(np.linalg.norm(ref), 1.0)))
    assert worst <= 1e-6, worst


def test_distribution_has_no_internal_force(robot):
    _, _, gm = robot
    rng = np.random.default_rng(RNG_SEED + 4)
    for y, _, u in random_states(gm, rng, 5):
        force = u[: gm.platform_index.size]
        t = gm.terms(y, np.zeros_like(y))
        drive = gm.distribute_with(t, force)
        np.testing.assert_allclose(t.gravity_force + t.drive_map @ drive, force, atol=1e-9)  # eq. (4)
        assert np.linalg.norm(gm.internal_force(y, drive)) <= 1e-9
        # Any other solution of (4) differs by an internal force and has a larger norm.
        other = drive + gm.internal_force(y, u)
        np.testing.assert_allclose(t.drive_map @ other, t.drive_map @ drive, atol=1e-9)
        assert np.linalg.norm(other) >= np.linalg.norm(drive)


def test_generic_model_matches_sliding_star_closed_form(shipped):
    _, gm, closed = shipped
    rng = np.random.default_rng(RNG_SEED + 5)
    for y, yd, u in random_states(gm, rng, 20):
        t = gm.terms(y, yd)
        np.testing.assert_allclose(t.r, closed.null_space(y), atol=1e-9)
        f, g = gm.dynamics(y, yd)
        f_ref, g_ref = closed.dynamics(y, yd)
        assert np.abs(f - f_ref).max() <= 1e-9 * max(1.0, np.abs(f_ref).max())
        assert np.abs(g - g_ref).max() <= 1e-9 * np.abs(g_ref).max()
        np.testing.assert_allclose(t.gravity_force, closed.gravity_force(y), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(gm.distribute(y, u[:2]), closed.distribute(y, u[:2]), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(gm.inverse_kinematics(y), closed.inverse_kinematics(y), atol=1e-12)


# --------------------------------------------------------------------------------- simulations
def circle_references(gm: GenericModel, radius: float, period: float, samples: int = 400):
    """Drive positions and velocities (samples, nu) along a circle from home (and a turn of 0.3 rad)."""
    k = gm.platform_index.size
    w = 2 * np.pi / period
    ts = np.arange(samples) * period / samples
    path = np.zeros((samples, k))
    path[:, 0], path[:, 1] = radius * (np.cos(w * ts) - 1), radius * np.sin(w * ts)
    if k == 3:
        path[:, 2] = 0.3 * np.sin(w * ts)
    s, guess = [], None
    for y in path:
        guess = gm.joint_coordinates(y, guess)
        s.append(guess)
    q = np.array(s)[:, gm.drive_index]
    qd = (np.roll(q, -1, 0) - np.roll(q, 1, 0)) / (2 * period / samples)
    return q, qd


def loop_closure_of_motion(gm: GenericModel, duration: float) -> float:
    """Largest loop-closure error [m] of a drive-PD motion along a fast circle in MuJoCo.

    Circle of 0.1 m radius in 0.52 s (14.6 m/s^2 centripetal) for the 2-DOF robots; 0.05 m in
    0.45 s (9.7 m/s^2) with the platform turning +-0.3 rad for the 3-DOF one; 1 s ramp from home.
    """
    m, k = gm.model, gm.platform_index.size
    radius, period = (0.1, 0.52) if k == 2 else (0.05, 0.45)
    q_ref, qd_ref = circle_references(gm, radius, period)
    kp, kd = (2e4, 300.0) if k == 2 else (2e3, 30.0)
    hold = gm.distribute(np.zeros(k), np.zeros(k))
    q_home = m.qpos0[gm.drive_index]
    d = mujoco.MjData(m)
    worst = 0.0
    for _ in range(int(round(duration / m.opt.timestep))):
        ramp = min(1.0, d.time)
        j = int(round(d.time / (period / len(q_ref)))) % len(q_ref)
        u = hold + kp * (q_home + ramp * (q_ref[j] - q_home) - d.qpos[gm.drive_index])
        u += kd * (ramp * qd_ref[j] - d.qvel[gm.drive_index])
        d.ctrl[:] = np.clip(u, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.linalg.norm(np.reshape(d.efc_pos[: d.ne], (-1, 3)), axis=1).max()))
    return worst


def test_loop_closure_of_an_aggressive_motion(robot):
    _, _, gm = robot
    assert loop_closure_of_motion(gm, 2.0) <= 1e-6


def test_gravity_hold_by_the_distribution(robot):
    """Drive inputs of eq. (6) with F = 0, held constant for 2 s from rest at home: drift <= 0.05 mm."""
    _, model, gm = robot
    k = gm.platform_index.size
    d = mujoco.MjData(model)
    d.ctrl[:] = gm.distribute(np.zeros(k), np.zeros(k))
    drift = 0.0
    for _ in range(int(round(2.0 / model.opt.timestep))):
        mujoco.mj_step(model, d)
        drift = max(drift, float(np.linalg.norm(d.qpos[gm.platform_index[:2]])))
    assert drift <= 0.05e-3, drift
    if k == 3:
        assert abs(d.qpos[gm.platform_index[2]]) <= 1e-4  # orientation [rad]


def test_unreachable_platform_position_is_reported(robot):
    _, _, gm = robot
    far = np.zeros(gm.platform_index.size)
    far[0] = 2.0  # beyond every leg's reach
    with pytest.raises(NumericalError, match="platform position"):
        gm.joint_coordinates(far)


def test_f_vanishes_at_rest(robot):
    _, _, gm = robot
    rng = np.random.default_rng(RNG_SEED + 6)
    for y, _, _ in random_states(gm, rng, 3):
        f, g = gm.dynamics(y, np.zeros_like(y))
        assert np.all(f == 0.0)
        np.testing.assert_allclose(g @ gm.terms(y, np.zeros_like(y)).reduced_mass, np.eye(y.size), atol=1e-9)


def test_damping_springs_and_armature_follow_mujoco():
    """Passive forces and armature enter the model as MuJoCo has them: 4-drive star with damped,
    armatured drives and sprung arms, against MuJoCo extrapolated to rigid loops (1e-6)."""
    model = robots.build_model("star4")
    gm0 = GenericModel(model)
    model.dof_damping[gm0.drive_index] = 8.0       # N s/m
    model.dof_armature[gm0.drive_index] = 0.2      # kg
    arms = np.setdiff1d(np.arange(model.nv), np.concatenate([gm0.drive_index, gm0.platform_index]))
    model.jnt_stiffness[arms] = 3.0                # N m/rad about the home angles
    gm = GenericModel(model)
    models = [with_impedance(model, d) for d in IMPEDANCES]
    rng = np.random.default_rng(RNG_SEED + 7)
    for y, yd, u in random_states(gm, rng, 10):
        t = gm.terms(y, yd)
        ref = rigid_mujoco_acceleration(models, t.s, t.sd, u, gm.platform_index)
        assert np.linalg.norm(gm.acceleration_of(t, u) - ref) <= 1e-6 * max(np.linalg.norm(ref), 1.0)
    # The springs load the drives at rest away from home: F_g differs from the spring-free model.
    y = np.array([0.04, -0.03])
    plain = GenericModel(robots.build_model("star4"))
    assert np.linalg.norm(gm.gravity_force(y) - plain.gravity_force(y)) > 0.1


def test_phi_dot_from_accelerations_against_the_difference(robot):
    """Phi_s' s' from the connected points' bias accelerations against the fourth-order
    difference of MuJoCo's Phi_s (truncation and rounding ~1e-13): 1e-9 relative."""
    _, _, gm = robot
    rng = np.random.default_rng(RNG_SEED + 8)
    for y, yd, _ in random_states(gm, rng, 10):
        s = gm.joint_coordinates(y)
        sd = gm.null_space_at(s) @ (yd * 4.0)
        ref = gm.phi_dot_sd_difference(s, sd)
        assert np.abs(gm.phi_dot_sd(s, sd) - ref).max() <= 1e-9 * np.abs(ref).max()


def test_evaluate_agrees_with_terms_and_ignores_history(robot):
    """evaluate (one pass, warm-started) against terms at each velocity on a cold model (1e-12),
    and the same numbers after a walk through the workspace (with and without the last s as the
    guess, as the controllers pass it) as on a fresh model."""
    name, model, gm = robot
    rng = np.random.default_rng(RNG_SEED + 9)
    walked = GenericModel(model, name)
    for y, yd, _ in random_states(gm, rng, 10):
        guess = None
        for step in range(5):  # a walk to y in small steps (the warm starts of a controller)
            guess = walked.evaluate(y * (0.8 + 0.05 * step), [yd], guess if step % 2 else None).s
        velocities = np.array([yd, np.zeros_like(yd), -2.0 * yd])
        warm, cold = walked.evaluate(y, velocities, guess), GenericModel(model, name).evaluate(y, velocities)
        for field in ("s", "reduced_mass", "g", "drive_jacobian", "gravity_force", "f"):
            a, b = getattr(warm, field), getattr(cold, field)
            assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(b).max()), field
        assert np.all(warm.f[1] == 0.0)
        for v, f in zip(velocities, warm.f):
            t = gm.terms(y, v)
            np.testing.assert_allclose(f, np.linalg.solve(t.reduced_mass, t.h), rtol=1e-12, atol=1e-12)


def test_phi_dot_of_body_anchored_connects():
    """Loops closed by <connect> between body anchors (not sites): the same Phi_s' s' (1e-9)."""
    spec = robots.build_spec(robots.ROBOTS["star4"])
    for i in range(1, 5):
        eq = spec.equality(f"loop{i}")
        eq.objtype, eq.name1, eq.name2 = mujoco.mjtObj.mjOBJ_BODY, f"arm{i}", "platform"
        eq.data[:3] = [0.45, 0.0, 0.0]  # the arm tip in the arm's frame
    gm = GenericModel(spec.compile())
    rng = np.random.default_rng(RNG_SEED + 10)
    for y, yd, _ in random_states(gm, rng, 3):
        s = gm.joint_coordinates(y)
        sd = gm.null_space_at(s) @ (yd * 4.0)
        ref = gm.phi_dot_sd_difference(s, sd)
        assert np.abs(gm.phi_dot_sd(s, sd) - ref).max() <= 1e-9 * np.abs(ref).max()


def reference_evaluation(model: mujoco.MjModel, s: np.ndarray, platform: np.ndarray, velocities: np.ndarray):
    """The reduced model (3)-(5) at a closed configuration s, written plainly from MuJoCo's full
    position and velocity stages: R from Phi_s (2), M, rest forces, and Phi_s' s' from the
    connected sites' accelerations at s'' = 0 (``mj_objectAcceleration``); f (m, k), g, J, F_g."""
    d = mujoco.MjData(model)
    d.qpos[:] = s
    mujoco.mj_fwdPosition(model, d)
    jac = d.efc_J.reshape(-1, model.nv)[: d.ne]
    rows = np.flatnonzero(np.abs(jac).max(axis=1) > 1e-12)
    other = np.setdiff1d(np.arange(model.nv), platform)
    phi = jac[rows]
    r = np.zeros((model.nv, platform.size))
    r[platform] = np.eye(platform.size)
    r[other] = -np.linalg.solve(phi[:, other], phi[:, platform])
    full_m = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, full_m)
    mujoco.mj_fwdVelocity(model, d)
    g_r = d.qfrc_passive - d.qfrc_bias
    reduced = r.T @ full_m @ r
    f = []
    for v in velocities:
        d.qvel[:], d.qacc[:] = r @ v, 0.0
        mujoco.mj_fwdVelocity(model, d)
        mujoco.mj_rnePostConstraint(model, d)
        acc = np.zeros(6)
        points = []
        for e in range(model.neq):
            pair = []
            for site in (model.eq_obj1id[e], model.eq_obj2id[e]):
                mujoco.mj_objectAcceleration(model, d, mujoco.mjtObj.mjOBJ_SITE, site, acc, 0)
                pair.append(acc[3:].copy())
            points.append(pair[0] - pair[1])
        phi_dot = np.concatenate(points)[rows]
        rdot = np.zeros(model.nv)
        rdot[other] = -np.linalg.solve(phi[:, other], phi_dot)  # R' y' = s'' at y'' = 0
        f.append(np.linalg.solve(reduced, r.T @ (d.qfrc_passive - d.qfrc_bias - g_r - full_m @ rdot)))
    transmission = np.zeros((model.nv, model.nu))
    drives = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    transmission[drives, np.arange(model.nu)] = model.actuator_gear[:, 0]
    return np.array(f), np.linalg.inv(reduced), (r.T @ transmission).T, r.T @ g_r


def test_evaluate_with_y_moving_against_a_plain_reference(robot):
    """evaluate along a path in 0.1 mm steps (warm starts, the controllers' guess) against the
    plain computation from MuJoCo's stages at the same s (1e-12 relative), and the loops closed."""
    name, model, gm = robot
    k = gm.n_outputs
    rng = np.random.default_rng(RNG_SEED + 11)
    guess = None
    for i in range(40):
        y = 0.02 + 1e-4 * i * np.arange(1, k + 1)
        yd = rng.uniform(-0.5, 0.5, k)
        velocities = np.vstack([yd, yd + 1e-3 * np.eye(k)])
        ev = gm.evaluate(y, velocities, guess)
        guess = ev.s
        if i % 8:
            continue
        assert np.abs(gm.loop_residual(ev.s)).max() <= 1e-13
        f, g, jac, f_g = reference_evaluation(model, ev.s, gm.platform_index, velocities)
        for got, ref in ((ev.f, f), (ev.g, g), (ev.drive_jacobian, jac), (ev.gravity_force, f_g)):
            assert np.abs(got - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


def test_workspace_check_leaves_the_evaluations_alone(robot):
    """The same evaluations and forward kinematics, to the last bit, with workspace checks of
    positions ahead in between; the check's conditioning is that of the evaluation's J (1e-12)
    and its refusals name the position."""
    name, model, _ = robot
    k = DOF[name]
    plain, checked = GenericModel(model, name), GenericModel(model, name)
    guesses = [None, None]
    for i in range(30):
        y = 0.01 + 2e-4 * i * np.arange(1, k + 1)
        velocities = np.vstack([np.full(k, 0.1), np.full(k, 0.1) + 1e-3 * np.eye(k)])
        a = plain.evaluate(y, velocities, guesses[0])
        checked.check_workspace(y + 0.004, "reference")
        b = checked.evaluate(y, velocities, guesses[1])
        guesses = [a.s, b.s]
        for field in ("s", "reduced_mass", "g", "drive_jacobian", "gravity_force", "f"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        q = a.s[plain.drive_index]
        np.testing.assert_array_equal(plain.forward_configuration(q, a.s), checked.forward_configuration(q, b.s))
        sv = np.linalg.svd(a.drive_jacobian, compute_uv=False)
        assert abs(checked.conditioning(y) - sv[-1] / sv[0]) <= 1e-12
    far = np.zeros(k)
    far[0] = 2.0
    with pytest.raises(WorkspaceError, match=r"reference \(2\.0000, .*the loops do not close"):
        checked.check_workspace(far, "reference")
