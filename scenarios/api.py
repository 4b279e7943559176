"""One call for notebooks and scripts: run a scenario and get its metrics and time series as arrays.

::

    from sliding_star.scenarios import api

    result = api.run("paper_experiment", overrides={"plant.payload": 0.5, "controllers.gpc-full.n": 10},
                     duration=1.0)
    result.metrics["gpc-full"]["rms_error_mm"]          # float
    gpc = result["gpc-full"]                             # ControllerSeries
    gpc.t, gpc.error, gpc.force                          # ndarrays (K,), (K, k), (K, nu)

The scenario is a shipped name, a path to a TOML file, a dict of its tables (as ``tomllib``
reads them: relative file names from ``base``, default the working directory) or a ``Scenario``.
The controllers to run are the scenario's by default, or a list of: labels or names of the
scenario's controllers, any registered controller name, controller objects (``horizon``,
``reset(model, ts)``, ``control(k, measurement, reference)``; labelled by their ``label``
attribute or class name) and factories (called without arguments; labelled by their name), or
``(label, item)`` pairs. ``Result.to_dataframe()`` gives one row per step and controller with
the units in the column names (pandas, an optional extra: ``pip install 'sliding-star[pandas]'``).

Overrides use the keys of ``sliding-star sweep --param`` (``TABLE.KEY``,
``controllers.LABEL.PARAM``, ``controller``), with Python values (lists for vectors), and are
validated like a scenario file. Nothing is written unless ``out`` is given (then the run folder
of ``sliding-star run``; its scenario.toml names an object controller by its class, which a file
cannot run again). A controller that fails stops only its own run: its ``status`` says why and
``Result.failed`` lists it; bad input raises ``ScenarioError`` before anything runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sliding_star import controllers as controller_registry
from sliding_star.controllers.plugins import canonical
from sliding_star.errors import SlidingStarError
from sliding_star.scenarios import boundary, config, outputs, runner, sweep
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.scenarios.schema import ScenarioError

__all__ = ["ControllerSeries", "Result", "run", "scenario_with"]


@dataclass(frozen=True)
class ControllerSeries:
    """The time series of one controller's run (row k: step k, t = k Ts), SI units.

    Attributes
    ----------
    label, name, status : str
        Label, controller name, ``"ok"`` or why the run stopped.
    t : ndarray, shape (K,)
        Sample times [s].
    reference, position, measured, error : ndarray, shape (K, k)
        w(k), true y(k), measured y(k), w(k) - y(k) in the robot's k platform coordinates
        (x, z [m]; phi [rad] on a 3-DOF platform).
    force_command, force : ndarray, shape (K, nu)
        Commanded and applied drive inputs of the robot's nu drives [N, or N m on rotary drives].
    internal_force, controller_time : ndarray, shape (K,)
        Internal (antagonistic) force [N or N m]; wall time of each ``control`` call [s].
    diagnostics : dict of str to ndarray, shape (K,)
        The controller's own named scalars (``diagnostics()``), if it reports any.
    """

    label: str
    name: str
    status: str
    t: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    measured: np.ndarray
    error: np.ndarray
    force_command: np.ndarray
    force: np.ndarray
    internal_force: np.ndarray
    controller_time: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def of(cls, r: ControllerRun) -> "ControllerSeries":
        """The series of a logged run."""
        return cls(r.label, r.name, r.status, r.t, r.reference, r.position, r.measured, r.error, r.force_command,
                   r.force, r.internal_force, r.controller_time, dict(r.diagnostics))


@dataclass(frozen=True)
class Result:
    """What ``run`` returns.

    Attributes
    ----------
    scenario : Scenario
        The validated scenario that ran (overrides applied).
    seed, steps : int
    ts : float
        Control period [s].
    metrics : dict
        ``{label: {metric: value}}`` as in ``metrics.json``.
    series : dict of str to ControllerSeries
        By label, in the scenario's order.
    folder : Path or None
        The run folder, if ``out`` was given.
    """

    scenario: Scenario
    seed: int
    steps: int
    ts: float
    metrics: dict[str, dict[str, Any]]
    series: dict[str, ControllerSeries]
    folder: Path | None
    raw: RunResult = field(repr=False)

    def to_dataframe(self) -> Any:
        """One row per step and controller (``pandas.DataFrame``), the units in the column names:
        ``controller``, ``name``, ``step``, ``t [s]``, per platform coordinate ``reference x [m]``,
        ``position x [m]``, ``measured x [m]``, ``error x [m]``, per drive ``force 1 [N]``,
        ``force command 1 [N]``, ``drive position 1 [m]``, then ``internal force [N]``,
        ``loop closure [m]``, ``controller time [s]`` and the controller's diagnostics.

        Raises
        ------
        ImportError
            One line, when pandas is not installed.
        """
        try:  # an optional extra: loaded when a frame is asked for
            pandas = importlib.import_module("pandas")
        except ImportError:
            raise ImportError("Result.to_dataframe needs pandas: pip install 'sliding-star[pandas]' "
                              "(or pip install pandas)") from None
        frames = [pandas.DataFrame(_columns(run)) for run in self.raw.runs]
        return pandas.concat(frames, ignore_index=True) if frames else pandas.DataFrame()

    def __getitem__(self, label: str) -> ControllerSeries:
        if label not in self.series:
            raise KeyError(f"no controller labelled {label!r}; this run has {', '.join(self.series)}")
        return self.series[label]

    @property
    def labels(self) -> list[str]:
        """The controllers' labels, in the scenario's order."""
        return list(self.series)

    @property
    def failed(self) -> list[str]:
        """``"label: status"`` of every controller run that stopped early."""
        return runner.failed(self.raw)


def _columns(run: ControllerRun) -> dict[str, Any]:
    """The columns of one controller's run for ``Result.to_dataframe``."""
    k = run.steps
    out: dict[str, Any] = {"controller": [run.label] * k, "name": [run.name] * k, "step": np.arange(k),
                           "t [s]": run.t}
    for i, (n, u) in enumerate(zip(run.output_names, run.output_units)):
        for what, values in (("reference", run.reference), ("position", run.position), ("measured", run.measured),
                             ("error", run.error)):
            out[f"{what} {n} [{u}]"] = values[:, i]
    for i, unit in enumerate(run.drive_units):
        out[f"force {i + 1} [{unit}]"] = run.force[:, i]
        out[f"force command {i + 1} [{unit}]"] = run.force_command[:, i]
        out[f"drive position {i + 1} [{'rad' if unit == 'N m' else 'm'}]"] = run.drive_position[:, i]
    torque = all(u == "N m" for u in run.drive_units)
    out["internal torque [N m]" if torque else "internal force [N]"] = run.internal_force
    out["loop closure [m]"] = run.loop_violation
    out["controller time [s]"] = run.controller_time
    for name, values in run.diagnostics.items():
        out[f"diagnostic {name}"] = values
    return out


def _frozen(value: Any) -> Any:
    """Lists as tuples (the form sweep axes hold values in)."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def _base_scenario(scenario: Any, base: str | Path | None) -> Scenario | str | Path:
    """A dict of tables validated (``config.from_raw``) as a file in ``base``; others as given."""
    if isinstance(scenario, Mapping):
        raw = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in scenario.items()}
        raw.setdefault("controllers", [{"name": "gpc-incremental"}])
        meta = raw.get("scenario", {})
        name = meta.get("name") if isinstance(meta, Mapping) and isinstance(meta.get("name"), str) else "scenario"
        folder = Path(base) if base is not None else Path.cwd()
        return config.from_raw(raw, folder / f"{name}.toml")
    return scenario


def scenario_with(scenario: str | Path | Mapping | Scenario, overrides: Mapping[str, Any] | None = None,
                  base: str | Path | None = None) -> Scenario:
    """A shipped scenario (by name), a scenario file, a dict of tables or a ``Scenario``, with
    overrides, validated.

    Raises
    ------
    ScenarioError
        One line naming the file or the override and the key.
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ScenarioError(f"overrides must be a mapping of keys to values, got {type(overrides).__name__}")
    source = _base_scenario(scenario, base)
    if isinstance(source, Scenario) and not overrides:
        return source
    axes = tuple(sweep.Axis(str(k), (_frozen(v),)) for k, v in (overrides or {}).items())
    try:
        return sweep.expand(sweep.SweepSpec(scenario=source, axes=axes)).runs[0].scenario
    except ScenarioError as exc:  # name the override as given here, not as a command-line --param
        raise ScenarioError(str(exc).replace("--param ", "override ").replace("this sweep has", "the scenario has")) from None


def _check_arguments(scenario: Any, duration: Any, seed: Any, out: Any) -> None:
    """Refuse the arguments of :func:`run` that the command line refuses, with its wording (the
    flag's name without ``--``)."""
    if not isinstance(scenario, (str, Path, Mapping, Scenario)) or str(scenario).strip() == "":
        raise ScenarioError(f"scenario {scenario!r}: expected a shipped scenario name, a path to a .toml file, a "
                            "dict of its tables or a Scenario")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, numbers.Real)):
        raise ScenarioError(f"duration {duration!r}: expected a number of seconds")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)):
        raise ScenarioError(f"seed {seed!r}: expected an integer")
    if out is not None and not isinstance(out, (str, Path)):
        raise ScenarioError(f"out {out!r}: expected a folder (str or Path)")
    try:  # the ranges of the command's flags
        boundary.check_flags(argparse.Namespace(duration=duration, seed=seed))
    except ScenarioError as exc:
        raise ScenarioError(str(exc).removeprefix("--")) from None


@dataclass
class _Choice:
    """The controllers ``run`` was asked for: the scenario's labels chosen, names to add, objects."""

    chosen: list[str] = field(default_factory=list)
    added: list[dict[str, Any]] = field(default_factory=list)
    objects: list[tuple[str, Any]] = field(default_factory=list)
    order: list[str] = field(default_factory=list)


def _is_controller(item: Any) -> bool:
    return all(hasattr(item, a) for a in ("reset", "control", "horizon"))


def _choose(scn: Scenario, items: Any) -> _Choice:
    """Sort the ``controllers`` argument of ``run`` (module docstring) into a ``_Choice``.

    Long: one branch per kind of item, each with its one-line refusal.
    """
    if isinstance(items, (str, bytes)) or not isinstance(items, (list, tuple)) or not items:
        raise ScenarioError(f"controllers {items!r}: expected a list of labels, names, controller objects or "
                            "factories")
    choice, labels = _Choice(), set()
    known = {c["label"] for c in scn.controllers} | {c["name"] for c in scn.controllers}
    for item in items:
        label, thing = item if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str) else (None, item)
        if isinstance(thing, str):
            if thing in known or canonical(thing) in known:
                label = next(c["label"] for c in scn.controllers if thing in (c["label"], c["name"])
                             or canonical(thing) == c["name"])
                choice.chosen.append(label)
            else:
                try:
                    controller_registry.factory(thing, base=scn.path.parent)
                except SlidingStarError as exc:
                    raise ScenarioError(f"controllers: {thing!r}: {exc}") from None
                label = label or thing
                choice.added.append({"name": thing, "label": label})
        elif _is_controller(thing):
            label = label or str(getattr(thing, "label", "") or type(thing).__name__)
            choice.objects.append((label, thing))
        elif callable(thing):
            try:
                made = thing()
            except (Exception, SystemExit) as exc:
                raise ScenarioError(f"controllers: factory {getattr(thing, '__name__', thing)!r} raised "
                                    f"{type(exc).__name__}: {exc}") from None
            if not _is_controller(made):
                raise ScenarioError(f"controllers: factory {getattr(thing, '__name__', thing)!r} returned "
                                    f"{type(made).__name__}, not a controller (horizon, reset, control)")
            label = label or str(getattr(thing, "__name__", type(made).__name__))
            choice.objects.append((label, made))
        else:
            raise ScenarioError(f"controllers: {thing!r} is neither a name nor a controller object nor a factory")
        if label in labels:
            raise ScenarioError(f"controllers: label {label!r} given twice; name them with (label, item) pairs")
        labels.add(label)
        choice.order.append(label)
    return choice


def _prepared(scn: Scenario, items: Any, duration: float | None, seed: int | None) -> runner.Prepared:
    """``runner.prepare`` for the controllers asked for (the scenario's by default)."""
    if items is None:
        return runner.prepare(scn, duration=duration, seed=seed)
    choice = _choose(scn, items)
    if choice.added:  # names of other controllers: the scenario validated again with them
        raw = dict(scn.raw)
        raw["controllers"] = list(scn.raw.get("controllers", [])) + choice.added
        scn = dataclasses.replace(config.from_raw(raw, scn.path), name=scn.name)
        choice.chosen += [c["label"] for c in choice.added]
    only = choice.chosen or [scn.controllers[0]["label"]]
    prep = runner.prepare(scn, only=only, duration=duration, seed=seed)
    if not choice.chosen:  # objects only: the placeholder leaves
        prep.controllers, prep.built = [], {}
    ts = scn.timing["ts"]
    for label, ctrl in choice.objects:
        where = f"controllers: {label!r}"
        try:
            ctrl.reset(prep.nominal, ts)
        except (Exception, SystemExit) as exc:
            raise ScenarioError(f"{where}: reset raised {type(exc).__name__}: {exc}") from None
        horizon = getattr(ctrl, "horizon", None)
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise ScenarioError(f"{where}: horizon must be an integer >= 1, got {horizon!r}")
        prep.controllers.append({"name": f"object {type(ctrl).__name__}", "label": label, "params": {}})
        prep.built[label] = ctrl
    prep.controllers.sort(key=lambda c: choice.order.index(c["label"]))  # the order they were given in
    return prep


def run(scenario: str | Path | Mapping | Scenario, overrides: Mapping[str, Any] | None = None, *,
        controllers: list[Any] | None = None, duration: float | None = None, seed: int | None = None,
        out: str | Path | None = None, base: str | Path | None = None) -> Result:
    """Run a scenario with overrides; return metrics and time series.

    Parameters
    ----------
    scenario : str, Path, dict or Scenario
        ``"paper_experiment"``, ``"path/to/file.toml"``, a dict of tables (``{"plant": {"mjcf":
        "mine.xml", ...}, "reference": {...}}``; without ``controllers`` incremental GPC) or a
        ``Scenario``.
    overrides : mapping, optional
        ``{"plant.payload": 0.5, "controllers.gpc-full.n": 10, "controller": "psd+gravity"}``.
    controllers : list, optional
        What to run (default: the scenario's controllers): labels or names of the scenario's,
        other registered names, controller objects, factories or ``(label, item)`` pairs.
    duration : float, optional
        Simulated time [s].
    seed : int, optional
        Random seed.
    out : str or Path, optional
        Write the run folder there (``metrics.json``, ``scenario.toml``, recording, figure as
        the scenario's ``[output]`` says); default: write nothing.
    base : str or Path, optional
        The folder a dict scenario's relative file names are read from (default: the working
        directory).

    Raises
    ------
    ScenarioError
        Bad input, before anything runs: a bad argument (with the wording of the command line's
        flags: ``duration -1: out of range (0, 3600] (seconds)``), scenario, override or
        controller, or an ``out`` that ``sliding-star run --out`` refuses.
    """
    _check_arguments(scenario, duration, seed, out)
    scn = scenario_with(scenario, overrides, base)
    if out is not None:
        outputs.check_out(out, scn.path, "run folder", flag="out")
    prep = _prepared(scn, controllers, duration, seed)
    result = runner.execute(prep)
    folder = None
    if out is not None:
        folder = Path(out)
        runner.write_outputs(prep, result, folder)
    series = {r.label: ControllerSeries.of(r) for r in result.runs}
    return Result(scenario=scn, seed=prep.seed, steps=prep.steps, ts=result.ts, metrics=result.metrics,
                  series=series, folder=folder, raw=result)
