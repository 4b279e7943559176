"""Parameter sweeps: a grid of variations of one scenario, run on a process pool or a Ray cluster.

A sweep varies scenario keys (``--param plant.payload=0,0.5,1``), which controller runs
(``--param controller=gpc-incremental,gpc-full``) and the seed (``--seeds K``: seeds 0..K-1).
The grid is the Cartesian product of the axes in the order given (the first axis varies
slowest, the seed fastest); each element is one *run*: one call of :func:`runner.prepare` and
:func:`runner.execute` on a scenario variant, in a worker process. Every variant is validated
by :func:`config.load` with the same schema as a scenario file before anything runs, and any
error is one line naming the key (:class:`~scenarios.config.ScenarioError`).

Results are deterministic: the table (``sweep.csv``) is sorted by the grid order and holds no
wall-clock number, so it is byte for byte the same whatever the engine or the number of
workers; the wall-clock numbers (controller time per step, real-time factor, run time) go to
``timing.csv``. Workers run with BLAS pinned to one thread (``BLAS_ENV``, set in the workers'
environment before they start, and again with threadpoolctl where it is installed).

Syntax of ``--param KEY=VALUES`` (see ``docs/sweeps.md``):

* ``KEY`` is ``TABLE.KEY`` with ``TABLE`` any table of a scenario file but ``scenario``,
  ``controllers`` and ``output`` (``plant``, ``timing``, ``reference``, ``disturbance``, ...);
  or ``controllers.LABEL.PARAM`` (a parameter of one controller); or ``controller`` (which
  controller runs: a label of the scenario or a registered name).
* ``VALUES`` are separated by commas outside brackets and quotes; each is a TOML literal
  (``0.5``, ``3``, ``true``, ``"circle"``, ``[1, 1, 1]``), and a bare word that is not one is a
  string (``circle``, ``psd+gravity``). So ``plant.coulomb_friction=[1,1,1],[3,3,3]`` has two
  values.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import dataclasses
import difflib
import io
import itertools
import json
import math
import multiprocessing
import os
import re
import shutil
import socket
import statistics
import tempfile
import time
import tomllib
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Iterator, Mapping, Sequence

from scenarios import config
from scenarios.config import Scenario, ScenarioError
from sliding_star.errors import SlidingStarError

#: Tables whose keys a sweep may vary as ``TABLE.KEY``: every table of a scenario file but
#: ``[scenario]`` (the seed is ``--seeds``), ``[[controllers]]`` (``controller`` and
#: ``controllers.LABEL.PARAM``) and ``[output]`` (``--record``).
SWEEPABLE_TABLES = tuple(t for t in config.TOP_LEVEL if t not in ("scenario", "controllers", "output"))
#: The axis that chooses which controller runs.
CONTROLLER_AXIS = "controller"
#: Metrics that are wall-clock measurements: written to ``timing.csv``, never to ``sweep.csv``.
TIMING_METRICS = ("controller_time_median_us", "controller_time_p99_us", "real_time_factor")
#: Environment of every worker process: one BLAS/OpenMP thread each.
BLAS_ENV: Mapping[str, str] = MappingProxyType(
    {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
#: Engines and recording modes.
ENGINES = ("pool", "ray")
RECORD_MODES = ("none", "each", "summary")
#: Timeline of the summary recording: the run index.
TIMELINE_RUN = "run"
#: Entity roots of the summary recording.
SUMMARY_DOC = "/sweep/summary"
SUMMARY_RUNS = "/sweep/runs"
SUMMARY_METRICS = "/sweep/metrics"
SUMMARY_PARAMS = "/sweep/params"
SUMMARY_TIMING = "/sweep/timing"

Progress = Callable[[int, int], None]

_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_+\-./]*$")
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


# ------------------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class Axis:
    """One varied key and its values, in the order given.

    Attributes
    ----------
    key : str
        ``"TABLE.KEY"``, ``"controllers.LABEL.PARAM"`` or ``"controller"``.
    values : tuple
        Parsed values (lists as tuples); at least one, no value twice.
    """

    key: str
    values: tuple[Any, ...]

    @property
    def is_controller(self) -> bool:
        """Whether this axis chooses the controller."""
        return self.key == CONTROLLER_AXIS


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes
    ----------
    scenario : str or Path
        A shipped scenario name or a path to a TOML file.
    axes : tuple of Axis
        The varied keys; the grid is their Cartesian product, the first axis slowest.
    seeds : int, optional
        ``K``: run seeds 0..K-1 at every grid point; ``None``: the scenario's seed only.
    duration : float, optional
        Simulated time of every run [s] (default: each variant's own).
    """

    scenario: str | Path
    axes: tuple[Axis, ...] = ()
    seeds: int | None = None
    duration: float | None = None


@dataclass(frozen=True)
class EngineConfig:
    """Where the runs execute.

    Attributes
    ----------
    engine : str
        ``"pool"`` (a local process pool) or ``"ray"`` (a Ray cluster).
    workers : int, optional
        Pool: number of worker processes (default: every core this process may use).
        Ray: CPUs of the local instance started when ``address`` is ``None``, or the most
        runs in flight on a cluster (default: no limit).
    address : str, optional
        Ray only: address of a running cluster (``auto``, ``HOST:PORT``, ``ray://HOST:10001``);
        ``None`` starts a local instance for the sweep.
    """

    engine: str = "pool"
    workers: int | None = None
    address: str | None = None

    def check(self) -> None:
        """Raise ScenarioError on an unknown engine, a bad worker count or a stray address."""
        if self.engine not in ENGINES:
            raise ScenarioError(f"--engine {self.engine!r}: expected one of {', '.join(ENGINES)}")
        if self.workers is not None and (isinstance(self.workers, bool) or int(self.workers) < 1):
            raise ScenarioError(f"--workers {self.workers!r}: expected a positive integer")
        if self.address is not None and self.engine != "ray":
            raise ScenarioError("--address: only with --engine ray")


@dataclass(frozen=True)
class Run:
    """One run of the grid: a validated scenario variant at one seed.

    Attributes
    ----------
    index : int
        Position in the grid order (0-based).
    point : int
        Index of the grid point (``index // seeds``).
    values : tuple of (str, Any)
        ``(key, value)`` of every axis at this point (values as validated).
    seed : int
    scenario : Scenario
        The validated variant (its ``output`` says whether to record).
    duration : float, optional
        Simulated time override [s].
    record : bool
        Write a run folder (``run.rrd``, ``metrics.json``, ``scenario.toml``).
    """

    index: int
    point: int
    values: tuple[tuple[str, Any], ...]
    seed: int
    scenario: Scenario
    duration: float | None = None
    record: bool = False


@dataclass
class RunOutcome:
    """What a worker sends back for one run.

    Attributes
    ----------
    index : int
    labels, names : list of str
        Controller labels and registry names, in run order.
    metrics : dict
        ``{label: {metric: value}}`` as :func:`metrics.compute` gives them.
    files : dict
        ``{file name: bytes}`` of the run folder (``record`` only).
    wall_s : float
        Wall-clock time of the whole run in the worker [s].
    worker : str
        ``host:pid`` of the worker.
    error : str, optional
        A one-line input error from :func:`runner.prepare` (then nothing else is set).
    """

    index: int
    labels: list[str] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    files: dict[str, bytes] = field(default_factory=dict)
    wall_s: float = 0.0
    worker: str = ""
    error: str | None = None


@dataclass
class Grid:
    """A validated sweep: the base scenario, the axes and every run in grid order."""

    spec: SweepSpec
    base: Scenario
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    points: list[tuple[tuple[str, Any], ...]]
    variants: list[Scenario]
    runs: list[Run]

    @property
    def shape(self) -> str:
        """``"6 points (3 × 2) × 2 seeds"``-like description."""
        dims = " × ".join(str(len(a.values)) for a in self.axes)
        n = len(self.points)
        return (f"{n} point{'s' if n != 1 else ''}" + (f" ({dims})" if len(self.axes) > 1 else "")
                + f" × {len(self.seeds)} seed{'s' if len(self.seeds) != 1 else ''}")


@dataclass
class SweepResult:
    """The outcome of a sweep, in grid order.

    Attributes
    ----------
    grid : Grid
    outcomes : list of RunOutcome
        One per run, sorted by run index.
    wall_s : float
        Wall-clock time of the whole execution [s] (workers started to last result).
    engine : EngineConfig
    workers : int
        Worker processes (pool) or CPUs (Ray) actually used.
    out : Path, optional
        The sweep folder written, if any.
    """

    grid: Grid
    outcomes: list[RunOutcome]
    wall_s: float
    engine: EngineConfig
    workers: int
    out: Path | None = None

    def rows(self) -> list[dict[str, Any]]:
        """The deterministic table: one row per run × controller, in grid order."""
        rows = []
        metric_keys = table_metrics()
        value_keys = [a.key for a in self.grid.axes if not a.is_controller]
        for run, oc in zip(self.grid.runs, self.outcomes):
            vals = dict(run.values)
            for label, name in zip(oc.labels, oc.names):
                m = oc.metrics[label]
                row: dict[str, Any] = {"run": run.index, "seed": run.seed}
                row.update({k: vals[k] for k in value_keys})
                row.update({"controller": label, "name": name, "status": m["status"], "steps": m["steps"]})
                row.update({k: m.get(k, math.nan) for k in metric_keys})
                rows.append(row)
        return rows

    def timing_rows(self) -> list[dict[str, Any]]:
        """The wall-clock numbers: one row per run × controller, in grid order."""
        rows = []
        for run, oc in zip(self.grid.runs, self.outcomes):
            for label in oc.labels:
                m = oc.metrics[label]
                row: dict[str, Any] = {"run": run.index, "seed": run.seed, "controller": label}
                row.update({k: m.get(k, math.nan) for k in TIMING_METRICS})
                row.update({"run_wall_s": oc.wall_s, "worker": oc.worker})
                rows.append(row)
        return rows

    def failed(self) -> list[str]:
        """``"run 3 gpc: stopped: ..."`` for every controller run that stopped early."""
        return [f"run {r['run']} {r['controller']}: {r['status']}" for r in self.rows() if r["status"] != "ok"]


def table_metrics() -> list[str]:
    """Metric columns of ``sweep.csv``: every metric of :data:`metrics.COLUMNS` but the timing ones."""
    from scenarios import metrics

    return [k for k in metrics.COLUMNS if k not in TIMING_METRICS]


# ------------------------------------------------------------------------------------ parsing
def split_values(text: str) -> list[str]:
    """Split ``VALUES`` at the commas that are outside brackets, braces and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    i = 0
    while i < len(text):
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 1
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
        i += 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_value(text: str, where: str) -> Any:
    """One value: a TOML literal, or a bare word taken as a string. Lists become tuples."""
    if not text:
        raise ScenarioError(f"{where}: empty value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if not _BARE_WORD.match(text):
            raise ScenarioError(f"{where}: cannot read {text!r} as a TOML value "
                                "(numbers, true/false, \"strings\", [lists])") from None
        value = text
    return _freeze(value)


def parse_param(text: str) -> Axis:
    """``"KEY=VALUES"`` (the argument of ``--param``) → :class:`Axis`.

    Raises
    ------
    ScenarioError
        On a malformed argument, a key outside the sweepable tables, an unreadable or repeated
        value (the message names the ``--param``).
    """
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--param {text!r}: expected KEY=VALUES, e.g. plant.payload=0,0.5,1")
    where = f"--param {key}"
    if key != CONTROLLER_AXIS:
        head, _, rest = key.partition(".")
        if head == "controllers":
            label, _, param = rest.rpartition(".")
            if not label or not param:
                raise ScenarioError(f"{where}: expected controllers.LABEL.PARAM")
        elif head not in SWEEPABLE_TABLES or not rest or "." in rest:
            known = list(SWEEPABLE_TABLES) + ["controllers", CONTROLLER_AXIS]
            hint = _did_you_mean(head, known)
            raise ScenarioError(f"{where}: expected TABLE.KEY with TABLE one of {', '.join(SWEEPABLE_TABLES)}, "
                                f"controllers.LABEL.PARAM or controller{hint}")
        elif isinstance(table := getattr(config, head.upper(), None), config.Table):  # not [reference]
            names = [k.name for k in table.keys]
            if rest not in names:
                raise ScenarioError(f"{where}: unknown key of [{head}]{_did_you_mean(rest, names)}")
    texts = split_values(values)
    if key == CONTROLLER_AXIS:
        parsed = tuple(_unquote(t) for t in texts)
        if any(not p for p in parsed):
            raise ScenarioError(f"{where}: empty controller name")
    else:
        parsed = tuple(parse_value(t, f"{where}={t}") for t in texts)
    seen: list[Any] = []
    for t, v in zip(texts, parsed):
        if any(_same(v, s) for s in seen):
            raise ScenarioError(f"{where}: value {t} given twice")
        seen.append(v)
    return Axis(key, parsed)


def _did_you_mean(name: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unquote(text: str) -> str:
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]
    return text


def _same(a: Any, b: Any) -> bool:
    """Equal as the schema would see them (``1`` and ``1.0`` are the same number)."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    if num(a) and num(b):
        return float(a) == float(b)
    return type(a) is type(b) and a == b


def _freeze(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, dict):
        return {k: _freeze(v) for k, v in value.items()}
    return value


def _thaw(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    if isinstance(value, dict):
        return {k: _thaw(v) for k, v in value.items()}
    return value


def toml_literal(value: Any) -> str:
    """A value as a TOML literal (floats with ``repr``: exact; lists and tuples as arrays)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_literal(v)}" for k, v in value.items()) + "}"
    if hasattr(value, "isoformat"):
        return value.isoformat()
    raise TypeError(f"cannot write {value!r} as TOML")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def dump_toml(raw: dict[str, Any]) -> str:
    """A TOML document of ``raw`` as :mod:`tomllib` reads it (tables, arrays of tables)."""
    lines = []
    tables = []
    for k, v in raw.items():
        if isinstance(v, dict) or (isinstance(v, list) and v and all(isinstance(e, dict) for e in v)):
            tables.append((k, v))
        else:
            lines.append(f"{_toml_key(k)} = {toml_literal(v)}")
    for k, v in tables:
        entries = [v] if isinstance(v, dict) else v
        head = f"[{_toml_key(k)}]" if isinstance(v, dict) else f"[[{_toml_key(k)}]]"
        for e in entries:
            lines.append("")
            lines.append(head)
            lines.extend(f"{_toml_key(a)} = {toml_literal(b)}" for a, b in e.items())
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- grid expansion
def expand(spec: SweepSpec) -> Grid:
    """Validate a sweep and list its runs in grid order; nothing runs, nothing is written.

    Every value of every axis is first checked alone (so that an error names that value), then
    every grid point as a whole, with :func:`config.load` and the same schema as a scenario file.

    Raises
    ------
    ScenarioError
        One line naming the scenario file or the ``--param`` and the key.
    """
    base = config.load(spec.scenario)
    if spec.seeds is not None and (isinstance(spec.seeds, bool) or int(spec.seeds) < 1):
        raise ScenarioError(f"--seeds {spec.seeds!r}: expected a positive integer")
    if spec.duration is not None and not (spec.duration > 0 and math.isfinite(spec.duration)):
        raise ScenarioError(f"--duration must be a positive number of seconds, got {spec.duration}")
    keys = [a.key for a in spec.axes]
    for k in keys:
        if keys.count(k) > 1:
            raise ScenarioError(f"--param {k}: given twice; list all its values in one --param")
    selectable = _controller_entries(base, spec.axes)
    for axis in spec.axes:
        if axis.key.startswith("controllers."):
            label = axis.key[len("controllers."):].rpartition(".")[0]
            if label not in selectable:
                raise ScenarioError(f"--param {axis.key}: no controller labelled {label!r}; this sweep has "
                                    + ", ".join(selectable))
    axes = []
    for axis in spec.axes:  # one value at a time: the error names it
        checked = [_validated_value(_load_variant(base, ((axis.key, v),), selectable), axis.key, v)
                   for v in axis.values]
        for i, v in enumerate(checked):
            if any(_same(v, w) for w in checked[:i]):
                raise ScenarioError(f"--param {axis.key}: value {_text(v)} given twice")
        axes.append(Axis(axis.key, tuple(checked)))
    points = list(itertools.product(*[[(a.key, v) for v in a.values] for a in spec.axes]))
    variants = [_load_variant(base, p, selectable) for p in points]
    seeds = tuple(range(int(spec.seeds))) if spec.seeds is not None else (base.seed,)
    runs = []
    for i, (point, scn) in enumerate(zip(points, variants)):
        values = tuple((k, _validated_value(scn, k, v)) for k, v in point)
        for seed in seeds:
            runs.append(Run(index=len(runs), point=i, values=values, seed=seed, scenario=scn,
                            duration=spec.duration))
    return Grid(spec=spec, base=base, axes=tuple(axes), seeds=seeds, points=points,
                variants=variants, runs=runs)


def _controller_entries(base: Scenario, axes: Sequence[Axis]) -> dict[str, dict[str, Any]]:
    """Raw ``[[controllers]]`` tables a sweep can run, by label: the scenario's, plus registered
    names given on the controller axis."""
    from controllers import base as controller_base

    raw_list = base.raw.get("controllers", [])
    entries = {c["label"]: copy.deepcopy(raw_list[i]) for i, c in enumerate(base.controllers)}
    by_name: dict[str, list[str]] = {}
    for c in base.controllers:
        by_name.setdefault(c["name"], []).append(c["label"])
    for axis in axes:
        if not axis.is_controller:
            continue
        for v in axis.values:
            if v in entries:
                continue
            if v in by_name:
                if len(by_name[v]) > 1:
                    raise ScenarioError(f"--param controller={v}: {v!r} names several controllers of "
                                        f"{base.path} ({', '.join(by_name[v])}); give a label")
                continue
            try:
                controller_base.factory(v)
            except SlidingStarError as exc:
                known = list(entries) + controller_base.available()
                raise ScenarioError(f"--param controller={v}: not a controller of {base.path} nor a registered one"
                                    f"{_did_you_mean(v, known)}; scenario: {', '.join(entries)}") from exc
            entries[v] = {"name": v}
    return entries


def _select(entries: dict[str, dict[str, Any]], base: Scenario, value: str) -> str:
    """Label of the controller a controller-axis value chooses."""
    if value in entries:
        return value
    return next(c["label"] for c in base.controllers if c["name"] == value)


def _load_variant(base: Scenario, point: Sequence[tuple[str, Any]], entries: dict[str, dict[str, Any]]) -> Scenario:
    """The base scenario with the point's values, validated as its file is (``config.from_raw``)."""
    raw = copy.deepcopy(base.raw)
    chosen = [c["label"] for c in base.controllers]
    params: dict[str, dict[str, Any]] = {}
    for key, value in point:
        if key == CONTROLLER_AXIS:
            chosen = [_select(entries, base, value)]
        elif key.startswith("controllers."):
            label, _, param = key[len("controllers."):].rpartition(".")
            params.setdefault(label, {})[param] = _thaw(value)
        else:
            table, _, name = key.partition(".")
            section = raw.setdefault(table, {})
            if not isinstance(section, dict):
                raise ScenarioError(f"{base.where(table)}: expected a table")
            section[name] = _thaw(value)
    controllers = []
    for label in chosen:
        entry = copy.deepcopy(entries[label])
        entry.update(params.get(label, {}))
        controllers.append(entry)
    raw["controllers"] = controllers
    describe = ", ".join(f"{k}={_text(v)}" for k, v in point)
    try:
        scn = config.from_raw(copy.deepcopy(raw), base.path)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc} (--param {describe})") from None
    return dataclasses.replace(scn, path=base.path, name=base.name, raw=raw)


def _validated_value(scn: Scenario, key: str, given: Any) -> Any:
    """The value of an axis as the schema validated it (``0`` → ``0.0`` for a float key)."""
    if key == CONTROLLER_AXIS:
        return scn.controllers[0]["label"]
    head, _, rest = key.partition(".")
    if head == "controllers":
        return given
    value = getattr(scn, head).get(rest, given)
    return value


def _text(value: Any) -> str:
    """A cell or a label: strings as they are, everything else as a TOML literal."""
    return value if isinstance(value, str) else toml_literal(value)


# -------------------------------------------------------------------------------- the worker
def worker_init() -> None:
    """Initializer of every worker process: one BLAS/OpenMP thread.

    The variables of :data:`BLAS_ENV` are already in the worker's environment when it starts
    (see :func:`_worker_environment`); here they are set again for libraries loaded later, and
    threadpoolctl (the ``bench`` extra), where installed, limits the libraries already loaded.
    """
    os.environ.update(BLAS_ENV)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    import numpy  # noqa: F401  (load numpy's and scipy's BLAS before limiting them)
    import scipy.linalg  # noqa: F401

    threadpool_limits(limits=1)


def blas_threads() -> dict[str, int]:
    """``{library: threads}`` of the BLAS/OpenMP libraries loaded in this process (needs threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return {}
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401

    return {f"{i['internal_api']}:{Path(i['filepath']).name}": int(i["num_threads"]) for i in threadpool_info()}


def execute_run(run: Run) -> RunOutcome:
    """Prepare and execute one run (in a worker); return its metrics and, to record, its files."""
    from scenarios import runner

    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        prep = runner.prepare(run.scenario, duration=run.duration, seed=run.seed)
    except SlidingStarError as exc:
        return RunOutcome(run.index, error=str(exc), worker=worker)
    result = runner.execute(prep)
    files: dict[str, bytes] = {}
    if run.record:
        with tempfile.TemporaryDirectory(prefix="sliding-star-run-") as tmp:
            folder = Path(tmp) / "run"
            runner.write_outputs(prep, result, folder)
            files = {p.name: p.read_bytes() for p in sorted(folder.iterdir())}
    return RunOutcome(
        index=run.index,
        labels=[r.label for r in result.runs],
        names=[r.name for r in result.runs],
        metrics=result.metrics,
        files=files,
        wall_s=time.perf_counter() - t0,
        worker=worker,
    )


def _probe(_: int) -> dict[str, Any]:
    return {"env": {k: os.environ.get(k) for k in BLAS_ENV}, "blas": blas_threads(), "pid": os.getpid()}


# ------------------------------------------------------------------------------------ engines
def default_workers() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _worker_environment(env: Mapping[str, str]) -> Iterator[None]:
    """Set ``env`` in this process's environment while worker processes are started (they
    inherit it, so BLAS reads it before any import), then restore it."""
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class PoolEngine:
    """Runs on a local :class:`~concurrent.futures.ProcessPoolExecutor` (spawn context).

    Parameters
    ----------
    workers : int
        Worker processes.
    """

    name = "pool"

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``fn(item)`` for every item, yielded as they complete."""
        ctx = multiprocessing.get_context("spawn")
        n = max(1, min(self.workers, len(items)))
        with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=worker_init) as pool:
            # Every worker is spawned inside submit(), so inside this block.
            with _worker_environment(BLAS_ENV):
                futures = [pool.submit(fn, item) for item in items]
            try:
                pending = set(futures)
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in done:
                        yield f.result()
            finally:
                for f in futures:
                    f.cancel()


class RayEngine:
    """Runs as Ray tasks (one CPU each) on a local instance or a running cluster.

    Parameters
    ----------
    workers : int, optional
        CPUs of the local instance, or the most tasks in flight on a cluster.
    address : str, optional
        Cluster address; ``None`` starts (and afterwards stops) a local instance.

    Raises
    ------
    ScenarioError
        If Ray is not installed or the cluster cannot be reached.
    """

    name = "ray"

    def __init__(self, workers: int | None, address: str | None) -> None:
        try:
            import ray
        except ImportError:
            raise ScenarioError("--engine ray: Ray is not installed; install the optional extra: "
                                "pip install 'sliding-star[ray]'") from None
        self._ray = ray
        self.address = address
        self.workers = workers

    @contextlib.contextmanager
    def session(self) -> Iterator[int]:
        """Connect (or start a local instance) for the sweep; yield the cluster's CPUs."""
        ray = self._ray
        owned = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                      "configure_logging": False}
            if self.address is None:
                kwargs["num_cpus"] = self.workers or default_workers()
            try:
                ray.init(address=self.address, **kwargs)
            except Exception as exc:  # noqa: BLE001 (Ray raises many kinds; one line for all)
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise ScenarioError(f"--engine ray --address {self.address}: cannot start or reach Ray: "
                                    f"{first}") from None
            owned = True
        try:
            yield int(ray.cluster_resources().get("CPU", 1))
        finally:
            if owned:
                ray.shutdown()

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """``fn(item)`` as Ray tasks, yielded as they complete (call within :meth:`session`)."""
        ray = self._ray
        remote = ray.remote(fn).options(num_cpus=1, max_retries=0, runtime_env={"env_vars": dict(BLAS_ENV)})
        limit = self.workers if (self.workers and self.address is not None) else len(items)
        queue = list(items)
        in_flight: list[Any] = []
        try:
            while queue or in_flight:
                while queue and len(in_flight) < limit:
                    in_flight.append(remote.remote(queue.pop(0)))
                done, in_flight = ray.wait(in_flight, num_returns=1)
                for ref in done:
                    yield ray.get(ref)
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)


@contextlib.contextmanager
def _engine(cfg: EngineConfig) -> Iterator[tuple[Any, int]]:
    cfg.check()
    if cfg.engine == "pool":
        workers = cfg.workers or default_workers()
        yield PoolEngine(workers), workers
    else:
        eng = RayEngine(cfg.workers, cfg.address)
        with eng.session() as cpus:
            yield eng, (min(cfg.workers, cpus) if cfg.workers else cpus)


def probe_workers(cfg: EngineConfig, tasks: int = 4) -> list[dict[str, Any]]:
    """What workers of an engine see: ``{"env": BLAS variables, "blas": {library: threads}, "pid": ...}``
    for each of ``tasks`` tasks (``blas`` is empty where threadpoolctl is not installed)."""
    with _engine(cfg) as (eng, _):
        return list(eng.map(_probe, list(range(tasks))))


# ----------------------------------------------------------------------------------- running
def default_out_dir(grid: Grid) -> Path:
    """``<output.dir>/<scenario>-sweep-<YYYYmmdd-HHMMSS>``."""
    from scenarios import runner

    return runner.default_run_dir(dataclasses.replace(grid.base, name=f"{grid.base.name}-sweep"))


def run_folder_name(grid: Grid, index: int) -> str:
    """Folder of run ``index`` under ``runs/`` (zero-padded, so that they sort in grid order)."""
    width = max(4, len(str(len(grid.runs) - 1)))
    return f"{index:0{width}d}"


def run(grid: Grid, engine: EngineConfig = EngineConfig(), *, out: Path | None = None, record: str = "none",
        progress: Progress | None = None) -> SweepResult:
    """Execute every run of a grid and, with ``out``, write the sweep folder.

    Parameters
    ----------
    grid : Grid
        From :func:`expand`.
    engine : EngineConfig
    out : Path, optional
        Sweep folder (must not exist or be empty); ``None`` writes nothing.
    record : str
        ``"none"``; ``"each"``: a run folder per run under ``runs/``; ``"summary"``: one
        ``summary.rrd`` with the metrics over the run index.
    progress : callable, optional
        ``progress(done, total)`` after every finished run.

    Returns
    -------
    SweepResult

    Raises
    ------
    ScenarioError
        On bad options, or an input error a worker found in :func:`runner.prepare` (then the
        remaining runs are cancelled and nothing is left written).
    """
    if record not in RECORD_MODES:
        raise ScenarioError(f"--record {record!r}: expected one of {', '.join(RECORD_MODES)}")
    if out is None and record != "none":
        raise ScenarioError(f"--record {record}: needs an output folder")
    engine.check()
    out = Path(out) if out is not None else None
    if out is not None and out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ScenarioError(f"{out}: sweep folder exists and is not empty; choose another --out")
    runs = [_for_recording(r, record == "each") for r in grid.runs]
    stage = out.with_name(f".{out.name}.partial") if out is not None else None
    if stage is not None:
        shutil.rmtree(stage, ignore_errors=True)
    outcomes: dict[int, RunOutcome] = {}
    try:
        with _engine(engine) as (eng, workers):
            t0 = time.perf_counter()
            if progress is not None:
                progress(0, len(runs))
            # Closed before the engine (pending runs cancelled) when anything goes wrong.
            with contextlib.closing(eng.map(execute_run, runs)) as results:
                for oc in results:
                    if oc.error is not None:
                        desc = ", ".join(f"{k}={_text(v)}" for k, v in grid.runs[oc.index].values)
                        raise ScenarioError(f"{oc.error} (sweep run {oc.index}" + (f": {desc})" if desc else ")"))
                    if oc.files and stage is not None:
                        folder = stage / "runs" / run_folder_name(grid, oc.index)
                        folder.mkdir(parents=True)
                        for name, data in oc.files.items():
                            (folder / name).write_bytes(data)
                        oc.files = {}
                    outcomes[oc.index] = oc
                    if progress is not None:
                        progress(len(outcomes), len(runs))
            wall = time.perf_counter() - t0
        result = SweepResult(grid, [outcomes[i] for i in range(len(runs))], wall, engine, workers, out)
        if stage is not None and out is not None:
            stage.mkdir(parents=True, exist_ok=True)
            write_outputs(result, stage, summary=record == "summary")
            if out.exists():
                out.rmdir()
            stage.rename(out)
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise
    return result


def _for_recording(r: Run, record: bool) -> Run:
    output = {**r.scenario.output, "record": record, "figure": False}
    name = f"{r.scenario.name}-run{r.index:04d}"  # a recording id of its own for every run
    return dataclasses.replace(r, record=record, scenario=dataclasses.replace(r.scenario, output=output, name=name))


# ------------------------------------------------------------------------------------ outputs
def cell(value: Any) -> str:
    """A CSV cell: exact floats (``repr``), integers, strings, lists as TOML arrays."""
    if isinstance(value, str):
        return value
    return toml_literal(value)


def csv_text(rows: list[dict[str, Any]]) -> str:
    """Rows (dicts with the same keys) as CSV text."""
    buf = io.StringIO()
    if rows:
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(list(rows[0]))
        for row in rows:
            writer.writerow([cell(v) for v in row.values()])
    return buf.getvalue()


def write_outputs(result: SweepResult, folder: Path, *, summary: bool = False) -> None:
    """Write ``sweep.csv``, ``timing.csv``, ``sweep.json`` (and ``summary.rrd``) into ``folder``."""
    grid = result.grid
    (folder / "sweep.csv").write_text(csv_text(result.rows()))
    (folder / "timing.csv").write_text(csv_text(result.timing_rows()))
    manifest = {
        "scenario": grid.base.name,
        "scenario_file": str(grid.base.path),
        "axes": {a.key: [_text(v) for v in a.values] for a in grid.axes},
        "seeds": list(grid.seeds),
        "duration": grid.spec.duration,
        "runs": len(grid.runs),
        "points": [dict((k, _text(v)) for k, v in r.values) | {"run": r.index, "seed": r.seed}
                   for r in grid.runs],
        "timing": {"engine": result.engine.engine, "address": result.engine.address, "workers": result.workers,
                   "wall_s": result.wall_s, "runs_per_s": len(grid.runs) / result.wall_s if result.wall_s else None},
    }
    (folder / "sweep.json").write_text(json.dumps(manifest, indent=2) + "\n")
    if summary:
        write_summary_recording(result, folder / "summary.rrd")


def summary_table(result: SweepResult) -> str:
    """Fixed-width table of the sweep: per grid point and controller, the mean over seeds of
    every deterministic metric (and how many runs stopped early)."""
    from scenarios import metrics

    grid = result.grid
    keys = [a.key for a in grid.axes if not a.is_controller]
    metric_keys = table_metrics()
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for row in _rows_with_point(result):
        groups.setdefault((row["_point"], row["controller"]), []).append(row)
    heads = keys + ["controller", "seeds"] + [f"{metrics.COLUMNS[k][0]} [{metrics.COLUMNS[k][1]}]" for k in metric_keys]
    body = []
    for (_, label), rows in groups.items():
        cells = [_text(rows[0][k]) for k in keys] + [label, str(len(rows))]
        for k in metric_keys:
            vals = [float(r[k]) for r in rows]
            cells.append(metrics.COLUMNS[k][2].format(statistics.fmean(vals)))
        stopped = sum(r["status"] != "ok" for r in rows)
        body.append((cells, f"   ({stopped} stopped)" if stopped else ""))
    widths = [max([len(h)] + [len(c[0][i]) for c in body]) for i, h in enumerate(heads)]
    n_text = len(keys) + 1
    fmt = lambda cells: "  ".join(c.ljust(w) if i < n_text else c.rjust(w)  # noqa: E731
                                  for i, (c, w) in enumerate(zip(cells, widths)))
    lines = [fmt(heads), "-" * len(fmt(heads))]
    lines.extend(fmt(c) + note for c, note in body)
    return "\n".join(lines)


def _rows_with_point(result: SweepResult) -> list[dict[str, Any]]:
    point_of = {r.index: r.point for r in result.grid.runs}
    return [dict(row, _point=point_of[row["run"]]) for row in result.rows()]


def summary_path(root: str, key: str, label: str | None = None) -> str:
    """Entity path of a summary series, e.g. ``summary_path(SUMMARY_METRICS, "rms_error_mm", "gpc")``
    (parts escaped with :func:`rerun.escape_entity_path_part`)."""
    import rerun as rr

    return "/".join([root, rr.escape_entity_path_part(key)] + ([rr.escape_entity_path_part(label)] if label else []))


def summary_recording_id(grid: Grid) -> str:
    """Fixed recording id of a sweep's summary: a UUID-5 of the scenario, the axes and the seeds."""
    axes = ";".join(f"{a.key}={','.join(_text(v) for v in a.values)}" for a in grid.axes)
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"sliding-star-sweep:{grid.base.name}:{axes}:{list(grid.seeds)}"))


def write_summary_recording(result: SweepResult, path: Path) -> None:
    """One Rerun recording of the whole sweep, on the timeline ``run`` (the run index).

    Entities: ``/sweep/metrics/{metric}/{label}`` (every deterministic metric of every
    controller over the runs), ``/sweep/params/{key}`` (the numeric varied values),
    ``/sweep/runs`` (one text line per run: its values, seed and status), ``/sweep/summary``
    (the summary table) and, when the scenario's ``output.timing`` is on,
    ``/sweep/timing/{metric}/{label}``. Logged with ``send_columns``; deterministic like run
    recordings (fixed id, no log time, no properties with a wall-clock time) unless timing is on.
    """
    import numpy as np
    import rerun as rr
    import rerun.blueprint as rrb

    from scenarios.recording import CONTROLLER_COLORS

    grid = result.grid
    rows = result.rows()
    timing_rows = result.timing_rows()
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    color = {lab: CONTROLLER_COLORS[i % len(CONTROLLER_COLORS)] for i, lab in enumerate(labels)}
    include_timing = bool(grid.base.output.get("timing", True))
    rec = rr.RecordingStream("sliding_star", recording_id=summary_recording_id(grid), send_properties=False)
    metric_keys = table_metrics()

    def index(runs: list[int]) -> list:
        return [rr.TimeColumn(TIMELINE_RUN, sequence=np.asarray(runs, dtype=np.int64))]

    def series(entity: str, runs: list[int], values: list[float], name: str, col) -> None:
        rec.log(entity, rr.SeriesPoints(names=[name], colors=[col], markers=["circle"], marker_sizes=[4.0]),
                static=True, strict=True)
        rec.send_columns(entity, indexes=index(runs), columns=rr.Scalars.columns(scalars=np.asarray(values, float)),
                         strict=True)

    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        views = [rrb.TimeSeriesView(name=f"{_metric_title(k)}", origin=f"{SUMMARY_METRICS}/{k}") for k in metric_keys]
        params = [a for a in grid.axes if not a.is_controller and all(_numeric(v) for v in a.values)]
        if params:
            views.append(rrb.TimeSeriesView(name="Varied values", origin=SUMMARY_PARAMS))
        blueprint = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(rrb.TextDocumentView(name="Sweep", origin=SUMMARY_DOC),
                             rrb.TextLogView(name="Runs", origin=SUMMARY_RUNS), row_shares=[2.0, 1.0]),
                rrb.Grid(*views),
                column_shares=[1.0, 3.0],
            ),
            rrb.TimePanel(timeline=TIMELINE_RUN, expanded=True),
            collapse_panels=False,
        )
        rec.save(path, default_blueprint=blueprint)
        rec.send_recording_name(f"{grid.base.name} sweep ({len(grid.runs)} runs)")
        rec.log(SUMMARY_DOC, rr.TextDocument(_summary_markdown(result), media_type="text/markdown"),
                static=True, strict=True)
        for k in metric_keys:
            for lab in labels:
                sel = [r for r in rows if r["controller"] == lab]
                series(summary_path(SUMMARY_METRICS, k, lab), [r["run"] for r in sel],
                       [float(r[k]) for r in sel], lab, color[lab])
        if include_timing:
            for k in TIMING_METRICS:
                for lab in labels:
                    sel = [r for r in timing_rows if r["controller"] == lab]
                    series(summary_path(SUMMARY_TIMING, k, lab), [r["run"] for r in sel],
                           [float(r[k]) for r in sel], lab, color[lab])
        for a in params:
            runs_ = [r.index for r in grid.runs]
            vals = np.array([_as_vector(dict(r.values)[a.key]) for r in grid.runs], dtype=float)
            for j in range(vals.shape[1]):
                name = a.key if vals.shape[1] == 1 else f"{a.key}[{j}]"
                series(summary_path(SUMMARY_PARAMS, name), runs_, list(vals[:, j]), name,
                       CONTROLLER_COLORS[j % len(CONTROLLER_COLORS)])
        status = {}
        for r in rows:
            status.setdefault(r["run"], []).append(f"{r['controller']} {r['status']}")
        texts = []
        for r in grid.runs:
            desc = ", ".join(f"{k}={_text(v)}" for k, v in r.values)
            texts.append(f"run {r.index}: {desc + ', ' if desc else ''}seed {r.seed}: {'; '.join(status[r.index])}")
        levels = [rr.TextLogLevel.INFO if all(s.endswith(" ok") for s in status[r.index]) else rr.TextLogLevel.ERROR
                  for r in grid.runs]
        rec.send_columns(SUMMARY_RUNS, indexes=index([r.index for r in grid.runs]),
                         columns=rr.TextLog.columns(text=texts, level=levels), strict=True)
        rec.flush(timeout_sec=60.0)
    except BaseException:
        rec.disconnect()
        Path(path).unlink(missing_ok=True)
        raise
    rec.disconnect()


def _metric_title(key: str) -> str:
    from scenarios import metrics

    head, unit, _ = metrics.COLUMNS[key]
    return f"{head} [{unit}]"


def _numeric(v: Any) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return True
    return isinstance(v, tuple) and bool(v) and all(_numeric(x) and not isinstance(x, tuple) for x in v)


def _as_vector(v: Any) -> list[float]:
    return [float(x) for x in v] if isinstance(v, tuple) else [float(v)]


def _summary_markdown(result: SweepResult) -> str:
    grid = result.grid
    lines = [f"# Sweep of `{grid.base.name}`", "", f"{len(grid.runs)} runs: {grid.shape}; seeds "
             + ", ".join(str(s) for s in grid.seeds), ""]
    for a in grid.axes:
        lines.append(f"- `{a.key}`: " + ", ".join(f"`{_text(v)}`" for v in a.values))
    lines += ["", "Mean over seeds:", "", "```text", summary_table(result), "```", "",
              "Every row: `sweep.csv` beside this file; entity paths: `docs/sweeps.md`."]
    return "\n".join(lines)
