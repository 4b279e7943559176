"""The golden-file comparisons of the tests: tolerances from the spread measured across BLAS kernels.

A result compared with a stored file (``tests/data/*.npz``) differs from it by rounding, and the
rounding depends on the kernel OpenBLAS picks for the machine (``OPENBLAS_CORETYPE``). ``python
-m benchmarks.kernels --write`` reruns the tests under three kernels, measures every compared
deviation and writes ``tests/data/kernel_spread.json``: per golden file and field the largest
relative deviation from the stored arrays over the kernels and cases (the spread), the safety
factor and the floor in ulps. The tolerance of a field is then

    tolerance = max(safety_factor * spread, floor_ulps * eps)    (eps = 2.2e-16, relative)

relative to the field's scale (its largest absolute stored value). tests/data/README.md lists
the files, the numbers and how each file is regenerated.

With the environment variable ``SLIDING_STAR_DUMP`` set to a path, every compared deviation is
also appended to that file, one JSON object a line (``{"quantity": ..., "value": ...}``), before
it is asserted; without it nothing is written and the assertions are the same.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import numpy as np

DATA = Path(__file__).with_name("data")
SPREAD_FILE = DATA / "kernel_spread.json"
DUMP_VARIABLE = "SLIDING_STAR_DUMP"
EPS = float(np.finfo(float).eps)


def relative_deviation(got: np.ndarray, want: np.ndarray) -> float:
    """max |got - want| / max |want| (both arrays of one shape; 0 when both are all zero)."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    if got.shape != want.shape:
        raise ValueError(f"shape {got.shape} compared with the stored {want.shape}")
    diff = float(np.abs(got - want).max(initial=0.0))
    scale = float(np.abs(want).max(initial=0.0))
    return diff / scale if scale > 0.0 else (0.0 if diff == 0.0 else float("inf"))


def record(quantity: str, value: float) -> None:
    """Append one compared number to the file named by ``SLIDING_STAR_DUMP`` (if set)."""
    path = os.environ.get(DUMP_VARIABLE)
    if path:
        with open(path, "a", encoding="utf-8") as f:
            f.write(json.dumps({"quantity": quantity, "value": float(value)}) + "\n")


@functools.cache
def _spread() -> dict:
    try:
        return json.loads(SPREAD_FILE.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{SPREAD_FILE} is missing: write it with `python -m benchmarks.kernels --write`") \
            from None


def tolerance(golden: str, field: str) -> float:
    """Relative tolerance of one field of a golden file, from its measured spread across kernels."""
    spread = _spread()
    try:
        measured = float(spread["golden"][golden][field]["spread"])
    except KeyError:
        raise KeyError(f"{SPREAD_FILE.name} has no spread for {golden} field {field!r}: measure it with "
                       "`python -m benchmarks.kernels --write`") from None
    return max(float(spread["safety_factor"]) * measured, float(spread["floor_ulps"]) * EPS)


def check(golden: str, case: str, got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    """Assert every field of ``got`` equals the stored one in ``want`` within the field's tolerance
    (all fields are recorded first, so a failing field does not hide the others' deviations)."""
    deviations = {field: relative_deviation(got[field], want[field]) for field in got}
    for field, deviation in deviations.items():
        record(f"golden/{golden}/{field}/{case}", deviation)
    for field, deviation in deviations.items():
        tol = tolerance(golden, field)
        assert deviation <= tol, f"{golden} {case} {field}: relative deviation {deviation:.3g} > tolerance {tol:.3g}"
