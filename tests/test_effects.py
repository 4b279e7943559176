"""Plant effects in isolation: backlash in the MJCF, Dahl friction, sensors, faults,
repeated references, the scenario keys."""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star import planners
from sliding_star.scenarios import config, references
from sliding_star import Geometry
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.plant.effects import (DahlFriction, DriveFault, HysteresisConfig, PayloadChange, PlantEffects, Sensor,
                                  SensorConfig)
from sliding_star.errors import ModelError, ParameterError
from sliding_star.builders.sliding_star_mjcf import Perturbation


def test_backlash_adds_motor_joints_and_keeps_the_contract():
    m = mjcf.load_model(None, Perturbation(backlash=(0.001, 0.0, 0.002), motor_mass=0.5))
    assert m.nq == m.nv == 10  # two motor joints
    mjcf.check_contract(m)
    assert set(mjcf.motor_joint_ids(m)) == {1, 3}
    j1 = m.joint("motor1")
    assert np.allclose(j1.range, [-0.0005, 0.0005])
    # the motor's reflected mass is taken from the carriage: the mass on the guide is unchanged
    assert m.body("carriage1").mass[0] + m.body("motor1").mass[0] == pytest.approx(1.5)
    g = Geometry.from_model(m)
    nominal = Geometry.from_model(mjcf.load_model())
    assert np.allclose(g.p0, nominal.p0) and np.allclose(g.length, nominal.length)
    assert m.key_qpos.shape == (1, 10)  # the home keyframe follows the new joints


def test_backlash_out_of_range_is_one_clear_error():
    with pytest.raises(ModelError, match="backlash"):
        Perturbation(backlash=(0.02, 0, 0))
    with pytest.raises(ModelError, match="motor_mass"):
        Perturbation(motor_mass=0.0)


def test_dahl_friction_is_bounded_and_hysteretic():
    d = DahlFriction(HysteresisConfig(level=(5.0, 0.0, 2.0), stiffness=1e5))
    d.reset(np.zeros(3))
    xs = np.concatenate([np.linspace(0, 1e-3, 200), np.linspace(1e-3, 0, 200)])
    f = np.array([d.update(np.array([x, x, x])).copy() for x in xs])
    assert np.all(np.abs(f[:, 0]) <= 5.0 + 1e-12) and np.all(f[:, 1] == 0.0)
    assert f[199, 0] == pytest.approx(-5.0, rel=1e-3)  # sliding forward: -F_c
    assert f[-1, 0] == pytest.approx(5.0, rel=1e-3)  # sliding back: +F_c
    # hysteresis: at the same position the force depends on the direction of motion
    assert f[100, 0] < 0 < f[300, 0]


def test_sensor_quantizes_delays_and_is_seeded():
    s = Sensor(SensorConfig(resolution=1e-5, delay=2), np.random.default_rng(0))
    out = [s.read(0.002 * k, np.full(3, 0.1 + 3.3e-6 * k)) for k in range(5)]
    assert out[0][0] == 0.0 and out[2][0] == 0.0 and out[4][0] == pytest.approx(0.004)
    assert np.allclose(out[4][1] / 1e-5, np.round(out[4][1] / 1e-5))
    a = Sensor(SensorConfig(noise=1e-6), np.random.default_rng(3))
    b = Sensor(SensorConfig(noise=1e-6), np.random.default_rng(3))
    assert np.array_equal(a.read(0, np.zeros(3))[1], b.read(0, np.zeros(3))[1])


def test_effect_configs_refuse_bad_values():
    with pytest.raises(ParameterError, match="delay"):
        SensorConfig(delay=-1)
    with pytest.raises(ParameterError, match="encoder"):
        SensorConfig(encoder="shaft")
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ParameterError, match="drive"):
            DriveFault(drive=bad, time=1.0)
    with pytest.raises(ParameterError, match="kind"):
        DriveFault(drive=1, time=1.0, kind="smoke")
    with pytest.raises(ParameterError, match="payload"):
        PayloadChange(time=1.0, payload=-1.0)
    with pytest.raises(ParameterError, match="at most one"):
        PlantEffects(faults=(DriveFault(1, 1.0), DriveFault(2, 1.0)))


def test_repeat_joins_rest_to_rest_references():
    tr = planners.test_trajectory(0.002, planners.TestTrajectoryConfig(laps=1))
    rep = references.repeat(tr, 3)
    assert len(rep) == 3 * (len(tr) - 1) + 1
    assert np.allclose(rep.position[len(tr) - 1], tr.position[-1], atol=1e-12)
    half = planners.Trajectory(t=tr.t[:100], position=tr.position[:100], velocity=tr.velocity[:100],
                               acceleration=tr.acceleration[:100]) if hasattr(planners, "Trajectory") else None
    if half is not None:
        with pytest.raises(config.ScenarioError, match="end where it starts"):
            references.repeat(half, 2)


def test_new_scenario_tables_are_validated(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[sensors]\ndelay = 30\n[[controllers]]\nname = "gravity"\n')
    with pytest.raises(config.ScenarioError, match=r"\[sensors\]\.delay: 30 is out of range"):
        config.load(f)
    f.write_text('[fault]\ntime = 1.0\n[[controllers]]\nname = "gravity"\n')
    with pytest.raises(config.ScenarioError, match=r"\[fault\]\.drive: missing"):
        config.load(f)
    f.write_text('[plant]\nbacklash = [0.1, 0, 0]\n[[controllers]]\nname = "gravity"\n')
    with pytest.raises(config.ScenarioError, match=r"\[plant\]\.backlash"):
        config.load(f)
