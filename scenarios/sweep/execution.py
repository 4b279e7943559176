"""Running a sweep: every run of the grid on an engine, then the sweep folder, written
completely or not at all.

Each run is one call of :func:`runner.prepare` and :func:`runner.execute` on a scenario
variant, in a worker process (:func:`execute_run`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

from sliding_star.scenarios import outputs, runner
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.scenarios.sweep.engines import EngineConfig, open_engine
from sliding_star.scenarios.sweep.grid import Grid, Run
from sliding_star.scenarios.sweep.outputs import write_outputs
from sliding_star.scenarios.sweep.results import RunOutcome, SweepResult
from sliding_star.errors import SlidingStarError

#: Recording modes: nothing, a run folder per run, or one summary recording.
RECORD_MODES = ("none", "each", "summary")

Progress = Callable[[int, int], None]


def execute_run(run: Run) -> RunOutcome:
    """Prepare and execute one run (in a worker); return its metrics and, to record, its files.
    What the controllers print goes to stderr (stdout holds the sweep's table)."""
    with contextlib.redirect_stdout(sys.stderr):
        return _execute_run(run)


def _execute_run(run: Run) -> RunOutcome:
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


def crashed_run(run: Run, reason: str) -> RunOutcome:
    """The outcome of a run whose worker process died: each of its controllers failed, no
    metrics (NaN in the tables)."""
    status = f"failed: {reason} during this run"
    ctrls = run.scenario.controllers
    return RunOutcome(index=run.index, labels=[c["label"] for c in ctrls], names=[c["name"] for c in ctrls],
                      metrics={c["label"]: {"status": status, "steps": 0} for c in ctrls})


def run_folder_name(grid: Grid, index: int) -> str:
    """Folder of run ``index`` under ``runs/`` (zero-padded, so that they sort in grid order)."""
    width = max(4, len(str(len(grid.runs) - 1)))
    return f"{index:0{width}d}"


def run(grid: Grid, engine: EngineConfig = EngineConfig(), *, out: Path | None = None, record: str = "none",
        progress: Progress | None = None, force: bool = False, default_out: bool = False) -> SweepResult:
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
    force : bool
        Replace ``out`` if it holds files.
    default_out : bool
        Without ``out``: write a new folder ``<output.dir>/<scenario>-sweep-<YYYYmmdd-HHMMSS>``.

    Returns
    -------
    SweepResult

    Raises
    ------
    ScenarioError
        On bad options, or an input error a worker found in :func:`runner.prepare` (then the
        remaining runs are cancelled and nothing is left written).
    """
    out = _check_options(engine, out, record, default_out)
    runs = [_for_recording(r, record == "each") for r in grid.runs]
    with contextlib.ExitStack() as stack:
        eng, workers = stack.enter_context(open_engine(engine))
        claim = None
        if out is not None or default_out:  # after the engine started, before any run
            claim = stack.enter_context(outputs.claim(out, parent=Path(grid.base.output["dir"]),
                                                      stem=f"{grid.base.name}-sweep", force=force, what="sweep folder",
                                                      scenario=grid.base.path))
            out = claim.path
        stage = claim.staging if claim is not None else None
        t0 = time.perf_counter()
        outcomes = _collect(grid, eng.map(execute_run, runs, crashed=crashed_run), stage, progress)
        wall = time.perf_counter() - t0
        result = SweepResult(grid, outcomes, wall, engine, workers, out)
        if claim is not None and stage is not None:
            write_outputs(result, stage, summary=record == "summary")
            claim.commit()
    return result


def _check_options(engine: EngineConfig, out: Path | None, record: str, default_out: bool) -> Path | None:
    """Refuse a bad recording mode, engine or sweep folder; return the folder as a Path."""
    if record not in RECORD_MODES:
        raise ScenarioError(f"--record {record!r}: expected one of {', '.join(RECORD_MODES)}")
    if out is None and not default_out and record != "none":
        raise ScenarioError(f"--record {record}: needs an output folder")
    engine.check()
    return Path(out) if out is not None else None


def _collect(grid: Grid, results, stage: Path | None, progress: Progress | None) -> list[RunOutcome]:
    """The outcomes as the engine yields them, sorted into grid order; the run folders of
    recorded runs written under ``stage/runs``.

    Raises
    ------
    ScenarioError
        On the first input error of a run (the engine's pending runs are cancelled).
    """
    outcomes: dict[int, RunOutcome] = {}
    if progress is not None:
        progress(0, len(grid.runs))
    # Closed before the engine (pending runs cancelled) when anything goes wrong.
    with contextlib.closing(results):
        for oc in results:
            if oc.error is not None:
                desc = grid.runs[oc.index].describe()
                raise ScenarioError(f"{oc.error} (sweep run {oc.index}" + (f": {desc})" if desc else ")"))
            if oc.files and stage is not None:
                folder = stage / "runs" / run_folder_name(grid, oc.index)
                folder.mkdir(parents=True)
                for name, data in oc.files.items():
                    (folder / name).write_bytes(data)
                oc.files = {}
            outcomes[oc.index] = oc
            if progress is not None:
                progress(len(outcomes), len(grid.runs))
    return [outcomes[i] for i in range(len(grid.runs))]


def _for_recording(r: Run, record: bool) -> Run:
    output = {**r.scenario.output, "record": record, "figure": False}
    name = f"{r.scenario.name}-run{r.index:04d}"  # a recording id of its own for every run
    return dataclasses.replace(r, record=record, scenario=dataclasses.replace(r.scenario, output=output, name=name))
