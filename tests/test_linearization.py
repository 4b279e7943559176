"""On-line difference linearization (7)-(9) reproduces f exactly at the current state.

Tolerance: 1e-12 relative to |f| (absolute 1e-15 m/s^2 where f itself is ~0), at random
states of the nominal Sliding Star model including zero velocity components, and on a synthetic
non-polynomial f.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sliding_star.controllers.linearization import difference_linearization
from sliding_star.model.closed_form import RobotModel

MODEL = RobotModel.from_mjcf()


def robot_f(y, yd):
    return MODEL.dynamics(y, yd)[0]


def synthetic_f(y, yd):
    """A non-quadratic velocity term with f(y, 0) = 0 for all y."""
    return np.array(
        [np.sin(y[0]) * yd[0] * yd[1] + yd[1] ** 3 + np.tanh(yd[0]) * np.cos(y[1]), np.exp(y[1]) * np.sin(yd[0] + 2 * yd[1])]
    )


def check_exact(fun, y, yd):
    lin = difference_linearization(fun, y, yd)
    x = np.concatenate([y, yd])
    lhs = lin.a_c @ x  # eq. (9)
    ref = np.concatenate([yd, fun(y, yd)])
    assert np.all(lin.a1 == 0.0)
    assert np.all(np.isfinite(lin.a_c))
    err = np.max(np.abs(lhs[2:] - ref[2:]))
    assert err <= 1e-12 * np.max(np.abs(ref[2:])) + 1e-15
    assert np.array_equal(lhs[:2], yd)
    return lin


velocity = st.one_of(st.just(0.0), st.floats(-1.0, 1.0))


@settings(max_examples=150, deadline=None)
@given(x=st.floats(-0.1, 0.1), z=st.floats(-0.1, 0.1), v1=velocity, v2=velocity)
def test_robot_model_reproduced_exactly(x, z, v1, v2):
    check_exact(robot_f, np.array([x, z]), np.array([v1, v2]))


@pytest.mark.parametrize("yd", [(0.0, 0.0), (0.0, 0.7), (-0.4, 0.0), (1e-14, 0.5), (0.3, -2e-12), (0.5, 0.6)])
def test_zero_and_tiny_velocity_components(yd):
    rng = np.random.default_rng(1)
    for _ in range(20):
        y = rng.uniform(-0.1, 0.1, 2)
        check_exact(robot_f, y, np.array(yd))
        check_exact(synthetic_f, y, np.array(yd))


def test_random_states_synthetic():
    rng = np.random.default_rng(2)
    for _ in range(500):
        y, yd = rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)
        yd[rng.random(2) < 0.3] = 0.0
        check_exact(synthetic_f, y, yd)


def test_epsilon_column_is_the_local_slope():
    """A zero component's column is the slope over [0, eps]: close to the derivative."""
    y, yd = np.array([0.03, -0.02]), np.array([0.0, 0.6])
    lin = difference_linearization(robot_f, y, yd)
    h = 1e-6
    deriv = (robot_f(y, yd + [h, 0]) - robot_f(y, yd - [h, 0])) / (2 * h)
    assert np.allclose(lin.a2[:, 0], deriv, rtol=1e-5, atol=1e-8)
