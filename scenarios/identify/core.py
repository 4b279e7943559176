"""An identification from start to end: the excitation, the experiment, the kinematic calibration
and the least squares, for any robot of the family and a user's own MJCF file.

``identify(scn, ...)`` returns an ``Identification``: the estimates of the chosen ``[plant]``
keys with their standard deviations, keyed as ``[plant]``, the excitation, the experiment and the
validation on the held-out end of the experiment (the measured drive forces against those the
nominal and the identified model predict).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sliding_star.scenarios import config, references, runner
from sliding_star.scenarios import robot as robot_mod
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.identify import calibration, estimate, excitation, experiment
from sliding_star.scenarios.identify import model as model_mod
from sliding_star.scenarios.identify.model import INERTIAL, Unknown

Progress = Callable[[str, int, int], None]

#: Encoder readings used by the kinematic calibration (spread evenly over the experiment).
CALIBRATION_SAMPLES = 60


@dataclass
class Identification:
    """What an identification found.

    Attributes
    ----------
    robot : str
        The robot's name (a user's file: its record's).
    keys : tuple of str
        The ``[plant]`` keys estimated.
    parameters, std : dict
        Estimate and standard deviation per key (per-drive keys as lists).
    excitation : excitation.Excitation
    experiment : experiment.Experiment
    estimate : estimate.Estimate
    calibration : calibration.Calibration or None
    validation : dict
        RMS drive force error on the held-out samples, nominal and identified model [N or N m],
        and the series for the figure (``t``, ``measured``, ``nominal``, ``identified``).
    timing : dict
        Seconds spent per stage.
    columns : list of Unknown
        What each regressor column is.
    record : Robot
        The robot's registry record (a user's file has no name in the registry).
    """

    robot: str
    keys: tuple[str, ...]
    parameters: dict[str, Any]
    std: dict[str, Any]
    excitation: excitation.Excitation
    experiment: experiment.Experiment
    estimate: estimate.Estimate
    calibration: calibration.Calibration | None
    validation: dict[str, Any]
    timing: dict[str, float] = field(default_factory=dict)
    columns: list[Unknown] = field(default_factory=list)
    record: Any = None  # the robot's registry record (units, a user's file)


def linear_columns(robot: model_mod.RobotLike, keys: tuple[str, ...]) -> tuple[list[Unknown], tuple[str, ...], tuple[bool, bool]]:
    """The regressor's columns (inertial keys in order, then viscous, then Coulomb per drive),
    the inertial keys and which friction columns there are."""
    inertial = tuple(k for k in keys if k in INERTIAL)
    friction = ("viscous_friction" in keys, "coulomb_friction" in keys)
    order = inertial + tuple(k for k, on in zip(("viscous_friction", "coulomb_friction"), friction) if on)
    return model_mod.unknowns(robot, order), inertial, friction


def bounds(columns: list[Unknown]) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the changes theta from the ``[plant]`` ranges."""
    lo = np.array([config.PLANT.key(c.key).lo - model_mod.NOMINAL[c.key] for c in columns], dtype=float)
    hi = np.array([config.PLANT.key(c.key).hi - model_mod.NOMINAL[c.key] for c in columns], dtype=float)
    return lo, hi


def equations(dyn: model_mod.JointDynamics, exp: experiment.Experiment, friction: tuple[bool, bool],
              cfg: estimate.FilterConfig) -> tuple[estimate.Equations, np.ndarray]:
    """The equations (3)-(5) at every ``decimation``-th sample of the experiment (``estimate``,
    steps 1-3), and which of them are usable (away from the ends; drives fast enough where
    Coulomb friction is identified)."""
    ts = float(exp.t[1] - exp.t[0])
    q = estimate.lowpass(exp.encoders, ts, cfg)
    u = estimate.lowpass(estimate.centred_forces(exp.forces), ts, cfg)
    n = q.shape[0]
    s = np.empty((n, dyn.nv))
    guess = None
    for k in range(n):
        s[k] = guess = dyn.joint_state(q[k], guess)
    sd = np.gradient(s, ts, axis=0)
    sdd = np.zeros_like(s)
    sdd[1:-1] = (s[2:] - 2.0 * s[1:-1] + s[:-2]) / ts**2
    edge = int(np.ceil(cfg.edge / ts))
    idx = np.arange(edge, n - edge, cfg.decimation)
    slip = sd[:, dyn.drive_dofs] + sdd[:, dyn.drive_dofs] / dyn.friction_rate
    sign = estimate.lowpass(np.sign(slip), ts, cfg)  # the Coulomb force's sign, filtered as the forces are
    b, w, force, dist = [], [], [], []
    for k in idx:
        bk, wk, fk = dyn.rows(s[k], sd[k], sdd[k], u[k], friction, sign[k])
        b.append(bk)
        w.append(wk)
        force.append(fk)
        dist.append(dyn.distribution(s[k]))
    eq = estimate.Equations(np.array(b), np.array(w), np.array(force), u[idx], np.array(dist), exp.t[idx])
    speed = np.min(np.abs(slip[idx]), axis=1)
    usable = speed >= cfg.min_speed if friction[1] else np.ones(idx.size, dtype=bool)
    return eq, usable


def _as_keys(columns: list[Unknown], values: np.ndarray, nominal: bool) -> dict[str, Any]:
    """Values per column as ``[plant]`` keys (per-drive keys as lists), nominal values added back."""
    out: dict[str, Any] = {}
    for c, v in zip(columns, values):
        v = float(v) + (model_mod.NOMINAL[c.key] if nominal else 0.0)
        if c.drive < 0:
            out[c.key] = v
        else:
            out.setdefault(c.key, []).append(v)
    return out


def prepare_design(scn: Scenario, keys: tuple[str, ...], cfg: excitation.ExcitationConfig
                   ) -> tuple[Any, Any, excitation.Excitation, model_mod.JointDynamics]:
    """The plant and nominal model of the scenario and the excitation designed for it, checked for
    identifiability before anything runs (``IdentificationError`` naming a parameter it cannot
    identify)."""
    robot = scn.robot
    plant_model, _, nominal = runner.build_models(scn)
    mjcf_path = mjcf_of(scn)
    columns, inertial, friction = linear_columns(robot, keys)
    dyn = model_mod.JointDynamics(robot, model_mod.nominal_values(robot, keys), inertial, mjcf_path)
    start = references.build(scn.reference, nominal, scn.timing["ts"], scn.where("reference"),
                             base=scn.path.parent)
    centre = references.platform_columns(start, nominal.output_names)[0][0]
    exc, w = excitation.design(dyn, np.asarray(centre, dtype=float), tuple(nominal.output_names), scn.timing["ts"],
                               friction, cfg)
    if columns:
        estimate.identifiability(w, columns)
    return plant_model, nominal, exc, dyn


def identify(scn: Scenario, keys: tuple[str, ...], controller: str | None = None,
             cfg: excitation.ExcitationConfig | None = None, filt: estimate.FilterConfig | None = None,
             seed: int | None = None, progress: Progress | None = None) -> Identification:
    """Identify the ``[plant]`` keys ``keys`` of the scenario's plant (module docstring).

    Parameters
    ----------
    scn : Scenario
    keys : tuple of str
        ``[plant]`` keys to estimate (``model.check_keys``).
    controller : str, optional
        The tracking controller: a label or name of the scenario's, or any registered name
        (default the scenario's first).
    cfg, filt : optional
        The excitation's design and the estimate's signal processing.
    seed : int, optional
        The plant's random seed (noise), default the scenario's.
    progress : callable, optional
        ``progress(label, k, n)`` of the experiment's closed loop.

    Long: the stages in order, each a call, with their timing.
    """
    cfg, filt = cfg or excitation.ExcitationConfig(), filt or estimate.FilterConfig()
    robot = scn.robot
    keys = model_mod.check_keys(robot, keys)
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    plant_model, nominal, exc, dyn = prepare_design(scn, keys, cfg)
    timing["design_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    entry = experiment.controller_entry(scn, controller)
    exp = experiment.run(scn, plant_model, nominal, exc.trajectory, entry, scn.seed if seed is None else seed,
                         progress)
    timing["experiment_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    values = model_mod.nominal_values(robot, tuple(k for k in keys if k != "arm_length_delta"))
    cal = None
    mjcf_path = mjcf_of(scn)
    if "arm_length_delta" in keys:
        pick = np.linspace(0, exp.t.size - 1, CALIBRATION_SAMPLES).astype(int)
        cal = calibration.calibrate(robot, values, exp.encoders[pick], nominal.n_outputs, mjcf_path)
        values["arm_length_delta"] = tuple(cal.delta)
    timing["calibration_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    columns, inertial, friction = linear_columns(robot, keys)
    if cal is not None:
        dyn = model_mod.JointDynamics(robot, values, inertial, mjcf_path)
    eq, usable = equations(dyn, exp, friction, filt)
    split = exp.t[0] + (1.0 - filt.validation) * (exp.t[-1] - exp.t[0])
    fit, held = eq.select(usable & (eq.t < split)), eq.select(usable & (eq.t >= split))
    if columns:
        est = estimate.solve(fit, columns, bounds(columns))
    else:  # the arm lengths alone: nothing linear to solve for
        est = estimate.Estimate(np.zeros(0), np.zeros(0), cal.condition_number if cal else float("nan"),
                                np.zeros(nominal.n_outputs), 0, ())
    timing["estimate_s"] = time.perf_counter() - t0
    parameters = _as_keys(columns, est.theta, nominal=True)
    std = _as_keys(columns, est.std, nominal=False)
    if cal is not None:
        parameters["arm_length_delta"], std["arm_length_delta"] = cal.delta.tolist(), cal.std.tolist()
    parameters = {k: parameters[k] for k in keys}
    std = {k: std[k] for k in keys}
    validation = validate(held, est.theta)
    return Identification(robot.name, keys, parameters, std, exc, exp, est, cal, validation, timing, columns, robot)


def validate(held: estimate.Equations, theta: np.ndarray) -> dict[str, Any]:
    """The drive forces on the held-out samples: measured, and as the nominal and the identified
    model predict them; the RMS error of each model [N or N m]."""
    nominal = estimate.predicted_drive_forces(held, np.zeros_like(theta))
    ident = estimate.predicted_drive_forces(held, theta)
    rms = lambda e: float(np.sqrt(np.mean(e**2))) if e.size else float("nan")  # noqa: E731
    return {"t": held.t, "measured": held.drive_force, "nominal": nominal, "identified": ident,
            "rms_nominal": rms(nominal - held.drive_force), "rms_identified": rms(ident - held.drive_force),
            "samples": int(held.t.size)}


def mjcf_of(scn: Scenario) -> Path | None:
    """Sliding Star's MJCF of the scenario (None for another robot)."""
    return runner._mjcf_path(scn) if scn.robot.name == robot_mod.DEFAULT_ROBOT and scn.robot.source is None else None
