"""The golden tolerances (``tests/golden.py``) and the command that measures them (``benchmarks.kernels``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import golden
from benchmarks import kernels


def test_spread_is_the_largest_deviation_and_the_tolerance_its_multiple():
    values = {
        "golden/a.npz/u/case1/compiled": {"default": 1e-12, "Prescott": 3e-12, "Haswell": 1e-12},
        "golden/a.npz/u/case2/reference": {"default": 2e-12, "Prescott": 2e-12, "Haswell": 2e-12},
        "golden/a.npz/y/case1": {"default": 0.0, "Prescott": 0.0, "Haswell": 0.0},
        "comparison/paper/gpc-full/rms_error_mm": {"default": 0.0257, "Prescott": 0.0257, "Haswell": 0.0257},
    }
    spreads = kernels.golden_spreads(values)
    assert set(spreads) == {"a.npz"}
    u, y = spreads["a.npz"]["u"], spreads["a.npz"]["y"]
    assert (u["spread"], u["cases"]) == (3e-12, 2)
    assert u["tolerance"] == pytest.approx(kernels.SAFETY_FACTOR * 3e-12, rel=1e-15)
    assert y["tolerance"] == kernels.FLOOR_ULPS * np.finfo(float).eps and y["margin"] is None


def test_the_tests_read_the_tolerance_the_command_wrote():
    """tests/data/kernel_spread.json: every field's tolerance as the command computes it."""
    written = json.loads(golden.SPREAD_FILE.read_text(encoding="utf-8"))
    assert written["safety_factor"] == kernels.SAFETY_FACTOR and written["floor_ulps"] == kernels.FLOOR_ULPS
    for file, fields in written["golden"].items():
        for field, entry in fields.items():
            assert golden.tolerance(file, field) == pytest.approx(entry["tolerance"], rel=1e-15)
    with pytest.raises(KeyError, match="benchmarks.kernels --write"):
        golden.tolerance("fast_path_reference.npz", "no such field")


def test_relative_deviation():
    assert golden.relative_deviation([1.0, -2.0], [1.0, -2.0 + 1e-12]) == pytest.approx(0.5e-12, rel=1e-3)
    assert golden.relative_deviation([0.0], [0.0]) == 0.0
    with pytest.raises(ValueError, match="shape"):
        golden.relative_deviation(np.zeros(3), np.zeros(4))
    assert kernels.relative_spread([2.0, 1.0, 2.0]) == 0.5 and kernels.relative_spread([0.0, 0.0]) == 0.0


def test_numbers_are_dumped_only_when_asked(tmp_path, monkeypatch):
    monkeypatch.delenv(golden.DUMP_VARIABLE, raising=False)
    golden.record("q", 1.0)  # nothing to write to: a no-op
    dump = tmp_path / "dump.jsonl"
    monkeypatch.setenv(golden.DUMP_VARIABLE, str(dump))
    golden.record("q", 2.5)
    assert [json.loads(line) for line in dump.read_text(encoding="utf-8").splitlines()] == [
        {"quantity": "q", "value": 2.5}]
    assert golden.DUMP_VARIABLE == kernels.DUMP_VARIABLE
