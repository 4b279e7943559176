"""The 10-minute run, marked ``slow``: skipped by default, run with ``pytest -m slow``
(two 10-minute runs, the second to check the repeat bit for bit: about 2-3 minutes)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest


@pytest.mark.slow
def test_ten_minutes_of_figure_eights_without_drift_growth_or_nonfinite_values():
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "long_run.py"
    spec = importlib.util.spec_from_file_location("long_run", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.long_run(10.0)
    assert out["nonfinite"] == 0
    assert out["loop_violation_last_second_m"] <= out["loop_violation_first_second_m"]
    assert out["rss_growth_MB"] <= 50.0
    errs = out["rms_error_per_minute_m"]
    assert max(errs) < 2 * min(errs)  # the tracking error does not drift either
    again = mod.long_run(10.0)
    assert again["digest"] == out["digest"]  # the same scenario and seed, bit for bit
