"""Property-based tests (hypothesis): scenario values and controller inputs drawn within
their documented ranges never crash and never give a non-finite output; the only errors are the
documented ones (ScenarioError for input, a run stopped with a NumericalError status)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sliding_star import controllers
from sliding_star.controllers import qp
from sliding_star.controllers.api import ReferenceWindow, notify_fault
from sliding_star.scenarios import config, runner
from sliding_star import RobotModel
from sliding_star.errors import SlidingStarError
from sliding_star.plant.plant import Measurement



MODEL = RobotModel.from_mjcf()


def _in_range(key: config.Key, scale: float = 1.0):
    lo = 0.0 if key.lo is None else key.lo
    hi = lo + 1.0 if key.hi is None else key.hi
    return st.floats(lo, lo + (hi - lo) * scale, allow_nan=False)


PLANT_KEYS = {k.name: k for k in config.PLANT.keys}
SENSOR_KEYS = {k.name: k for k in config.SENSORS.keys}


@st.composite
def scenario_values(draw):
    vec = lambda name, s=1.0: [draw(_in_range(PLANT_KEYS[name], s)) for _ in range(3)]  # noqa: E731
    plant = {
        "payload": draw(_in_range(PLANT_KEYS["payload"])),
        "arm_length_delta": [draw(st.floats(-0.002, 0.002)) for _ in range(3)],
        "viscous_friction": vec("viscous_friction", 0.2),
        "coulomb_friction": vec("coulomb_friction", 0.2),
        "hysteresis_friction": vec("hysteresis_friction", 0.2),
        "hysteresis_stiffness": draw(_in_range(PLANT_KEYS["hysteresis_stiffness"])),
        "backlash": vec("backlash", 0.2),
        "motor_mass": draw(_in_range(PLANT_KEYS["motor_mass"])),
    }
    sensors = {
        "resolution": draw(_in_range(SENSOR_KEYS["resolution"], 0.01)),
        "noise": draw(_in_range(SENSOR_KEYS["noise"], 0.01)),
        "delay": draw(st.integers(0, 3)),
        "encoder": draw(st.sampled_from(["carriage", "motor"])),
    }
    fault = draw(st.one_of(st.none(), st.tuples(st.integers(1, 3), st.floats(0.0, 0.2), st.sampled_from(["zero", "stuck"]))))
    name = draw(st.sampled_from(["gpc-incremental", "psd+gravity", "gpc"]))
    return plant, sensors, fault, name


def _toml(table: dict) -> str:
    def val(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)
    return "\n".join(f"{k} = {val(v)}" for k, v in table.items())


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(scenario_values())
def test_scenario_values_in_range_never_crash(tmp_path, values):
    plant, sensors, fault, name = values
    text = f"[plant]\n{_toml(plant)}\n[sensors]\n{_toml(sensors)}\n"
    if fault is not None:
        text += f'[fault]\ndrive = {fault[0]}\ntime = {fault[1]!r}\nkind = "{fault[2]}"\n'
    text += ('[reference]\nplanner = "hold"\nposition = [0.02, 0.01]\nduration = 0.2\n[timing]\nhold = 0.0\n'
             f'[[controllers]]\nname = "{name}"\n' + ("fault_aware = true\n" if name != "psd+gravity" else ""))
    f = tmp_path / "p.toml"
    f.write_text(text)
    try:
        prep = runner.prepare(config.load(f))
    except config.ScenarioError:
        return  # a documented, one-line refusal
    result = runner.execute(prep)
    for r in result.runs:
        assert r.status == "ok" or r.status.startswith("stopped: ")
        for field in ("position", "measured", "force_command", "force", "loop_violation"):
            assert np.isfinite(getattr(r, field)).all(), field
        assert np.all(np.abs(r.force) <= 150.0 + 1e-9)


points = st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)).filter(lambda p: np.hypot(*p) <= 0.1)
CONTROLLERS = [("gpc", {}), ("gpc-incremental", {}), ("psd+gravity", {}), ("gravity", {}),
               ("gpc", {"design": "drives", "bounds": True}), ("gpc-incremental", {"fault_aware": True})]


@settings(max_examples=15, deadline=None)
@given(st.sampled_from(range(len(CONTROLLERS))), st.lists(points, min_size=3, max_size=3),
       st.lists(points, min_size=1, max_size=25), st.one_of(st.none(), st.integers(1, 3)))
def test_controller_outputs_are_finite_or_a_documented_error(which, ys, window, failed):
    name, params = CONTROLLERS[which]
    ctrl = controllers.make(name, **params)
    ctrl.reset(MODEL, 0.002)
    w = np.array(window, dtype=float)
    ref = ReferenceWindow(w, np.zeros_like(w), np.zeros_like(w))
    for k, y in enumerate(ys):
        if failed is not None and k == 1:
            notify_fault(ctrl, failed, "zero")
        y = np.array(y)
        meas = Measurement(t=k * 0.002, q=MODEL.inverse_kinematics(y), y=y)
        try:
            u = ctrl.control(k, meas, ref)
        except SlidingStarError:
            return  # documented errors only (NumericalError, WorkspaceError, ParameterError)
        assert np.shape(u) == (3,) and np.isfinite(u).all()
        if params.get("bounds"):
            # The QP holds each bound on ũ = u - u_g to its feasibility tolerance, relative to
            # 1 + |bound| (|bound| <= 300 N): 3e-8 N (measured up to 4.6e-9 N beyond 150 N).
            assert np.all(np.abs(u) <= 150.0 + qp.FEASIBILITY_TOL * (1.0 + 300.0))
