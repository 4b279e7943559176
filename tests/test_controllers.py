"""Closed-loop tests of the controllers on the MuJoCo plant (Ts = 2 ms) and their API.

Stated tolerances:
* ideal plant, figure-eight (|y| <= 0.12 m, rest to rest, peak speed >= 0.5 m/s): both GPC
  variants RMS error <= 0.2 µm and max <= 0.5 µm with the defaults; PSD+gravity is
  reported beside them (asserted only inside a broad band so the documented figure stays true);
* offset-free: Coulomb friction 3 N per guide + payload unknown to the model, 0.5 s move, 1 s
  hold: incremental GPC (qu = 3e-5: at the default it hunts around the goal) final error <= 2 um;
  full-action GPC offset >= 5x that and offset(1.0 kg) / offset(0.5 kg) in [1.6, 2.4];
* antagonism: plant arm 1 longer by 1 mm, encoders read through the nominal calibration:
  PSD internal force RMS >= 10 N (true geometry); both GPC <= 0.05 N once the first 50 ms (the
  0.6 mm step the miscalibrated encoders show at t = 0, which saturates the drives) are over;
  PSD without anti-windup winds its integrators up far beyond the drive limit;
* controllers never output non-finite forces; invalid parameters raise one clear error.

Run with ``-s`` to see the measured numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sliding_star import controllers
from closed_loop import figure_eight, point_to_point, run
from sliding_star.controllers.api import ReferenceWindow
from sliding_star.controllers.gravity import GravityCompensated
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.builders.sliding_star_mjcf import Perturbation
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement, Plant

TS = 0.002
MODEL = RobotModel.from_mjcf()
FIG8_T = 3.0  # peak speed 0.74 m/s, max radius 0.111 m
FIG8_STEPS = int((FIG8_T + 0.1) / TS)


def report(label: str, text: str) -> None:
    print(f"\n[measured] {label}: {text}")


# ------------------------------------------------------------------------------ registry / API
def test_registry_names_and_composition():
    assert {"gpc-full", "gpc-incremental", "psd", "gravity"} <= set(controllers.available())
    assert "gpc" not in controllers.available()  # an alias of gpc-full, not a second name
    c = controllers.make("psd+gravity")
    assert isinstance(c, GravityCompensated) and c.horizon == 1
    assert controllers.make("gpc", n=12).horizon == 12
    with pytest.raises(ParameterError, match="did you mean 'gpc'"):
        controllers.make("gcp")
    with pytest.raises(ParameterError, match="only 'NAME\\+gravity'"):
        controllers.make("psd+friction")
    with pytest.raises(ParameterError, match="unexpected keyword"):
        controllers.make("psd", gain=3)


# ------------------------------------------------------------------------------ ideal tracking
def test_figure_eight_reference_is_demanding():
    t = np.arange(0, FIG8_T + 0.2, TS)
    p, v, _ = figure_eight(FIG8_T)(t)
    assert np.max(np.linalg.norm(p, axis=1)) <= 0.12
    assert np.max(np.linalg.norm(v, axis=1)) >= 0.5
    assert np.allclose(p[[0, -1]], 0.0, atol=1e-12) and np.allclose(v[[0, -1]], 0.0, atol=1e-12)


@pytest.fixture(scope="module")
def fig8():
    results = {}
    for name, kw in [
        ("gpc", {}),
        ("gpc-incremental", {}),
        ("psd+gravity", {}),
        ("gpc", {"design": "drives"}),
    ]:
        plant = Plant.from_mjcf(ts=TS)
        results[(name, tuple(kw.items()))] = run(controllers.make(name, **kw), plant, MODEL, figure_eight(FIG8_T), FIG8_STEPS)
    for key, r in results.items():
        report(f"figure-eight {key}", f"RMS {r.rms * 1e6:.3g} µm, max {r.max * 1e6:.3g} µm, "
               f"internal RMS {r.internal_rms:.2e} N, copper {r.copper_energy:.2f} J")
    return results


@pytest.mark.parametrize("name", ["gpc", "gpc-incremental"])
def test_gpc_tracks_figure_eight(fig8, name):
    """Measured: RMS / max 0.0127 / 0.036 µm (full), 0.054 / 0.178 µm (incremental)."""
    r = fig8[(name, ())]
    assert r.rms <= 0.2e-6
    assert r.max <= 0.5e-6


def test_gpc_direct_drive_design_tracks_figure_eight(fig8):
    """Measured: RMS / max 0.0113 / 0.029 µm."""
    r = fig8[("gpc", (("design", "drives"),))]
    assert r.rms <= 0.2e-6 and r.max <= 0.5e-6
    assert r.internal_rms <= 1e-3  # minimum-norm solution of the rank-deficient system


def test_gpc_with_increment_limit_keeps_the_drive_force_slew():
    """increment_limit = 0.01 N per sample on the figure-eight's first 0.3 s (N = 10): every
    commanded drive force moves by at most 0.01 N per step (to the QP's feasibility tolerance,
    1e-10 (1 + |bound|)), while the unconstrained GPC moves them by up to 0.019 N; the slew-limited
    one lags (measured RMS 0.058 mm against 0.004 mm)."""
    free = run(controllers.make("gpc", n=10, design="drives"), Plant.from_mjcf(ts=TS), MODEL, figure_eight(FIG8_T), 150)
    slew = run(controllers.make("gpc", n=10, design="drives", increment_limit=0.01), Plant.from_mjcf(ts=TS), MODEL,
               figure_eight(FIG8_T), 150)
    assert np.abs(np.diff(free.u, axis=0)).max() > 0.015
    assert np.abs(np.diff(slew.u, axis=0)).max() <= 0.01 + 1e-9
    assert slew.rms <= 0.2e-3


def test_gpc_with_output_bounds_keeps_the_platform_in_the_box():
    """The figure-eight reaches x = +0.1 m; with output_bounds x <= 0.05 m the predicted
    positions are kept inside, and on the ideal plant the platform overshoots the bound by at
    most 0.5 mm (measured 0.24 mm: it arrives at 0.7 m/s and the prediction is linearized), against
    more than 40 mm beyond it without."""
    box = ((-1.0, -1.0), (0.05, 1.0))
    free = run(controllers.make("gpc"), Plant.from_mjcf(ts=TS), MODEL, figure_eight(FIG8_T), 700)
    kept = run(controllers.make("gpc", output_bounds=box), Plant.from_mjcf(ts=TS), MODEL, figure_eight(FIG8_T), 700)
    assert free.y[:, 0].max() > 0.09
    assert kept.y[:, 0].max() <= 0.05 + 5e-4


def test_psd_figures_beside(fig8):
    r = fig8[("psd+gravity", ())]
    # a finding, not a requirement: a stiff PSD tracks to about half a millimetre here
    assert 0.1e-3 < r.rms < 2e-3


# ------------------------------------------------------------------------------ offset-free
def perturbed_hold(name, payload, **params):
    plant = Plant.from_mjcf(ts=TS, perturbation=Perturbation(payload=payload, coulomb_friction=(3.0, 3.0, 3.0)))
    traj = point_to_point((0.0, 0.0), (0.06, 0.04), 0.5)
    return run(controllers.make(name, **params), plant, MODEL, traj, int(1.5 / TS))


def test_offset_free_incremental_against_full_action():
    """Measured: incremental GPC at qu = 3e-5 final 0.093 µm (1.0 kg); full-action GPC at its
    default 4.46 µm (0.5 kg), 8.91 µm (1.0 kg). At the incremental default qu = 7e-7 the loop
    hunts around the goal against the dry friction (a limit cycle of about 10 µm; 1.85 µm final
    at 3e-6, 0.62 µm at 1e-5): the integrator removes the offset, the stiff loop does not settle."""
    inc = perturbed_hold("gpc-incremental", 1.0, qu=3e-5)
    full_05 = perturbed_hold("gpc", 0.5)
    full_10 = perturbed_hold("gpc", 1.0)
    ratio = full_10.final / full_05.final
    report("offset", f"incremental (1.0 kg) final {inc.final * 1e6:.3f} um; full-action final "
           f"{full_05.final * 1e6:.2f} um (0.5 kg), {full_10.final * 1e6:.2f} um (1.0 kg), ratio {ratio:.3f}")
    assert inc.final <= 2e-6
    assert full_05.final >= 5 * inc.final and full_10.final >= 5 * inc.final
    assert 1.6 <= ratio <= 2.4
    # a steady offset: the same at the start and at the end of the last 0.25 s
    assert abs(full_10.error[-125] - full_10.final) < 0.05 * full_10.final


# ------------------------------------------------------------------------------ antagonism
@pytest.fixture(scope="module")
def antagonism():
    out = {}
    traj = point_to_point((0.0, 0.0), (0.05, 0.03), 0.4)
    for label, name, kw in [
        ("psd", "psd+gravity", {}),
        ("psd-no-aw", "psd+gravity", {"anti_windup": False}),
        ("gpc", "gpc", {}),
        ("gpc-incremental", "gpc-incremental", {}),
    ]:
        plant = Plant.from_mjcf(ts=TS, perturbation=Perturbation(arm_length_delta=(0.001, 0.0, 0.0)),
                                sensor_geometry=MODEL.geometry)  # encoders read with the nominal calibration
        ctrl = controllers.make(name, **kw)
        integ = []
        r = run(_Probe(ctrl, integ), plant, MODEL, traj, int(1.0 / TS))
        out[label] = (r, np.array(integ) if integ else None)
        report(f"antagonism {label}", f"internal RMS {r.internal_rms:.4g} N, copper {r.copper_energy:.2f} J, "
               f"final error {r.final * 1e3:.3f} mm, max |u| {np.abs(r.u).max():.1f} N")
    return out


class _Probe:
    """Pass-through recording the PSD integrators (if any) after every step."""

    def __init__(self, ctrl, log):
        self.ctrl, self.log, self.horizon = ctrl, log, ctrl.horizon

    def reset(self, model, ts):
        self.ctrl.reset(model, ts)

    def control(self, k, m, w):
        u = self.ctrl.control(k, m, w)
        inner = getattr(self.ctrl, "inner", self.ctrl)
        if hasattr(inner, "integrator"):
            self.log.append(inner.integrator.copy())
        return u


def test_psd_drives_fight_under_calibration_error(antagonism):
    r, integ = antagonism["psd"]
    assert r.internal_rms >= 10.0
    assert np.max(np.abs(integ)) <= 150.0 + 1e-9  # clamped: bounded by the drive limit


@pytest.mark.parametrize("name", ["gpc", "gpc-incremental"])
def test_gpc_has_no_antagonism(antagonism, name):
    """Measured: 0.028 N RMS after the first 50 ms; over the whole second 4.9 N (full) and 5.8 N
    (incremental), all of it from the first steps, where the 0.6 mm step the miscalibrated
    encoders show saturates the drives (150 N) and the clipped forces leave (6)'s range."""
    r, _ = antagonism[name]
    assert float(np.sqrt(np.mean(r.internal[25:] ** 2))) <= 0.05
    assert r.internal_rms <= 0.05 * antagonism["psd"][0].internal_rms


def test_psd_without_anti_windup_runs_away(antagonism):
    """Documented failure mode: the integrators keep integrating against each other."""
    _, integ = antagonism["psd-no-aw"]
    peak = np.max(np.abs(integ), axis=1)
    report("psd without anti-windup", f"max |I| {peak[249]:.0f} N at 0.5 s, {peak[-1]:.0f} N at 1.0 s")
    assert peak[-1] > 5 * 150.0  # far beyond anything the drive can deliver
    assert peak[-1] > 1.5 * peak[249]  # and still growing


# ------------------------------------------------------------------------------ robustness
ALL = ["gpc", "gpc-incremental", "psd", "gravity", "psd+gravity", "gpc+gravity"]


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    name=st.sampled_from(["gpc", "gpc-incremental", "psd+gravity", "gravity"]),
    design=st.sampled_from(["force", "drives"]),
)
def test_outputs_are_finite_on_random_measurements(seed, name, design):
    rng = np.random.default_rng(seed)
    kw = {"design": design, "n": 8} if name.startswith("gpc") else {}
    ctrl = controllers.make(name, **kw)
    ctrl.reset(MODEL, TS)
    y = rng.uniform(-0.08, 0.08, 2)
    for k in range(5):
        y = np.clip(y + rng.normal(0, 2e-3, 2), -0.1, 0.1)  # up to ~1 m/s jumps between samples
        m = Measurement(k * TS, MODEL.inverse_kinematics(y), y)
        w = rng.uniform(-0.1, 0.1, (ctrl.horizon, 2))
        u = ctrl.control(k, m, ReferenceWindow(w, np.zeros_like(w), np.zeros_like(w)))
        assert u.shape == (3,) and np.all(np.isfinite(u))


@pytest.mark.parametrize("name", ALL)
def test_non_finite_measurement_raises_instead_of_returning_nan(name):
    ctrl = controllers.make(name)
    ctrl.reset(MODEL, TS)
    w = np.zeros((ctrl.horizon, 2))
    bad = Measurement(0.0, np.array([np.nan, 0.0, 0.0]), np.array([np.nan, 0.0]))
    with pytest.raises(NumericalError):
        ctrl.control(0, bad, ReferenceWindow(w, w, w))


@pytest.mark.parametrize(
    "name,kw,match",
    [
        ("gpc", {"n": 0}, r"horizon N must be an integer >= 1"),
        ("gpc-incremental", {"n": -2}, r"horizon N must be an integer >= 1"),
        ("gpc", {"n": 10, "n_o": 10}, r"N_o must be an integer in \[0, N-1\] = \[0, 9\]"),
        ("gpc", {"n": 10, "n_u": 11}, r"N_u must be an integer in \[1, N\] = \[1, 10\]"),
        ("gpc-incremental", {"n": 10, "n_u": 0}, r"N_u must be an integer in \[1, N\] = \[1, 10\]"),
        ("gpc", {"qu": -1e-6}, r"penalization qu must be a number in \[0, inf\)"),
        ("gpc-incremental", {"qy": -1.0}, r"penalization qy must be a number in \[0, inf\)"),
        ("gpc", {"design": "torques"}, r"design must be one of"),
        ("gpc", {"delay": 21}, r"delay must be a whole number of samples in \[0, 20\]"),
        ("gpc-incremental", {"delay": 1.5}, r"delay must be a whole number of samples in \[0, 20\]"),
        ("gpc", {"tail": "ramp"}, r"tail must be one of \('hold', 'zero'\)"),
        ("gpc", {"increment_limit": 5.0}, r'increment_limit needs design = "drives"'),
        ("gpc", {"design": "drives", "increment_limit": -1.0}, r"increment_limit must be a number in \(0, inf\) N"),
        ("gpc", {"output_bounds": ((0.1, 0.0), (0.0, 0.1))}, r"output_bounds must be \(\(x_lo, z_lo\), \(x_hi, z_hi\)\)"),
        ("psd", {"omega": -100.0}, r"omega must be a number in \(0, inf\)"),
        ("psd", {"kp": -1.0}, r"kp must be a number in \[0, inf\)"),
    ],
)
def test_invalid_parameters_raise_one_clear_error(name, kw, match):
    with pytest.raises(ParameterError, match=match) as info:
        controllers.make(name, **kw)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["gpc", "gpc-incremental", "psd", "gravity"])
@pytest.mark.parametrize("ts", [0.0, -0.002, float("nan")])
def test_invalid_sampling_period(name, ts):
    with pytest.raises(ParameterError, match=r"Ts must be a number of seconds in \(0, inf\)"):
        controllers.make(name).reset(MODEL, ts)


def test_ts_not_a_multiple_of_the_physics_step():
    with pytest.raises(ParameterError, match=r"Ts = 0.0013 s must be a whole multiple of the physics dt = 0.0005 s"):
        Plant.from_mjcf(ts=0.0013)


@pytest.mark.parametrize("name", ["gpc", "gpc-incremental"])
def test_delay_is_read_from_the_time_stamps(name):
    """delay=None (default) takes each reading's age from Measurement.t: fresh readings give
    exactly delay=0; readings one sample old give exactly the explicit delay=1."""
    rng = np.random.default_rng(5)
    ys = np.cumsum(rng.normal(0, 2e-4, (8, 2)), axis=0)
    w = np.tile([0.01, 0.005], (20, 1))
    win = ReferenceWindow(w, np.zeros_like(w), np.zeros_like(w))
    for lag in (0, 1):
        auto, fixed = controllers.make(name), controllers.make(name, delay=lag)
        auto.reset(MODEL, TS)
        fixed.reset(MODEL, TS)
        for k, y in enumerate(ys):
            m = Measurement(max(k - lag, 0) * TS, MODEL.inverse_kinematics(y), y)
            assert np.array_equal(auto.control(k, m, win), fixed.control(k, m, win)), (lag, k)
    bad = controllers.make(name)
    bad.reset(MODEL, TS)
    bad.control(0, Measurement(0.0, MODEL.inverse_kinematics(ys[0]), ys[0]), win)
    with pytest.raises(NumericalError, match="samples old by its time stamp"):
        bad.control(1, Measurement(1.0, MODEL.inverse_kinematics(ys[1]), ys[1]), win)  # from the future
