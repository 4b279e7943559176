"""Property-based fuzzing of scenario files and flags (hypothesis): scenario files generated from
the schema with bad values, bad types, bad encodings and bad paths. For every one the command
exits with the documented status (2), prints at most 3 lines on stderr and no traceback, and
writes nothing. The examples are derandomized (the same every run) and their number fixed, so
that CI time stays small: 5 properties x 120 examples."""

from __future__ import annotations

import contextlib
import io
import math
import os
import tempfile
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sliding_star.scenarios import cli, config, references
from sliding_star.scenarios.schema import Key

#: Examples per property (CI runs FUZZ_EXAMPLES x the number of properties).
FUZZ_EXAMPLES = 120

FUZZ = settings(max_examples=FUZZ_EXAMPLES, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

BASE = {"scenario": {"description": "fuzz"}, "reference": {"planner": "hold", "position": [0.0, 0.0], "duration": 0.05},
        "timing": {"hold": 0.0}, "output": {"record": False, "figure": False}, "controllers": [{"name": "gravity"}]}

TABLES = [config.SCENARIO, config.PLANT, config.SENSORS, config.TIMING, config.DISTURBANCE, config.FAULT,
          config.PAYLOAD_CHANGE, config.OUTPUT]
KEYS = [(t.name, None, k) for t in TABLES for k in t.keys if k.name != "dir"]
KEYS += [("reference", name, k) for name, p in references.PLANNERS.items() for k in p.keys]


def bad_value(key: Key) -> st.SearchStrategy:
    """Values the key must refuse: out of range, the wrong type, not finite, not a choice."""
    wrong_type = st.one_of(st.text(max_size=8), st.booleans(), st.lists(st.integers(), max_size=2),
                           st.dictionaries(st.text(max_size=3), st.integers(), max_size=1))
    if key.kind in ("float", "int"):
        above = (st.floats(min_value=key.hi, exclude_min=True, allow_nan=False, allow_infinity=False)
                 if key.kind == "float" else st.integers(min_value=int(key.hi) + 1, max_value=2**63 - 1))
        below = (st.floats(max_value=key.lo, exclude_max=not key.positive, allow_nan=False, allow_infinity=False)
                 if key.lo is not None and key.kind == "float" else
                 st.integers(max_value=int(key.lo) - 1, min_value=-(2**63)) if key.lo is not None else above)
        not_finite = st.sampled_from([math.nan, math.inf, -math.inf])
        wrong = wrong_type.filter(lambda v: isinstance(v, bool) or not isinstance(v, (int, float)))
        fractions = [st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v))] \
            if key.kind == "int" else []
        return st.one_of(above, below, not_finite, wrong, *fractions)
    if key.kind == "bool":
        return st.one_of(st.integers(), st.text(max_size=5), st.floats(allow_nan=False))
    if key.kind in ("str", "path"):
        options = [st.integers(), st.booleans(), st.just(""), st.lists(st.text(max_size=3), min_size=1, max_size=2)]
        if key.choices:
            options.append(st.text(min_size=1, max_size=10).filter(lambda s: s not in key.choices))
        return st.one_of(*options)
    n = {"vec2": 2, "vec3": 3, "drives": 3}.get(key.kind, 2)
    shaped = st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=0, max_size=5).filter(
        lambda v: len(v) != n)
    out_of_range = st.lists(st.floats(min_value=key.hi, exclude_min=True, allow_nan=False, allow_infinity=False),
                            min_size=n, max_size=n)
    if key.kind == "points":
        shaped = st.lists(st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3), min_size=2, max_size=3)
        out_of_range = st.lists(st.lists(st.floats(min_value=key.hi, exclude_min=True, allow_nan=False,
                                                   allow_infinity=False), min_size=2, max_size=2), min_size=2,
                                max_size=3)
    return st.one_of(shaped, out_of_range, st.text(max_size=4))


@st.composite
def bad_scenario(draw) -> dict:
    """The base scenario with one key of one table set to a value it must refuse."""
    table, planner, key = draw(st.sampled_from(KEYS))
    doc = {k: (dict(v) if isinstance(v, dict) else list(v)) for k, v in BASE.items()}
    if table == "reference":
        doc["reference"] = {"planner": planner}
        doc["timing"] = {"hold": 0.0, "duration": 0.05}
    doc.setdefault(table, {})
    doc[table] = {**doc[table], key.name: draw(bad_value(key))}
    return doc


def run_in_empty_folder(argv: list[str], files: dict[str, bytes]) -> tuple[int, str, set[str], set[str]]:
    """Run the command in a fresh folder holding ``files``; the exit status, stderr, and the
    folder's contents before and after."""
    with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
        root = Path(tmp)
        for name, data in files.items():
            (root / name).write_bytes(data)
        before = {p.name for p in root.rglob("*")}
        err, cwd = io.StringIO(), os.getcwd()
        try:
            os.chdir(root)
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                try:
                    code = cli.main([a.replace("{tmp}", tmp) for a in argv])
                except SystemExit as exc:
                    code = exc.code
        finally:
            os.chdir(cwd)
        return code, err.getvalue(), before, {p.name for p in root.rglob("*")}


def assert_refused(code: int, err: str, before: set[str], after: set[str]) -> None:
    assert code == 2, err
    assert "Traceback" not in err and 1 <= len(err.strip().splitlines()) <= 3, err
    assert after == before, f"wrote {after - before}"


@FUZZ
@given(bad_scenario())
def test_bad_values_and_types_are_refused(doc):
    assert_refused(*run_in_empty_folder(["run", "s.toml"], {"s.toml": tomli_w.dumps(doc).encode()}))


@FUZZ
@given(st.sampled_from(KEYS), st.text(min_size=1, max_size=12))
def test_unknown_keys_are_refused(where, name):
    table, planner, _ = where
    known = {k.name for t, p, k in KEYS if t == table and p in (planner, None)} | {"planner", "repeat"}
    doc = {k: (dict(v) if isinstance(v, dict) else list(v)) for k, v in BASE.items()}
    doc.setdefault(table, {})
    doc[table] = {**doc[table], ("_" + name if name in known else name): 1.0}
    assert_refused(*run_in_empty_folder(["run", "s.toml"], {"s.toml": tomli_w.dumps(doc).encode()}))


@FUZZ
@given(st.one_of(st.binary(min_size=1, max_size=200),
                 st.sampled_from(["utf-16", "utf-32", "latin-1", "cp1252"]).map(
                     lambda enc: tomli_w.dumps({**BASE, "scenario": {"description": "caf\u00e9 \u00b5"}}).encode(enc))))
def test_bad_encodings_are_refused(data):
    assert_refused(*run_in_empty_folder(["run", "s.toml"], {"s.toml": data}))


@FUZZ
@given(st.one_of(st.text(max_size=20).map(lambda s: "../" + s), st.text(max_size=10).map(lambda s: s + "/x"),
                 st.text(max_size=10).map(lambda s: "." + s), st.text(min_size=101, max_size=120),
                 st.text(max_size=10).filter(lambda s: any(c in s for c in " \\:*?\"<>|\t\n"))))
def test_names_that_are_paths_are_refused(name):
    doc = {**BASE, "scenario": {"name": name}}
    assert_refused(*run_in_empty_folder(["run", "s.toml"], {"s.toml": tomli_w.dumps(doc).encode()}))


@FUZZ
@given(st.one_of(
    st.tuples(st.just("--duration"), st.one_of(st.floats(max_value=0.0), st.floats(min_value=3600.0, exclude_min=True),
                                               st.just(math.nan))),
    st.tuples(st.just("--seed"), st.one_of(st.integers(max_value=-1), st.integers(min_value=2**32))),
    st.tuples(st.just("--seeds"), st.one_of(st.integers(max_value=0), st.integers(min_value=10_001))),
    st.tuples(st.just("--workers"), st.one_of(st.integers(max_value=0), st.integers(min_value=257)))))
def test_flags_out_of_range_are_refused(flag):
    name, value = flag
    command = "sweep" if name in ("--seeds", "--workers") else "run"
    files = {"s.toml": tomli_w.dumps(BASE).encode()}
    assert_refused(*run_in_empty_folder([command, "s.toml", name, repr(value) if isinstance(value, float)
                                         else str(value)], files))
