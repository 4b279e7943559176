"""The controllers on any robot of the family: GPC (both routes), PSD, gravity compensation and
the shared pieces with k platform coordinates and nu drives.

The plant here is the reduced model (5) of a robot's own generic model, integrated over each
period with the drive inputs held (two-stage Runge-Kutta; the controllers' model is exact
unless a test perturbs the geometry). Independent checks: Sliding Star's closed form against
its generic model, the fast generic GPC route against the reference route, the closed-form
discretization against Van Loan's matrix exponential, and the distribution's internal force
against the model's own null space.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sliding_star.controllers import generic_step, gpc, make
from sliding_star.controllers.api import ReferenceWindow, notify_fault
from sliding_star.controllers.gpc_controller import GPC, GPCConfig
from sliding_star.controllers.gravity import gravity_compensation
from sliding_star.controllers.linearization import difference_linearization
from sliding_star.builders import generators as robots
from sliding_star.errors import ParameterError, WorkspaceError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.builders.sliding_star_mjcf import MJCF_DIR
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement

TS = 0.002
#: Generic models of the family, built once (each build compiles an MjSpec).
_MODELS: dict[str, GenericModel] = {}


def generic(name: str | robots.PrismaticStar | robots.RotaryPlatform) -> GenericModel:
    key = name if isinstance(name, str) else repr(name)
    if key not in _MODELS:
        label = name if isinstance(name, str) else name.name
        _MODELS[key] = GenericModel(robots.build_model(name), label)
    return _MODELS[key]


def move(y1: np.ndarray, t_move: float):
    """Min-jerk move from home (y = 0) to y1 over t_move, then hold: (t) -> (p, v, a) (len(t), k)."""
    y1 = np.asarray(y1, dtype=float)

    def traj(t: np.ndarray):
        tau = np.clip(t / t_move, 0.0, 1.0)[:, None]
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / t_move
        sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / t_move**2
        return s * y1, sd * y1, sdd * y1

    return traj


def window(traj, k: int, n: int) -> ReferenceWindow:
    p, v, a = traj(TS * np.arange(k + 1, k + n + 1))
    return ReferenceWindow(p, v, a)


def simulate(controller, plant: GenericModel, nominal: GenericModel, traj, steps: int):
    """Closed loop on the reduced model of ``plant`` from rest at home.

    The controller is reset with ``nominal`` and measures the drive positions q of the plant and
    its platform position y (an ideal platform sensor: with a geometry error the redundant drive
    positions do not fit the nominal loops). Returns (y (steps, k) true positions at k+1,
    w (steps, k), u (steps, nu), internal force |u_int| with the plant's geometry (steps,)).
    """
    controller.reset(nominal, TS)
    k = plant.n_outputs
    y, yd = np.zeros(k), np.zeros(k)
    s = plant.joint_coordinates(y)
    ys, ws, us, internal = [], [], [], []
    for step in range(steps):
        q = s[plant.drive_index]
        ref = window(traj, step, controller.horizon)
        u = np.asarray(controller.control(step, Measurement(step * TS, q.copy(), y.copy()), ref), dtype=float)
        internal.append(float(np.linalg.norm(plant.internal_force(y, u))))
        y, yd, s = _period(plant, y, yd, np.clip(u, -plant.force_limit, plant.force_limit), s)
        ys.append(y)
        ws.append(ref.position[0])
        us.append(u)
    return np.array(ys), np.array(ws), np.array(us), np.array(internal)


def _period(plant: GenericModel, y, yd, u, s):
    """One period Ts of the reduced model (5) under held u: two-stage Runge-Kutta (midpoint)."""

    def accel(y, yd, guess):
        ev = plant.evaluate(y, yd[None, :], guess)
        return ev.f[0] + ev.g @ (ev.drive_jacobian.T @ u + ev.gravity_force), ev.s  # eqs. (4)-(5)

    a0, s = accel(y, yd, s)
    ym, vm = y + 0.5 * TS * yd, yd + 0.5 * TS * a0
    am, s = accel(ym, vm, s)
    return y + TS * vm, yd + TS * am, plant.joint_coordinates(y + TS * vm, s)


def replay(controller, model, measurements, traj, faults=()):
    """The controller's outputs (steps, nu) on a recorded sequence of measurements."""
    controller.reset(model, TS)
    out = []
    for step, m in enumerate(measurements):
        for at, drive in faults:
            if at == step:
                notify_fault(controller, drive, "zero", model.n_drives)
        out.append(np.asarray(controller.control(step, m, window(traj, step, controller.horizon)), dtype=float))
    return np.array(out)


def wobbly_measurements(model, traj, steps: int, seed: int):
    """Measurements near the reference (a lagging, noisy platform) for open-loop replays."""
    rng = np.random.default_rng(seed)
    p, _, _ = traj(TS * np.arange(steps))
    out = []
    for step in range(steps):
        y = p[max(step - 2, 0)] + rng.normal(0.0, 2e-5, model.n_outputs)
        out.append(Measurement(step * TS, np.zeros(model.n_drives), y))
    return out


# --------------------------------------------------------------------------------- the pieces
@pytest.mark.parametrize("k", [2, 3])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0, 400.0])
def test_closed_form_discretization_equals_van_loan(k, scale):
    """(10) in closed form (series for small |α|, the 3k exponential beyond) against the
    (2k + nu) Van Loan exponential of ``gpc.zoh_discretize``: 1e-13 relative."""
    rng = np.random.default_rng(int(scale * 10) + k)
    a2, bg = scale * rng.standard_normal((k, k)), rng.standard_normal((k, 4))
    a, b = generic_step.zoh_second_order(a2, bg, TS)
    a_c = np.zeros((2 * k, 2 * k))
    a_c[:k, k:], a_c[k:, k:] = np.eye(k), a2
    a_ref, b_ref = gpc.zoh_discretize(a_c, np.vstack([np.zeros((k, 4)), bg]), TS)
    assert np.abs(a - a_ref).max() <= 1e-13 * np.abs(a_ref).max()
    assert np.abs(b - b_ref).max() <= 1e-13 * np.abs(b_ref).max()


@pytest.mark.parametrize("yd", [(0.3, -0.2, 0.5), (0.0, 0.4, 1e-10), (0.0, 0.0, 0.0), (0.2, 0.0, 0.0)])
def test_one_evaluation_gives_the_difference_linearization(yd):
    """A2 from f at ``velocity_probes`` equals ``difference_linearization`` with f called one
    velocity at a time (zero components replaced by eps): to rounding."""
    yd = np.array(yd)
    mix = np.array([[1.0, 0.3, -0.2], [0.1, -0.7, 0.4], [0.5, 0.2, 0.9]])

    def f(_y, v):  # quadratic in the velocity, f(y, 0) = 0 as (5)
        return mix @ (v * np.abs(v)) + np.array([v[0] * v[1], v[1] * v[2], v[2] * v[0]])

    velocities, plan = generic_step.velocity_probes(yd, 1e-8)
    a2 = generic_step.velocity_matrix(yd, np.array([f(None, v) for v in velocities]), plan, 1e-8)
    expected = difference_linearization(f, np.zeros(3), yd, eps=1e-8).a2
    np.testing.assert_allclose(a2, expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("k", [2, 3])
@pytest.mark.parametrize("incremental", [True, False])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0, 400.0])
def test_step_buffers_equal_the_closed_form_pieces(k, incremental, scale):
    """``GenericStep.discrete_model`` (power series on prebuilt buffers; the exponential beyond
    the radius) against ``zoh_second_order`` (+ ``incremental_model``): 1e-14 relative, twice in
    a row (the buffers are overwritten, not accumulated)."""
    rng = np.random.default_rng(int(scale * 10) + k)
    step = generic_step.GenericStep(k, 4, TS, 1e-8, incremental)
    for _ in range(2):
        a2, bg = scale * rng.standard_normal((k, k)), rng.standard_normal((k, 4))
        a, b = step.discrete_model(a2, bg)
        a_ref, b_ref = generic_step.zoh_second_order(a2, bg, TS)
        if incremental:
            a_ref, b_ref = generic_step.incremental_model(a_ref, b_ref, TS)
        assert a.shape == a_ref.shape and b.shape == b_ref.shape
        assert np.abs(a - a_ref).max() <= 1e-14 * np.abs(a_ref).max()
        assert np.abs(b - b_ref).max() <= 1e-14 * np.abs(b_ref).max()


@pytest.mark.parametrize("yd", [(0.3, -0.2, 0.5), (0.0, 0.4, 1e-10), (0.0, 0.0, 0.0), (0.2, 0.0, 0.0), (-0.1, 0.3, 0.0)])
def test_step_velocity_matrix_equals_the_probes(yd):
    """``GenericStep.velocity_matrix`` (one evaluation; the rows of a staircase when every
    component moves) gives the A2 of ``velocity_probes`` + ``velocity_matrix``: identical."""
    mix = np.array([[1.0, 0.3, -0.2], [0.1, -0.7, 0.4], [0.5, 0.2, 0.9]])

    def f(v):
        return mix @ (v * np.abs(v)) + np.array([v[0] * v[1], v[1] * v[2], v[2] * v[0]])

    class Evaluation:
        def __init__(self, velocities):
            self.f = np.array([f(v) for v in velocities])

    yd = np.array(yd, dtype=float)
    a2, ev = generic_step.GenericStep(3, 3, TS, 1e-8, True).velocity_matrix(yd.tolist(), Evaluation)
    velocities, plan = generic_step.velocity_probes(yd, 1e-8)
    assert ev.f.shape[0] == velocities.shape[0]
    np.testing.assert_array_equal(a2, generic_step.velocity_matrix(yd, Evaluation(velocities).f, plan, 1e-8))


# ------------------------------------------------------------------------------ GPC, two routes
def test_generic_sliding_star_gives_the_closed_form_forces():
    """GPC on the generic model of mjcf/robots/sliding_star.xml (fast generic route) gives the
    forces of GPC on Sliding Star's closed form (its compiled kernel) over a closed-loop run:
    the run is recorded with the closed form, then its measurements are replayed into both."""
    closed = RobotModel.from_mjcf(MJCF_DIR / "robots" / "sliding_star.xml")
    gm = GenericModel.from_mjcf(MJCF_DIR / "robots" / "sliding_star.xml")
    traj = move((0.03, -0.02), 0.25)
    steps = 150
    for incremental, design in ((True, "force"), (False, "drives")):
        ctrl = GPC(GPCConfig(incremental=incremental, design=design))
        ctrl.reset(closed, TS)
        assert ctrl.backend == "compiled"
        y, yd = np.zeros(2), np.zeros(2)
        measurements, forces = [], []
        for step in range(steps):  # the reduced model of the closed form as the plant
            m = Measurement(step * TS, closed.inverse_kinematics(y), y.copy())
            u = ctrl.control(step, m, window(traj, step, ctrl.horizon))
            measurements.append(m)
            forces.append(u)
            a = closed.acceleration(y, yd, u)
            y, yd = y + TS * yd + 0.5 * TS * TS * a, yd + TS * a
        on_generic = replay(GPC(GPCConfig(incremental=incremental, design=design)), gm, measurements, traj)
        forces = np.array(forces)
        assert np.abs(on_generic - forces).max() <= 1e-8 * np.abs(forces).max(), (incremental, design)
        assert np.abs(y - (0.03, -0.02)).max() < 1e-3  # the recorded run did track


CONFIGS = [
    dict(incremental=True),
    dict(incremental=True, design="drives"),
    dict(incremental=False),
    dict(incremental=False, design="drives", n_u=5, tail="zero"),
    dict(incremental=True, delay=2),
    dict(incremental=True, fault_aware=True, design="drives"),
    dict(incremental=False, velocity="half-step", n_o=2),
]


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_fast_generic_route_equals_the_reference_route(name):
    """Backend "auto" (one model.evaluate, closed-form (10), compiled Riccati) against
    "reference" (the model's methods, Van Loan, stacked QR of (19)): 1e-9 relative."""
    gm = generic(name)
    target = (0.02, -0.015, 0.1)[: gm.n_outputs]
    traj = move(target, 0.05)
    measurements = wobbly_measurements(gm, traj, 12, seed=3)
    for params in CONFIGS:
        faults = [(6, 2)] if params.get("fault_aware") else []
        fast = GPC(GPCConfig(n=10, backend="auto", **params))
        ref = GPC(GPCConfig(n=10, backend="reference", **params))
        u_fast = replay(fast, gm, measurements, traj, faults)
        u_ref = replay(ref, gm, measurements, traj, faults)
        assert (fast.backend, ref.backend) == ("compiled", "reference")
        assert u_fast.shape == (12, gm.n_drives)
        assert np.abs(u_fast - u_ref).max() <= 1e-9 * np.abs(u_ref).max(), params
        if faults:
            assert np.all(u_fast[6:, 1] == 0.0)  # the failed drive is no longer used


# ------------------------------------------------------------------------------- closed loops
TARGETS = {"star4": (0.03, -0.02), "rotary_platform": (0.02, -0.015, 0.3)}


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_incremental_gpc_tracks_on_the_reduced_model(name):
    """Incremental GPC (fast route) tracks a 36 mm move (and 0.3 rad for the 3-DOF platform)
    on the robot's reduced model: RMS error <= 0.05 mm, orientation RMS <= 0.5 mrad, final
    error <= 1 µm; the commanded inputs have no internal part (<= 1e-9 N or N m)."""
    gm = generic(name)
    ctrl = make("gpc-incremental")
    y, w, u, internal = simulate(ctrl, gm, gm, move(TARGETS[name], 0.25), 200)
    assert ctrl.backend == "compiled"
    err = y - w
    rms = np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))
    assert rms <= 0.05e-3, rms
    if gm.n_outputs == 3:
        assert np.sqrt(np.mean(err[:, 2] ** 2)) <= 0.5e-3
    assert np.abs(err[-1]).max() <= 1e-6
    assert internal.max() <= 1e-9
    print(f"\n{name}: RMS {rms * 1e3:.4f} mm, internal force max {internal.max():.2e}")


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_incremental_gpc_tracks_the_mujoco_robot(name):
    """The same move on MuJoCo's own simulation of the robot (its MJCF from
    ``robots.build_model``: soft loop closures, RK4 at 0.5 ms, inputs held over Ts), sensors
    reading the drive and platform joints: RMS error <= 0.05 mm (orientation <= 0.5 mrad),
    internal force of u <= 1e-9."""
    gm, model = generic(name), robots.build_model(name)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ctrl = make("gpc-incremental")
    ctrl.reset(gm, TS)
    traj, errors, internal = move(TARGETS[name], 0.25), [], []
    for step in range(200):
        q, y = data.qpos[gm.drive_index].copy(), data.qpos[gm.platform_index].copy()
        ref = window(traj, step, ctrl.horizon)
        data.ctrl[:] = ctrl.control(step, Measurement(data.time, q, y), ref)
        if step % 25 == 0:
            internal.append(float(np.linalg.norm(gm.internal_force(y, data.ctrl))))
        for _ in range(round(TS / model.opt.timestep)):
            mujoco.mj_step(model, data)
        errors.append(data.qpos[gm.platform_index] - ref.position[0])
    err = np.array(errors)
    rms = np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))
    assert rms <= 0.05e-3, rms
    if gm.n_outputs == 3:
        assert np.sqrt(np.mean(err[:, 2] ** 2)) <= 0.5e-3
    assert max(internal) <= 1e-9
    print(f"\n{name} on MuJoCo: RMS {rms * 1e3:.4f} mm, internal force max {max(internal):.1e}")


def test_psd_gravity_fights_a_1_mm_error_where_gpc_does_not():
    """star4 whose arms are 1 mm longer than the nominal model's: PSD+gravity (per-drive
    references from the nominal inverse kinematics) builds >= 10 N internal force holding and
    moving; GPC's distribution (6) only the share that the wrong J gives (< 1 N)."""
    nominal = generic("star4")
    true = generic(robots.PrismaticStar(name="star4", guide_angles=(45.0, 135.0, 225.0, 315.0), arm_length=0.451))
    traj = move((0.02, 0.01), 0.2)
    _, _, _, psd_internal = simulate(make("psd+gravity"), true, nominal, traj, 150)
    _, _, _, gpc_internal = simulate(make("gpc-incremental"), true, nominal, traj, 150)
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    assert rms(psd_internal[50:]) >= 10.0
    assert gpc_internal.max() < 1.0
    print(f"\nstar4, arms +1 mm: internal force RMS psd+gravity {rms(psd_internal[50:]):.1f} N, "
          f"gpc-incremental {rms(gpc_internal):.3f} N")


def test_psd_tracks_rotary_drives_with_gains_in_newton_metres_per_radian():
    """PSD+gravity on rotary_platform: gains from the drive-space inertia in kg m^2; it holds
    the platform within 1 mm and 5 mrad of a slow move with no model error."""
    gm = generic("rotary_platform")
    ctrl = make("psd+gravity")
    y, w, _, _ = simulate(ctrl, gm, gm, move((0.01, -0.01, 0.05), 0.2), 120)
    inertia = 0.0764  # kg m^2 at home (controllers.psd docstring)
    assert ctrl.inner.kp == pytest.approx(3 * inertia * 100.0**2, rel=1e-3)
    assert np.abs(y - w)[:, :2].max() < 1e-3 and np.abs(y - w)[:, 2].max() < 5e-3


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_psd_with_feedforward_tracks_with_the_generic_inverse_dynamics(name):
    """psd-ff: the inverse dynamics (5)-(6) of the reference on the generic model as the
    feedforward; on its own model it tracks the move within 0.01 mm."""
    gm = generic(name)
    y, w, _, _ = simulate(make("psd-ff"), gm, gm, move(TARGETS[name], 0.25), 150)
    assert np.abs(y - w)[:, :2].max() < 1e-5


# ------------------------------------------------------------------------------- the rest
@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_gravity_compensation_holds_without_internal_force(name):
    """u_g = distribute(y, 0): J^T u_g = -F_g to 1e-12 and no internal part (<= 1e-9)."""
    gm = generic(name)
    y = np.array((0.01, -0.02, 0.1)[: gm.n_outputs])
    u = gravity_compensation(gm, y)
    np.testing.assert_allclose(gm.drive_jacobian(y).T @ u, -gm.gravity_force(y), atol=1e-12)
    assert np.linalg.norm(gm.internal_force(y, u)) <= 1e-9


def test_generic_models_refuse_what_does_not_fit_them():
    gm = generic("star4")
    with pytest.raises(ParameterError, match="backlash gap has 3 values, robot 'star4' has 4 drives"):
        make("backlash-compensated", gap=[1e-4] * 3).reset(gm, TS)
    with pytest.raises(ParameterError, match="reference route for a generic model"):
        make("gpc", design="drives", bounds=True, backend="compiled").reset(gm, TS)
    with pytest.raises(ParameterError, match="must bound the 3 platform coordinates"):
        make("gpc", output_bounds=((-1, -1), (1, 1))).reset(generic("rotary_platform"), TS)
    ctrl = make("gpc-incremental", fault_aware=True)
    ctrl.reset(gm, TS)
    ctrl.notify_fault(4, "zero")  # drive 4 exists on star4
    ctrl.notify_fault(3, "zero")
    with pytest.raises(ParameterError, match="2-DOF platform needs at least two drives"):
        ctrl.notify_fault(1, "zero")
    with pytest.raises(ParameterError, match="1 ... 4"):
        notify_fault(ctrl, 5, "zero", gm.n_drives)


def test_bounded_gpc_runs_on_the_reference_route_for_a_generic_model():
    """bounds = true on star4 (backend "auto" -> reference): the forces stay within the limit."""
    gm = generic("star4")
    ctrl = make("gpc", design="drives", bounds=True, n=8)
    u = replay(ctrl, gm, wobbly_measurements(gm, move((0.05, 0.0), 0.02), 3, seed=1), move((0.05, 0.0), 0.02))
    assert ctrl.backend == "reference"
    assert np.abs(u).max() <= gm.force_limit[0] * (1 + 1e-9)
    assert np.isclose(np.abs(u).max(), gm.force_limit[0])  # a bound was active


def test_reference_outside_the_workspace_is_refused():
    gm = generic("rotary_platform")
    ctrl = make("gpc-incremental", n=5)
    ctrl.reset(gm, TS)
    far = np.tile([0.0, 0.0, 0.0], (5, 1))
    far[-1] = (0.6, 0.0, 0.0)
    with pytest.raises(WorkspaceError, match="GPC: reference at step 0"):
        ctrl.control(0, Measurement(0.0, np.zeros(4), np.zeros(3)), ReferenceWindow(far, far, far))


def test_unchecked_windows_are_checked_and_the_runners_are_marked_checked():
    """A window not known to be inside the workspace is checked every step (a sample out of
    reach stops the GPC with WorkspaceError); the runner's windows carry ``checked=True`` (every
    reference sample was checked before the run) and the same run gives the same forces with
    the per-step check skipped."""
    model = GenericModel(robots.build_model("rotary_platform"), "rotary_platform")
    y0 = np.zeros(3)
    meas = Measurement(0.0, model.inverse_kinematics(y0), y0)
    zeros = np.zeros((20, 3))
    far = np.tile([0.4, 0.0, 0.0], (20, 1))  # beyond the legs' reach
    ctrl = make("gpc-incremental")
    ctrl.reset(model, 0.002)
    with pytest.raises(WorkspaceError, match="GPC"):
        ctrl.control(0, meas, ReferenceWindow(far, zeros, zeros))
    near = np.tile([0.01, 0.0, 0.05], (20, 1))
    forces = []
    for checked in (False, True):
        ctrl = make("gpc-incremental")
        ctrl.reset(model, 0.002)
        forces.append(ctrl.control(0, meas, ReferenceWindow(near, zeros, zeros, checked=checked)))
    np.testing.assert_array_equal(forces[0], forces[1])
