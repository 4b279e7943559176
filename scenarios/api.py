"""One call for notebooks and scripts: run a scenario and get its metrics and time series as arrays.

::

    from sliding_star.scenarios import api

    result = api.run("paper_experiment", overrides={"plant.payload": 0.5, "controllers.gpc-full.n": 10},
                     duration=1.0)
    result.metrics["gpc-full"]["rms_error_mm"]          # float
    gpc = result["gpc-full"]                             # ControllerSeries
    gpc.t, gpc.error, gpc.force                          # ndarrays (K,), (K, k), (K, nu)

Overrides use the keys of ``sliding-star sweep --param`` (``TABLE.KEY``,
``controllers.LABEL.PARAM``, ``controller``), with Python values (lists for vectors), and are
validated like a scenario file. Nothing is written unless ``out`` is given (then the run folder
of ``sliding-star run``). A controller that fails stops only its own run: its ``status`` says
why and ``Result.failed`` lists it; bad input raises ``ScenarioError`` before anything runs.
"""

from __future__ import annotations

import argparse
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from sliding_star.scenarios import boundary, outputs, runner, sweep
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


def _frozen(value: Any) -> Any:
    """Lists as tuples (the form sweep axes hold values in)."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def scenario_with(scenario: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A shipped scenario (by name) or a scenario file, with overrides, validated.

    Raises
    ------
    ScenarioError
        One line naming the file or the override and the key.
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ScenarioError(f"overrides must be a mapping of keys to values, got {type(overrides).__name__}")
    axes = tuple(sweep.Axis(str(k), (_frozen(v),)) for k, v in (overrides or {}).items())
    try:
        return sweep.expand(sweep.SweepSpec(scenario=scenario, axes=axes)).runs[0].scenario
    except ScenarioError as exc:  # name the override as given here, not as a command-line --param
        raise ScenarioError(str(exc).replace("--param ", "override ").replace("this sweep has", "the scenario has")) from None


def _check_arguments(scenario: Any, controllers: Any, duration: Any, seed: Any, out: Any) -> None:
    """Refuse the arguments of :func:`run` that the command line refuses, with its wording (the
    flag's name without ``--``)."""
    if not isinstance(scenario, (str, Path)) or str(scenario).strip() == "":
        raise ScenarioError(f"scenario {scenario!r}: expected a shipped scenario name or a path to a .toml file")
    if controllers is not None and (isinstance(controllers, str) or not isinstance(controllers, (list, tuple))
                                    or not all(isinstance(c, str) for c in controllers)):
        raise ScenarioError(f"controllers {controllers!r}: expected a list of labels or names")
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


def run(scenario: str | Path, overrides: Mapping[str, Any] | None = None, *, controllers: list[str] | None = None,
        duration: float | None = None, seed: int | None = None, out: str | Path | None = None) -> Result:
    """Run a scenario (shipped name or path) with overrides; return metrics and time series.

    Parameters
    ----------
    scenario : str or Path
        ``"paper_experiment"`` or ``"path/to/file.toml"``.
    overrides : mapping, optional
        ``{"plant.payload": 0.5, "controllers.gpc-full.n": 10, "controller": "psd+gravity"}``.
    controllers : list of str, optional
        Labels (or names) to run; default all.
    duration : float, optional
        Simulated time [s].
    seed : int, optional
        Random seed.
    out : str or Path, optional
        Write the run folder there (``metrics.json``, ``scenario.toml``, recording, figure as
        the scenario's ``[output]`` says); default: write nothing.

    Raises
    ------
    ScenarioError
        Bad input, before anything runs: a bad argument (with the wording of the command line's
        flags: ``duration -1: out of range (0, 3600] (seconds)``), scenario or override, or an
        ``out`` that ``sliding-star run --out`` refuses.
    """
    _check_arguments(scenario, controllers, duration, seed, out)
    scn = scenario_with(scenario, overrides)
    if out is not None:
        outputs.check_out(out, scn.path, "run folder", flag="out")
    prep = runner.prepare(scn, only=controllers, duration=duration, seed=seed)
    result = runner.execute(prep)
    folder = None
    if out is not None:
        folder = Path(out)
        runner.write_outputs(prep, result, folder)
    series = {r.label: ControllerSeries.of(r) for r in result.runs}
    return Result(scenario=scn, seed=prep.seed, steps=prep.steps, ts=result.ts, metrics=result.metrics,
                  series=series, folder=folder, raw=result)
