"""``sliding-star export-c``: a scenario's controller step as standalone C, with its lockstep data.

The controller is made and reset as ``sliding-star run`` makes it (``runner.prepare``), its C is
generated (``sliding_star.controllers.export``), and one closed loop of the scenario is run in
Python with the controller wrapped in a recorder: per step what the controller receives (the
encoder readings q(k), the reference window w(k+1) ... w(k+N), and for ``psd-ff`` its
velocities and accelerations) goes to ``inputs.csv`` and the forces it returned to
``expected.csv``. The folder is claimed before the run (``outputs.claim``: absent or empty, or
replaced with ``--force``) and written all or nothing.

``check(folder)`` builds the folder with ``cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic`` and
runs its harness on ``inputs.csv``: the largest deviation from ``expected.csv`` relative to the
largest force, and the C step's time.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sliding_star.controllers import export as cexport
from sliding_star.controllers.plugins import canonical as canonical_controller
from sliding_star.scenarios import outputs, runner
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.errors import SlidingStarError

__all__ = ["Check", "Exported", "MIN_STEPS", "check", "compiler", "export", "find_entry"]

#: Fewest steps the lockstep data holds (the scenario's run is extended, its reference held at its end).
MIN_STEPS = 1000


@dataclass(frozen=True)
class Exported:
    """What ``export`` wrote (``python_step_us``: the Python controller's median time per step [µs]
    in the recorded run)."""

    folder: Path
    controller: str
    label: str
    steps: int
    files: list[str]
    status: str
    python_step_us: float


@dataclass(frozen=True)
class Check:
    """The lockstep comparison of an exported folder.

    Attributes
    ----------
    deviation : float
        Largest |u_C - u_Python| over the largest |u_Python| (the whole run).
    steps : int
        Steps compared.
    step_us : float or None
        The C step's time [µs] (fastest pass of the harness), if timed.
    """

    deviation: float
    steps: int
    step_us: float | None


class _Recorder:
    """A controller that records what the wrapped one receives and returns, per step."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.horizon = inner.horizon
        self.rows: list[list[float]] = []
        self.forces: list[list[float]] = []
        self.seconds: list[float] = []  # the wrapped controller's own time per step

    def reset(self, model: Any, ts: float) -> None:  # the runner reset it already in prepare
        self.inner.reset(model, ts)

    def notify_fault(self, drive: int, kind: str) -> None:
        method = getattr(self.inner, "notify_fault", None)
        if callable(method):
            method(drive, kind)

    def control(self, k: int, measurement: Any, reference: Any) -> np.ndarray:
        row = [float(k), float(measurement.t), *np.asarray(measurement.q, dtype=float).tolist()]
        row += np.asarray(reference.position, dtype=float).ravel().tolist()
        if self.horizon == 1:  # the PSD with feedforward reads the window's velocity and acceleration
            row += np.asarray(reference.velocity, dtype=float).ravel().tolist()
            row += np.asarray(reference.acceleration, dtype=float).ravel().tolist()
        t0 = time.perf_counter()
        u = self.inner.control(k, measurement, reference)
        self.seconds.append(time.perf_counter() - t0)
        self.rows.append(row)
        self.forces.append([float(k), *np.asarray(u, dtype=float).tolist()])
        return u


def find_entry(scn: Scenario, controller: str) -> dict:
    """The ``[[controllers]]`` entry ``controller`` names (a label or a name), or, for an exportable
    name the scenario does not have, one with that controller's defaults.

    Raises
    ------
    ParameterError
        A controller that cannot be exported (a plug-in, a composition, an unknown name).
    """
    for entry in scn.controllers:
        if entry["label"] == controller:
            cexport.check_exportable(entry["name"])
            return entry
    base = canonical_controller(controller) if ":" not in controller else controller
    cexport.check_exportable(base)
    for entry in scn.controllers:
        if canonical_controller(entry["name"]) == base:
            return entry
    return {"name": base, "label": base, "params": {}}


def _checks(scn: Scenario, entry: dict) -> None:
    """What the C step cannot reproduce: a measurement delay the GPC compensates."""
    if scn.sensors["delay"] and cexport.check_exportable(entry["name"]) != "psd-ff":
        raise ScenarioError(f"{scn.where('sensors', 'delay')}: a measurement delay: the exported GPC takes every "
                            "reading as fresh (no delay compensation in the C step)")


def _csv(header: list[str], rows: list[list[float]]) -> str:
    lines = [",".join(header)]
    lines += [",".join(str(int(r[0])) if i == 0 else repr(v) for i, v in enumerate(r)) for r in rows]
    return "\n".join(lines) + "\n"


def _headers(nq: int, ny: int, n: int, nu: int, derivatives: bool) -> tuple[list[str], list[str]]:
    coords = ("x", "z", "phi")[:ny]
    inputs = ["k", "t"] + [f"q{i + 1}" for i in range(nq)]
    for prefix in ("w", "wd", "wdd") if derivatives else ("w",):
        inputs += [f"{prefix}{j + 1}_{c}" for j in range(n) for c in coords]
    return inputs, ["k"] + [f"u{i + 1}" for i in range(nu)]


def _note(scn: Scenario, label: str, steps: int, nominal: object) -> str:
    nu, names = int(nominal.n_drives), ", ".join(nominal.output_names)
    return (f"`inputs.csv` holds, per step k of a Python run of scenario `{scn.name}` (controller `{label}`, "
            f"{steps} steps of Ts on the MuJoCo plant, seed {scn.seed}), what the controller received: k, the "
            f"time stamp t [s], the encoder readings q1 ... q{nu} and the reference window (w1_* = w(k+1), ... "
            f"over the platform coordinates {names}; for the PSD also its velocities wd and accelerations wdd). "
            f"`expected.csv` holds the drive inputs the Python controller returned (k, u1 ... u{nu}). `lockstep "
            "inputs.csv` writes the C step's in the same layout: they agree to 1e-9 of the largest input (what "
            "the test of the export asserts).")


def export(scn: Scenario, controller: str, out: Path | None, force: bool = False,
           steps: int | None = None) -> Exported:
    """Generate the C of one controller of a scenario and record its lockstep data into a folder.

    Parameters
    ----------
    scn : Scenario
    controller : str
        A label or name of the scenario's controllers, or an exportable name (its defaults).
    out : Path, optional
        The folder (default ``<output.dir>/<scenario>-<controller>-c-<time>``).
    force : bool
        Replace ``out`` if it holds files.
    steps : int, optional
        Steps of the recorded run (default: the scenario's, at least ``MIN_STEPS``).

    Raises
    ------
    ScenarioError, ParameterError
        Bad input, one line (nothing written).
    """
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise ScenarioError(f"--steps {steps!r}: must be a whole number of steps >= 1")
    entry = find_entry(scn, controller)
    _checks(scn, entry)
    ts = scn.timing["ts"]
    scn1 = dataclasses.replace(scn, controllers=[entry])
    prep = runner.prepare(scn1, duration=None if steps is None else steps * ts)
    if prep.steps < MIN_STEPS and steps is None:  # a short scenario: its reference held at its end
        prep = runner.prepare(scn1, duration=MIN_STEPS * ts)
    ctrl = prep.built[entry["label"]]
    if getattr(prep.nominal, "compiled", False):
        # The exported C transcribes the model's Python reference (its loop closures' warm starts
        # included): record the run on it, not on its compiled twin, whose rounding the closure's
        # tolerance lets differ by ~1e-13 m (amplified by the controller's derivative terms).
        prep.nominal.use_reference()
    try:
        files = cexport.sources(ctrl, entry["name"], ts, _note(scn, entry["label"], prep.steps, prep.nominal),
                                start=prep.reference[0][0])
    except SlidingStarError as exc:
        raise ScenarioError(f"{scn.path}: [[controllers]] {entry['label']!r}: {exc}") from None
    with outputs.claim(out, parent=Path(scn.output["dir"]), stem=f"{scn.name}-{entry['label']}-c", force=force,
                       what="export folder", scenario=scn.path) as claim:
        recorder = _Recorder(ctrl)
        prep.built[entry["label"]] = recorder
        result = runner.run_controller(prep, entry)
        nominal = prep.nominal
        head_in, head_out = _headers(nominal.n_drives, nominal.n_outputs, recorder.horizon, nominal.n_drives,
                                     recorder.horizon == 1 and cexport.check_exportable(entry["name"]) == "psd-ff")
        files["inputs.csv"] = _csv(head_in, recorder.rows)
        files["expected.csv"] = _csv(head_out, recorder.forces)
        for name, text in files.items():
            (claim.staging / name).write_text(text, encoding="utf-8")
        folder = claim.commit()
    step_us = float(np.median(recorder.seconds)) * 1e6 if recorder.seconds else float("nan")
    return Exported(folder, cexport.check_exportable(entry["name"]), entry["label"], len(recorder.rows),
                    sorted(files), result.status, step_us)


def compiler() -> str | None:
    """The C compiler ``check`` uses (``cc``, else ``gcc`` or ``clang``), or None."""
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _read_forces(text: str) -> np.ndarray:
    rows = [line.split(",") for line in text.strip().splitlines()[1:]]
    return np.array(rows, dtype=float)


def check(folder: Path, repeats: int = 0, cc: str | None = None) -> Check:
    """Build an exported folder, run its harness on ``inputs.csv``, compare with ``expected.csv``.

    Parameters
    ----------
    folder : Path
    repeats : int
        Passes of the harness to time (0: no timing).
    cc : str, optional
        The compiler (default ``compiler()``).

    Raises
    ------
    ScenarioError
        No compiler, a build that fails (its first line), or a harness that fails.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 0:
        raise ScenarioError(f"--repeats {repeats!r}: must be a whole number >= 0")
    cc = cc or compiler()
    if cc is None:
        raise ScenarioError("no C compiler (cc, gcc or clang) on PATH to build the exported folder with")
    folder = Path(folder)
    with tempfile.TemporaryDirectory(prefix="ssc-build-") as tmp:
        exe = Path(tmp) / "lockstep"
        sources = sorted(str(p) for p in folder.glob("*.c"))
        build = subprocess.run([cc, *cexport.CC_FLAGS, *sources, "-lm", "-o", str(exe)], capture_output=True,
                               text=True)
        if build.returncode != 0:
            first = (build.stderr.strip().splitlines() or ["(no message)"])[0]
            raise ScenarioError(f"{folder}: the exported C does not build: {first}")
        cmd = [str(exe), str(folder / "inputs.csv")] + ([str(repeats)] if repeats else [])
        run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise ScenarioError(f"{folder}: the lockstep harness failed: {run.stderr.strip()}")
    got = _read_forces(run.stdout)
    want = _read_forces((folder / "expected.csv").read_text(encoding="utf-8"))
    if got.shape != want.shape or not np.array_equal(got[:, 0], want[:, 0]):
        raise ScenarioError(f"{folder}: the harness wrote {got.shape[0]} steps, expected.csv has {want.shape[0]}")
    scale = float(np.max(np.abs(want[:, 1:]))) or 1.0
    deviation = float(np.max(np.abs(got[:, 1:] - want[:, 1:]))) / scale
    step_us = None
    if repeats:
        tail = run.stderr.strip().splitlines()[-1]
        step_us = float(tail.split(": ")[-1].split(" us")[0])
    return Check(deviation, int(want.shape[0]), step_us)
