"""The identification experiment: the excitation tracked in closed loop on the scenario's plant,
recording only what a real robot gives, the drive forces and the encoder readings.

The loop is the scenario runner's own (``runner.execute``: the same plant, sensors, effects and
aborts as ``sliding-star run``), with the tracking controller wrapped so that the encoder
readings it is given (``Measurement.q``) are kept; the drive forces are the runner's log of the
forces the plant applied.
"""

from __future__ import annotations


from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios import runner
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.runlog import RunResult
from sliding_star.scenarios.schema import ScenarioError

#: The tracking controller when the scenario's first one is not wanted: PSD with gravity compensation.
FALLBACK_CONTROLLER = "psd+gravity"


class EncoderLog:
    """A controller that records the encoder readings it is given, then asks the wrapped one.

    Parameters
    ----------
    inner : controller
        The tracking controller (made and reset by ``runner.make_controller``).
    steps : int
        Room for this many readings.
    n_drives : int
    """

    def __init__(self, inner: Any, steps: int, n_drives: int) -> None:
        self.inner = inner
        self.horizon = inner.horizon
        self.encoders = np.full((steps, n_drives), np.nan)
        method = getattr(inner, "diagnostics", None)
        if callable(method):
            self.diagnostics = method

    def reset(self, model: Any, ts: float) -> None:
        """Reset the wrapped controller."""
        self.inner.reset(model, ts)

    def control(self, k: int, measurement: Any, window: Any) -> Any:
        """Keep the encoder readings q(k) [m or rad], then the wrapped controller's u(k)."""
        self.encoders[k] = measurement.q
        return self.inner.control(k, measurement, window)

    def notify_fault(self, drive: int, kind: str) -> None:
        """Pass a drive fault on to the wrapped controller, if it listens."""
        method = getattr(self.inner, "notify_fault", None)
        if callable(method):
            method(drive, kind)


@dataclass
class Experiment:
    """What an identification experiment recorded.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sampling instants [s].
    encoders : ndarray, shape (n, nu)
        Drive encoder readings q(k) [m or rad] (with the sensors' noise, resolution, delay).
    forces : ndarray, shape (n, nu)
        Drive forces u(k) the plant applied over [t_k, t_k + Ts) [N or N m].
    controller : str
        Label of the tracking controller.
    result : RunResult
        The run as ``sliding-star run`` has it (for the recording and the tracking metrics).
    """

    t: np.ndarray
    encoders: np.ndarray
    forces: np.ndarray
    controller: str
    result: RunResult


#: Controllers that do not track a reference (gravity compensation alone): PSD + gravity instead.
NOT_TRACKING = ("gravity",)


def controller_entry(scn: Scenario, name: str | None) -> dict:
    """The tracking controller: the scenario's first (default; PSD + gravity where that one does not
    track, as gravity compensation alone), one of its labels, or a registered name."""
    if name is None:
        first = scn.controllers[0]
        return first if first["name"] not in NOT_TRACKING else \
            {"name": FALLBACK_CONTROLLER, "label": FALLBACK_CONTROLLER, "params": {}}
    for c in scn.controllers:
        if name in (c["label"], c["name"]):
            return c
    return {"name": name, "label": name, "params": {}}


def run(scn: Scenario, plant_model: Any, nominal: Any, trajectory: Trajectory, entry: dict, seed: int,
        progress: Callable[[str, int, int], None] | None = None) -> Experiment:
    """Track ``trajectory`` with the controller ``entry`` on the scenario's plant.

    Raises
    ------
    ScenarioError
        If the run stopped (a diverging loop, a controller failure): the experiment is unusable.
    """
    steps = len(trajectory)
    log = EncoderLog(runner.make_controller(scn, entry, nominal), steps, nominal.n_drives)
    label = entry["label"]
    # The scenario prepared as a run would be (robot record, effects, true model), then given the
    # excitation, the tracking controller and the models built for the experiment.
    base = runner.prepare(scn, seed=seed)
    prep = replace(base, plant_model=plant_model, nominal=nominal, trajectory=trajectory, controllers=[entry],
                               steps=steps, built={label: log}, plant=None)
    result = runner.execute(prep, progress=progress)
    run_ = result.runs[0]
    if run_.status != "ok":
        raise ScenarioError(f"{scn.path}: the identification experiment did not complete: {run_.status}")
    return Experiment(t=run_.t.copy(), encoders=log.encoders[: run_.t.size].copy(), forces=run_.force.copy(),
                      controller=label, result=result)
