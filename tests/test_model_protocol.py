"""The model protocol (``sliding_star.model.protocol``): both models satisfy it, and every one of
its operations gives the same numbers on Sliding Star's closed form and on the generic model of
the same MJCF (``mjcf/robots/sliding_star.xml``).

The two are independent computations: the closed form from the geometry read off the MJCF
(``RobotModel``), the generic model from MuJoCo's kinematics, inertia and constraint Jacobian
with the loops closed by Newton's method (``GenericModel``). Tolerances: 1e-12 relative for
positions and 1e-11 for the dynamic terms (measured: up to 2e-13 on the drive positions, 1e-13
on f and the internal force, ~5e-14 on the rest), and the same bounds for each model's
``ModelPoint`` against its own model's methods (the compiled kernel against the numpy closed
form; the one-pass evaluation against the generic model's methods).
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star.builders.sliding_star_mjcf import MJCF_DIR
from sliding_star.errors import NumericalError, WorkspaceError
from sliding_star.model.closed_form import ClosedFormPoint, PointTerms, RobotModel
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.model.protocol import Model, ModelPoint
from sliding_star.model.terms import PointEvaluation

MJCF = MJCF_DIR / "robots" / "sliding_star.xml"
#: Relative tolerances: positions and kinematics; dynamic terms.
KINEMATIC, DYNAMIC = 1e-12, 1e-11
#: Platform states (y [m], y' [m/s]) and drive forces u [N] spread over the workspace.
STATES = [((0.0, 0.0), (0.0, 0.0), (0.0, 0.0, 0.0)),
          ((0.02, -0.03), (0.3, -0.2), (5.0, -3.0, 2.0)),
          ((-0.05, 0.04), (-0.4, 0.1), (-20.0, 10.0, 30.0)),
          ((0.06, 0.05), (0.0, 0.5), (1.0, 1.0, -40.0))]
FORCE = np.array([3.0, -4.0])  # a resultant F [N]


@pytest.fixture(scope="module")
def models() -> tuple[RobotModel, GenericModel]:
    return RobotModel.from_mjcf(MJCF), GenericModel.from_mjcf(MJCF)


def _relative(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1.0))


def _states():
    for y, yd, u in STATES:
        yield np.array(y), np.array(yd), np.array(u)


def _protocol_members(protocol: type) -> set[str]:
    names = set(getattr(protocol, "__annotations__", {}))
    return names | {n for n, v in vars(protocol).items() if callable(v) and not n.startswith("_")}


def test_both_models_and_their_points_satisfy_the_protocol(models):
    closed, generic = models
    plain = RobotModel(closed.geometry)
    plain.kernel = None  # the numpy closed form, as without the compiled kernels
    y = np.array([0.01, 0.02])
    for m in (closed, generic, plain):
        assert isinstance(m, Model)
        assert isinstance(m.at(y), ModelPoint)
    assert isinstance(closed.at(y), PointTerms) and isinstance(plain.at(y), ClosedFormPoint)
    assert isinstance(generic.at(y), PointEvaluation)
    assert closed.kernel is not None and generic.kernel is None
    for name in ("star4", "rotary_platform"):  # the other robots of the family
        other = GenericModel.from_mjcf(MJCF_DIR / "robots" / f"{name}.xml")
        assert isinstance(other, Model) and isinstance(other.at(np.zeros(other.n_outputs)), ModelPoint)


def test_the_attributes_agree(models):
    closed, generic = models
    for name in ("name", "n_outputs", "n_drives", "output_names", "output_units", "drive_units"):
        assert getattr(closed, name) == getattr(generic, name), name
    np.testing.assert_array_equal(closed.force_limit, generic.force_limit)
    np.testing.assert_array_equal(closed.drive_index, generic.drive_index)


def test_kinematics_agree(models):
    closed, generic = models
    for y, _, _ in _states():
        q = closed.inverse_kinematics(y)
        assert _relative(generic.inverse_kinematics(y), q) <= KINEMATIC
        s = closed.joint_coordinates(y)
        assert _relative(generic.joint_coordinates(y), s) <= KINEMATIC
        np.testing.assert_array_equal(s[closed.drive_index], q)
        assert _relative(closed.forward_kinematics(q), y) <= KINEMATIC
        assert _relative(generic.forward_kinematics(q), y) <= KINEMATIC
        assert _relative(generic.drive_jacobian(y), closed.drive_jacobian(y)) <= KINEMATIC
        assert abs(generic.conditioning(y) - closed.conditioning(y)) <= KINEMATIC
        phi_s, r = closed.constraint_jacobian(y), closed.null_space(y)
        assert _relative(generic.constraint_jacobian(y), phi_s) <= KINEMATIC  # same rows, same signs
        assert _relative(generic.null_space(y), r) <= KINEMATIC
        assert np.abs(phi_s @ r).max() <= 1e-13  # eq. (2): Phi_s R = 0
        for m in models:
            m.check_workspace(y)
    for m in models:
        with pytest.raises(WorkspaceError, match="far point"):
            m.check_workspace(np.array([0.5, 0.5]), "far point")


def test_dynamics_agree(models):
    closed, generic = models
    for y, yd, u in _states():
        assert _relative(generic.reduced_mass(y), closed.reduced_mass(y)) <= DYNAMIC
        assert _relative(generic.gravity_force(y), closed.gravity_force(y)) <= DYNAMIC
        (f_c, g_c), (f_g, g_g) = closed.dynamics(y, yd), generic.dynamics(y, yd)
        assert _relative(f_g, f_c) <= DYNAMIC and _relative(g_g, g_c) <= DYNAMIC
        assert _relative(generic.acceleration(y, yd, u), closed.acceleration(y, yd, u)) <= DYNAMIC
        drive = closed.distribute(y, FORCE)
        assert _relative(generic.distribute(y, FORCE), drive) <= DYNAMIC
        assert _relative(closed.drive_jacobian(y).T @ drive + closed.gravity_force(y), FORCE) <= DYNAMIC  # (4), (6)
        assert _relative(generic.internal_force(y, u), closed.internal_force(y, u)) <= DYNAMIC
        assert np.abs(closed.internal_force(y, drive)).max() <= 1e-9  # minimum norm: no internal part


def _point_against_model(point: ModelPoint, m: Model, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> None:
    """Every term of ``m.at(y, [yd])`` against the model's own methods at (y, yd)."""
    f, g = m.dynamics(y, yd)
    assert _relative(point.reduced_mass, m.reduced_mass(y)) <= DYNAMIC
    assert _relative(point.g, g) <= DYNAMIC
    assert _relative(point.gravity_force, m.gravity_force(y)) <= DYNAMIC
    assert _relative(point.drive_jacobian, m.drive_jacobian(y)) <= KINEMATIC
    assert _relative(point.f, f[None, :]) <= DYNAMIC
    assert _relative(point.drift(yd), f) <= DYNAMIC
    assert _relative(point.drift(0.5 * yd), m.dynamics(y, 0.5 * yd)[0]) <= DYNAMIC  # a velocity not asked for
    assert _relative(point.force_acceleration(yd, FORCE), f + g @ FORCE) <= DYNAMIC  # eq. (5)
    assert _relative(point.acceleration(yd, u), m.acceleration(y, yd, u)) <= DYNAMIC
    drive = point.distribute(FORCE)
    assert _relative(drive, m.distribute(y, FORCE)) <= DYNAMIC
    a = m.acceleration(y, yd, u)
    assert _relative(point.inverse_dynamics(yd, a), m.drive_jacobian(y).T @ u + m.gravity_force(y)) <= DYNAMIC


def test_points_agree_with_their_models_and_each_other(models):
    closed, generic = models
    plain = RobotModel(closed.geometry)
    plain.kernel = None
    for y, yd, u in _states():
        points = {"compiled": closed.at(y, [yd]), "numpy": plain.at(y, [yd]), "generic": generic.at(y, [yd])}
        _point_against_model(points["compiled"], closed, y, yd, u)
        _point_against_model(points["numpy"], plain, y, yd, u)
        _point_against_model(points["generic"], generic, y, yd, u)
        want = points["compiled"]
        for label in ("numpy", "generic"):
            got = points[label]
            for name in ("reduced_mass", "g", "gravity_force", "drive_jacobian", "f"):
                assert _relative(getattr(got, name), getattr(want, name)) <= DYNAMIC, (label, name)
            assert _relative(got.distribute(FORCE), want.distribute(FORCE)) <= DYNAMIC, label
            assert _relative(got.inverse_dynamics(yd, yd), want.inverse_dynamics(yd, yd)) <= DYNAMIC, label


def test_a_point_nearby_starts_the_loop_closure(models):
    """``near`` keeps the assembly mode; the numbers are those of a fresh evaluation (to the
    closure tolerance)."""
    _, generic = models
    y, yd = np.array([0.02, -0.03]), np.array([0.3, -0.2])
    first = generic.at(y, [yd])
    second = generic.at(y + 1e-3, [yd], near=first)
    fresh = GenericModel.from_mjcf(MJCF).at(y + 1e-3, [yd])
    assert _relative(second.f, fresh.f) <= DYNAMIC
    assert _relative(second.g, fresh.g) <= DYNAMIC


def test_out_of_reach_is_a_workspace_error(models):
    closed, generic = models
    plain = RobotModel(closed.geometry)
    plain.kernel = None
    far = np.array([2.0, 2.0])
    for m in (closed, plain):
        with pytest.raises(WorkspaceError):
            m.at(far)
    with pytest.raises(NumericalError):
        generic.at(far)


def test_every_protocol_member_is_checked():
    """The tests above cover the whole protocol: a new member needs a comparison here."""
    covered_model = {"name", "n_outputs", "n_drives", "output_names", "output_units", "drive_units", "force_limit",
                     "drive_index", "kernel", "inverse_kinematics", "joint_coordinates", "forward_kinematics",
                     "check_workspace", "drive_jacobian", "conditioning", "constraint_jacobian", "null_space",
                     "reduced_mass", "dynamics", "gravity_force", "acceleration", "distribute", "internal_force", "at"}
    covered_point = {"reduced_mass", "g", "gravity_force", "drive_jacobian", "f", "drift", "force_acceleration",
                     "acceleration", "distribute", "inverse_dynamics"}
    assert _protocol_members(Model) == covered_model
    assert _protocol_members(ModelPoint) == covered_point
