"""Velocity estimates (``controllers.velocity``): against exact motion, the alpha-beta closed
form, the GPC's virtual past positions, and measured on the test trajectory."""

from __future__ import annotations

import numpy as np
import pytest

import controllers
from controllers.velocity import ObserverNoise, VelocityEstimator, model_acceleration, observer_gain
from scenarios import config, runner
from sliding_star.errors import ParameterError
from sliding_star.model import RobotModel

MODEL = RobotModel.from_mjcf()
TS = 0.002


def _constant_acceleration(kind: str, a: np.ndarray, steps: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Estimates and true velocities of p = a t²/2 from rest, the acceleration given exactly."""
    est = VelocityEstimator(kind, TS, 2)
    out, true = [], []
    for k in range(steps):
        t = k * TS
        out.append(est.update(0.5 * a * t * t, a if k else None).copy())
        true.append(a * t)
    return np.array(out), np.array(true)


def test_backward_difference_lags_half_a_sample_and_half_step_removes_it():
    a = np.array([3.0, -7.0])
    v_d, true = _constant_acceleration("difference", a)
    v_h, _ = _constant_acceleration("half-step", a)
    assert np.allclose(v_d[1:], true[1:] - 0.5 * TS * a, rtol=0, atol=1e-12)  # v(k - 1/2)
    assert np.allclose(v_h[1:], true[1:], rtol=0, atol=1e-12)


def test_observer_is_exact_when_the_model_is():
    """Started at rest on a motion from rest with the true acceleration: no innovation, exact."""
    a = np.array([3.0, -7.0])
    v_o, true = _constant_acceleration("observer", a)
    assert np.allclose(v_o, true, rtol=0, atol=1e-12)


@pytest.mark.parametrize("sigma_a, sigma_p", [(10.0, 1e-6), (1.0, 1e-6), (100.0, 1e-5)])
def test_observer_gain_is_the_alpha_beta_filter_of_the_tracking_index(sigma_a, sigma_p):
    """Steady-state Kalman gain of the white-acceleration model = Kalata's alpha-beta gains for
    the tracking index lambda = sigma_a Ts² / sigma_p, to 1e-9."""
    lam = sigma_a * TS * TS / sigma_p
    r = np.sqrt(lam * lam + 8.0 * lam)
    alpha = -(lam * lam + 8.0 * lam - (lam + 4.0) * r) / 8.0
    beta = (lam * lam + 4.0 * lam - lam * r) / 4.0
    gain = observer_gain(TS, ObserverNoise(sigma_a, sigma_p))
    assert gain == pytest.approx([alpha, beta / TS], rel=1e-9)


def test_model_acceleration_equals_the_numpy_model():
    rng = np.random.default_rng(5)
    for _ in range(10):
        y, v, u = rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.5, 0.5, 2), rng.uniform(-100, 100, 3)
        assert np.allclose(model_acceleration(MODEL, y, v, u), MODEL.acceleration(y, v, u), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", ["half-step", "observer"])
def test_gpc_virtual_positions_give_the_estimates(kind):
    """The past positions handed to the backward differences reproduce v̂(k), v̂(k-1) to rounding."""
    ctrl = controllers.make("gpc-incremental", velocity=kind, backend="reference")
    ctrl.reset(MODEL, TS)
    rng = np.random.default_rng(1)
    v_prev, hist = np.zeros(2), []
    for k in range(6):
        y = rng.uniform(-1e-3, 1e-3, 2)
        virtual = ctrl._virtual_history(y, hist, 0)  # as control() calls it
        v = ctrl._vel.velocity.copy()
        if k >= 1:
            assert np.allclose((y - virtual[0]) / TS, v, rtol=1e-9, atol=1e-12)
        if k >= 2:
            assert np.allclose((virtual[0] - virtual[1]) / TS, v_prev, rtol=1e-9, atol=1e-12)
        assert len(virtual) == min(k, 2)
        ctrl._applied(rng.uniform(-50.0, 50.0, 3))  # the drive forces of this step
        hist, v_prev = [y, *hist][:2], v


def test_bad_choice_is_named():
    with pytest.raises(ParameterError, match="velocity must be one of"):
        controllers.make("gpc", velocity="central")
    with pytest.raises(ParameterError, match="velocity = 'difference'"):
        controllers.make("psd", velocity="observer", backend="compiled")


def test_full_action_gpc_velocity_choices_on_the_test_trajectory():
    """Measured (ideal plant): RMS / max error difference 0.0257 / 0.106 mm, half-step 0.0011 /
    0.0077 mm, observer 0.0011 / 0.0077 mm (the default is the difference). Asserted: each model-based estimate at
    least 10x below the backward difference in RMS."""
    scn = config.load("paper_experiment")
    scn.output["record"] = scn.output["figure"] = False
    scn.controllers = [dict(name="gpc", label=v, params={"velocity": v}) for v in ("difference", "half-step", "observer")]
    m = runner.execute(runner.prepare(scn)).metrics
    for v in ("half-step", "observer"):
        assert m[v]["rms_error_mm"] <= 0.1 * m["difference"]["rms_error_mm"], (v, m[v]["rms_error_mm"])
        assert m[v]["max_error_mm"] <= 0.2 * m["difference"]["max_error_mm"]
