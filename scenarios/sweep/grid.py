"""The grid of a sweep: every run, in grid order, each a scenario variant validated before
anything runs.

The grid is the Cartesian product of the axes in the order given (the first axis varies
slowest, the seed fastest). Every variant is validated by :func:`config.from_raw` with the same
schema as a scenario file, and any error is one line naming the ``--param`` and the key.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from sliding_star.controllers import available as available_controllers
from sliding_star.controllers import factory as controller_factory
from sliding_star.scenarios import budget, config
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.schema import ScenarioError, did_you_mean
from sliding_star.scenarios.sweep.grammar import CONTROLLER_AXIS, Axis, same_value, thaw, value_text
from sliding_star.errors import SlidingStarError


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes
    ----------
    scenario : str, Path or Scenario
        A shipped scenario name, a path to a TOML file, or a validated scenario.
    axes : tuple of Axis
        The varied keys; the grid is their Cartesian product, the first axis slowest.
    seeds : int, optional
        ``K``: run seeds 0..K-1 at every grid point; ``None``: the scenario's seed only.
    duration : float, optional
        Simulated time of every run [s] (default: each variant's own).
    """

    scenario: str | Path | Scenario
    axes: tuple[Axis, ...] = ()
    seeds: int | None = None
    duration: float | None = None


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

    def describe(self) -> str:
        """``"plant.payload=0.5, controller=gpc"``: the values of this run's grid point."""
        return ", ".join(f"{k}={value_text(v)}" for k, v in self.values)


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


def expand(spec: SweepSpec) -> Grid:
    """Validate a sweep and list its runs in grid order; nothing runs, nothing is written.

    Every value of every axis is first checked alone (so that an error names that value), then
    every grid point as a whole, with :func:`config.from_raw` and the same schema as a scenario
    file.

    Raises
    ------
    ScenarioError
        One line naming the scenario file or the ``--param`` and the key.
    """
    base = spec.scenario if isinstance(spec.scenario, Scenario) else config.load(spec.scenario)
    _check_spec(spec)
    budget.check_sweep_size(math.prod(len(a.values) for a in spec.axes) * (spec.seeds or 1))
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
            if any(same_value(v, w) for w in checked[:i]):
                raise ScenarioError(f"--param {axis.key}: value {value_text(v)} given twice")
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
    for scn in variants:  # the work of every run, before any runs
        budget.check_sweep(len(runs), budget.check_run(scn, spec.duration))
    return Grid(spec=spec, base=base, axes=tuple(axes), seeds=seeds, points=points,
                variants=variants, runs=runs)


def _check_spec(spec: SweepSpec) -> None:
    """Refuse a bad seed count or duration, and a key given on two axes."""
    if spec.seeds is not None and (isinstance(spec.seeds, bool) or int(spec.seeds) < 1):
        raise ScenarioError(f"--seeds {spec.seeds!r}: expected a positive integer")
    if spec.duration is not None and not (spec.duration > 0 and math.isfinite(spec.duration)):
        raise ScenarioError(f"--duration must be a positive number of seconds, got {spec.duration}")
    keys = [a.key for a in spec.axes]
    for k in keys:
        if keys.count(k) > 1:
            raise ScenarioError(f"--param {k}: given twice; list all its values in one --param")


def _controller_entries(base: Scenario, axes: Sequence[Axis]) -> dict[str, dict[str, Any]]:
    """Raw ``[[controllers]]`` tables a sweep can run, by label: the scenario's, plus registered
    names given on the controller axis."""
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
                controller_factory(v, base=base.path.parent)
            except SlidingStarError as exc:
                known = list(entries) + available_controllers()
                raise ScenarioError(f"--param controller={v}: not a controller of {base.path} nor a registered one"
                                    f"{did_you_mean(v, known)}; scenario: {', '.join(entries)}") from exc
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
            params.setdefault(label, {})[param] = thaw(value)
        else:
            table, _, name = key.partition(".")
            section = raw.setdefault(table, {})
            if not isinstance(section, dict):
                raise ScenarioError(f"{base.where(table)}: expected a table")
            section[name] = thaw(value)
    controllers = []
    for label in chosen:
        entry = copy.deepcopy(entries[label])
        entry.update(params.get(label, {}))
        controllers.append(entry)
    raw["controllers"] = controllers
    describe = ", ".join(f"{k}={value_text(v)}" for k, v in point)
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
    return getattr(scn, head).get(rest, given)
