"""Every plant effect on every robot of the family, in the robot's units.

Closed loops (``benchmarks/effects_table.py``'s point-to-point move and effects, run short):
incremental GPC at its default settings is offset-free under LuGre friction on every robot, and
each effect changes the tracking. Plant-level checks: LuGre and Dahl act as a torque on a rotary
drive, a generated robot's backlash reads on the motors the gap it hides from the links. The
numbers quoted are those measured (docs/realism.md, "Other robots of the family").
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from benchmarks import effects_table as et
from sliding_star.plant.effects import HysteresisConfig, PlantEffects, SensorConfig
from sliding_star.plant.friction import LuGreConfig
from sliding_star.robots import registry

ROBOTS = registry.names()
#: Hold after the move [s] of the closed loops here (the table: 1 s); the tail is its last 0.5 s.
HOLD = 0.6


@lru_cache(maxsize=None)
def _run(robot: str, effect: str | None, hold: float, params: tuple = ()) -> dict:
    fx = et.effect(effect) if effect is not None else None
    return et.run(robot, fx, hold, dict(params) if effect is None else None)


def _without(robot: str, fx: et.Effect, hold: float) -> dict:
    return _run(robot, None, hold, tuple(sorted(fx.baseline_params.items())))


@pytest.mark.parametrize("robot", ROBOTS)
def test_incremental_gpc_is_offset_free_under_lugre_friction(robot):
    """Tail mean of |e| <= 2 µm after a 1 s hold (measured: Sliding Star 0.67 µm, star4 0.0049 µm,
    the rotary platform 0.61 µm, delta4 1.36 µm), the friction acting on the move (RMS 50 to 100
    times that without it)."""
    fx = et.effect("LuGre friction")
    with_, without = _run(robot, fx.name, 1.0), _without(robot, fx, 1.0)
    assert with_["status"] == "ok"
    assert with_["tail_mean_um"] <= 2.0, with_
    assert with_["rms_um"] >= 20.0 * without["rms_um"], (with_, without)


#: Effects whose run may stop (diverge): motor encoders outside the gap on the rotary platform
#: (its phi hunts across the gaps: stopped at 50 mm), an unannounced fault of a non-redundant pair
#: (delta4: its one redundant drive fails, stopped at 50 mm).
MAY_STOP = {("backlash, motor encoders", "rotary_platform"), ("drive fault", "sliding_star"),
            ("drive fault", "rotary_platform"), ("drive fault", "delta4")}
#: Effects that leave the tracking as it was: a fault the controller is told of (it
#: redistributes over the other drives: measured the same RMS to 3 digits).
UNCHANGED = {"drive fault, controller notified", "LuGre friction"}


@pytest.mark.parametrize("effect", [e.name for e in et.EFFECTS if e.name not in UNCHANGED])
@pytest.mark.parametrize("robot", ROBOTS)
def test_each_effect_changes_the_tracking(robot, effect):
    """The RMS error with the effect is at least 1.25 times that without it, or the run stops
    (the smallest ratio measured: 1.45, a compensated 3-sample delay on the rotary platform)."""
    fx = et.effect(effect)
    with_, without = _run(robot, effect, HOLD), _without(robot, fx, HOLD)
    assert without["status"] == "ok"
    if with_["status"] != "ok":
        assert (effect, robot) in MAY_STOP, with_["status"]
        return
    assert with_["rms_um"] >= 1.25 * without["rms_um"], (with_, without)


def test_a_notified_fault_leaves_the_tracking():
    """Told of the fault, incremental GPC redistributes over the remaining drives: the same RMS
    within 2 % (measured the same to 3 digits), where the unaware one diverges."""
    fx = et.effect("drive fault, controller notified")
    with_, without = _run("rotary_platform", fx.name, HOLD), _without("rotary_platform", fx, HOLD)
    assert with_["status"] == "ok" and with_["rms_um"] == pytest.approx(without["rms_um"], rel=0.02)
    assert _run("rotary_platform", "drive fault", HOLD)["status"] != "ok"


def _push_rotary(effects: PlantEffects, scale: float, steps: int):
    """The rotary platform held by gravity compensation (6) plus ``scale`` [N m] times the pattern
    J_q c / max |J_q c| (c a direction of (x, z, phi)): every drive pushed the way it turns."""
    loaded = registry.load("rotary_platform")
    plant = registry.make_plant(loaded, effects=effects)
    plant.reset()
    y0 = np.zeros(3)
    pattern = loaded.nominal.drive_jacobian(y0) @ np.array([0.8, 0.6, 0.5])
    u = loaded.nominal.distribute(y0, np.zeros(3)) + scale * pattern / np.abs(pattern).max()
    for _ in range(steps):
        plant.step(u)
    return plant


def test_lugre_and_dahl_are_torques_on_rotary_drives():
    """A push of at most 0.5 N m on the drives: LuGre stiction of 1 N m per drive holds the
    platform (within its presliding, < 0.2 mrad per drive; measured 0.09 mrad), without it the
    drives turn (more than 5 mrad; measured 101 mrad). Sliding under a 10 N m push, the LuGre
    torque on every drive moving faster than 0.05 rad/s is the Coulomb level 0.7 N m against the
    motion (within 5 %), and the Dahl torque its level 1 N m, against the motion."""
    lugre = PlantEffects(lugre=LuGreConfig(static=1.0, coulomb=0.7, stiffness=1e4, drive_mass=0.1))
    free, held = _push_rotary(PlantEffects(), 0.5, 100), _push_rotary(lugre, 0.5, 100)
    assert np.abs(free.encoder_positions() - free.model.qpos0[free.drive_index]).max() > 5e-3
    assert np.abs(held.encoder_positions() - held.model.qpos0[held.drive_index]).max() < 0.2e-3
    for plant, effects, level in ((_push_rotary(lugre, 10.0, 25), "_lugre", 0.7),
                                  (_push_rotary(PlantEffects(hysteresis=HysteresisConfig(level=1.0, stiffness=1e5)),
                                                10.0, 25), "_dahl", 1.0)):
        v = plant.data.qvel[plant.drive_index]
        friction, moving = np.asarray(getattr(plant, effects).force), np.abs(v) > 0.05
        assert moving.sum() >= 3
        np.testing.assert_allclose(friction[moving], -level * np.sign(v[moving]), rtol=0.05)


@pytest.mark.parametrize("robot, gap", [("star4", 0.001), ("rotary_platform", 0.001)])
def test_backlash_motor_encoders_read_the_gap_carriage_encoders_do_not(robot, gap):
    """Gravity compensation held for 0.2 s on a plant with a gap in every drive: each loaded
    motor rests against an end of its gap, so motor encoders read the drive joint +- gap/2
    while the joint encoders read the joint (the gap in m, or rad on a rotary drive)."""
    loaded = registry.load(robot, {"backlash": gap})
    k = loaded.info.dof
    u = loaded.nominal.distribute(np.zeros(k), np.zeros(k))
    readings = {}
    for encoder in ("carriage", "motor"):
        plant = registry.make_plant(loaded, effects=PlantEffects(sensors=SensorConfig(encoder=encoder)))
        plant.reset()
        for _ in range(100):
            plant.step(u)
        readings[encoder] = plant.measure().q - plant.data.qpos[plant.drive_index]
    np.testing.assert_array_equal(readings["carriage"], 0.0)
    loaded_drives = np.abs(u) > 0.05 * np.abs(u).max()
    offset = np.abs(readings["motor"][loaded_drives])
    np.testing.assert_allclose(offset, gap / 2, rtol=0.05)  # measured within 0.2 %: the end stops give
