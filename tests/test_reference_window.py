"""The reference window a controller sees at step k (docs/controllers.md, "The reference window:
which sample a controller sees at step k"), as the runner builds it, and the example user
controller aligned with it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sliding_star.scenarios import api

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "user_controller.py"

#: A module beside the test's scenario: the example's PD as shipped, the same PD on the window's
#: first row w(k+1) (the misaligned sample), and the PD keeping every window it sees.
_MODULE = f'''
import importlib.util
import numpy as np

_spec = importlib.util.spec_from_file_location("user_controller_example", {str(EXAMPLE)!r})
example = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(example)


class Misaligned(example.TaskPD):
    def present(self, reference):
        return reference.sample(1)  # w(k+1) against y(k)


class Spy(example.TaskPD):
    horizon = 3
    seen = []

    def reset(self, model, ts):
        super().reset(model, ts)
        Spy.seen.clear()

    def control(self, k, measurement, reference):
        Spy.seen.append((k, measurement.t, np.array(reference.position)))
        return super().control(k, measurement, reference)


def aligned(kp: float = 2500.0, kd: float = 100.0):
    return example.make_task_pd(kp, kd)


def misaligned(kp: float = 2500.0, kd: float = 100.0):
    return Misaligned(kp, kd)


def spy():
    return Spy()
'''

_SCENARIO = '''
[scenario]
description = "The example PD on the test trajectory."
[reference]
planner = "test_trajectory"
[output]
record = false
figure = false
'''


def _scenario(tmp_path: Path, controllers: dict[str, str]) -> Path:
    (tmp_path / "window_pd.py").write_text(_MODULE, encoding="utf-8")
    path = tmp_path / "window_pd.toml"
    tables = "".join(f'[[controllers]]\nname = "window_pd:{f}"\nlabel = "{label}"\n'
                     for label, f in controllers.items())
    path.write_text(_SCENARIO + tables, encoding="utf-8")
    return path


def test_runner_window_at_step_k_holds_samples_k_plus_1_to_k_plus_n(tmp_path):
    """At step k the measurement is taken at t = k Ts and the window holds w(k+1) ... w(k+N),
    the last sample held past the end of the reference; the error of the metrics pairs w(k) with
    y(k). Checked at every step of a 0.1 s run and of the last steps of a full one."""
    path = _scenario(tmp_path, {"spy": "spy"})
    for duration in (0.1, None):
        result = api.run(path, duration=duration)
        spy = result.raw.runs[0]
        seen = sys.modules["window_pd"].Spy.seen  # the module the run imported beside the scenario
        ref, ts = result.raw.reference_position, result.ts
        last = len(ref) - 1
        assert len(seen) == result.steps > 0
        for k, t, window in seen if duration else seen[-10:]:
            assert abs(t - k * ts) <= 1e-12
            assert np.array_equal(window, ref[np.minimum(np.arange(k + 1, k + 4), last)]), k
        assert np.array_equal(spy.reference, ref[np.minimum(np.arange(result.steps), last)])


def test_example_controller_pairs_y_k_with_w_k(tmp_path):
    """The first 0.5 s of the test trajectory: the example PD as shipped (y(k) against w(k))
    tracks 0.0060 mm RMS, the same PD on w(k+1) 0.062 mm (measured; the whole trajectory: 0.16
    against 0.76 mm). A bound of 0.02 mm between them: a controller that pairs y(k) with the
    window's first row fails it."""
    path = _scenario(tmp_path, {"aligned": "aligned", "misaligned": "misaligned"})
    m = api.run(path, duration=0.5).metrics
    assert m["aligned"]["rms_error_mm"] < 0.02 < m["misaligned"]["rms_error_mm"], m
