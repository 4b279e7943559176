"""The compared numbers of the tests under three OpenBLAS kernels, and the golden tolerances from their spread.

``python -m benchmarks.kernels`` runs ``tests/test_comparisons.py``, ``tests/test_fast_path.py``
and ``tests/test_planners.py`` in a subprocess once per kernel: ``default`` (``OPENBLAS_CORETYPE``
as found in the environment), ``Prescott`` and ``Haswell``. Each run loads this module as a pytest
plugin and sets ``SLIDING_STAR_DUMP``: the golden comparisons (``tests/golden.py``) append their
relative deviations from the stored files, and the plugin appends every metric of the comparison
cases (``scenarios.comparison.run_cases``; wall times left out) and each test's outcome. Then it
prints, per compared quantity, the value under each kernel and the relative spread, and the
tests that failed under each kernel.

``--write`` also writes ``tests/data/kernel_spread.json`` (per golden file and field the largest
deviation over the kernels and cases, the safety factor and the floor the tolerances are made
of) and the table of tests/data/README.md. Exit status: 0 every test passed under every kernel,
1 some failed, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from sliding_star.scenarios import comparison

ROOT = Path(__file__).resolve().parents[1]
TEST_FILES = ("tests/test_comparisons.py", "tests/test_fast_path.py", "tests/test_planners.py")
#: Kernel name -> OPENBLAS_CORETYPE (None: as found in the environment).
KERNELS: dict[str, str | None] = {"default": None, "Prescott": "Prescott", "Haswell": "Haswell"}
DUMP_VARIABLE = "SLIDING_STAR_DUMP"  # as tests/golden.py
SPREAD_FILE = ROOT / "tests" / "data" / "kernel_spread.json"
README = ROOT / "tests" / "data" / "README.md"
#: tolerance = max(SAFETY_FACTOR * spread, FLOOR_ULPS * eps), relative to the field's scale.
SAFETY_FACTOR = 100.0
FLOOR_ULPS = 4
TABLE_START = "<!-- spread table: written by python -m benchmarks.kernels --write -->"
TABLE_END = "<!-- end of spread table -->"
_MACHINE_TIMES = re.compile(r"time|real_time|wall")


# ------------------------------------------------------------------------ the pytest plugin
def _append(record: dict) -> None:
    """One JSON line onto the dump file."""
    with open(os.environ[DUMP_VARIABLE], "a", encoding="utf-8") as f:
        f.write(json.dumps(record) + "\n")


def _dumping_run_cases(run_cases):
    """``run_cases`` that also dumps every numeric metric it measured (wall times left out)."""
    def wrapped(names=None):
        metrics = run_cases(names)
        for case, labels in metrics.items():
            for label, values in labels.items():
                for key, value in values.items():
                    if isinstance(value, (int, float)) and not isinstance(value, bool) \
                            and not _MACHINE_TIMES.search(key):
                        _append({"quantity": f"comparison/{case}/{label}/{key}", "value": float(value)})
        return metrics
    return wrapped


def pytest_configure(config) -> None:
    """With ``SLIDING_STAR_DUMP`` set: dump the comparison cases' metrics as they are measured."""
    if os.environ.get(DUMP_VARIABLE):
        comparison.run_cases = _dumping_run_cases(comparison.run_cases)


def pytest_runtest_logreport(report) -> None:
    """With ``SLIDING_STAR_DUMP`` set: dump each test's outcome (a failed set-up counts as failed)."""
    if os.environ.get(DUMP_VARIABLE) and (report.when == "call" or report.outcome != "passed"):
        _append({"test": report.nodeid, "outcome": report.outcome})


# ---------------------------------------------------------------------------- the command
def _environment(coretype: str | None, dump: Path | None = None) -> dict[str, str]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if coretype is not None:
        env["OPENBLAS_CORETYPE"] = coretype
    if dump is not None:
        env[DUMP_VARIABLE] = str(dump)
    return env


def kernel_in_use(coretype: str | None) -> str:
    """The OpenBLAS kernel (``architecture`` of threadpoolctl) numpy loads with that setting."""
    code = ("import numpy, threadpoolctl; print(', '.join(i.get('architecture', '?') for i in "
            "threadpoolctl.threadpool_info() if i['user_api'] == 'blas'))")
    done = subprocess.run([sys.executable, "-c", code], env=_environment(coretype), capture_output=True, text=True)
    if done.returncode != 0:
        return "unknown (threadpoolctl is not installed: pip install -e '.[bench]')"
    return done.stdout.strip()


def run_kernel(coretype: str | None, files: tuple[str, ...] = TEST_FILES) -> tuple[list[dict], int]:
    """Run the test files under one kernel; the dumped records and pytest's exit status."""
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp) / "dump.jsonl"
        dump.touch()
        cmd = [sys.executable, "-m", "pytest", "-q", "--tb=short", "-p", "no:cacheprovider",
               "-p", "benchmarks.kernels", *files]
        status = subprocess.run(cmd, cwd=ROOT, env=_environment(coretype, dump)).returncode
        return [json.loads(line) for line in dump.read_text(encoding="utf-8").splitlines()], status


def relative_spread(values: list[float]) -> float:
    """(max - min) / max |v| of one quantity over the kernels (0 when all are 0)."""
    scale = max(abs(v) for v in values)
    return (max(values) - min(values)) / scale if scale > 0 else 0.0


def golden_spreads(values: dict[str, dict[str, float]]) -> dict[str, dict[str, dict]]:
    """Per golden file and field: the largest relative deviation over kernels and cases, the tolerance
    made of it and the margin (tolerance / spread; None when the spread is 0 and the floor is the
    tolerance)."""
    out: dict[str, dict[str, dict]] = {}
    for quantity, by_kernel in values.items():
        if quantity.startswith("golden/"):
            _, file, field, _case = quantity.split("/", 3)
            entry = out.setdefault(file, {}).setdefault(field, {"spread": 0.0, "cases": 0})
            entry["spread"] = max(entry["spread"], *by_kernel.values())
            entry["cases"] += 1
    eps = sys.float_info.epsilon
    for fields in out.values():
        for entry in fields.values():
            entry["tolerance"] = max(SAFETY_FACTOR * entry["spread"], FLOOR_ULPS * eps)
            entry["margin"] = entry["tolerance"] / entry["spread"] if entry["spread"] > 0 else None  # the floor
    return out


def spread_table(spreads: dict[str, dict[str, dict]], kernels: dict[str, str]) -> str:
    """The markdown table of tests/data/README.md."""
    lines = [f"Measured under {', '.join(f'{k} ({v})' for k, v in kernels.items())}; safety factor "
             f"{SAFETY_FACTOR:g}, floor {FLOOR_ULPS} ulps ({FLOOR_ULPS * sys.float_info.epsilon:.2g}).", "",
             "| golden file | field | comparisons per kernel | spread (largest relative deviation) | tolerance "
             "| margin |",
             "|---|---|---|---|---|---|"]
    for file, fields in spreads.items():
        for field, e in fields.items():
            margin = "(the floor)" if e["margin"] is None else f"{e['margin']:.3g}"
            lines.append(f"| `{file}` | {field} | {e['cases']} | {e['spread']:.3g} | {e['tolerance']:.3g} | {margin} |")
    return "\n".join(lines)


def write_spreads(spreads: dict, kernels: dict[str, str]) -> None:
    """Write tests/data/kernel_spread.json and the table between the markers of tests/data/README.md."""
    text = README.read_text(encoding="utf-8")
    start, end = text.find(TABLE_START), text.find(TABLE_END)
    if start < 0 or end < start:
        raise SystemExit(f"{README}: the markers of the spread table are missing")
    data = {"safety_factor": SAFETY_FACTOR, "floor_ulps": FLOOR_ULPS, "kernels": kernels, "golden": spreads}
    table = text[:start] + TABLE_START + "\n" + spread_table(spreads, kernels) + "\n" + text[end:]
    SPREAD_FILE.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    README.write_text(table, encoding="utf-8")


def _report(values: dict[str, dict[str, float]], outcomes: dict[str, list[dict]], status: dict[str, int]) -> None:
    names = list(outcomes)
    print(f"\n{'quantity':<72}" + "".join(f"{k:>13}" for k in names) + f"{'rel. spread':>13}")
    for quantity in sorted(values):
        by_kernel = values[quantity]
        cells = "".join(f"{by_kernel[k]:>13.6g}" if k in by_kernel else f"{'-':>13}" for k in names)
        print(f"{quantity:<72}{cells}{relative_spread(list(by_kernel.values())):>13.3g}")
    for kernel in names:
        failed = [r["test"] for r in outcomes[kernel] if r["outcome"] == "failed"]
        passed = sum(r["outcome"] == "passed" for r in outcomes[kernel])
        print(f"\n{kernel}: pytest exit status {status[kernel]}, {passed} passed, {len(failed)} failed"
              + "".join(f"\n  FAILED {t}" for t in failed))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.kernels", description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true",
                        help="write tests/data/kernel_spread.json and the table of tests/data/README.md")
    parser.add_argument("--json", type=Path, help="also write every value and outcome to this JSON file")
    args = parser.parse_args(argv)
    kernels = {name: kernel_in_use(coretype) for name, coretype in KERNELS.items()}
    for name, coretype in KERNELS.items():
        print(f"{name}: OPENBLAS_CORETYPE={coretype or os.environ.get('OPENBLAS_CORETYPE', '(unset)')}, "
              f"OpenBLAS kernel {kernels[name]}")
    values: dict[str, dict[str, float]] = {}
    outcomes: dict[str, list[dict]] = {}
    status: dict[str, int] = {}
    for name, coretype in KERNELS.items():
        print(f"\n== {name}: {' '.join(TEST_FILES)}", flush=True)
        records, status[name] = run_kernel(coretype)
        outcomes[name] = [r for r in records if "test" in r]
        for r in records:
            if "quantity" in r:
                values.setdefault(r["quantity"], {})[name] = r["value"]
    _report(values, outcomes, status)
    spreads = golden_spreads(values)
    print("\n" + spread_table(spreads, kernels))
    if args.json is not None:
        args.json.write_text(json.dumps({"kernels": kernels, "values": values, "outcomes": outcomes,
                                         "golden": spreads}, indent=1) + "\n", encoding="utf-8")
    if args.write:
        write_spreads(spreads, kernels)
        print(f"\nwrote {SPREAD_FILE.relative_to(ROOT)} and the table of {README.relative_to(ROOT)}")
    return 0 if all(s == 0 for s in status.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
