"""Running a scenario: build the plant, the nominal model, the reference and the controllers,
close the loop for each controller, and write the run folder.

Everything that can be wrong with the input is checked before the run folder is created
(``prepare``); a numerical failure during a run stops that controller's run, keeps what was
logged and is reported (``RunResult.failed``).

The plug-in contract (docs/controllers.md): each controller is made and reset exactly once per
run (in ``prepare``, so that bad parameters fail before anything runs); any exception its
``control`` raises stops only its own run, marked failed with a one-line reason, while the
other controllers run and are written; an optional ``diagnostics()`` method is called after
each ``control`` and its named scalars are logged per step (``ControllerRun.diagnostics``).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np

from sliding_star import controllers
from sliding_star.controllers.api import ReferenceWindow, notify_fault
from sliding_star.controllers.plugins import canonical as canonical_controller
from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios import budget, figure, outputs, recording, references, toml_writer
from sliding_star.scenarios import metrics as metrics_mod
from sliding_star.scenarios import robot as robot_mod
from sliding_star.scenarios.config import Scenario, ScenarioError
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.plant import effects as effects_mod
from sliding_star.plant import friction
from sliding_star.model import kinematics as kin
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.errors import NumericalError, SlidingStarError, WorkspaceError
from sliding_star.plant.plant import Plant, closed_form
from sliding_star.robots import registry

Progress = Callable[[str, int, int], None]
_DIAGNOSTIC_NAME = re.compile(r"[A-Za-z0-9_.-]+")


@dataclass
class Prepared:
    """A scenario made ready to run: everything built and checked, nothing written yet.

    ``plant`` is the plant ``prepare`` made and checked (the effects included): the first
    controller's run steps it, every later run a fresh one (``new_plant``, with a fresh true
    model of ``own_model``), so each starts from the same state. A change to ``plant_model``
    after ``prepare`` reaches the fresh plants only.
    """

    scenario: Scenario
    plant_model: mujoco.MjModel
    nominal: Any  # the robot's nominal model: RobotModel (Sliding Star) or GenericModel
    trajectory: Trajectory
    controllers: list[dict]
    steps: int
    seed: int
    built: dict[str, Any] = field(default_factory=dict)  # label -> controller made and reset, not yet run
    robot: registry.Robot | None = None  # the robot's record
    own_model: mujoco.MjModel | None = None  # the MJCF of the plant's own geometry (Robot.plant_models)
    true_model: Any = None  # the plant's own model of prepare's plant (its true geometry in its coordinates)
    effects: effects_mod.PlantEffects = field(default_factory=effects_mod.PlantEffects)
    plant: Plant | None = None  # made and checked by prepare, not yet run

    @property
    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference in the controllers' window columns, position, velocity, acceleration (n, k)."""
        return references.platform_columns(self.trajectory, self.nominal.output_names)

    @property
    def sliding_star(self) -> bool:
        """Whether the plant's true model is a closed form (Sliding Star's): the closed loop then
        takes its internal force from the closed-form null directions."""
        return closed_form(self.true_model) is not None


def _mjcf_path(scn: Scenario) -> Path:
    name = Path(scn.plant["mjcf"])
    candidates = [scn.path.parent / name, mjcf.MJCF_DIR / name] if not name.is_absolute() else [name]
    for c in candidates:
        if c.is_file():
            return c
    raise ScenarioError(f"{scn.where('plant', 'mjcf')}: MJCF file {str(name)!r} not found (looked in "
                        + ", ".join(str(c.parent) for c in candidates) + ")")


def build_models(scn: Scenario) -> tuple[mujoco.MjModel, mujoco.MjModel, Any]:
    """The (perturbed) plant model, the MJCF of its own geometry (``Robot.plant_models``: the plant
    model itself but for a generated robot's backlash) and the nominal controllers' model of a
    scenario's robot.

    Raises
    ------
    ScenarioError
        Naming ``[plant]`` and what the model refused.
    """
    robot = robot_mod.robot(scn.plant["robot"])
    path = _mjcf_path(scn) if "mjcf" in robot.plant_keys else None
    try:
        plant_model, own_model = robot.plant_models(scn.plant, path)
        nominal = robot.nominal_model(path)
    except SlidingStarError as exc:
        raise ScenarioError(f"{scn.where('plant')}: {exc}") from None
    plant_model.opt.timestep = own_model.opt.timestep = scn.timing["dt"]
    return plant_model, own_model, nominal


def new_plant(prep: Prepared) -> Plant:
    """A fresh plant of a prepared scenario: its drives held over Ts, its sensors reading the
    drives through the nominal model's forward kinematics, its effects, its own true model."""
    return Plant(prep.plant_model, ts=prep.scenario.timing["ts"], sensor_model=prep.nominal, effects=prep.effects,
                 true_model=prep.robot.true_model(prep.own_model))


def prepare(scn: Scenario, only: list[str] | None = None, duration: float | None = None,
            seed: int | None = None) -> Prepared:
    """Build and check everything a run needs; raise a one-line error on bad input.

    Parameters
    ----------
    scn : Scenario
    only : list of str, optional
        Labels (or names) of the controllers to run; default all.
    duration : float, optional
        Simulated time [s], overriding the scenario's.
    seed : int, optional
        Random seed, overriding the scenario's.
    """
    budget.check_run(scn, duration, 1 if only else None)  # exactly again below, once planned
    robot = robot_mod.robot(scn.plant["robot"])
    plant_model, own_model, nominal = build_models(scn)
    trajectory = references.build(scn.reference, nominal, scn.timing["ts"], scn.where("reference"),
                                  base=scn.path.parent)
    chosen = scn.controllers
    if only:
        only = [o if any(o == c["label"] for c in chosen) else canonical_controller(o) for o in only]  # "gpc": gpc-full
        known = {c["label"] for c in chosen} | {c["name"] for c in chosen}
        for o in only:
            if o not in known:
                raise ScenarioError(f"{scn.path}: --controller {o!r}: not in this scenario; it has "
                                    + ", ".join(c["label"] for c in chosen))
        chosen = [c for c in chosen if c["label"] in only or c["name"] in only]
    built = {c["label"]: make_controller(scn, c, nominal) for c in chosen}  # once: bad parameters fail here
    total = duration if duration is not None else scn.timing["duration"]
    if total is None or total <= 0:
        total = trajectory.duration + scn.timing["hold"]
    if not np.isfinite(total) or total <= 0:
        raise ScenarioError(f"{scn.path}: --duration must be a positive number of seconds, got {total}")
    steps = int(round(total / scn.timing["ts"]))
    budget.check_steps(scn, total, len(trajectory), len(chosen))
    seed = scn.seed if seed is None else int(seed)
    prep = Prepared(scn, plant_model, nominal, trajectory, chosen, max(steps, 1), seed, built, robot=robot,
                    own_model=own_model, effects=plant_effects(scn, seed))  # bad effects (LuGre F_c > F_s) fail here
    try:  # the plant of the robot with its effects, checked once before any run and kept for the first
        prep.plant = new_plant(prep)
    except SlidingStarError as exc:
        raise ScenarioError(f"{scn.where('plant', 'robot')}: the plant of {robot.name!r}: {exc}") from None
    prep.true_model = prep.plant.true_model
    return prep


def make_controller(scn: Scenario, entry: dict, nominal: Any) -> Any:
    """Make one ``[[controllers]]`` entry and reset it with the nominal model and Ts.

    Raises
    ------
    ScenarioError
        One line naming the entry, for any exception of the factory or of ``reset`` (a
        set-up that cannot run is bad input: nothing is written).
    """
    where = f"{scn.path}: [[controllers]] {entry['label']!r}"
    try:
        ctrl = controllers.make(entry["name"], base=scn.path.parent, **entry["params"])
        budget.check_horizon(getattr(ctrl, "horizon", 1), where)
        ctrl.reset(nominal, scn.timing["ts"])
    except budget.BudgetError:
        raise  # names the entry already
    except SlidingStarError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    except (Exception, SystemExit) as exc:  # a plug-in's own error type (or sys.exit): one line, naming it
        raise ScenarioError(f"{where}: set-up raised {type(exc).__name__}: {exc}") from None
    horizon = getattr(ctrl, "horizon", None)
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ScenarioError(f"{where}: horizon must be an integer >= 1, got {horizon!r}")
    return ctrl


def plant_effects(scn: Scenario, seed: int) -> effects_mod.PlantEffects:
    """The plant effects of a scenario ([plant] hysteresis and LuGre friction, [sensors], [fault],
    [payload_change]) in its robot's units (the LuGre spring on its drive-space mass).

    Raises
    ------
    ScenarioError
        If a value is refused (names the table).
    """
    p, s, f, c = scn.plant, scn.sensors, scn.fault, scn.payload_change
    try:
        lugre = friction.LuGreConfig(static=p["lugre_static"], coulomb=p["lugre_coulomb"],
                                     stribeck_velocity=p["lugre_stribeck_velocity"], stiffness=p["lugre_stiffness"],
                                     damping_ratio=p["lugre_damping_ratio"], viscous=p["lugre_viscous"],
                                     drive_mass=robot_mod.robot(p["robot"]).drive_mass)
        lugre.check_step(scn.timing["dt"])
        return effects_mod.PlantEffects(
            hysteresis=effects_mod.HysteresisConfig(level=p["hysteresis_friction"], stiffness=p["hysteresis_stiffness"]),
            lugre=lugre,
            sensors=effects_mod.SensorConfig(resolution=s["resolution"], noise=s["noise"], delay=s["delay"],
                                             encoder=s["encoder"]),
            faults=(effects_mod.DriveFault(f["drive"], f["time"], f["kind"]),) if f["drive"] else (),
            payload_changes=(effects_mod.PayloadChange(c["time"], c["payload"]),) if c["payload"] >= 0 else (),
            seed=int(seed), initial_payload=p["payload"],
        )
    except SlidingStarError as exc:
        raise ScenarioError(f"{scn.path}: {exc}") from None


@dataclass
class _StepLog:
    """What one closed loop logs per step k (the rest is derived afterwards, ``_controller_run``).

    Attributes
    ----------
    qpos : ndarray, shape (K, nq)
        The plant's whole qpos row at k (true platform and drive positions).
    measured : ndarray, shape (K, k)
        Measured platform position y(k) [m, rad].
    command, force : ndarray, shape (K, nu)
        Commanded and applied drive inputs [N or N m].
    violation : ndarray, shape (K,)
        Loop-closure violation over the step [m].
    controller_time : ndarray, shape (K,)
        Wall-clock time of ``control`` [s].
    """

    qpos: np.ndarray
    measured: np.ndarray
    command: np.ndarray
    force: np.ndarray
    violation: np.ndarray
    controller_time: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (K,), NaN where not reported

    def diagnose(self, k: int, values: Any, label: str) -> None:
        """Log the controller's ``diagnostics()`` of step k (a dict of named finite scalars)."""
        if not isinstance(values, dict):
            raise NumericalError(f"controller {label!r}: diagnostics() must return a dict of named numbers, "
                                 f"got {type(values).__name__}")
        for name, value in values.items():
            series = self.diagnostics.get(name)
            if series is None and not (isinstance(name, str) and _DIAGNOSTIC_NAME.fullmatch(name)):
                raise NumericalError(f"controller {label!r}: diagnostic name {name!r} must be letters, digits, "
                                     "'_', '-' or '.'")
            if series is None:
                series = self.diagnostics[name] = np.full(self.controller_time.shape[0], np.nan)
            try:
                series[k] = value
            except (TypeError, ValueError):
                raise NumericalError(f"controller {label!r}: diagnostic {name!r} must be a number, "
                                     f"got {value!r}") from None

    @classmethod
    def zeros(cls, steps: int, nq: int, n_outputs: int = 2, n_drives: int = 3) -> "_StepLog":
        """Room for ``steps`` steps of a plant with ``nq`` position coordinates, k platform
        coordinates and nu drives."""
        return cls(np.zeros((steps, nq)), np.zeros((steps, n_outputs)), np.zeros((steps, n_drives)),
                   np.zeros((steps, n_drives)), np.zeros(steps), np.zeros(steps))


def run_controller(prep: Prepared, entry: dict, progress: Progress | None = None) -> ControllerRun:
    """Close the loop of one controller on a fresh plant and log every step."""
    scn = prep.scenario
    ts = scn.timing["ts"]
    plant, prep.plant = prep.plant or new_plant(prep), None  # prepare's plant first; a later run's fresh
    ctrl = prep.built.pop(entry["label"], None)  # made and reset by prepare; a second execute makes anew
    if ctrl is None:
        ctrl = make_controller(scn, entry, prep.nominal)
    plant.reset(prep.reference[0][0])
    t_start = time.perf_counter()  # the wall time includes the loop's own set-up
    log = _StepLog.zeros(prep.steps, plant.data.qpos.size, prep.nominal.n_outputs, prep.nominal.n_drives)
    done, status, events = _close_loop(prep, entry, plant, ctrl, log, progress)
    wall = time.perf_counter() - t_start
    run = _controller_run(prep, entry, plant, log, done, status, events, wall)
    run.diagnostics = {name: values[:done].copy() for name, values in log.diagnostics.items()}
    return run


def _disturbance_steps(scn: Scenario) -> tuple[int, int]:
    """Steps at which the ``[disturbance]`` pulse switches on and off (-1, -1: no pulse)."""
    dist, ts = scn.disturbance, scn.timing["ts"]
    if dist["length"] <= 0:
        return -1, -1
    return int(round(dist["start"] / ts)), int(round((dist["start"] + dist["length"]) / ts))


def _apply_plant_events(plant: Plant, ctrl: object, label: str, t: float, events: list) -> float:
    """Apply the faults and payload changes due now, tell a fault-aware controller of a fault,
    log them in ``events``; return the time of the next event [s]."""
    for ev in plant.apply_events():
        events.append((t, ev.text))
        if ev.kind == "fault" and notify_fault(ctrl, ev.drive, ev.fault):
            events.append((t, f"controller {label!r} notified of the fault of drive{ev.drive}"))
    return plant.next_event_time()


def _read_only_views(columns: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views of the reference position, velocity and acceleration (n, k) that cannot be written
    into (windows are views: a controller must not write into them)."""
    views = tuple(a.view() for a in columns)
    for a in views:
        a.flags.writeable = False
    return views


def _diagnostics_method(ctrl: object) -> Callable[[], dict] | None:
    """The controller's ``diagnostics`` method, or None if it has none."""
    method = getattr(ctrl, "diagnostics", None)
    return method if callable(method) else None


class _NotDriveForces(TypeError):
    """What a controller's ``control`` returned is not an array of numbers."""


def _drive_forces(u: Any, label: str) -> np.ndarray:
    """``u`` as a float array; raise :class:`_NotDriveForces` if it is not numbers (strings, None)."""
    try:
        return np.asarray(u, dtype=float)
    except (TypeError, ValueError) as exc:
        reason = (str(exc).splitlines() or [""])[0]
        raise _NotDriveForces(f"controller {label!r} returned a {type(u).__name__} that is not drive forces "
                              f"({reason})") from None


def _stop_status(exc: BaseException, label: str, t: float) -> str:
    """The one-line status of a run stopped by ``exc`` at time t [s]: ``"stopped: ..."`` for the
    project's numerical and workspace errors, ``"failed: ... raised TYPE ..."`` for any other."""
    if isinstance(exc, (NumericalError, WorkspaceError)):
        return f"stopped: controller {label!r} at t = {t:.3f} s: {exc}"
    if isinstance(exc, _NotDriveForces):
        return f"failed: {exc} at t = {t:.3f} s"
    reason = (str(exc).strip().splitlines() or [""])[0]
    return f"failed: controller {label!r} raised {type(exc).__name__} at t = {t:.3f} s: {reason}"


def _close_loop(prep: Prepared, entry: dict, plant: Plant, ctrl: object, log: _StepLog,
                progress: Progress | None) -> tuple[int, str, list]:
    """The control loop: every step measure, control, step the plant and log into ``log``; return
    the steps logged (fewer than ``prep.steps`` if the run stopped), the status (``"ok"`` or
    ``"stopped: ..."``) and the events (time [s], text).

    Lean loop: windows are views where they lie inside the trajectory (the same samples as
    ``traj.window``); per step only what changes is logged (``_StepLog``).
    """
    scn, traj, steps, label = prep.scenario, prep.trajectory, prep.steps, entry["label"]
    ts, abort, dist = scn.timing["ts"], scn.timing["abort_error"], scn.disturbance
    horizon, diagnose = int(ctrl.horizon), _diagnostics_method(ctrl)
    clock, isfinite = time.perf_counter, math.isfinite
    status, events, done, last, n_drives = "ok", [], 0, len(traj.t) - 1, prep.nominal.n_drives
    pos, vel, acc = _read_only_views(prep.reference)
    views, outputs = traj.lower is None, tuple(prep.nominal.output_names)  # a corridor comes in traj.window
    qpos, data, half_ts = plant.data.qpos, plant.data, 0.5 * ts
    platform, offset, _ = robot_mod.platform_coordinates(plant)
    (ix, iz), (off_x, off_z) = (int(i) for i in platform[:2]), (float(v) for v in offset[:2])
    on_step, off_step = _disturbance_steps(scn)
    next_event = plant.next_event_time()
    log_qpos, log_meas, log_cmd, log_force, log_viol, log_ctime = (
        log.qpos, log.measured, log.command, log.force, log.violation, log.controller_time)
    for k in range(steps):
        t = k * ts
        if k == on_step:
            plant.set_platform_force(dist["force"])
            events.append((t, f"disturbance on: force {dist['force']} N"))
        elif k == off_step:
            plant.set_platform_force((0.0, 0.0))
            events.append((t, "disturbance off"))
        if data.time + half_ts >= next_event:  # faults and payload changes due now (as apply_events)
            next_event = _apply_plant_events(plant, ctrl, label, t, events)
        if views and k + horizon <= last:
            window = ReferenceWindow(pos[k + 1 : k + 1 + horizon], vel[k + 1 : k + 1 + horizon],
                                     acc[k + 1 : k + 1 + horizon], checked=True)  # every sample checked in prepare
        else:
            window = replace(traj.window(k, horizon, outputs), checked=True)
        try:
            meas = plant.measure()
            c0 = clock()
            u = ctrl.control(k, meas, window)
            log_ctime[k] = clock() - c0
            u = _drive_forces(u, label)
            if diagnose is not None:
                log.diagnose(k, diagnose(), label)
        except (Exception, SystemExit) as exc:  # a sensor or controller failure (sys.exit too) stops this run only
            if k == 0 and isinstance(exc, (NumericalError, WorkspaceError)):
                raise  # nothing logged yet: the set-up itself is wrong
            status = _stop_status(exc, label, t)
            events.append((t, status))
            return k, status, events
        log_qpos[k] = qpos  # true platform and drive positions at k (derived afterwards)
        log_meas[k] = meas.y
        try:
            if u.shape != (n_drives,):
                raise NumericalError(f"controller {label!r} returned drive forces of shape {u.shape}, "
                                     f"not ({n_drives},), at t = {t:.3f} s")
            log_cmd[k] = u
            values = u.tolist()
            if not isfinite(sum(values)) and not all(map(isfinite, values)):  # the sum alone may overflow
                raise NumericalError(f"controller {label!r} returned non-finite drive forces {u} at t = {t:.3f} s")
            y_x, y_z = qpos[ix] + off_x, qpos[iz] + off_z  # plant.platform_position() at k
            log_force[k] = plant.step(u)
            log_viol[k] = plant.step_loop_violation
            ref_k = pos[k if k < last else last]
            err = math.hypot(ref_k[0] - y_x, ref_k[1] - y_z)  # |w - y| of (x, z), as np.linalg.norm
            if err > abort:
                raise NumericalError(f"controller {label!r} diverged: tracking error {err * 1e3:.1f} mm > "
                                     f"abort_error {abort * 1e3:.1f} mm at t = {t:.3f} s")
        except NumericalError as exc:
            status = f"stopped: {exc}"
            events.append((t, status))
            return k + 1, status, events
        done = k + 1
        if progress is not None and (k % 50 == 0 or k == steps - 1):
            progress(label, k + 1, steps)
    return done, status, events


def _controller_run(prep: Prepared, entry: dict, plant: Plant, log: _StepLog, done: int,
                    status: str, events: list, wall: float) -> ControllerRun:
    """The logged samples of a closed loop, with times, reference, true positions and internal
    force derived from what was logged."""
    ts, ref = prep.scenario.timing["ts"], prep.reference[0]
    last = ref.shape[0] - 1
    ks = np.arange(done)
    platform, offset, drive = robot_mod.platform_coordinates(plant)
    position = log.qpos[:done][:, platform] + offset
    # Internal force with the plant's true geometry, at the configuration where u(k) starts acting.
    if prep.sliding_star:
        internal = np.einsum("ki,ki->k", kin.null_directions(plant.geometry, position), log.force[:done])
    else:
        internal = metrics_mod.internal_force_series(plant.true_model, log.qpos[:done],
                                                     log.force[:done])
    nominal = prep.nominal
    return ControllerRun(
        label=entry["label"], name=entry["name"], internal_force=internal, status=status, wall_time=wall,
        events=events, t=ks * ts, reference=ref[np.minimum(ks, last), :].copy(), position=position,
        measured=log.measured[:done], drive_position=log.qpos[:done][:, drive],
        force_command=log.command[:done], force=log.force[:done], loop_violation=log.violation[:done],
        controller_time=log.controller_time[:done], output_names=tuple(nominal.output_names),
        output_units=tuple(nominal.output_units), drive_units=tuple(nominal.drive_units), qpos=log.qpos[:done])


def execute(prep: Prepared, progress: Progress | None = None) -> RunResult:
    """Run every chosen controller and compute the metrics (writes nothing)."""
    scn = prep.scenario
    runs = [run_controller(prep, entry, progress) for entry in prep.controllers]
    ts = scn.timing["ts"]
    result = RunResult(
        scenario=scn.name, seed=prep.seed, ts=ts,
        geometry=closed_form(prep.true_model),
        reference_t=prep.trajectory.t.copy(), reference_position=prep.reference[0].copy(),
        runs=runs, robot=scn.plant["robot"], plant_model=prep.plant_model,
    )
    result.metrics = {r.label: metrics_mod.compute(r, ts) for r in runs}
    if prep.trajectory.lower is not None:  # a corridor: how far each controller left it
        for r in runs:
            result.metrics[r.label]["corridor_violation_um"] = metrics_mod.corridor_violation(
                r, prep.trajectory.lower, prep.trajectory.upper) * 1e6
    return result


def failed(result: RunResult) -> list[str]:
    """Statuses of the controller runs that stopped early."""
    return [f"{r.label}: {r.status}" for r in result.runs if r.status != "ok"]


def write_files(prep: Prepared, result: RunResult, folder: Path, live: str | None = None) -> dict[str, float]:
    """Write ``metrics.json``, ``scenario.toml`` (resolved), ``run.rrd`` and ``figure.png`` into
    an existing (staging) folder; ``live``, a viewer's gRPC URL, gets the recording too. Returns
    the seconds spent on the recording and the figure."""
    scn = prep.scenario
    cost: dict[str, float] = {}
    if scn.output["record"]:
        try:
            cost["record_s"] = recording.write_recording(result, folder / "run.rrd", include_timing=scn.output["timing"],
                                                         stream_to=live)
        except RuntimeError as exc:  # the recording's file writer failed (a full disk, a file size limit)
            raise outputs.OutputError(f"{folder.parent}: run.rrd could not be written: {exc}") from None
    if scn.output["figure"]:
        t0 = time.perf_counter()
        figure.write_figure(result, folder / "figure.png")
        cost["figure_s"] = time.perf_counter() - t0
    (folder / "scenario.toml").write_text(resolved_toml(prep), encoding="utf-8")
    payload = {"scenario": scn.name, "seed": prep.seed, "ts": result.ts, "steps": prep.steps,
               "controllers": result.metrics}
    (folder / "metrics.json").write_text(metrics_mod.strict_json(payload), encoding="utf-8")
    return cost


#: Bytes of a run folder: a fixed part (figure, static recording) and per logged step [B].
OUTPUT_BYTES_FIXED, OUTPUT_BYTES_PER_STEP = 1_000_000, 1_500


def output_bytes(prep: Prepared) -> int:
    """An estimate (generous by about 1.5) of the bytes a run folder will take."""
    per_step = OUTPUT_BYTES_PER_STEP if prep.scenario.output["record"] else 200
    return OUTPUT_BYTES_FIXED + per_step * prep.steps * len(prep.controllers)


def write_outputs(prep: Prepared, result: RunResult, out: Path, force: bool = False,
                  live: str | None = None) -> dict[str, float]:
    """Write the run folder ``out`` all or nothing (:func:`outputs.claim`: staged, then renamed).
    Returns the seconds spent on the recording and the figure."""
    with outputs.claim(out, force=force, what="run folder") as claim:
        claim.require_space(output_bytes(prep))
        cost = write_files(prep, result, claim.staging, live)
        claim.commit()
    return cost


def resolved_toml(prep: Prepared) -> str:
    """The scenario with every default filled in, as TOML (what actually ran); ``sliding-star run``
    runs it again to the same metrics."""
    scn = prep.scenario
    tables: dict[str, Any] = {
        "scenario": {"name": scn.name, "description": scn.description or None, "seed": prep.seed},
        "plant": _portable_plant(scn),
        "sensors": scn.sensors, "timing": {**scn.timing, "duration": prep.steps * scn.timing["ts"]},
        "reference": _portable_reference(scn),
        "disturbance": scn.disturbance, "output": scn.output}
    if scn.fault["drive"]:
        tables["fault"] = scn.fault
    if scn.payload_change["payload"] >= 0:
        tables["payload_change"] = scn.payload_change
    document: dict[str, Any] = {name: {k: v for k, v in table.items() if v is not None}
                                for name, table in tables.items()}
    document["controllers"] = [{"name": c["name"], "label": c["label"], **c["params"]} for c in prep.controllers]
    comment = f"Resolved scenario {scn.name} (from {scn.path}), seed {prep.seed}, {prep.steps} steps"
    if any(":" in c["name"] for c in prep.controllers):  # a module beside the scenario file is not beside this one
        comment += f"; its module:factory controllers import from sys.path or {scn.path.parent.resolve()}"
    return toml_writer.dumps(document, comment)


def _portable_plant(scn: Scenario) -> dict[str, Any]:
    """``[plant]`` as it ran: the keys the robot takes, an MJCF as found from anywhere."""
    keys = robot_mod.robot(scn.plant["robot"]).plant_keys
    plant = {k: v for k, v in scn.plant.items() if k in keys}
    return {**plant, "mjcf": _portable_mjcf(scn)} if "mjcf" in plant else plant


def _portable_mjcf(scn: Scenario) -> str:
    """``[plant].mjcf`` as found from anywhere: a shipped file by its name, any other as an
    absolute path."""
    path = _mjcf_path(scn)
    shipped = mjcf.MJCF_DIR / path.name
    return path.name if shipped.is_file() and shipped.resolve() == path.resolve() else str(path.resolve())


def _portable_reference(scn: Scenario) -> dict[str, Any]:
    """``[reference]`` with a trajectory file as an absolute path (it resolved from the scenario file)."""
    ref = dict(scn.reference)
    if ref.get("file"):
        name = Path(ref["file"])
        ref["file"] = str((name if name.is_absolute() else scn.path.parent / name).resolve())
    return ref
