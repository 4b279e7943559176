"""The compiled steps of a generic model (``sliding_star.controllers._generic_kernels``) against the
Python they transcribe.

``GenericGPC`` (the state estimate, the difference linearization, the ZOH series, the Riccati
criterion and the distribution in one call on the compiled generic model) against the fast
generic step in Python (``GPC._fast_step`` with ``GPC._virtual_history``: the same model calls,
numpy's linear algebra) and the reference route, on star4 and the rotary platform, for every
estimate, both designs, full actions and increments, a delay and a lost drive: replayed
measurements of a lagging, noisy platform; ``GenericPSD`` (the PSD, with gravity compensation
and with the feedforward of psd-ff) against its numpy reference in closed loop on the reduced
model. Tolerances: the GPC's forces to 1e-12 relative of the fast Python step (the model's
numbers are the same bit for bit, the linear algebra differs by rounding) and 1e-9 of the
reference; the PSD's to 1e-8 (its drive references close the loops to the closure tolerance
of 1e-13 m from other starts than the reference's, times gains of 1e4 N/m and a derivative of
1/Ts). A step the kernel declines runs on the Python step with the same results.
"""

from __future__ import annotations

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.controllers.api import ReferenceWindow, notify_fault
from sliding_star.controllers.compiled import generic_kernels
from sliding_star.controllers.gpc_controller import GPC, GPCConfig
from sliding_star.errors import SlidingStarError
from sliding_star.plant.plant import Measurement
from test_generic_controllers import TS, _period, generic, move, window, wobbly_measurements

pytestmark = pytest.mark.skipif(generic_kernels is None, reason="the compiled generic kernels are not built")

GPC_CONFIGS = [
    dict(incremental=True), dict(incremental=True, design="drives"), dict(incremental=False),
    dict(incremental=False, design="drives", n_u=5, tail="zero"), dict(incremental=True, delay=2),
    dict(incremental=True, fault_aware=True, design="drives"), dict(incremental=False, velocity="half-step", n_o=2),
    dict(incremental=True, velocity="observer"), dict(incremental=False, velocity="difference"),
    dict(incremental=True, velocity="difference", n=5, n_u=2),
]


def _replay(ctrl: GPC, gm, measurements, traj, faults, python_step: bool = False) -> np.ndarray:
    ctrl.reset(gm, TS)
    if python_step:  # the fast generic step in Python: the kernel off
        ctrl._kernel = None
    out = []
    for step, m in enumerate(measurements):
        for at, drive in faults:
            if at == step:
                notify_fault(ctrl, drive, "zero", gm.n_drives)
        out.append(np.asarray(ctrl.control(step, m, window(traj, step, ctrl.horizon)), dtype=float))
    return np.array(out)


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
@pytest.mark.parametrize("params", GPC_CONFIGS, ids=lambda p: ",".join(f"{k}={v}" for k, v in p.items()))
def test_generic_gpc_kernel_equals_the_python_step_and_the_reference(name, params):
    gm = generic(name)
    traj = move((0.02, -0.015, 0.1)[: gm.n_outputs], 0.05)
    measurements = wobbly_measurements(gm, traj, 30, seed=3)
    faults = [(6, 2)] if params.get("fault_aware") else []
    config = dict(n=10, **params) if "n" not in params else params
    kernel = GPC(GPCConfig(**config))
    u_kernel = _replay(kernel, gm, measurements, traj, faults)
    assert isinstance(kernel._kernel, generic_kernels.GenericGPC) and kernel.backend == "compiled"
    u_python = _replay(GPC(GPCConfig(**config)), gm, measurements, traj, faults, python_step=True)
    u_ref = _replay(GPC(GPCConfig(backend="reference", **config)), gm, measurements, traj, faults)
    scale = np.abs(u_ref).max()
    assert np.abs(u_kernel - u_python).max() <= 1e-12 * scale
    assert np.abs(u_kernel - u_ref).max() <= 1e-9 * scale


def test_generic_gpc_kernel_declines_to_the_python_step():
    """Far beyond the series radius of (10) (5 m/s over one period on the rotary platform at
    Ts = 10 ms): the kernel declines after its estimate, the Python step runs from the kernel's
    past positions and tells it the forces; the run goes on as the Python step's alone."""
    gm = generic("rotary_platform")
    ts = 0.01
    a, b = GPC(GPCConfig(n=10)), GPC(GPCConfig(n=10))
    a.reset(gm, ts)
    b.reset(gm, ts)
    b._kernel = None
    ys = [np.zeros(3), np.zeros(3), np.array([0.05, -0.05, 0.0]), np.array([0.05, -0.05, 0.0]),
          np.array([0.051, -0.049, 0.01])]
    for step, y in enumerate(ys):
        w = window(move(y, 0.05), step, 10)
        m = Measurement(step * ts, np.zeros(gm.n_drives), y)
        u_a, u_b = a.control(step, m, w), b.control(step, m, w)
        assert np.abs(u_a - u_b).max() <= 1e-12 * max(np.abs(u_b).max(), 1.0), step
    assert a._near is not None  # the Python step ran (its evaluation kept)


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
@pytest.mark.parametrize("controller", ["psd", "psd+gravity", "psd-ff"])
def test_generic_psd_kernel_in_lockstep_with_the_reference(name, controller):
    """Closed loop on the reduced model (a 36 mm move, 0.1 rad on the rotary platform): the
    compiled PSD's forces against the numpy route's on the same measurements, 1e-8 relative."""
    gm = generic(name)
    target = (0.02, -0.015, 0.1)[: gm.n_outputs]
    traj = move(target, 0.25)
    a, b = controllers.make(controller), controllers.make(controller, backend="reference")
    a.reset(gm, TS)
    b.reset(gm, TS)
    psd_a, psd_b = (getattr(getattr(c, "inner", c), "feedback", getattr(c, "inner", c)) for c in (a, b))
    assert isinstance(psd_a._kernel, generic_kernels.GenericPSD) and psd_b._kernel is None
    k = gm.n_outputs
    y, yd, s = np.zeros(k), np.zeros(k), gm.joint_coordinates(np.zeros(k))
    worst, scale = 0.0, 0.0
    for step in range(200):
        m = Measurement(step * TS, s[gm.drive_index].copy(), y.copy())
        ref = window(traj, step, 1)
        u_a, u_b = np.asarray(a.control(step, m, ref)), np.asarray(b.control(step, m, ref))
        worst, scale = max(worst, float(np.abs(u_a - u_b).max())), max(scale, float(np.abs(u_b).max()))
        y, yd, s = _period(gm, y, yd, np.clip(u_a, -gm.force_limit, gm.force_limit), s)
    assert worst <= 1e-8 * scale, worst / scale
    assert np.abs(y - target).max() < 1e-5  # the loop tracked


def test_generic_psd_kernel_declines_out_of_the_workspace():
    """A reference the loops do not close at: the kernel declines (the state untouched) and the
    reference route says why."""
    gm = generic("star4")
    ctrl = controllers.make("psd")
    ctrl.reset(gm, TS)
    q = gm.inverse_kinematics(np.zeros(2))
    before = ctrl._state.copy()
    far = np.array([[0.0, 5.0]])
    assert ctrl._kernel.control(q, far) is None
    assert np.array_equal(ctrl._state, before)
    with pytest.raises(SlidingStarError):
        ctrl.control(0, Measurement(0.0, q, np.zeros(2)), ReferenceWindow(far, np.zeros_like(far), np.zeros_like(far)))

