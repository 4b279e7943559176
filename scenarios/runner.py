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

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np

from sliding_star import controllers
from sliding_star.controllers.plugins import canonical as canonical_controller
from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios import budget, closed_loop, figure, identified, outputs, recording, references, toml_writer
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


def _mjcf_path(scn: Scenario) -> Path:
    return robot_mod.mjcf_path(scn.plant["mjcf"], scn.path.parent, scn.where("plant", "mjcf"))


def build_models(scn: Scenario) -> tuple[mujoco.MjModel, mujoco.MjModel, Any]:
    """The (perturbed) plant model, the MJCF of its own geometry (``Robot.plant_models``: the plant
    model itself but for a generated robot's backlash) and the controllers' model of a scenario's
    robot: the nominal one, or with ``[model] identified`` the nominal MJCF with the identified
    parameters applied.

    Raises
    ------
    ScenarioError
        Naming ``[plant]`` and what the model refused.
    """
    robot = scn.robot
    path = _mjcf_path(scn) if "mjcf" in robot.plant_keys else None
    try:
        plant_model, own_model = robot.plant_models(scn.plant, path)
        nominal = robot.nominal_model(path)
        if scn.model["parameters"] is not None:  # [model] identified: the nominal MJCF with those parameters
            who = robot if robot.source is not None else scn.plant["robot"]
            nominal = identified.identified_model(who, scn.model["parameters"]["parameters"], path)
    except SlidingStarError as exc:
        raise ScenarioError(f"{scn.where('plant')}: {exc}") from None
    plant_model.opt.timestep = own_model.opt.timestep = scn.timing["dt"]
    return plant_model, own_model, nominal


def new_plant(prep: Prepared) -> Plant:
    """A fresh plant of a prepared scenario: its drives held over Ts, its sensors reading the
    drives through the nominal model's forward kinematics, its effects, its own true model."""
    return Plant(prep.plant_model, ts=prep.scenario.timing["ts"], sensor_model=prep.nominal, effects=prep.effects,
                 true_model=prep.robot.true_model(prep.own_model))


def model_line(scn: Scenario, labels: list[str]) -> str:
    """One line: which model the controllers (``labels``) and the planners use."""
    if scn.model["parameters"] is None:
        return f"model: nominal {scn.plant['robot']} for {', '.join(labels)}"
    short = lambda v: "[" + ", ".join(f"{x:.4g}" for x in v) + "]" if isinstance(v, tuple) else f"{v:.4g}"  # noqa: E731
    values = ", ".join(f"{k} {short(v)}" for k, v in scn.model["parameters"]["parameters"].items())
    return f"model: identified ({scn.model['identified']}: {values}) for {', '.join(labels)}"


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
    robot = scn.robot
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
                                     drive_mass=scn.robot.drive_mass)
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


def loop_options(prep: Prepared, label: str, progress: Progress | None = None) -> closed_loop.LoopOptions:
    """How the runner closes a loop of the prepared scenario: its abort error, disturbance pulse,
    plant events and corridor, windows checked (``prepare`` checked every reference sample), the
    nominal model's platform coordinates named in the abort message."""
    scn, nominal = prep.scenario, prep.nominal
    on_step, off_step = _disturbance_steps(scn)
    pulse = closed_loop.Disturbance(scn.disturbance["force"], on_step, off_step) if on_step >= 0 else None
    return closed_loop.LoopOptions(
        label=label, abort_error=scn.timing["abort_error"], disturbance=pulse, events=True,
        corridor=_corridor_columns(prep.trajectory, tuple(nominal.output_names)), checked=True, progress=progress,
        outputs=tuple(nominal.output_names), units=tuple(nominal.output_units))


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
    log = closed_loop.close_loop(plant, ctrl, prep.reference, prep.steps, loop_options(prep, entry["label"], progress))
    wall = time.perf_counter() - t_start
    run = _controller_run(prep, entry, plant, log, wall)
    run.diagnostics = {name: values.copy() for name, values in log.diagnostics.items()}
    return run


def _disturbance_steps(scn: Scenario) -> tuple[int, int]:
    """Steps at which the ``[disturbance]`` pulse switches on and off (-1, -1: no pulse)."""
    dist, ts = scn.disturbance, scn.timing["ts"]
    if dist["length"] <= 0:
        return -1, -1
    return int(round(dist["start"] / ts)), int(round((dist["start"] + dist["length"]) / ts))


def _corridor_columns(traj: Trajectory, outputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray] | None:
    """The trajectory's corridor bounds (n, k) in the platform coordinates ``outputs`` (x and z
    bounded, y and phi not: -inf, inf), or None."""
    return traj.corridor(outputs)


def _controller_run(prep: Prepared, entry: dict, plant: Plant, log: closed_loop.LoopLog,
                    wall: float) -> ControllerRun:
    """The logged samples of a closed loop, with times, reference, true positions and internal
    force derived from what was logged."""
    ts, ref = prep.scenario.timing["ts"], prep.reference[0]
    last = ref.shape[0] - 1
    ks = np.arange(log.done)
    platform, offset, drive = robot_mod.platform_coordinates(plant)
    position = log.qpos[:, platform] + offset
    # Internal force with the plant's true geometry, at the configuration where u(k) starts acting
    # (a closed-form true model: its null directions in closed form).
    if plant.geometry is not None:
        internal = np.einsum("ki,ki->k", kin.null_directions(plant.geometry, position), log.force)
    else:
        internal = metrics_mod.internal_force_series(plant.true_model, log.qpos, log.force)
    nominal = prep.nominal
    return ControllerRun(
        label=entry["label"], name=entry["name"], internal_force=internal, status=log.status, wall_time=wall,
        events=log.events, t=ks * ts, reference=ref[np.minimum(ks, last), :].copy(), position=position,
        measured=log.measured, drive_position=log.qpos[:, drive],
        force_command=log.command, force=log.force, loop_violation=log.violation,
        controller_time=log.controller_time, output_names=tuple(nominal.output_names),
        output_units=tuple(nominal.output_units), drive_units=tuple(nominal.drive_units), qpos=log.qpos)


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
    bounds = _corridor_columns(prep.trajectory, tuple(prep.nominal.output_names))
    if bounds is not None:  # a corridor: how far each controller left it
        for r in runs:
            result.metrics[r.label]["corridor_violation_um"] = metrics_mod.corridor_violation(r, *bounds) * 1e6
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
    if scn.model["identified"] is not None:
        tables["model"] = {"identified": scn.model["identified"]}
    document: dict[str, Any] = {name: {k: v for k, v in table.items() if v is not None}
                                for name, table in tables.items()}
    document["controllers"] = [{"name": c["name"], "label": c["label"], **c["params"]} for c in prep.controllers]
    comment = f"Resolved scenario {scn.name} (from {scn.path}), seed {prep.seed}, {prep.steps} steps"
    if any(":" in c["name"] for c in prep.controllers):  # a module beside the scenario file is not beside this one
        comment += f"; its module:factory controllers import from sys.path or {scn.path.parent.resolve()}"
    return toml_writer.dumps(document, comment)


def _portable_plant(scn: Scenario) -> dict[str, Any]:
    """``[plant]`` as it ran: the keys the robot takes, an MJCF as found from anywhere."""
    keys = scn.robot.plant_keys
    plant = {k: v for k, v in scn.plant.items() if k in keys and v is not None}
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
