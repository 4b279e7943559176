"""The plant of every robot of the family (``family.make_plant``, one ``Plant``): loop closure of
an aggressive motion, gravity hold, sensors, faults and payload, and Sliding Star's plant the same
as the one its MJCF makes."""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star.robots import registry as family
from sliding_star.plant.effects import DriveFault, HysteresisConfig, PayloadChange, PlantEffects, SensorConfig
from sliding_star.errors import ParameterError
from sliding_star.plant.friction import LuGreConfig
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.plant.plant import Plant

NAMES = ("sliding_star", "star4", "rotary_platform")
#: Duration of the aggressive motion [s] (also in benchmarks/bench_generic_model.py --long).
MOTION_DURATION = 10.0


@pytest.fixture(scope="module", params=NAMES)
def loaded(request):
    return family.load(request.param)


def circle(gm: GenericModel, samples: int = 400):
    """Drive positions and velocities (samples, nu) and the period [s] of a fast circle from home:
    0.1 m radius in 0.52 s (14.6 m/s^2) for a 2-DOF robot, 0.05 m in 0.45 s (9.7 m/s^2) with
    +-0.3 rad of turn for the 3-DOF one."""
    k = gm.n_outputs
    radius, period = (0.1, 0.52) if k == 2 else (0.05, 0.45)
    w, t = 2 * np.pi / period, np.arange(samples) * period / samples
    path = np.zeros((samples, k))
    path[:, 0], path[:, 1] = radius * (np.cos(w * t) - 1), radius * np.sin(w * t)
    if k == 3:
        path[:, 2] = 0.3 * np.sin(w * t)
    guess, q = None, []
    for y in path:
        guess = gm.joint_coordinates(y, guess)
        q.append(guess[gm.drive_index])
    q = np.array(q)
    return q, (np.roll(q, -1, 0) - np.roll(q, 1, 0)) / (2 * period / samples), period


def aggressive_motion(loaded: family.LoadedRobot, duration: float) -> tuple[float, float]:
    """Largest loop closure [m] and platform speed [m/s] of a drive-PD tracking of the fast circle
    on the plant (Ts = dt = 0.5 ms, 1 s ramp from home, gravity compensation (6) at home)."""
    gm = loaded.nominal if isinstance(loaded.nominal, GenericModel) else GenericModel(loaded.plant_model)
    q_ref, qd_ref, period = circle(gm)
    plant = family.make_plant(loaded, ts=0.0005)
    kp, kd = (2e4, 300.0) if gm.n_outputs == 2 else (2e3, 30.0)
    hold = gm.distribute(np.zeros(gm.n_outputs), np.zeros(gm.n_outputs))
    q_home = gm.model.qpos0[gm.drive_index]
    drive = gm.drive_index
    speed = 0.0
    for _ in range(int(round(duration / plant.ts))):
        t = plant.time
        ramp = min(1.0, t)
        j = int(round(t / (period / len(q_ref)))) % len(q_ref)
        u = hold + kp * (q_home + ramp * (q_ref[j] - q_home) - plant.data.qpos[drive])
        plant.step(u + kd * (ramp * qd_ref[j] - plant.data.qvel[drive]))
        speed = max(speed, float(np.linalg.norm(plant.platform_velocity()[:2])))
    return plant.max_loop_violation, speed


def test_loop_closure_of_an_aggressive_motion_on_the_plant(loaded):
    closure, speed = aggressive_motion(loaded, MOTION_DURATION)
    assert speed > 0.5  # m/s: the motion is fast (1.2 m/s on the 2-DOF robots, 0.7 m/s rotary)
    assert closure <= 1e-6, closure


def test_gravity_hold_on_the_plant(loaded):
    """u = distribute(y, 0) held for 2 s from rest: drift <= 0.05 mm (and 0.1 mrad)."""
    k = loaded.info.dof
    y0 = np.array([0.03, 0.02, 0.1][:k])
    plant = family.make_plant(loaded)
    plant.reset(y0)
    u = loaded.nominal.distribute(y0, np.zeros(k))
    assert np.linalg.norm(loaded.nominal.internal_force(y0, u)) <= 1e-9
    drift = 0.0
    for _ in range(int(round(2.0 / plant.ts))):
        plant.step(u)
        drift = max(drift, float(np.linalg.norm(plant.platform_position()[:2] - y0[:2])))
    assert drift <= 0.05e-3, drift
    if k == 3:
        assert abs(plant.platform_position()[2] - y0[2]) <= 1e-4


def test_distribution_has_no_internal_force(loaded):
    rng = np.random.default_rng(7)
    k = loaded.info.dof
    for model in (loaded.nominal, loaded.true_model):
        for _ in range(20):
            y = np.concatenate([rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.2, 0.2, k - 2)])
            force = rng.uniform(-20, 20, k)
            u = model.distribute(y, force)
            assert np.linalg.norm(model.internal_force(y, u)) <= 1e-9


def test_measurement_and_reset_from_a_moving_state(loaded):
    k = loaded.info.dof
    plant = family.make_plant(loaded, sensor_model=loaded.nominal)
    y0, yd0 = np.array([0.02, -0.01, 0.05][:k]), np.array([0.1, 0.05, -0.2][:k])
    plant.reset(y0, yd0)
    np.testing.assert_allclose(plant.platform_position(), y0, atol=1e-12)
    np.testing.assert_allclose(plant.platform_velocity(), yd0, atol=1e-12)
    assert plant.loop_violation() <= 1e-12
    u = loaded.nominal.distribute(y0, np.zeros(k))
    for _ in range(50):
        plant.step(u)
        m = plant.measure()
        assert m.q.shape == (loaded.info.drives,) and m.y.shape == (k,)
        np.testing.assert_allclose(m.y, plant.platform_position(), atol=1e-8)  # FK of the encoders
    assert m.t == pytest.approx(50 * plant.ts)


def test_sliding_star_plant_is_unchanged():
    """make_plant("sliding_star") is the plant of Sliding Star's MJCF with its closed form: the
    same trajectory, bit for bit."""
    a = family.make_plant("sliding_star")
    b = Plant.from_mjcf()
    assert type(a) is Plant and a.geometry is not None
    for plant in (a, b):
        plant.reset((0.02, 0.01))
    for k in range(100):
        u = np.array([10.0 * np.sin(0.1 * k), 5.0, -7.0])
        np.testing.assert_array_equal(a.step(u), b.step(u))
        np.testing.assert_array_equal(a.measure().y, b.measure().y)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


def test_generated_plant_effects_faults_payload_and_force():
    loaded = family.load("star4")
    fx = PlantEffects(sensors=SensorConfig(noise=1e-6, resolution=1e-6, delay=2),
                      payload_changes=(PayloadChange(0.01, 0.5),))
    plant = family.make_plant(loaded, effects=fx, sensor_model=loaded.nominal)
    assert isinstance(plant, Plant) and plant.geometry is None
    plant.reset()
    mass = plant.model.body("platform").mass[0]
    u = loaded.nominal.distribute(np.zeros(2), np.zeros(2))
    readings = []
    for _ in range(10):
        plant.apply_events()
        readings.append(plant.measure())
        plant.step(u)
    assert readings[3].t == pytest.approx(readings[5].t - 2 * plant.ts)  # two samples late
    assert np.all(np.abs(readings[-1].q / 1e-6 - np.round(readings[-1].q / 1e-6)) <= 1e-6)  # quantized
    assert plant.model.body("platform").mass[0] == pytest.approx(mass + 0.5)
    ev = plant.fail_drive(4, "stuck")
    assert ev.drive == 4 and plant.step(u + 1.0)[3] == pytest.approx(u[3])
    with pytest.raises(ParameterError, match=r"faulty drive must be 1\.\.4"):
        plant.fail_drive(5)
    plant.set_platform_force((1.0, -2.0))
    np.testing.assert_array_equal(plant.data.xfrc_applied[plant._platform_body], [1.0, 0, -2.0, 0, 0, 0])
    np.testing.assert_allclose(plant.current(loaded.nominal.force_limit), 6.0)
    rotary = family.make_plant("rotary_platform")
    rotary.set_platform_force((0.0, 0.0, 0.5))
    assert rotary.data.xfrc_applied[rotary._platform_body, 4] == -0.5  # torque along -y
    with pytest.raises(ParameterError, match="hysteresis level: robot 'star4' has 4 drives, got 3 values"):
        family.make_plant(loaded, effects=PlantEffects(hysteresis=HysteresisConfig(level=(1.0, 0.0, 0.0))))
    with pytest.raises(ParameterError, match="LuGre static: robot 'star4' has 4 drives, got 3 values"):
        family.make_plant(loaded, effects=PlantEffects(lugre=LuGreConfig(static=(30.0, 20.0, 30.0), coulomb=10.0)))


def test_scheduled_fault_of_a_fourth_drive():
    """A scheduled fault on drive 4 of the 4-drive star: applied at its time (input zero from
    then on); drive 5 refused by the plant against its own count, drive 4 by Sliding Star's."""
    loaded = family.load("star4")
    plant = family.make_plant(loaded, effects=PlantEffects(faults=(DriveFault(4, 0.004),)))
    plant.reset()
    u = loaded.nominal.distribute(np.zeros(2), np.zeros(2)) + 1.0
    applied = []
    for _ in range(4):
        events = plant.apply_events()
        applied.append(plant.step(u))
    assert [e.drive for e in plant.events] == [4] and plant.events[0].t == pytest.approx(0.004)
    assert applied[1][3] == pytest.approx(u[3]) and applied[2][3] == 0.0 and applied[3][3] == 0.0
    np.testing.assert_array_equal(applied[3][:3], applied[0][:3])
    assert not events
    with pytest.raises(ParameterError, match=r"faulty drive must be 1\.\.4 \(robot 'star4' has 4 drives\), got 5"):
        family.make_plant(loaded, effects=PlantEffects(faults=(DriveFault(5, 0.1),)))
    with pytest.raises(ParameterError, match=r"faulty drive must be 1, 2 or 3 \(robot 'sliding_star' has 3 drives\), got 4"):
        family.make_plant("sliding_star", effects=PlantEffects(faults=(DriveFault(4, 0.1),)))


def test_lugre_stiction_holds_the_star4_platform():
    """A 5 N push on the platform (distributed by (6)) held for 0.2 s: without friction the
    platform moves (about a t^2 / 2 = 19 mm); LuGre stiction of 30 N per drive holds it within
    its presliding deflection (< 0.05 mm)."""
    loaded = family.load("star4")
    u = loaded.nominal.distribute(np.zeros(2), np.array([5.0, 0.0]))
    moved = []
    for effects in (None, PlantEffects(lugre=LuGreConfig(static=30.0, coulomb=20.0))):
        plant = family.make_plant(loaded, effects=effects)
        plant.reset()
        for _ in range(100):
            plant.step(u)
        moved.append(float(np.linalg.norm(plant.platform_position())))
    assert moved[0] > 5e-3 and moved[1] < 0.05e-3, moved


def test_every_plant_has_the_family_interface(loaded):
    plant = family.make_plant(loaded)
    info = loaded.info
    assert (plant.n_drives, plant.n_outputs) == (info.drives, info.dof)
    y0 = np.array([0.01, -0.02, 0.05][: info.dof])
    plant.reset(y0)
    np.testing.assert_allclose(plant.data.qpos[plant.platform_index] + plant.platform_offset, y0, atol=1e-12)
    np.testing.assert_array_equal(plant.data.qpos[plant.drive_index], plant.encoder_positions())
    # The true model is the plant's own: its inverse kinematics are the plant's drive positions.
    np.testing.assert_allclose(plant.true_model.inverse_kinematics(y0), plant.encoder_positions(), atol=1e-9)
    assert plant.force_limit.shape == (info.drives,) and plant.last_u.shape == (info.drives,)
