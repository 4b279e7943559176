"""The work budget: what a command will need, estimated from its input before anything runs,
and refused beyond documented limits (within a second, before any large allocation).

Estimated are the samples of the planned reference, the control steps and physics steps of
every closed loop, the rows logged, a predictive controller's horizon and the runs of a sweep.
The estimates come from the scenario's numbers alone (path lengths, speed limits, times); the
limits keep a command's memory to about a gigabyte and its time to hours at most. They are
listed in docs/reliability.md.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sliding_star.scenarios.schema import ScenarioError


class BudgetError(ScenarioError):
    """A command asks for more work than the documented limits allow (names what and how much)."""


@dataclass(frozen=True)
class Limits:
    """Upper bounds of the work of one command.

    Attributes
    ----------
    reference_samples : int
        Samples of the planned reference, repeats included (2e6: 4000 s at 2 ms).
    steps : int
        Control steps of one closed loop (2e6).
    logged_rows : int
        Control steps summed over the controllers of a run (4e6: about 1 GB of logs).
    physics_steps : int
        Physics steps of one closed loop (2e7).
    horizon : int
        Prediction horizon N of a controller or of a planning GPC [samples] (1000).
    sweep_runs : int
        Runs of a sweep (10 000).
    sweep_steps : int
        Control steps summed over every run and controller of a sweep (2e8).
    file_bytes : int
        Size of a trajectory file read by ``planner = "file"`` (256 MB).
    design_work : int
        Work of a range-space design (27)-(28): its design steps, each weighted by
        ``1 + (N / 32)^2`` (the planning GPC's cost per step grows as N^2 beyond N of about 32)
        (100 000: 60 to 140 times the shipped designs').
    """

    reference_samples: int = 2_000_000
    steps: int = 2_000_000
    logged_rows: int = 4_000_000
    physics_steps: int = 20_000_000
    horizon: int = 1000
    sweep_runs: int = 10_000
    sweep_steps: int = 200_000_000
    file_bytes: int = 256 * 2**20
    design_work: int = 100_000


LIMITS = Limits()

#: Upper estimate of the centre-line length of the shipped range-space corridors [m].
_CORRIDOR_LENGTH = 1.0


@dataclass(frozen=True)
class Estimate:
    """What one run of a scenario will need.

    Attributes
    ----------
    reference_samples : int
    steps : int
        Control steps of each closed loop.
    physics_steps : int
        Physics steps of each closed loop.
    controllers : int
    """

    reference_samples: int
    steps: int
    physics_steps: int
    controllers: int

    @property
    def logged_rows(self) -> int:
        """Control steps summed over the controllers."""
        return self.steps * self.controllers


def _path_length(ref: dict[str, Any]) -> float:
    """An upper estimate of the length of a kinematically planned path [m]."""
    planner = ref["planner"]
    if planner == "test_trajectory":
        return ref["laps"] * 4.0 * (ref["a"] + ref["b"])
    if planner == "point_to_point":
        return math.dist(ref["start"][:2], ref["end"][:2])
    if ref["shape"] == "circle":
        return 2.0 * math.pi * ref["radius"]
    if ref["shape"] == "lemniscate":
        return 4.0 * (ref["a"] + ref["b"])
    pts = ref["points"] or ()
    return sum(math.dist(p, q) for p, q in zip(pts, pts[1:]))


def _rotation_duration(ref: dict[str, Any]) -> float:
    """An estimate of the duration of a 3-DOF platform's planned rotation alone [s] (0: none)."""
    if ref["planner"] == "point_to_point":
        turn = abs(ref["end"][2] - ref["start"][2]) if len(ref["start"]) == 3 else 0.0
    else:
        turn = abs(ref.get("phi_end", 0.0) - ref.get("phi_start", 0.0))
    if turn == 0.0:
        return 0.0
    w, a = ref["omega_max"], ref["alpha_max"]
    return turn / w + 2.0 * w / a + 4.0 * math.sqrt(turn / a)


def reference_duration(ref: dict[str, Any]) -> float:
    """An estimate of the duration of the planned reference, one repeat [s] (within a factor 2
    for the shipped scenarios).

    A kinematic design within speed and acceleration limits takes about l / v_max plus the time
    to reach the speed (21); the other planners state their time.
    """
    planner = ref["planner"]
    if planner in ("test_trajectory", "point_to_point", "path"):
        if ref.get("t_final"):
            return float(ref["t_final"])
        length, v, a = _path_length(ref), ref["v_max"], ref["a_max"]
        translation = length / v + 2.0 * v / a + 4.0 * math.sqrt(length / a)
        return max(translation, _rotation_duration(ref))
    if planner == "curve_based":
        return float(ref["t_final"])
    if planner == "range_space":
        return _CORRIDOR_LENGTH / ref["v_max"] + 2.0 * ref["v_max"] / ref["a_max"]
    if planner == "hold":
        return float(ref["duration"])
    return 0.0  # a file: its size is checked instead


def _refuse(what: str, value: float, limit: float, hint: str) -> BudgetError:
    return BudgetError(f"{what}: {value:.3g} is beyond the limit of {limit:.3g} ({hint}; see docs/reliability.md)")


def check_horizon(n: Any, where: str, limits: Limits = LIMITS) -> None:
    """Refuse a prediction horizon beyond ``limits.horizon`` (a GPC's memory grows as N^2)."""
    if isinstance(n, (int, float)) and not isinstance(n, bool) and n > limits.horizon:
        raise _refuse(f"{where}: horizon N", n, limits.horizon, "a predictive controller's memory grows as N^2")


def design_work(ref: dict[str, Any]) -> float:
    """The work of a range-space design: design steps (duration over ``ts_design``), each
    weighted by ``1 + (N / 32)^2`` (the cost per step of the planning GPC, measured over
    N = 25..200, is about constant up to N = 32 and then grows as N^2)."""
    return reference_duration(ref) / ref["ts_design"] * (1.0 + (ref["n"] / 32.0) ** 2)


def check_reference(scn: Any, limits: Limits = LIMITS) -> int:
    """Refuse a reference that would have too many samples; return the estimate."""
    ref, ts = scn.reference, scn.timing["ts"]
    where = scn.where("reference")
    if ref["planner"] == "file" and ref.get("file"):
        path = Path(ref["file"])
        path = path if path.is_absolute() else scn.path.parent / path
        size = os.stat(path).st_size if path.is_file() else 0
        if size > limits.file_bytes:
            raise _refuse(f"{where}.file: {path}: size [bytes]", size, limits.file_bytes, "a trajectory file")
        return 0
    if ref["planner"] == "curve_based":
        check_horizon(ref["t_final"] / ref["ts_design"], f"{where} (curve_based t_final / ts_design)", limits)
    if ref["planner"] == "range_space":
        work = design_work(ref)
        if work > limits.design_work:
            steps = reference_duration(ref) / ref["ts_design"]
            raise _refuse(f"{where}: range-space design work ({steps:.3g} design steps at ts_design = "
                          f"{ref['ts_design']:g} s, horizon n = {ref['n']})", work, limits.design_work,
                          "raise ts_design or v_max, or lower n")
    samples = (reference_duration(ref) / ts + 1.0) * ref.get("repeat", 1)
    if samples > limits.reference_samples:
        raise _refuse(f"{where}: reference samples (about {reference_duration(ref):.3g} s at ts = {ts:g} s"
                      f", {ref.get('repeat', 1)} repeat(s))", samples, limits.reference_samples,
                      "raise v_max / a_max, or lower laps, repeat, duration or t_final")
    return int(samples)


def check_run(scn: Any, duration: float | None = None, controllers: int | None = None,
              limits: Limits = LIMITS) -> Estimate:
    """Estimate one run of a scenario and refuse it beyond ``limits``.

    Parameters
    ----------
    scn : Scenario
    duration : float, optional
        The ``--duration`` override [s].
    controllers : int, optional
        Controllers that will run (default: all of the scenario's).

    Raises
    ------
    BudgetError
        One line naming what is too large, its estimate and the limit.
    """
    timing = scn.timing
    samples = check_reference(scn, limits)
    for c in scn.controllers:
        check_horizon(c["params"].get("n"), f"{scn.path}: [[controllers]] {c['label']!r}", limits)
    total = duration if duration is not None else timing["duration"]
    if not total:
        total = max(samples - 1, 0) * timing["ts"] + timing["hold"]
    return check_steps(scn, total, samples, len(scn.controllers) if controllers is None else int(controllers), limits)


def check_steps(scn: Any, total: float, samples: int, n_ctrl: int, limits: Limits = LIMITS) -> Estimate:
    """Refuse ``total`` seconds of closed loop for ``n_ctrl`` controllers beyond ``limits``."""
    timing = scn.timing
    steps = int(math.ceil(total / timing["ts"]))
    physics = steps * int(round(timing["ts"] / timing["dt"]))
    est = Estimate(samples, steps, physics, n_ctrl)
    if steps > limits.steps:
        raise _refuse(f"{scn.path}: control steps ({total:.6g} s at ts = {timing['ts']:g} s)", steps, limits.steps,
                      "shorten the duration or raise [timing].ts")
    if physics > limits.physics_steps:
        raise _refuse(f"{scn.path}: physics steps ({total:.6g} s at dt = {timing['dt']:g} s)", physics,
                      limits.physics_steps, "shorten the duration or raise [timing].dt")
    if est.logged_rows > limits.logged_rows:
        raise _refuse(f"{scn.path}: logged steps ({n_ctrl} controllers x {steps} steps)", est.logged_rows,
                      limits.logged_rows, "run fewer controllers (--controller) or a shorter duration")
    return est


def check_sweep_size(runs: int, where: str = "sweep", limits: Limits = LIMITS) -> None:
    """Refuse a sweep of more than ``limits.sweep_runs`` runs (before the grid is built)."""
    if runs > limits.sweep_runs:
        raise _refuse(f"{where}: runs", runs, limits.sweep_runs, "fewer --param values or --seeds")


def check_sweep(runs: int, per_run: Estimate, limits: Limits = LIMITS) -> None:
    """Refuse a sweep whose runs together exceed ``limits.sweep_steps`` control steps."""
    check_sweep_size(runs, limits=limits)
    total = runs * per_run.logged_rows
    if total > limits.sweep_steps:
        raise _refuse(f"sweep: control steps ({runs} runs x {per_run.logged_rows} steps)", total, limits.sweep_steps,
                      "fewer runs or a shorter --duration")
