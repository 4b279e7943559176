"""Each plant effect changes what it physically should, measured on closed loops
through the scenario machinery. The numbers asserted here, with their tolerances, are those
reported in docs/realism.md."""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star.scenarios import config, runner

HOLD_REF = '''
[reference]
planner = "point_to_point"
start = [0.0, 0.0]
end = [0.04, 0.03]
v_max = 0.2
a_max = 2.0
'''


def _run(tmp_path, text: str, only=None, duration=None, seed=None, name="s"):
    f = tmp_path / f"{name}.toml"
    f.write_text(text)
    prep = runner.prepare(config.load(f), only=only, duration=duration, seed=seed)
    return {r.label: r for r in runner.execute(prep).runs}


def _err(run) -> np.ndarray:
    return np.linalg.norm(run.reference - run.position, axis=1)


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def test_hysteresis_friction_and_payload_change_offset_removed_by_incremental_gpc(tmp_path):
    runs = _run(tmp_path, HOLD_REF + '''
[plant]
hysteresis_friction = [3.0, 3.0, 3.0]
[payload_change]
time = 1.0
payload = 1.0
[timing]
hold = 1.5
[[controllers]]
name = "gpc-incremental"
[[controllers]]
name = "gpc"
label = "gpc-full"
''')
    inc, full = runs["gpc-incremental"], runs["gpc-full"]
    assert any("payload becomes 1 kg" in text for _, text in full.events)
    # The offset is the mean error vector over the last 0.5 s. What remains around it is not an
    # offset but the presliding resonance of the Dahl friction, a spring of stiffness sigma on
    # each carriage: sqrt(sigma / m) / 2 pi ~ 120 Hz for m ~ 1.7 kg; measured 160 Hz with the
    # default loop, 1.25 µm RMS, within the presliding range F_c / sigma = 3 µm. It does not decay
    # with a longer hold (1.25 µm mean |e| over the last second of a 3 s hold), so the bound on |e|
    # is the offset-free bound of the controller tests (<= 2 µm), and the offset itself is
    # asserted separately.
    offset = lambda r: float(np.linalg.norm((r.reference - r.position)[-250:].mean(axis=0)))  # noqa: E731
    assert offset(inc) < 0.1e-6  # offset-free: measured 0.007 µm
    assert _err(inc)[-250:].max() <= 2e-6  # measured 1.35 µm (the presliding oscillation)
    assert offset(full) > 5e-6  # full-action GPC keeps the offset of the unknown load: 8.9 µm (42.4 µm at qu = 3e-6)
    assert offset(full) > 50 * offset(inc)


def test_backlash_motor_encoder_dead_band_of_the_order_of_the_gap(tmp_path):
    gap = 0.0005
    runs = _run(tmp_path, HOLD_REF + f'''
[plant]
backlash = [{gap}, {gap}, {gap}]
[sensors]
encoder = "motor"
[timing]
hold = 1.5
[[controllers]]
name = "psd+gravity"
''')
    tail = _err(runs["psd+gravity"])[-250:]
    # The loop closes on the motors: the platform rests where gravity has pushed the carriages
    # against one end of each gap, an offset of order gap/2 that no integrator sees.
    assert 0.25 * gap < tail.mean() < gap


def test_backlash_carriage_encoder_raises_tracking_error(tmp_path):
    text = '''
[reference]
planner = "test_trajectory"
[timing]
hold = 0.2
[plant]
backlash = [GAP, GAP, GAP]
[[controllers]]
name = "gpc-incremental"
qu = 3e-5
'''
    # qu = 3e-5 as in scenarios/backlash.toml: at the default 7e-7 the loop through the gap diverges.
    ideal = _rms(_err(_run(tmp_path, text.replace("GAP", "0.0"), name="a")["gpc-incremental"]))
    gap = _rms(_err(_run(tmp_path, text.replace("GAP", "0.0005"), name="b")["gpc-incremental"]))
    assert gap > 2 * ideal  # each force reversal crosses the gap: measured 17.2 µm against 6.04 µm RMS
    assert gap < 0.0005  # but the error stays below the gap


def test_encoder_resolution_sets_an_error_floor_of_its_order(tmp_path):
    res = 1e-5
    text = HOLD_REF + '''
[sensors]
resolution = RES
[timing]
hold = 1.0
[[controllers]]
name = "gpc-incremental"
'''
    tail = _err(_run(tmp_path, text.replace("RES", str(res)), name="r")["gpc-incremental"])[-250:]
    exact = _err(_run(tmp_path, text.replace("RES", "0.0"), name="e")["gpc-incremental"])[-250:]
    assert exact.max() < 0.01e-6
    # Measured: mean 4.97 µm, max 13.6 µm (the stiff default loop, qu = 7e-7, chatters over about
    # one step; 2.47 / 4.74 µm at qu = 3e-5).
    assert 0.05 * res < tail.mean() < res and tail.max() < 2.0 * res


def test_noise_raises_error_and_currents_in_proportion(tmp_path):
    text = '''
[scenario]
seed = 7
[reference]
planner = "hold"
position = [0.03, 0.02]
duration = 1.0
[sensors]
noise = SIGMA
[timing]
hold = 0.0
[[controllers]]
name = "gpc-incremental"
'''
    base = _run(tmp_path, text.replace("SIGMA", "0.0"), name="n0")["gpc-incremental"]
    out = {}
    for sigma in (1e-6, 2e-6):
        r = _run(tmp_path, text.replace("SIGMA", str(sigma)), name=f"n{sigma:g}")["gpc-incremental"]
        out[sigma] = (_rms(_err(r)[100:]), _rms((r.force - base.force)[100:] / 25.0))
    e1, i1 = out[1e-6]
    e2, i2 = out[2e-6]
    assert e1 > 10 * _rms(_err(base)[100:])
    assert e2 / e1 == pytest.approx(2.0, rel=0.05)  # linear loop: error ∝ noise
    assert i2 / i1 == pytest.approx(2.0, rel=0.05)  # and current ∝ noise


def test_one_sample_delay_is_handled_at_the_defaults(tmp_path):
    """Measured (test trajectory, delay 1): RMS / final error gpc-full 0.087 µm / 0.006 µm,
    gpc-incremental 0.40 µm / 0.006 µm (no delay: 0.024 and 0.137 µm), psd+gravity 1.37 mm /
    0.006 µm. Both GPC predict the present state from the old reading with the controls they
    designed since (``delay`` = None, the default: the age from the time stamps). Without that
    (``delay = 0``) both diverge at their defaults (the full-action run stops at the 50 mm abort
    error at 2.39 s)."""
    runs = _run(tmp_path, '''
[reference]
planner = "test_trajectory"
[sensors]
delay = 1
[timing]
hold = 0.5
[[controllers]]
name = "gpc"
label = "gpc-full"
[[controllers]]
name = "gpc-incremental"
[[controllers]]
name = "psd+gravity"
[[controllers]]
name = "gpc"
label = "gpc-full-uncompensated"
delay = 0
''')
    bound = {"gpc-full": 0.05e-3, "gpc-incremental": 0.05e-3, "psd+gravity": 2e-3}  # RMS [m]
    for label, rms_max in bound.items():
        r = runs[label]
        e = _err(r)
        assert r.status == "ok", label
        assert _rms(e) < rms_max, label  # GPC: near its no-delay figure; PSD: about a sample of lag
        assert e[-1] < 20e-6, label  # and it settles: no limit cycle, no instability
    assert _err(runs["gpc-full-uncompensated"])[-1] > 100e-6  # what the compensation removes


def test_drive_fault_fault_aware_incremental_gpc_keeps_tracking():
    prep = runner.prepare(config.load("drive_fault"))
    result = runner.execute(prep)
    runs = {r.label: r for r in result.runs}
    aware = runs["gpc-incremental-aware"]
    k = int(round(2.0 / prep.scenario.timing["ts"]))
    e = _err(aware)
    assert aware.status == "ok"
    assert _rms(e[k:]) <= 3 * _rms(e[:k])
    assert np.max(np.abs(aware.force_command)) <= 150.0
    assert np.all(aware.force[k:, 0] == 0.0)  # drive 1 gives nothing after the fault
    assert any("fault: drive1 fails" in text for _, text in aware.events)
    assert any("notified" in text for _, text in aware.events)
    # the unaware incremental GPC keeps using drive 1's share: it does not stay on the path
    unaware = runs["gpc-incremental"]
    assert unaware.status != "ok" or _rms(_err(unaware)[k:]) > 10 * _rms(e[k:])


def test_bounded_gpc_never_exceeds_limits_and_beats_clipping():
    prep = runner.prepare(config.load("saturation"))
    runs = {r.label: r for r in runner.execute(prep).runs}
    bounded, clipped = runs["gpc-bounded"], runs["gpc-clipped"]
    assert np.max(np.abs(clipped.force_command)) > 150.0  # the trajectory does saturate
    assert np.max(np.abs(bounded.force_command)) <= 150.0 + 1e-9
    assert _rms(_err(bounded)) < 0.7 * _rms(_err(clipped))


def test_same_scenario_and_seed_give_identical_runs(tmp_path):
    text = HOLD_REF + '''
[plant]
hysteresis_friction = [1.0, 2.0, 1.0]
backlash = [0.0002, 0.0, 0.0]
[sensors]
noise = 1e-6
resolution = 1e-6
delay = 1
[timing]
hold = 0.2
[[controllers]]
name = "gpc-incremental"
'''
    a = _run(tmp_path, text, seed=3, name="a")["gpc-incremental"]
    b = _run(tmp_path, text, seed=3, name="b")["gpc-incremental"]
    c = _run(tmp_path, text, seed=4, name="c")["gpc-incremental"]
    for field in ("position", "measured", "force_command", "force", "loop_violation"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert not np.array_equal(a.measured, c.measured)
