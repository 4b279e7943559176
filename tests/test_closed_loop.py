"""The closed loop (``scenarios.closed_loop.close_loop``): what it runs per step, against a plain
loop written out here; its windows, observer, events, abort message and log options.

Stated tolerances: the loop's logs equal the plain loop's bit for bit (the same calls in the
same order); the windows are the reference rows exactly (views inside, the last row held past
the end); the observer sees the plant at step k's time (to 1e-12 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.controllers.api import ReferenceWindow
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.effects import DriveFault, PlantEffects
from sliding_star.plant.plant import Plant
from sliding_star.robots import registry
from sliding_star.scenarios.closed_loop import Disturbance, LoopOptions, close_loop

TS = 0.002
MODEL = RobotModel.from_mjcf()


def _circle(rows: int, radius: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A slow quarter circle from home (rows, 2) [m], with zero velocity and acceleration columns."""
    th = np.linspace(0.0, 0.5 * np.pi, rows)
    p = np.column_stack([radius * (np.cos(th) - 1.0), radius * np.sin(th)])
    return p, np.zeros_like(p), np.zeros_like(p)


class _Zero:
    """No drive forces at all: the platform falls."""

    def __init__(self, n_drives: int) -> None:
        self.horizon, self.n_drives = 1, n_drives

    def reset(self, model, ts) -> None:
        pass

    def control(self, k, measurement, window):
        return np.zeros(self.n_drives)


def _reset(name: str, **params):
    ctrl = controllers.make(name, **params)
    ctrl.reset(MODEL, TS)
    return ctrl


def test_the_loop_runs_the_plain_loop():
    """measure, control with w(k+1 ... k+N), step: the same forces, measurements and states bit for bit."""
    ref, steps = _circle(260), 200
    a, b = Plant.from_mjcf(ts=TS), Plant.from_mjcf(ts=TS)
    ca, cb = _reset("gpc-incremental", n=10), _reset("gpc-incremental", n=10)
    a.reset(ref[0][0])
    b.reset(ref[0][0])
    log = close_loop(a, ca, ref, steps, LoopOptions(diagnostics=False))
    u_plain, qpos_plain, y_plain = [], [], []
    for k in range(steps):
        m = b.measure()
        qpos_plain.append(b.data.qpos.copy())
        y_plain.append(m.y)
        u = cb.control(k, m, ReferenceWindow(*(c[k + 1 : k + 11] for c in ref)))
        u_plain.append(u.copy())
        b.step(u)
    assert log.status == "ok" and log.done == steps and log.events == []
    assert np.array_equal(log.command, u_plain)
    assert np.array_equal(log.measured, y_plain)
    assert np.array_equal(log.qpos, qpos_plain)
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert log.controller_time.shape == (steps,) and np.all(log.controller_time > 0.0)


def test_windows_are_the_reference_rows_and_hold_the_last_past_the_end():
    ref, horizon, steps = _circle(12), 5, 15
    lower, upper = ref[0] - 0.01, ref[0] + 0.01
    seen = []
    plant = Plant.from_mjcf(ts=TS)
    plant.reset(ref[0][0])
    ctrl = controllers.make("gravity")
    ctrl.reset(MODEL, TS)
    ctrl.horizon = horizon

    def observer(k, measurement, window, u):
        seen.append((k, window))

    log = close_loop(plant, ctrl, ref, steps, LoopOptions(observer=observer, corridor=(lower, upper), checked=True))
    assert log.status == "ok" and [k for k, _ in seen] == list(range(steps))
    for k, window in seen:
        rows = np.minimum(np.arange(k + 1, k + 1 + horizon), len(ref[0]) - 1)
        assert window.checked and len(window) == horizon
        assert np.array_equal(window.position, ref[0][rows]) and np.array_equal(window.lower, lower[rows])
        assert np.array_equal(window.upper, upper[rows]) and np.array_equal(window.velocity, ref[1][rows])
        if k + horizon <= len(ref[0]) - 1:
            assert not window.position.flags.writeable  # a view of the reference, read-only


def test_the_observer_sees_the_step_before_the_plant_moves_and_hears_of_faults():
    ref, steps = _circle(100), 60
    plant = Plant.from_mjcf(ts=TS, effects=PlantEffects(faults=(DriveFault(2, 20 * TS, "zero"),)))
    plant.reset(ref[0][0])
    ctrl = _reset("gpc-incremental", fault_aware=True)
    twin = _reset("gpc-incremental", fault_aware=True)

    class Twin:
        times, faults, differences = [], [], []

        def __call__(self, k, measurement, window, u):
            self.times.append(plant.time - k * TS)
            self.differences.append(float(np.abs(twin.control(k, measurement, window) - u).max()))

        def notify_fault(self, drive, kind):
            self.faults.append((drive, kind))
            twin.notify_fault(drive, kind)

    observer = Twin()
    log = close_loop(plant, ctrl, ref, steps, LoopOptions(observer=observer))
    assert log.status == "ok" and len(observer.times) == steps
    assert np.abs(observer.times).max() < 1e-12
    assert observer.faults == [(2, "zero")] and not twin.drives.all_active and not ctrl.drives.all_active
    assert max(observer.differences) == 0.0  # the same controller on the same measurements and windows
    texts = [text for _, text in log.events]
    assert texts[0].startswith("fault: drive2 fails") and "notified" in texts[1]
    assert log.events[0][0] == pytest.approx(20 * TS)


def test_disturbance_switches_on_and_off():
    ref, steps = _circle(80), 60
    plant = Plant.from_mjcf(ts=TS)
    plant.reset(ref[0][0])
    forces = []
    observer = lambda k, m, w, u: forces.append(plant.data.xfrc_applied[plant._platform_body, [0, 2]].copy())  # noqa: E731
    log = close_loop(plant, _reset("psd+gravity"), ref, steps,
                     LoopOptions(disturbance=Disturbance([5.0, -3.0], 10, 30), observer=observer))
    assert [text for _, text in log.events] == ["disturbance on: force [5.0, -3.0] N", "disturbance off"]
    assert [t for t, _ in log.events] == pytest.approx([10 * TS, 30 * TS])
    on = np.array([np.array_equal(f, [5.0, -3.0]) for f in forces])
    assert on[10:30].all() and not on[:10].any() and not on[30:].any()


def test_abort_names_sliding_stars_coordinates():
    ref = (np.zeros((50, 2)),) * 3
    plant = Plant.from_mjcf(ts=TS)
    plant.reset(ref[0][0])
    log = close_loop(plant, _Zero(3), ref, 50, LoopOptions(label="idle", abort_error=1e-3))
    assert log.status.startswith("stopped: controller 'idle' diverged: tracking error |w - y| of (x, z) ")
    assert "mm > abort_error 1.0 mm at t = " in log.status and "; errors x " in log.status
    assert "phi" not in log.status
    assert log.done < 50 and log.qpos.shape[0] == log.done  # the step that crossed it is logged
    y = log.qpos[-1][list(plant.geometry.qadr_platform)] + plant.geometry.platform_offset
    assert np.linalg.norm(y) > 1e-3


def test_abort_names_a_turning_platforms_coordinates_and_units():
    loaded = registry.load("rotary_platform")
    plant = registry.make_plant(loaded, ts=TS, sensor_model=loaded.nominal)
    ref = (np.zeros((50, 3)),) * 3
    plant.reset(ref[0][0])
    log = close_loop(plant, _Zero(plant.n_drives), ref, 50, LoopOptions(label="idle", abort_error=1e-3))
    assert "diverged: tracking error |w - y| of (x, z) " in log.status, log.status
    assert "; errors x " in log.status and ", z " in log.status and " mrad" in log.status
    assert ", phi " in log.status


def test_without_the_log_only_the_last_row_is_kept():
    ref, steps = _circle(80), 40
    full, lean = Plant.from_mjcf(ts=TS), Plant.from_mjcf(ts=TS)
    for p in (full, lean):
        p.reset(ref[0][0])
    a = close_loop(full, _reset("psd+gravity"), ref, steps)
    b = close_loop(lean, _reset("psd+gravity"), ref, steps, LoopOptions(log=False))
    assert b.done == a.done == steps and b.qpos.shape[0] == 1 and b.command.shape == (1, 3)
    assert np.array_equal(b.command[0], a.command[-1]) and np.array_equal(b.qpos[0], a.qpos[-1])
    assert np.array_equal(full.data.qpos, lean.data.qpos)


def test_a_failing_controller_stops_its_run_with_a_status():
    class Boom(_Zero):
        def control(self, k, measurement, window):
            if k == 5:
                raise RuntimeError("solver gave up\nsecond line")
            return super().control(k, measurement, window)

    ref = _circle(20)
    plant = Plant.from_mjcf(ts=TS)
    plant.reset(ref[0][0])
    log = close_loop(plant, Boom(3), ref, 10, LoopOptions(label="boom"))
    assert log.status == "failed: controller 'boom' raised RuntimeError at t = 0.010 s: solver gave up"
    assert log.done == 5 and log.command.shape == (5, 3)


@pytest.mark.parametrize("reference, steps, options, match", [
    ((np.zeros((5, 2)), np.zeros((5, 2))), 3, LoopOptions(), "position, velocity, acceleration"),
    ((np.zeros((5, 2)), np.zeros((5, 2)), np.zeros((4, 2))), 3, LoopOptions(), "one shape"),
    ((np.zeros((5, 3)),) * 3, 3, LoopOptions(), "3 columns"),
    ((np.zeros((5, 2)),) * 3, -1, LoopOptions(), "steps must be"),
])
def test_bad_arguments_are_one_line_errors(reference, steps, options, match):
    plant = Plant.from_mjcf(ts=TS)
    plant.reset((0.0, 0.0))
    with pytest.raises(ParameterError, match=match) as err:
        close_loop(plant, _Zero(3), reference, steps, options)
    assert "\n" not in str(err.value)


def test_abort_error_must_be_positive():
    with pytest.raises(ParameterError, match="abort_error"):
        LoopOptions(abort_error=0.0)
