"""The baselines: the PSD tuning's margins against an independent frequency response, the
feedforward of ``psd-ff`` against the model, and the backlash correction against the plant."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize, signal

from sliding_star import controllers
from sliding_star.controllers import psd_tuning
from sliding_star.controllers.backlash import BacklashCompensated
from sliding_star.controllers.psd import drive_space_inertia
from sliding_star.controllers.psd_ff import feedforward
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement

MODEL = RobotModel.from_mjcf()
TS = 0.002
MASS = drive_space_inertia(MODEL)


def _scipy_loop(g: psd_tuning.PSDGains, delay: int = 0):
    """L(z) built with scipy: the ZOH of 1/(m s^2) by cont2discrete, the PID by its parts."""
    num_p, den_p, _ = signal.cont2discrete(([1.0 / MASS], [1.0, 0.0, 0.0]), TS, method="zoh")
    num_p = np.trim_zeros(np.ravel(num_p), "f")
    den_p = np.polymul(np.ravel(den_p), np.r_[1.0, np.zeros(delay)])
    a = g.t_f / (g.t_f + TS)
    # PID parts: Kp, Ki Ts z/(z-1), (1-a) Kd/Ts (z-1)/(z-a), summed over (z-1)(z-a).
    c_num = (g.kp * np.poly([1.0, a]) + g.ki * TS * np.polymul([1.0, 0.0], [1.0, -a])
             + (1.0 - a) * g.kd / TS * np.poly([1.0, 1.0]))
    c_den = np.poly([1.0, a])

    num, den = np.polymul(c_num, num_p), np.polymul(c_den, den_p)
    num = np.r_[np.zeros(den.size - num.size), num]  # freqz reads powers of z^-1: equal lengths

    def response(w):
        _, h = signal.freqz(num, den, worN=np.atleast_1d(w) * TS)
        return h

    return response, np.polyadd(den, num)


def _independent_margins(g: psd_tuning.PSDGains, delay: int = 0) -> tuple[float, float, float]:
    """(crossover [rad/s], PM [deg], GM [dB] above the crossover) by root finding on scipy's response."""
    response, _ = _scipy_loop(g, delay)
    nyq = np.pi / TS
    w = np.geomspace(1e-3 * nyq, 0.999999 * nyq, 4000)
    mag = np.abs(response(w))
    i = np.nonzero(np.diff(np.sign(mag - 1.0)))[0][-1]
    wc = optimize.brentq(lambda x: abs(response(x)[0]) - 1.0, w[i], w[i + 1], xtol=1e-12)
    pm = 180.0 + np.degrees(np.angle(response(wc)[0]))  # the phase lies in (-180, 0] there
    im = np.imag(response(w))
    above = [j for j in np.nonzero(np.diff(np.sign(im)))[0] if w[j] > wc and np.real(response(w[j]))[0] < 0]
    if not above:
        return wc, pm, np.inf
    j = above[0]
    wp = optimize.brentq(lambda x: np.imag(response(x)[0]), w[j], w[j + 1], xtol=1e-12)
    return wc, pm, -20.0 * np.log10(abs(response(wp)[0]))


@pytest.mark.parametrize("design", ["tuned", "omega100", "omega50"])
def test_margins_against_an_independent_frequency_response(design):
    """The tuning's margins against scipy's freqz with root finding: crossover to 1e-3, PM to
    0.05 deg, GM to 0.05 dB; stability from scipy's closed-loop roots. Measured: the tuned design
    crossover 241.2 rad/s, PM 45.0 deg, GM 10.8 dB; omega = 100: PM 23.0 deg, GM 6.93 dB."""
    if design == "tuned":
        g, m = psd_tuning.tune(MASS, TS)
    else:
        g = psd_tuning.pid_gains(MASS, 100.0 if design == "omega100" else 50.0, TS)
        m = psd_tuning.margins(g, MASS, TS)
    wc, pm, gm = _independent_margins(g)
    assert m.crossover == pytest.approx(wc, rel=1e-3)
    assert m.pm_deg == pytest.approx(pm, abs=0.05)
    assert m.gm_db == pytest.approx(gm, abs=0.05)
    _, char = _scipy_loop(g)
    assert m.stable == bool(np.all(np.abs(np.roots(char)) < 1.0))
    if design == "tuned":
        assert m.stable and m.pm_deg >= 45.0 - 1e-3 and m.gm_db >= 6.0 and m.gm_low_db >= 6.0
        assert m.crossover > psd_tuning.margins(psd_tuning.pid_gains(MASS, 52.0, TS), MASS, TS).crossover


def test_tuning_is_the_highest_crossover_meeting_the_margins():
    """5 % more ω on the tuned shape breaks a margin (the bisection stopped at the boundary)."""
    g, _ = psd_tuning.tune(MASS, TS)
    m = psd_tuning.margins(psd_tuning.pid_gains(MASS, 1.05 * g.omega, TS, g.p), MASS, TS)
    assert not (m.stable and m.pm_deg >= 45.0 and m.gm_db >= 6.0 and m.gm_low_db >= 6.0)


def test_a_sample_of_delay_lowers_the_tuned_bandwidth():
    g0, m0 = psd_tuning.tune(MASS, TS)
    g1, m1 = psd_tuning.tune(MASS, TS, delay=1)
    wc, pm, _ = _independent_margins(g1, delay=1)
    assert m1.crossover == pytest.approx(wc, rel=1e-3) and m1.pm_deg == pytest.approx(pm, abs=0.05)
    assert m1.crossover < 0.8 * m0.crossover


def test_tuning_rejects_bad_input():
    with pytest.raises(ParameterError, match="mass"):
        psd_tuning.tune(-1.0, TS)


def test_feedforward_is_the_inverse_dynamics_of_the_model():
    """The model's acceleration under u_ff is the reference's to rounding; at rest u_ff is the
    gravity compensation; it has no internal part."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        w, wd, wdd = rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.5, 0.5, 2), rng.uniform(-10, 10, 2)
        u = feedforward(MODEL, w, wd, wdd)
        assert np.allclose(MODEL.acceleration(w, wd, u), wdd, rtol=0, atol=1e-10)
        assert np.linalg.norm(MODEL.internal_force(w, u)) <= 1e-10
    w = np.array([0.02, -0.01])
    assert np.allclose(feedforward(MODEL, w, np.zeros(2), np.zeros(2)), MODEL.distribute(w, np.zeros(2)), atol=1e-12)


def test_psd_ff_registered_and_its_backends():
    """psd-ff runs on Sliding Star's compiled kernel ("auto", "compiled") or the reference; the
    model-based velocity estimates only on the reference (as the PSD's)."""
    assert "psd-ff" in controllers.available() and "backlash-compensated" in controllers.available()
    for backend, expected in (("auto", "compiled"), ("compiled", "compiled"), ("reference", "reference")):
        ctrl = controllers.make("psd-ff", backend=backend)
        ctrl.reset(MODEL, TS)
        assert ctrl.backend == expected
    with pytest.raises(ParameterError, match="velocity = 'difference'"):
        controllers.make("psd-ff", backend="compiled", velocity="observer")


def test_psd_margin_tuning_option():
    ctrl = controllers.make("psd", omega=None)
    ctrl.reset(MODEL, TS)
    g, _ = psd_tuning.tune(MASS, TS)
    assert (ctrl.kp, ctrl.ki, ctrl.kd) == pytest.approx((g.kp, g.ki, g.kd), rel=1e-12)


class _Echo:
    """Returns a fixed force and keeps the measurement it was given."""

    horizon = 1

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def reset(self, model, ts):
        pass

    def control(self, k, measurement, reference):
        self.seen = measurement
        return self.u


def test_backlash_correction_moves_each_reading_by_half_the_gap_against_the_needed_force():
    """At rest the needed force is the gravity compensation; each reading moves by g/2 opposite
    its sign (tanh(|u_g| / 1 N) = 1 to 1e-6 at these forces), the platform by FK of them."""
    inner = _Echo(np.zeros(3))
    gap = np.array([4e-4, 6e-4, 1e-3])
    ctrl = BacklashCompensated(inner, gap)
    ctrl.reset(MODEL, TS)
    y = np.array([0.01, 0.02])
    q = MODEL.inverse_kinematics(y)
    window = controllers.ReferenceWindow(y[None, :], np.zeros((1, 2)), np.zeros((1, 2)))
    ctrl.control(0, Measurement(0.0, q, y), window)
    sign = np.sign(MODEL.distribute(y, np.zeros(2)))
    assert np.allclose(inner.seen.q, q - 0.5 * gap * sign, atol=1e-9)
    assert np.allclose(inner.seen.y, MODEL.forward_kinematics(inner.seen.q), atol=1e-12)
    with pytest.raises(ParameterError, match="gap"):
        BacklashCompensated(inner, [-1e-3, 0, 0])
