"""LuGre friction of the drives: the model against its analytic cases, its integrator, its
effect on the plant (stiction, sliding) and on the closed loops (offset-free control).
The numbers quoted in comments are those reported in docs/realism.md."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sliding_star.scenarios import config, runner
from sliding_star import RobotModel
from sliding_star.plant.effects import HysteresisConfig, PlantEffects
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.plant.friction import DRIVE_MASS, LuGreConfig, LuGreFriction, critical_damping
from sliding_star.builders.sliding_star_mjcf import Perturbation
from sliding_star.plant.plant import Plant

H = 0.0005  # the plant's physics step [s]
FS, FC, VS, S0, S2 = 3.0, 2.0, 1e-3, 1e6, 5.0


def _g(v: float) -> float:
    """The Stribeck curve g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2) [N]."""
    return FC + (FS - FC) * math.exp(-((v / VS) ** 2))


def _lugre(viscous: float = S2, ratio: float = 1.0, stiffness: float = S0) -> LuGreFriction:
    cfg = LuGreConfig(static=(FS, FS, FS), coulomb=(FC, FC, FC), stribeck_velocity=VS, stiffness=stiffness,
                      damping_ratio=ratio, viscous=viscous)
    return LuGreFriction(cfg, H)


def test_steady_sliding_force_is_the_stribeck_curve_plus_viscous():
    f = _lugre()
    for v in (-0.3, -2e-3, -4e-4, 1e-4, 1e-3, 0.05):
        vel = [v, v, v]
        for _ in range(20000):
            force = f.update(vel)
        expected = math.copysign(_g(v), v) + S2 * v
        assert -force[0] == pytest.approx(expected, rel=1e-9)


def test_bristle_update_is_exact_for_constant_velocity_whatever_the_step():
    # dz/dx = 1 - sigma0 z / g(v) from z = 0: z(x) = (g / sigma0) (1 - exp(-sigma0 x / g)), x = v t
    v = 2e-4
    g = _g(v)
    for h, n in ((H, 40), (H / 8, 320)):
        cfg = LuGreConfig(static=FS, coulomb=FC, stribeck_velocity=VS, stiffness=S0, damping_ratio=0.0)
        f = LuGreFriction(cfg, h)
        for _ in range(n):
            f.update([v, v, v])
        x = v * h * n
        assert f.z[0] == pytest.approx(g / S0 * (1.0 - math.exp(-S0 * x / g)), rel=1e-12)


def test_presliding_stiffness_is_sigma0_from_rest_and_larger_at_a_reversal_from_sliding():
    # dF/dx = sigma0 (1 - sigma0 z sgn(v) / g(v)): sigma0 at z = 0. At a reversal from steady
    # sliding at v' >> v_s, z = -sgn(v) F_c / sigma0 and g(v) = F_s at the slow new motion, so
    # the slope is sigma0 (1 + F_c / F_s) (2 sigma0 without a Stribeck drop, like the Dahl model).
    v = 1e-7  # far below v_s: g = F_s, and the slope is measured over 0.5 nm steps
    f = _lugre(viscous=0.0, ratio=0.0)
    f0 = -f.update([v, v, v])[0]
    f1 = -f.update([v, v, v])[0]
    assert (f1 - f0) / (v * H) == pytest.approx(S0, rel=1e-3)
    for _ in range(2000):
        f.update([-0.01, -0.01, -0.01])  # steady sliding backwards
    f.update([v, v, v])
    a = -f.force[0]
    b = -f.update([v, v, v])[0]
    assert (b - a) / (v * H) == pytest.approx(S0 * (1.0 + FC / FS), rel=1e-3)


def _mass_on_friction(f: LuGreFriction, force, n: int, m: float = DRIVE_MASS):
    """A mass m [kg] on the LuGre friction of drive 1, pushed by force(k) [N]; the friction force
    held over each step and the motion exact for it (as the plant's RK4 is for a held force)."""
    x = vel = 0.0
    xs, vs = np.empty(n), np.empty(n)
    for k in range(n):
        a = (force(k) + f.update([vel, 0.0, 0.0])[0]) / m
        x += vel * H + 0.5 * a * H * H
        vel += a * H
        xs[k], vs[k] = x, vel
    return xs, vs


def test_force_below_breakaway_gives_a_bounded_presliding_displacement_and_no_drift():
    # ramped slowly to F (quasi-static, v << v_s so g = F_s): dz/dx = 1 - sigma0 z / F_s, so the
    # bristles (and the mass) move x = -(F_s / sigma0) ln(1 - F / F_s), about F / sigma0 for F << F_s
    for load in (0.3, 1.5, 2.4):
        f = _lugre()
        n_ramp = 6000  # 3 s (faster ramps end with a slight reversal: 0.26 % more at 1 s, 2.4 N)
        xs, vs = _mass_on_friction(f, lambda k: load * min(1.0, k / n_ramp), 12000)
        expected = -(FS / S0) * math.log(1.0 - load / FS)
        assert xs[-1] == pytest.approx(expected, rel=1e-3)  # measured 0.09 % at 2.4 N
        assert f.z[0] == pytest.approx(load / S0, rel=1e-12)  # at rest the bristles carry the load
        assert abs(xs[-1] - xs[8000]) < 1e-12  # no drift over the last 2 s
        assert abs(vs[-1]) < 1e-12
    assert -(FS / S0) * math.log(1.0 - 0.3 / FS) == pytest.approx(0.3 / S0, rel=0.06)
    # applied as a step (the critically damped presliding spring): bounded, at rest, no drift
    f = _lugre()
    xs, vs = _mass_on_friction(f, lambda k: 2.4, 8000)
    assert 0.0 < xs[-1] < -(FS / S0) * math.log(1.0 - 2.4 / FS) * 1.5
    assert abs(xs[-1] - xs[4000]) < 1e-12 and abs(vs[-1]) < 1e-12


def test_prescribed_motion_never_creates_energy_without_micro_damping():
    # With sigma1 = 0 the LuGre model is passive: the work done on the bristles is at least the
    # change of their stored energy sigma0 z^2 / 2. The end-of-step spring force adds only
    # numerical dissipation, so the discrete sum keeps the inequality step by step.
    rng = np.random.default_rng(4)
    f = _lugre(viscous=0.0, ratio=0.0)
    work, z_prev = 0.0, 0.0
    for v in rng.normal(0.0, 2e-3, 4000) * rng.integers(0, 2, 4000):
        work += -f.update([v, v, v])[0] * v * H
        assert work >= 0.5 * S0 * f.z[0] ** 2 - 0.5 * S0 * z_prev**2 - 1e-15
        work -= 0.5 * S0 * f.z[0] ** 2 - 0.5 * S0 * z_prev**2
        z_prev = f.z[0]


def test_released_mass_stops_and_converges_with_the_step_size():
    # A mass sliding at 0.1 m/s with F_c = F_s (no Stribeck drop) stops after about
    # m v^2 / (2 F_c) = 6.5 mm. The energy (kinetic + bristles) grows in no step by more than
    # (F_s h)^2 / (2 m): the most a force held over a step can add when the velocity reverses
    # within it (the stop), gone as h^2; the stopping distance converges with the step.
    def stop(h: float, stiffness: float = S0, ratio: float = 1.0) -> tuple[float, float]:
        cfg = LuGreConfig(static=FC, coulomb=FC, stribeck_velocity=VS, stiffness=stiffness, damping_ratio=ratio)
        f = LuGreFriction(cfg, h)
        for _ in range(int(2e-3 / h)):
            f.update([0.1, 0.0, 0.0])  # bristles at their steady sliding deflection first
        x, vel, energy, gain = 0.0, 0.1, np.inf, 0.0
        for _ in range(int(0.3 / h)):
            a = f.update([vel, 0.0, 0.0])[0] / DRIVE_MASS
            x += vel * h + 0.5 * a * h * h
            vel += a * h
            e = 0.5 * DRIVE_MASS * vel**2 + 0.5 * stiffness * f.z[0] ** 2
            gain, energy = max(gain, e - energy), e
        assert np.isfinite(x) and (ratio == 0.0 or abs(vel) < 1e-9)  # undamped bristles ring on
        return x, gain / ((FC * h) ** 2 / (2 * DRIVE_MASS))
    for ratio in (0.0, 0.5, 1.0):
        for h in (H, H / 10):
            assert stop(h, ratio=ratio)[1] <= 1.0 + 1e-6  # measured up to 1.000 (sigma1 = 0, h = H)
    coarse, fine, finest = stop(H)[0], stop(H / 10)[0], stop(H / 100)[0]
    analytic = DRIVE_MASS * 0.1**2 / (2 * FC)
    # at the stop the bristles unload backwards from F_c / sigma0 along dz/dx = 1 + sigma0 z / F_c:
    # the mass ends (F_c / sigma0) ln 2 = 1.386 µm short of the Coulomb distance
    assert finest == pytest.approx(analytic - FC / S0 * math.log(2.0), abs=1e-9)
    assert abs(coarse - finest) < 1e-9 and abs(fine - finest) < 1e-9  # measured < 1e-14 m
    assert stop(H, stiffness=4e6)[1] <= 1.0 + 1e-6  # the stiffest accepted at critical damping


def test_stability_check_refuses_a_spring_too_stiff_for_the_step():
    cfg = LuGreConfig(static=FS, coulomb=FC, stiffness=1e7)
    with pytest.raises(ParameterError, match="too stiff for the physics step"):
        LuGreFriction(cfg, H)
    LuGreFriction(cfg, H / 10)  # fine at a smaller step
    assert cfg.damping[0] == pytest.approx(2.0 * math.sqrt(1e7 * 2.6))
    assert critical_damping(1e6) == pytest.approx(3224.90, rel=1e-5)


def test_config_refuses_inconsistent_levels_with_one_clear_line():
    with pytest.raises(ParameterError, match="coulomb of drive 2 must be in"):
        LuGreConfig(static=(3.0, 2.0, 3.0), coulomb=(2.0, 2.5, 2.0))
    with pytest.raises(ParameterError, match="drive 1 has no static level"):
        LuGreConfig(static=(0.0, 2.0, 3.0), coulomb=(1.0, 1.0, 1.0))
    with pytest.raises(ParameterError, match="stiffness must be numbers in"):
        LuGreConfig(static=3.0, coulomb=2.0, stiffness=-1.0)
    with pytest.raises(NumericalError, match="velocity must be finite"):
        _lugre().update([0.0, math.nan, 0.0])
    assert not LuGreConfig().enabled


@settings(max_examples=60, deadline=None)
@given(fs=st.floats(0.01, 50.0), frac=st.floats(0.01, 1.0), vs=st.floats(1e-5, 0.1), s0=st.floats(1e4, 4e6),
       ratio=st.floats(0.0, 1.0), vel=st.lists(st.floats(-5.0, 5.0), min_size=1, max_size=50))
def test_any_accepted_parameters_give_finite_bounded_bristles(fs, frac, vs, s0, ratio, vel):
    cfg = LuGreConfig(static=fs, coulomb=fs * frac, stribeck_velocity=vs, stiffness=s0, damping_ratio=ratio)
    f = LuGreFriction(cfg, H)
    for v in vel:
        force = f.update([v, -v, 0.0])
        assert all(math.isfinite(x) for x in force)
        assert abs(f.z[0]) <= fs / s0 * (1 + 1e-12)  # |z| never exceeds F_s / sigma0 from z = 0


# ------------------------------------------------------------------------------- the plant
MODEL = RobotModel.from_mjcf()
Y0 = np.zeros(2)


def _pattern() -> np.ndarray:
    """Drive forces (3,) with largest component 1 N along a platform direction in which every
    drive moves (the smallest |q'| is half the largest): J_q e, no internal part."""
    jq = MODEL.leg_terms(Y0).jq
    e = np.array([math.cos(math.radians(176.0)), math.sin(math.radians(176.0))])
    p = jq @ e
    return p / np.abs(p).max()


def _push(plant: Plant, extra: np.ndarray, steps: int):
    """Gravity compensation (6) at the true position plus constant extra drive forces [N]."""
    plant.reset(Y0)
    out = []
    for _ in range(steps):
        y, yd = plant.platform_position(), plant.platform_velocity()
        u = MODEL.distribute(y, np.zeros(2)) + extra
        plant.step(u)
        out.append((y, yd, u, plant.platform_position(), plant.platform_velocity()))
    return out


def test_stiction_holds_below_breakaway_where_mujoco_frictionloss_creeps():
    extra = 0.8 * FS * _pattern()  # largest drive force 2.4 N < F_s = 3 N, applied as a step
    lugre = Plant.from_mjcf(effects=PlantEffects(lugre=LuGreConfig(static=FS, coulomb=FC)))
    log = _push(lugre, extra, 1050)  # 2.1 s
    y = np.array([r[3] for r in log])
    assert np.linalg.norm(y[-1] - y[49]) <= 0.1e-6  # creep from 0.1 s to 2.1 s: measured 0.0000 µm
    assert np.linalg.norm(y[-1] - Y0) < 10e-6  # the presliding displacement: measured 3.7 µm
    # MuJoCo's frictionloss at the same level is a soft constraint: it creeps like a damper
    soft = Plant.from_mjcf(perturbation=Perturbation(coulomb_friction=(FS, FS, FS)))
    y = np.array([r[3] for r in _push(soft, extra, 1050)])
    assert np.linalg.norm(y[-1] - y[49]) > 1e-3  # measured 2.26 mm in 2 s (largest drive 1.26 mm/s)


def test_above_breakaway_the_platform_slides_against_the_coulomb_force():
    lugre = Plant.from_mjcf(effects=PlantEffects(lugre=LuGreConfig(static=FS, coulomb=FC)))
    log = _push(lugre, 8.0 * _pattern(), 100)  # smallest drive force 3.9 N > F_s
    for y, yd, u, y1, yd1 in log[20::20]:
        ym, ydm = 0.5 * (y + y1), 0.5 * (yd + yd1)
        qd = MODEL.leg_terms(ym).jq @ ydm
        assert np.abs(qd).min() > 20 * VS  # every drive slides, beyond the Stribeck range
        measured = (yd1 - yd) / lugre.ts
        free = MODEL.acceleration(ym, ydm, u)  # the reduced model (5) without friction
        coulomb = MODEL.acceleration(ym, ydm, u - FC * np.sign(qd))
        # friction's share of the acceleration is the Coulomb force's: measured to 3e-6
        assert np.linalg.norm(measured - coulomb) <= 0.01 * np.linalg.norm(free - coulomb)


# --------------------------------------------------------------------------- closed loops
OFFSET_FREE = '''
[plant]
lugre_static = [3.0, 3.0, 3.0]
lugre_coulomb = [2.0, 2.0, 2.0]
[reference]
planner = "point_to_point"
start = [0.0, 0.0]
end = [0.06, 0.04]
v_max = 0.3
a_max = 3.0
[timing]
hold = 1.0
[[controllers]]
name = "gpc-incremental"
[[controllers]]
name = "gpc"
label = "gpc-full"
[[controllers]]
name = "gpc"
label = "gpc-full-soft"
qu = 3e-6
velocity = "difference"
'''


def test_stiction_alone_offsets_full_action_gpc_not_incremental_and_nothing_rings(tmp_path):
    f = tmp_path / "lugre.toml"
    f.write_text(OFFSET_FREE)
    runs = {r.label: r for r in runner.execute(runner.prepare(config.load(f))).runs}
    tail = {k: (r.reference - r.position)[-250:] for k, r in runs.items()}  # the last 0.5 s
    offset = {k: float(np.linalg.norm(e.mean(axis=0))) for k, e in tail.items()}
    # The paper's passive resistances: a soft full-action loop (qu = 3e-6, backward difference)
    # sticks where its force falls below F_s, measured 27.7 µm; at the default qu = 3e-7 the loop is
    # stiff enough to push through the breakaway (measured 0.0056 µm).
    assert offset["gpc-full-soft"] >= 5e-6
    assert offset["gpc-full"] <= 2e-6
    assert offset["gpc-incremental"] <= 2e-6  # measured 0.007 µm
    e = tail["gpc-incremental"]
    amplitude = float(np.linalg.norm(e - e.mean(axis=0), axis=1).max())
    # No growing oscillation: the stiff default loop (qu = 7e-7) keeps 0.70 µm of motion on the
    # damped presliding spring, the error alternating every sample about the goal (measured;
    # below 0.1 µm at qu = 3e-5).
    assert amplitude <= 1e-6


def test_scenario_refuses_coulomb_above_static(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(OFFSET_FREE.replace("lugre_coulomb = [2.0, 2.0, 2.0]", "lugre_coulomb = [2.0, 4.0, 2.0]"))
    with pytest.raises(config.ScenarioError, match="bad.toml.*coulomb of drive 2"):
        runner.prepare(config.load(f))


def test_lugre_and_dahl_together_apply_their_sum():
    fx = PlantEffects(lugre=LuGreConfig(static=FS, coulomb=FC), hysteresis=HysteresisConfig(level=1.0))
    plant = Plant.from_mjcf(effects=fx)
    _push(plant, 8.0 * _pattern(), 20)
    applied = plant.data.qfrc_applied[plant._drive_dof]
    assert np.allclose(applied, np.asarray(plant._dahl.force) + np.asarray(plant._lugre.force), rtol=0, atol=1e-12)
    assert np.abs(plant._dahl.force).max() > 0.9 and np.abs(plant._lugre.force).max() > 1.9  # both sliding
