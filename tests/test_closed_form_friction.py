"""The drives' viscous friction in Sliding Star's closed form: with joint damping b on the drive
joints of the MJCF, the velocity term of (3) gets -J^T B J y'. Every path of the closed form
(numpy, the compiled kernel's terms, the CasADi twin, the exported C's constants) against the
generic model of the same MJCF (MuJoCo's dof damping as a velocity-dependent passive force).
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.controllers.export import generator
from sliding_star.model.closed_form import ClosedFormPoint, RobotModel
from sliding_star.model.kinematics import Geometry
from sliding_star.model.mjcf_model import GenericModel

try:
    from sliding_star.model.casadi_model import CasadiModel  # the optional extra casadi
except ImportError:
    CasadiModel = None

DAMPING = (6.0, 6.0, 6.0)


@pytest.fixture(scope="module")
def models():
    """The closed form and the generic model of the shipped MJCF with damping [6, 6, 6] N s/m."""
    model = mjcf.load_model(None, mjcf.Perturbation(viscous_friction=DAMPING))
    return RobotModel(Geometry.from_model(model)), GenericModel(model, "sliding_star damped")


def _states(n: int = 6):
    rng = np.random.default_rng(3)
    return [(rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.5, 0.5, 2)) for _ in range(n)]


def test_the_geometry_reads_the_drives_damping(models):
    closed, _ = models
    assert closed.damping.tolist() == list(DAMPING)
    assert RobotModel.from_mjcf().damping.tolist() == [0.0, 0.0, 0.0]


def test_the_velocity_term_equals_the_generic_models_to_1e_9(models):
    """f(y, y') of (5), numpy and compiled, against GenericModel's: measured 1e-15 relative."""
    closed, generic = models
    for y, v in _states():
        f_ref, g_ref = generic.dynamics(y, v)
        scale = np.max(np.abs(f_ref))
        f, g = closed.dynamics(y, v)
        assert np.max(np.abs(f - f_ref)) <= 1e-9 * scale, (y, v, f, f_ref)
        assert np.allclose(g, g_ref, rtol=1e-9, atol=0.0)
        for point in (closed.at(y), ClosedFormPoint(closed, y)):
            assert np.max(np.abs(np.array(point.drift(v)) - f_ref)) <= 1e-9 * scale
        # The friction is there: without it f differs by g J^T B J y'.
        jac = closed.drive_jacobian(y)
        friction = g @ (jac.T @ (np.array(DAMPING) * (jac @ v)))
        undamped = RobotModel(Geometry.from_model(mjcf.load_model(None))).dynamics(y, v)[0]
        assert np.allclose(undamped - friction, f_ref, rtol=1e-9, atol=1e-12)


def test_inverse_dynamics_and_acceleration_take_the_friction(models):
    """F = R^T M R y'' - h and y'' under u, compiled terms against the numpy closed form."""
    closed, generic = models
    u = np.array([5.0, -3.0, 2.0])
    for y, v in _states(3):
        point = closed.at(y)
        a = np.array(point.acceleration(v, u))
        assert np.allclose(a, closed.acceleration(y, v, u), rtol=1e-9, atol=1e-12)
        assert np.allclose(point.inverse_dynamics(v, a), closed.gravity_force(y) + closed.drive_jacobian(y).T @ u,
                           rtol=1e-9, atol=1e-9)
        assert np.allclose(a, generic.acceleration(y, v, u), rtol=1e-9, atol=1e-9)


@pytest.mark.skipif(CasadiModel is None, reason="needs the extra casadi")
def test_the_casadi_twin_takes_the_friction(models):
    closed, _ = models
    cm = CasadiModel(closed)
    for y, v in _states(3):
        f = CasadiModel.numbers(cm.reduced(y, v)[0])
        assert np.allclose(f, closed.dynamics(y, v)[0], rtol=1e-12, atol=1e-14)


def test_the_exported_constants_carry_the_friction(models):
    """The exported C's ModelConst holds b per leg (the compiled kernels' own field)."""
    closed, _ = models
    text = generator._model_const(closed)
    assert text.count(", 6.0}") == 3, text
