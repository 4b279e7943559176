"""The compiled kernels (``sliding_star.controllers._kernels``) against the reference implementations.

Each kernel must give what its reference gives (tolerance 1e-12 relative per evaluation, 1e-9
over closed loops in lockstep), decline (return None, state untouched) where it cannot, and
leave every controller's state as the reference leaves it. ``tests/test_fast_path.py`` holds
both backends to the stored closed-loop logs. No timing here (``python -m benchmarks``).
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.controllers.api import ReferenceWindow
from sliding_star.controllers.gravity import gravity_compensation
from sliding_star.controllers.predictor import SecondOrderPredictor
from fast_path_cases import TS, lockstep, random_positions, reference_motion
from sliding_star.controllers import compiled
from sliding_star.model import kinematics as kin
from sliding_star.errors import NumericalError, ParameterError, WorkspaceError
from sliding_star.builders.sliding_star_mjcf import Perturbation
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement, Plant

MODEL = RobotModel.from_mjcf()
kernels = compiled.kernels
# Installed without a C compiler: nothing to compare (tests/test_plugins.py checks that the
# kernels are built wherever a C compiler works).
pytestmark = pytest.mark.skipif(kernels is None, reason=f"compiled kernels not built: {compiled.missing}")


def close(a, b, rtol: float) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= rtol * max(float(np.abs(b).max(initial=0.0)), 1e-300)


def test_kernels_are_built():
    """``pip install -e .`` compiles them; without them everything runs (slower) on the reference."""
    assert kernels is not None, compiled.missing
    assert MODEL.kernel is not None


# ------------------------------------------------------------------------------------ model
def test_model_kernel_equals_reference():
    rng = np.random.default_rng(0)
    for y in random_positions(0, 60, MODEL):
        q, jq, jphi, kv, mass, g, fg = MODEL.kernel.evaluate(*y.tolist())
        m = MODEL.reduced_mass(y)
        assert close(q, MODEL.inverse_kinematics(y), 1e-12)
        assert close(jq, MODEL.drive_jacobian(y), 1e-12)
        assert close(jphi, MODEL.leg_terms(y).jphi, 1e-12)
        assert close(mass, (m[0, 0], m[0, 1], m[1, 1]), 1e-12)
        assert close(g, np.linalg.inv(m)[[0, 0, 1], [0, 1, 1]], 1e-12)
        assert close(fg, MODEL.gravity_force(y), 1e-12)
        yd = rng.uniform(-1.5, 1.5, 2)  # the velocity term of (5): g sum_i kv_i (jphi_i . y')^2
        f = np.array([[g[0], g[1]], [g[1], g[2]]]) @ (np.array(kv).T @ (np.array(jphi) @ yd) ** 2)
        assert close(f, MODEL.dynamics(y, yd)[0], 1e-12)
        assert close(MODEL.kernel.gravity(*y.tolist()), MODEL.distribute(y, np.zeros(2)), 1e-12)
        assert close(MODEL.kernel.inverse_kinematics(*y.tolist()), MODEL.inverse_kinematics(y), 1e-12)


def test_model_kernel_declines_out_of_reach():
    far = (0.0, 0.6)  # beyond every arm
    assert MODEL.kernel.evaluate(*far) is None
    assert MODEL.kernel.gravity(*far) is None
    assert MODEL.kernel.inverse_kinematics(*far) is None
    with pytest.raises(WorkspaceError):
        gravity_compensation(MODEL, np.array(far))  # the Python code raises what the kernel declines
    with pytest.raises(NumericalError):
        gravity_compensation(MODEL, np.array([0.0, np.inf]))


def test_kernel_objects_pickle_by_rebuilding():
    model = pickle.loads(pickle.dumps(MODEL))
    y = np.array([0.02, -0.03])
    assert model.kernel is not None and close(model.kernel.gravity(*y), MODEL.kernel.gravity(*y), 0.0)
    fk = pickle.loads(pickle.dumps(kin.ForwardKinematics(MODEL.geometry)))
    q = MODEL.inverse_kinematics(y)
    assert fk.kernel is not None and close(fk(q), y, 1e-12)


# ------------------------------------------------------------------------ forward kinematics
def test_forward_kinematics_kernel_equals_reference():
    rng = np.random.default_rng(1)
    perturbed = Plant.from_mjcf(perturbation=Perturbation(arm_length_delta=(0.001, -0.0005, 0.0))).geometry
    for geom in (MODEL.geometry, perturbed):
        fk = kin.ForwardKinematics(geom)
        for y in random_positions(2, 40, MODEL):
            q = kin.inverse_kinematics(geom, y) + rng.normal(0.0, 2e-4, 3) * rng.choice([0.0, 1.0])
            ref = kin.forward_kinematics(geom, q)
            assert close(fk.kernel(q), ref, 1e-13)
            assert close(fk(q[::1].tolist()), ref, 1e-13)  # any sequence of 3 numbers
        strided = np.repeat(kin.inverse_kinematics(geom, np.zeros(2)), 2)[::2]  # a non-contiguous view
        assert close(fk.kernel(strided), kin.forward_kinematics(geom, strided), 1e-13)
    fk = kin.ForwardKinematics(MODEL.geometry)
    assert fk.kernel(np.array([0.0, np.nan, 0.0])) is None
    with pytest.raises(NumericalError):
        fk(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(NumericalError):
        fk(np.zeros(2))  # the kernel refuses the shape, the reference reports it


# ----------------------------------------------------------------------------------- GPC
def _pair(name: str, params: dict):
    compiled_route = controllers.make(name, **params, backend="compiled")
    reference = controllers.make(name, **params, backend="reference")
    compiled_route.reset(MODEL, TS)
    reference.reset(MODEL, TS)
    return compiled_route, reference


def _lockstep(name: str, params: dict, steps: int = 250, strided: bool = False, fault_at: int | None = None):
    """The compiled and the reference backend in lockstep (``lockstep``): forces, designed
    inputs and the incremental action compared at every step; with ``fault_at`` drive 3 fails."""
    a, b = _pair(name, params)
    inner_a, inner_b = getattr(a, "inner", a), getattr(b, "inner", b)
    assert inner_a.backend == "compiled" and inner_b.backend == "reference"
    fault = (fault_at, 3) if fault_at is not None else None

    def check(k, u_a, u_b):
        assert close(u_a, u_b, 1e-9), (k, u_a, u_b)
        # The designed inputs to 1e-9 of the forces: an increment is a small difference of forces
        # (0.03 N of 30 N), alone it keeps about 3e-9 of its own size (measured at qu = 7e-7).
        scale = max(float(np.abs(u_b).max()), float(np.abs(inner_b.delay.latest).max()))
        assert float(np.abs(inner_a.delay.latest - inner_b.delay.latest).max()) <= 1e-9 * scale, k
        if inner_a._action is not None:
            assert close(inner_a._action, inner_b._action, 1e-9)

    lockstep(a, b, steps, fault=fault, strided=strided, check=check)
    return a


GPC_CASES = [
    ("gpc", {}), ("gpc", {"design": "drives"}), ("gpc", {"n": 10, "n_u": 4, "n_o": 1}),
    ("gpc", {"n": 1, "n_u": 1}), ("gpc", {"n": 15, "n_u": 7, "n_o": 3, "qy": 2.0}),
    ("gpc-incremental", {}), ("gpc-incremental", {"design": "drives"}), ("gpc-incremental", {"n": 40, "n_u": 10}),
    ("gpc-incremental", {"n": 20, "n_u": 5, "design": "drives", "qu": 1e-4}), ("gpc+gravity", {"n": 5}),
    ("gpc", {"delay": 2}), ("gpc", {"delay": 5, "design": "drives", "n_u": 6}), ("gpc-incremental", {"delay": 1}),
    ("gpc-incremental", {"delay": 3, "design": "drives"}),
    ("gpc", {"n": 20, "n_u": 5, "tail": "zero"}), ("gpc-incremental", {"n": 20, "n_u": 5, "tail": "zero"}),
    ("gpc-incremental", {"n": 30, "n_u": 1, "n_o": 2, "tail": "zero", "design": "drives"}),
    ("gpc", {"design": "drives", "bounds": True}), ("gpc", {"design": "drives", "bounds": True, "n_u": 5}),
]


@pytest.mark.parametrize("name, params", GPC_CASES)
def test_gpc_kernel_in_lockstep_with_reference(name, params):
    _lockstep(name, params)


@pytest.mark.parametrize("name, params", [("gpc", {}), ("gpc-incremental", {"design": "drives"}),
                                          ("gpc+gravity", {"design": "drives", "delay": 2})])
def test_gpc_kernel_after_a_drive_fault(name, params):
    a = _lockstep(name, {"fault_aware": True, **params}, steps=150, fault_at=60)
    assert not getattr(a, "inner", a).drives.all_active


@pytest.mark.parametrize("params", [{}, {"n_u": 6}, {"n_u": 6, "tail": "zero"}, {"delay": 2}])
def test_bounded_gpc_kernel_in_lockstep_with_active_bounds(params):
    """Drive forces within +-25 N (the robot's model with lower limits): bounds are active on
    many steps, and the compiled step (box check on the Riccati moves, else the QP on (19),
    warm-started) gives the reference's forces (a cold dual active set per step) to 1e-9."""
    model = RobotModel(dataclasses.replace(MODEL.geometry, force_limit=np.full(3, 25.0)))
    a, b = (controllers.make("gpc", design="drives", bounds=True, **params, backend=backend)
            for backend in ("compiled", "reference"))
    a.reset(model, TS)
    b.reset(model, TS)
    assert a.backend == "compiled" and b.backend == "reference"
    at_limit = 0
    for k, u_a, u_b in lockstep(a, b, 200):
        assert close(u_a, u_b, 1e-9), (k, u_a, u_b)
        at_limit += bool(np.any(np.abs(u_b) > 25.0 - 1e-6))
    assert at_limit >= 20, at_limit


@pytest.mark.parametrize("params", [
    {"design": "drives", "increment_limit": 0.01, "n": 10},
    {"design": "drives", "increment_limit": 0.01, "bounds": True, "n": 10, "n_u": 4},
    {"output_bounds": ((-1.0, -0.02), (0.03, 1.0)), "n": 10},
    {"output_bounds": ((-1.0, -0.02), (0.03, 1.0)), "n": 10, "n_u": 3, "tail": "zero", "design": "drives"},
])
def test_gpc_kernel_with_inequalities_in_lockstep(params):
    """Drive-force increments and predicted positions bounded (the reference motion leaves
    x <= 30 mm and z >= -20 mm, and asks for faster slews than 0.01 N per step): the compiled step
    (stacked system, QP warm-started) gives the reference's forces (a cold QP) to 1e-9, with
    inequalities active on many steps."""
    a, b = _pair("gpc", params)
    assert a.backend == "compiled" and b.backend == "reference"
    plant = Plant.from_mjcf(ts=TS)
    at_bound = []

    def check(k, u_a, u_b):
        assert close(u_a, u_b, 1e-9), (k, u_a, u_b)
        y = plant.measure().y  # at step k: the plant steps after the check
        at_bound.append(bool(y[0] > 0.03 - 2e-4 or y[1] < -0.02 + 2e-4))

    steps = lockstep(a, b, 150, plant=plant, check=check)
    if "increment_limit" in params:  # a slew at its limit
        u_ref = np.array([u_b for _, _, u_b in steps])
        active = int(np.sum(np.abs(np.diff(u_ref, axis=0)).max(axis=1) > 0.01 - 1e-7))
    else:  # the platform at the box
        active = sum(at_bound)
    assert active >= 10, active


def test_gpc_kernel_reads_strided_windows():
    _lockstep("gpc-incremental", {}, steps=60, strided=True)


def test_gpc_kernel_declines_beyond_the_series_radius():
    """Far from rest the closed-form prediction does not apply (N |A2 Ts| > 2): the kernel
    returns None and leaves the action alone, and the controller runs the step on the reference."""
    ts = 0.01
    a, b = (controllers.make("gpc-incremental", n=40, backend=backend) for backend in ("compiled", "reference"))
    for ctrl in (a, b):
        ctrl.reset(MODEL, ts)
    p = np.array([-0.04, 0.03])
    y = p + np.array([0.05, -0.05])  # 5 m/s over one period: N |A2 Ts| = 4.7
    for ctrl in (a, b):
        ctrl.control(0, Measurement(0.0, MODEL.inverse_kinematics(p), p), _window(p, 40))
    assert np.abs(a._action - b._action).max() <= 1e-9  # [N]; both about 0 (at rest on the reference)
    before = a._action.copy()
    assert a._kernel.step(y, p, p, _window(y, 40).position, a._action) is None
    assert np.array_equal(a._action, before)
    m = Measurement(ts, MODEL.inverse_kinematics(y), y)
    assert close(a.control(1, m, _window(y, 40)), b.control(1, m, _window(y, 40)), 1e-9)


def _window(y: np.ndarray, n: int) -> ReferenceWindow:
    w = np.repeat(y[None, :], n, axis=0)
    return ReferenceWindow(w, np.zeros_like(w), np.zeros_like(w))


def test_gpc_kernel_absent_where_the_reference_must_decide():
    """qu = 0 (minimum-norm solution) runs on the reference only: "auto" takes it, "compiled" is
    refused with a one-line error."""
    for params in ({"design": "drives", "qu": 0.0}, {"design": "drives", "bounds": True, "qu": 0.0}):
        ctrl = controllers.make("gpc", **params)
        ctrl.reset(MODEL, TS)
        assert ctrl.backend == "reference" and ctrl._kernel is None
        with pytest.raises(ParameterError, match="backend 'compiled' needs qu > 0"):
            controllers.make("gpc", **params, backend="compiled")


def test_gpc_kernel_rejects_bad_arguments():
    ctrl = controllers.make("gpc")
    ctrl.reset(MODEL, TS)
    y = np.zeros(2)
    with pytest.raises(TypeError, match="w must be"):
        ctrl._kernel.step(y, y, y, np.zeros((19, 2)), None)
    with pytest.raises(ValueError, match="p must have 2"):
        ctrl._kernel.step(y, np.zeros(3), y, np.zeros((20, 2)), None)
    coef, qy, qu = SecondOrderPredictor(20, False).coefficients, np.ones(40), np.full(40, 3e-6)
    with pytest.raises(ValueError, match="qu > 0"):
        kernels.GPC(MODEL.kernel, 20, 0, 20, 2, False, TS, 1e-8, coef, qy, 0.0 * qu)
    with pytest.raises(TypeError, match="coef"):  # a failed re-initialisation leaves it unusable, not unsafe
        ctrl._kernel.__init__(MODEL.kernel, 40, 0, 40, 2, False, TS, 1e-8, coef, np.ones(80), np.full(80, 3e-6))
    with pytest.raises(RuntimeError, match="before a successful __init__"):
        ctrl._kernel.step(y, y, y, np.zeros((20, 2)), None)


# ----------------------------------------------------------------------------------- PSD
@pytest.mark.parametrize("params", [{}, {"anti_windup": False, "omega": 300.0}, {"kp": 2e5, "ki": 0.0}])
def test_psd_kernel_in_lockstep_with_reference(params):
    a, b = _pair("psd", params)
    assert a._kernel is not None
    plant = Plant.from_mjcf(perturbation=Perturbation(arm_length_delta=(0.001, 0.0, 0.0)), ts=TS,
                            sensor_geometry=MODEL.geometry)
    w, v, acc = reference_motion(np.arange(302) * TS)
    plant.reset(w[0])
    grav = controllers.make("gravity")
    grav.reset(MODEL, TS)
    for k in range(300):
        m = plant.measure()
        win = ReferenceWindow(w[k + 1 : k + 2], v[k + 1 : k + 2], acc[k + 1 : k + 2])
        u_a, u_b = a.control(k, m, win), b.control(k, m, win)
        assert close(u_a, u_b, 1e-12), (k, u_a, u_b)
        assert close(a._state, b._state, 1e-12)
        plant.step(u_a + grav.control(k, m, win))
    assert np.abs(a._state[:6]).max() > 0.0  # D and I states were exercised


def test_psd_kernel_declines_out_of_reach_and_keeps_its_state():
    a, _ = _pair("psd", {})
    y = np.array([0.0, 0.0])
    a.control(0, Measurement(0.0, MODEL.inverse_kinematics(y), y), _window(y, 1))
    before = a._state.copy()
    assert a._kernel.step(MODEL.inverse_kinematics(y), 0.0, 0.6) is None
    assert np.array_equal(a._state, before)
    with pytest.raises(WorkspaceError):
        a.control(1, Measurement(TS, MODEL.inverse_kinematics(y), y), _window(np.array([0.0, 0.6]), 1))


def test_psd_feedforward_kernel_in_lockstep_with_reference():
    """psd-ff on the kernel (one call: the inverse dynamics at the middle of the period and the
    PSD law on IK(w(k))) against its numpy reference on the same measurements, a perturbed
    plant (the feedback works): 1e-12 relative per step, the PSD state too."""
    a, b = _pair("psd-ff", {})
    assert (a.backend, b.backend) == ("compiled", "reference")
    plant = Plant.from_mjcf(perturbation=Perturbation(arm_length_delta=(0.001, 0.0, 0.0)), ts=TS,
                            sensor_geometry=MODEL.geometry)
    w, v, acc = reference_motion(np.arange(302) * TS)
    plant.reset(w[0])
    for k in range(300):
        m = plant.measure()
        win = ReferenceWindow(w[k + 1 : k + 2], v[k + 1 : k + 2], acc[k + 1 : k + 2])
        u_a, u_b = a.control(k, m, win), b.control(k, m, win)
        assert close(u_a, u_b, 1e-12), (k, u_a, u_b)
        assert close(a.feedback._state, b.feedback._state, 1e-12)
        plant.step(u_a)
    assert np.abs(a.feedback._state[:6]).max() > 0.0


def test_psd_feedforward_kernel_declines_out_of_reach_and_keeps_its_state():
    a, _ = _pair("psd-ff", {})
    y, zero = np.array([0.0, 0.0]), np.zeros(2)
    a.control(0, Measurement(0.0, MODEL.inverse_kinematics(y), y), _window(y, 1))
    before = a.feedback._state.copy()
    assert a.feedback._kernel.step_feedforward(MODEL.inverse_kinematics(y), y, zero, zero, np.array([0.0, 0.6]),
                                               zero, zero) is None
    assert np.array_equal(a.feedback._state, before)
    with pytest.raises(WorkspaceError):
        a.control(1, Measurement(TS, MODEL.inverse_kinematics(y), y), _window(np.array([0.0, 0.6]), 1))
