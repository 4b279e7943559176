"""Velocity estimates (``controllers.velocity``): against exact motion, the alpha-beta closed
form, the GPC's virtual past positions, and measured on the test trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.controllers.velocity import ObserverNoise, VelocityEstimator, model_acceleration, observer_gain
from sliding_star.scenarios import config, runner
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel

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


def _zoh_motion(bias: np.ndarray, steps: int = 40, seed: int = 3):
    """Positions at the samples of a motion from rest with a piecewise-constant acceleration
    (one random value per period, as under a zero-order hold), its velocities and accelerations,
    and a model acceleration wrong by the constant ``bias`` (m/s²)."""
    rng = np.random.default_rng(seed)
    acc = rng.uniform(-20.0, 20.0, (steps, 2))  # ā(j) over [j Ts, (j+1) Ts]
    p, v = np.zeros((steps + 1, 2)), np.zeros((steps + 1, 2))
    for j in range(steps):
        p[j + 1] = p[j] + TS * v[j] + 0.5 * TS * TS * acc[j]
        v[j + 1] = v[j] + TS * acc[j]
    return p, v, acc, acc + bias


@pytest.mark.parametrize("bias", [np.zeros(2), np.array([2.0, -9.81 * 0.1])])
def test_disturbance_estimate_is_exact_on_a_zero_order_hold_motion_whatever_a_constant_model_error(bias):
    """Velocity and velocity increment exact (to 1e-9 m/s) from the third sample on, with the
    model's acceleration right or wrong by a constant; the backward difference is Ts/2 ā(k-1)
    late, its increment Ts (ā(k-1) - ā(k-2)) / 2 off."""
    p, v, acc, model = _zoh_motion(bias)
    est, diff = VelocityEstimator("disturbance", TS, 2), VelocityEstimator("difference", TS, 2)
    for k in range(len(p)):
        a = model[k - 1] if k else None  # the model's acceleration over the last period
        est.update(p[k], a)
        diff.update(p[k])
        if k >= 2:
            assert np.allclose(est.velocity, v[k], rtol=0, atol=1e-9)
            assert np.allclose(est.increment, TS * acc[k - 1], rtol=0, atol=1e-9)
            assert np.allclose(est.disturbance, -bias, rtol=0, atol=1e-6)
            assert np.allclose(diff.velocity, v[k] - 0.5 * TS * acc[k - 1], rtol=0, atol=1e-9)
            assert np.allclose(diff.increment, 0.5 * TS * (acc[k - 1] + acc[k - 2]), rtol=0, atol=1e-9)


def test_disturbance_estimate_at_rest_is_zero_under_a_wrong_model():
    """At rest under constant forces the model may predict any acceleration (an unknown payload,
    friction): the estimate (and so the incremental GPC's state) is zero from the third sample,
    while the half-step estimate carries Ts/2 times the model's error."""
    p, a = np.array([0.01, -0.02]), np.array([0.98, -3.0])
    est, half = VelocityEstimator("disturbance", TS, 2), VelocityEstimator("half-step", TS, 2)
    for k in range(5):
        est.update(p, a if k else None)
        half.update(p, a if k else None)
    assert np.array_equal(est.velocity, np.zeros(2)) and np.array_equal(est.increment, np.zeros(2))
    assert np.allclose(half.velocity, 0.5 * TS * a, rtol=1e-12)


@pytest.mark.parametrize("kind", ["half-step", "observer", "disturbance"])
@pytest.mark.parametrize("name", ["gpc-full", "gpc-incremental"])
def test_gpc_virtual_positions_give_the_estimates(kind, name):
    """The past positions handed to the backward differences reproduce the estimate to rounding:
    v̂(k), v̂(k-1) for full actions; for increments the measured position difference y(k) - y(k-1)
    and the estimated velocity increment (the state (15))."""
    ctrl = controllers.make(name, velocity=kind, backend="reference")
    ctrl.reset(MODEL, TS)
    rng = np.random.default_rng(1)
    v_prev, hist = np.zeros(2), []
    for k in range(6):
        y = rng.uniform(-1e-3, 1e-3, 2)
        virtual = ctrl._virtual_history(y, hist, 0)  # as control() calls it
        v = ctrl._vel.velocity.copy()
        if name == "gpc-full":
            if k >= 1:
                assert np.allclose((y - virtual[0]) / TS, v, rtol=1e-9, atol=1e-12)
            if k >= 2:
                assert np.allclose((virtual[0] - virtual[1]) / TS, v_prev, rtol=1e-9, atol=1e-12)
        else:
            if k >= 1:
                assert np.array_equal(virtual[0], hist[0])
            if k >= 2:
                inc = (y - virtual[0]) - (virtual[0] - virtual[1])
                assert np.allclose(inc / TS, ctrl._vel.increment, rtol=1e-9, atol=1e-9)
        assert len(virtual) == min(k, 2)
        ctrl._applied(rng.uniform(-50.0, 50.0, 3))  # the drive forces of this step
        hist, v_prev = [y, *hist][:2], v


def test_bad_choice_is_named():
    with pytest.raises(ParameterError, match="velocity must be one of"):
        controllers.make("gpc", velocity="central")
    with pytest.raises(ParameterError, match="velocity = 'difference'"):
        controllers.make("psd", velocity="observer", backend="compiled")


def test_default_estimate_on_the_test_trajectory():
    """Ideal plant, the defaults (velocity "disturbance"; qu 3e-7 full, 7e-7 incremental) against
    the backward difference at the same qu and psd-ff. Measured: RMS 2.42e-5 mm full, 1.37e-4 mm
    incremental, psd-ff 1.61e-4 mm; with the backward difference the full-action loop rings
    (0.145 mm RMS, 191 µm final) and the incremental one diverges (stopped at 50 mm). Asserted: each default at least
    as good as psd-ff (full: 3x better), the difference at the same qu 100x worse or stopped."""
    scn = config.load("paper_experiment")
    scn.output["record"] = scn.output["figure"] = False
    scn.controllers = [dict(name=n, label=f"{n} {v}", params={"velocity": v}) for n in ("gpc-full", "gpc-incremental")
                       for v in ("disturbance", "difference")] + [dict(name="psd-ff", label="psd-ff", params={})]
    result = runner.execute(runner.prepare(scn))
    m = result.metrics
    status = {r.label: r.status for r in result.runs}
    ff = m["psd-ff"]["rms_error_mm"]
    assert m["gpc-full disturbance"]["rms_error_mm"] <= ff / 3, m["gpc-full disturbance"]["rms_error_mm"]
    assert m["gpc-incremental disturbance"]["rms_error_mm"] <= ff, m["gpc-incremental disturbance"]["rms_error_mm"]
    for n in ("gpc-full", "gpc-incremental"):
        assert status[f"{n} disturbance"] == "ok"
        worse = m[f"{n} difference"]["rms_error_mm"] >= 100 * m[f"{n} disturbance"]["rms_error_mm"]
        assert worse or status[f"{n} difference"] != "ok", (n, m[f"{n} difference"]["rms_error_mm"])
