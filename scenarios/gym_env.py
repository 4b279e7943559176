"""A Gymnasium environment of every robot of the family: a scenario's closed loop with a learning
agent in the controller's place, one control period per ``step``.

::

    import gymnasium, sliding_star                     # importing sliding_star registers the id
    env = gymnasium.make("SlidingStar-v0", robot="star4")          # the robot's default scenario
    env = gymnasium.make("SlidingStar-v0", mjcf="rr3.xml", output_site="tool", outputs=["x", "z"])  # your own
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

A user's own robot (``mjcf=`` any closed-loop MJCF a scenario's ``[plant] mjcf`` accepts, with
``output_site=`` and ``outputs=`` as ``[plant]`` takes them) is read by the scenario loader; without
``scenario=`` it runs the test trajectory from home (``USER_REFERENCE``), with one its ``[plant] mjcf``
is set to the file. A Sliding Star-contract file replaces the ``[plant].mjcf`` of a Sliding Star
scenario (default ``paper_experiment``).

The loop is the runner's (``closed_loop.LoopStepper``: the scenario's disturbance, faults,
payload changes, sensors, abort error, in the same order), so that a controller driven through
this environment runs exactly the steps ``sliding-star run`` runs.

Observation: a Box (2 nu + 2 k + 3 N k,) of float64 without bounds, the blocks of
``controllers.policy.ObservationLayout`` (``env.unwrapped.layout.slices()``): encoder readings q
[m or rad] and their backward difference, the platform position y from the encoders [m, rad]
and its backward difference, the reference positions, velocities and accelerations
w(k+1) ... w(k+N). Action: the drive inputs u(k) (nu,) [N or N m] in the Box [-limit, limit] of
the plant's drive limits (the plant saturates there too); with ``residual_on=NAME`` the action
is added to the drive inputs of the controller NAME. Reward of step k (dimensionless)::

    r(k) = -(tracking_weight |e_xz| + orientation_weight |e_phi| + internal_weight |u_int(k)|)

with e = w(k+1) - y(k+1) the true tracking error after the step (x, z in mm; phi in mrad on a
platform that turns) and u_int(k) the internal (antagonistic) part of the applied drive inputs
[N or N m] (as the metrics compute it). Termination: the run stops (the tracking error above the
scenario's abort error, the physics unstable, the base controller failed; ``info["status"]``
says why). Truncation: the scenario's end (its duration, or the trajectory plus its hold).
``reset(seed=s)`` runs the sensors' noise from seed s (the scenario's seed: the noise of
``sliding-star run``); ``reset()`` draws that seed from the environment's generator.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from sliding_star.controllers.plugins import canonical as canonical_controller
from sliding_star.controllers.plugins import factory as controller_factory
from sliding_star.controllers.policy import Observation, ObservationLayout, base_window, check_window
from sliding_star.errors import ParameterError, SlidingStarError
from sliding_star.model import kinematics as kin
from sliding_star.scenarios import closed_loop, config, runner
from sliding_star.scenarios import metrics as metrics_mod
from sliding_star.scenarios import robot as robot_mod
from sliding_star.scenarios.schema import ScenarioError

__all__ = ["ENV_ID", "USER_CONTROLLER", "USER_REFERENCE", "SlidingStarEnv", "default_scenario"]

#: The id ``import sliding_star`` registers.
ENV_ID = "SlidingStar-v0"


def default_scenario(robot: str) -> str:
    """The shipped scenario an environment of ``robot`` runs by default: the robot's own (its
    registry record's ``default_scenario``: ``paper_experiment`` for Sliding Star)."""
    return robot_mod.robot(robot).default_scenario


def _weight(name: str, value: Any, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
        raise ParameterError(f"{name} must be a finite number >= 0 per {unit}, got {value!r}")
    return float(value)


#: The reference of an environment made from a user's MJCF file without a scenario (the test
#: trajectory: a figure-eight through home, every sample within 95 mm of it).
USER_REFERENCE = {"planner": "test_trajectory"}
#: The controller such a scenario names (none runs but the one ``residual_on`` names).
USER_CONTROLLER = "gpc-incremental"


def _file_keys(output_site: str | None, outputs: Any) -> dict[str, Any]:
    """The ``[plant]`` keys of a user's file given to the environment (only those given)."""
    keys: dict[str, Any] = {}
    if output_site is not None:
        keys["output_site"] = output_site
    if outputs is not None:
        keys["outputs"] = list(outputs) if isinstance(outputs, tuple) else outputs  # the loader checks them
    return keys


def _user_scenario(base: tuple[dict[str, Any], Path] | None, file: Path, keys: dict[str, Any]) -> config.Scenario:
    """A scenario around a user's MJCF file through the scenario loader (``[plant] mjcf``): the
    scenario file's tables ``base`` (tables, path) with its ``[plant] mjcf`` set (and the keys
    given), or, without one, the test trajectory from home."""
    if base is not None:
        raw, path = base
        plant = raw.get("plant", {})
        return config.from_raw({**raw, "plant": {**(plant if isinstance(plant, dict) else {}), "mjcf": str(file), **keys}},
                               path)
    raw = {"scenario": {"description": f"{ENV_ID} on {file.name}: the test trajectory from home"},
           "plant": {"mjcf": str(file), **keys}, "reference": dict(USER_REFERENCE),
           "controllers": [{"name": USER_CONTROLLER}]}
    return config.from_raw(raw, file.with_suffix(".toml"))


def _is_users_file(file: Path, keys: dict[str, Any], base: tuple[dict[str, Any], Path] | None) -> bool:
    """Whether ``file`` is a user's own robot (not a Sliding Star file), by the scenario loader's
    rule (``robot.resolve``) with ``keys`` or else the ``[plant]`` output keys of the scenario
    file's tables ``base`` (their values checked by the loader after)."""
    plant = {"robot": robot_mod.DEFAULT_ROBOT, "mjcf": str(file), "output_site": None, "outputs": None}
    given = {"mjcf": str(file)}
    scenario_plant = base[0].get("plant", {}) if base is not None else {}
    for key in ("output_site", "outputs"):
        value = keys.get(key, scenario_plant.get(key) if isinstance(scenario_plant, dict) else None)
        if value is not None:
            plant[key] = given[key] = value
    return robot_mod.resolve(plant, given, file.parent, f"{ENV_ID}: [plant]").source is not None


def _load_scenario(robot: str | None, scenario: str | Path | None, mjcf: str | Path | None,
                   output_site: str | None = None, outputs: Any = None) -> config.Scenario:
    """The scenario of the environment (one-line errors naming an unknown robot or scenario, a
    file the scenario loader refuses, ``robot`` with a user's file)."""
    if robot is not None and robot not in robot_mod.robot_names():
        raise ScenarioError(f"unknown robot {robot!r}; known: {', '.join(robot_mod.robot_names())}")
    keys = _file_keys(output_site, outputs)
    if mjcf is None and keys:
        raise ScenarioError(f"{', '.join(f'{k}=' for k in keys)}: a user's MJCF file's keys; give the file as mjcf=PATH")
    if mjcf is not None and robot is not None and robot != robot_mod.DEFAULT_ROBOT:
        raise ScenarioError(f"mjcf={str(mjcf)!r}: only Sliding Star runs an MJCF file of its own; robot {robot!r} is "
                            "generated (a user's file is a robot of its own: leave out robot=)")
    base = config.read(scenario) if scenario is not None else None  # its tables: its own [plant] mjcf not read yet
    file = Path(mjcf).resolve() if mjcf is not None else None
    if file is not None and _is_users_file(file, keys, base):
        if robot is not None:
            raise ScenarioError(f"robot={robot!r} with mjcf={str(mjcf)!r}: the file is not a Sliding Star file but a "
                                "robot of its own; leave out robot=")
        return _user_scenario(base, file, keys)
    scn = config.from_raw(*base) if base is not None else config.load(default_scenario(robot or robot_mod.DEFAULT_ROBOT))
    if robot is not None and scn.plant["robot"] != robot:
        raise ScenarioError(f"scenario {scn.name!r} runs robot {scn.plant['robot']!r}, not {robot!r}")
    if file is not None:
        if scn.plant["robot"] != robot_mod.DEFAULT_ROBOT:
            raise ScenarioError(f"mjcf={str(mjcf)!r}: only Sliding Star runs an MJCF file of its own; robot "
                                f"{scn.plant['robot']!r} is generated")
        scn = dataclasses.replace(scn, plant={**scn.plant, "mjcf": str(file)})
    return scn


def _prepare(scn: config.Scenario, duration: float | None, own_reference: bool) -> runner.Prepared:
    """The scenario made ready (``runner.prepare``); ``own_reference``: the reference is the
    default of a user's file (``USER_REFERENCE``), and a sample outside the robot's workspace
    says how to give another."""
    try:
        return runner.prepare(scn, duration=duration)
    except ScenarioError as exc:
        if not own_reference or "[reference]" not in str(exc):
            raise
        raise ScenarioError(f"{exc} (the default reference of mjcf=, the test trajectory within 95 mm of home: "
                            "give scenario=FILE.toml with a [reference] inside the robot's workspace)") from None


def _residual_entry(scn: config.Scenario, name: str) -> dict[str, Any]:
    """The scenario's ``[[controllers]]`` entry labelled or named ``name`` (its parameters), or
    the controller ``name`` with its defaults."""
    for entry in scn.controllers:
        if name in (entry["label"], entry["name"]) or canonical_controller(name) == entry["name"]:
            return entry
    return {"name": canonical_controller(name), "label": name, "params": {}}


class SlidingStarEnv(gymnasium.Env):
    """A scenario's closed loop as a Gymnasium environment (any robot of the family).

    Parameters
    ----------
    robot : str, optional
        A robot of ``sliding-star robots``; its default scenario (``default_scenario``) unless
        ``scenario`` is given (which must then run this robot).
    scenario : str or Path, optional
        A shipped scenario's name or a scenario file (default: the robot's default scenario).
        Its controllers are not run (except the one ``residual_on`` names).
    mjcf : str or Path, optional
        An MJCF file (a path, relative to the working folder): a Sliding Star-contract file in
        place of the scenario's ``[plant].mjcf`` (Sliding Star only, no ``output_site`` or
        ``outputs``), or any closed-loop MJCF a scenario's ``[plant] mjcf`` accepts, the user's
        own robot (read by the scenario loader, ``config.from_raw``; not with ``robot``): then
        ``scenario``'s ``[plant] mjcf`` is set to it, or without ``scenario`` the environment runs
        the test trajectory from home (``USER_REFERENCE``: a figure-eight within 95 mm of home,
        every sample checked against the robot's workspace; a one-line error where it leaves it).
    window : int
        Reference samples N in the observation, >= 1.
    residual_on : str, optional
        A controller (a label or name of the scenario's, with its parameters, or any controller
        name): the action is added to its drive inputs.
    tracking_weight : float
        Weight of the tracking error |e_xz| in the reward [1/mm], >= 0.
    orientation_weight : float
        Weight of the orientation error |e_phi| [1/mrad], >= 0 (platforms that turn).
    internal_weight : float
        Weight of the internal force |u_int| [1/N or 1/(N m)], >= 0.
    duration : float, optional
        Simulated time of an episode [s] (default: the scenario's).
    abort_error : float, optional
        Tracking error that ends an episode [m] (default: the scenario's ``[timing].abort_error``).
    render_mode : {"rgb_array"}, optional
        ``render()`` returns an image (height, width, 3) of uint8 from the camera ``front``.
    width, height : int
        The image's size [pixels].
    output_site : str, optional
        With a user's ``mjcf``: the site whose coordinates are the outputs (``[plant]
        output_site``; default the file's platform joints).
    outputs : list of str, optional
        With a user's ``mjcf``: the outputs among x, y, z [m] and phi [rad] (``[plant] outputs``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 500}

    def __init__(self, robot: str | None = None, scenario: str | Path | None = None, mjcf: str | Path | None = None,
                 window: int = 10, residual_on: str | None = None, tracking_weight: float = 1.0,
                 orientation_weight: float = 1.0, internal_weight: float = 0.01, duration: float | None = None,
                 abort_error: float | None = None, render_mode: str | None = None, width: int = 480,
                 height: int = 360, output_site: str | None = None,
                 outputs: list[str] | tuple[str, ...] | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ParameterError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                                 f"got {render_mode!r}")
        self.weights = (_weight("tracking_weight", tracking_weight, "mm"),
                        _weight("orientation_weight", orientation_weight, "mrad"),
                        _weight("internal_weight", internal_weight, "N or N m"))
        window = check_window(window)  # a bad window fails before anything is planned
        scn = _load_scenario(robot, scenario, mjcf, output_site, outputs)
        self._entry = _residual_entry(scn, residual_on) if residual_on else None
        if self._entry is not None:
            controller_factory(self._entry["name"], base=scn.path.parent)  # an unknown name, before the planning
        self.prepared = _prepare(dataclasses.replace(scn, controllers=[self._entry] if self._entry else []), duration,
                                 own_reference=scenario is None and scn.robot.source is not None)
        self.scenario, self.nominal, self.ts = self.prepared.scenario, self.prepared.nominal, scn.timing["ts"]
        label = self._entry["label"] if self._entry else "policy"
        options = runner.loop_options(self.prepared, label)
        if abort_error is not None:
            options = dataclasses.replace(options, abort_error=abort_error)  # checked by LoopOptions
        self._options = dataclasses.replace(options, log=False, diagnostics=False)
        self.layout = ObservationLayout(int(self.nominal.n_drives), int(self.nominal.n_outputs), window)
        self._observation = Observation(self.layout, self.ts)
        self._base = self.prepared.built.get(label) if self._entry else None
        self.horizon = max(self.layout.window, int(getattr(self._base, "horizon", 1)))
        prep = self.prepared
        self._plant = runner.new_plant(prep)
        self._where = robot_mod.platform_coordinates(self._plant)[:2]
        units = tuple(self.nominal.output_units)
        self._metre = [i for i, u in enumerate(units) if u == "m"]
        self._radian = [i for i, u in enumerate(units) if u == "rad"]
        limit = np.asarray(self._plant.force_limit, dtype=np.float64)
        self.action_space = spaces.Box(-limit, limit, dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.layout.size,), dtype=np.float64)
        self.render_mode, self._size = render_mode, (int(height), int(width))
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.ts, 9)}
        self._renderer: Any = None
        self._stepper: closed_loop.LoopStepper | None = None
        self._ended, self._last_obs = True, np.zeros(self.layout.size)

    # ------------------------------------------------------------------------------ episodes
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode: a fresh plant at w(0) (its sensor noise from ``seed``, or from a
        seed drawn from the environment's generator), a fresh nominal model and base controller
        (an episode does not depend on those before it)."""
        super().reset(seed=seed)
        noise_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        prep = self.prepared
        # Fresh models each episode: a generic model's warm starts keep no trace of the episodes before.
        plant_model, own_model, nominal = runner.build_models(prep.scenario)
        fresh = dataclasses.replace(prep, plant_model=plant_model, own_model=own_model, nominal=nominal, plant=None,
                                    effects=runner.plant_effects(prep.scenario, noise_seed))
        self._plant = runner.new_plant(fresh)
        self._plant.reset(prep.reference[0][0])
        if self._entry is not None:
            self._base = runner.make_controller(prep.scenario, self._entry, nominal)
        self._stepper = closed_loop.LoopStepper(self._plant, prep.reference, prep.steps, self._options, self.horizon,
                                                self._base)
        self._observation.reset()
        self._ended = False
        self._last_obs = self._observe()
        return self._last_obs.copy(), {"k": 0, "t": 0.0, "noise_seed": noise_seed}

    def _observe(self) -> np.ndarray:
        """Begin the stepper's next step (its events, its window), measure, and observe."""
        window = self._stepper.begin()
        return self._observation(self._stepper.measure(), window)

    def _final_observation(self) -> np.ndarray:
        """The observation at the end of an episode (nothing more is applied); the last one if
        the sensors cannot read the state (an unstable plant)."""
        k = int(round(self._plant.time / self.ts))
        try:
            return self._observation(self._plant.measure(), self._stepper.reference_window(k))
        except SlidingStarError:
            return self._last_obs.copy()

    def _action(self, action: Any) -> np.ndarray:
        """The action as drive inputs (nu,): ValueError for a wrong shape or a value not finite."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be {self.action_space.shape[0]} drive inputs, got {action!r}") from None
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} (drive inputs [N or N m]), "
                             f"got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return a

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One control period Ts with the drive inputs ``action`` (or the residual on the base
        controller's)."""
        if self._ended or self._stepper is None:
            raise gymnasium.error.ResetNeeded("the episode has ended (or not begun): call reset() before step()")
        a, stepper = self._action(action), self._stepper
        k, seen = stepper.k, len(stepper.events)
        info: dict[str, Any] = {"k": k, "t": (k + 1) * self.ts}
        u = a
        if self._base is not None:
            try:
                base = np.asarray(self._base.control(k, stepper.measurement,
                                                     base_window(stepper.window, self._base.horizon)), dtype=float)
                u = base + a
            except (Exception, SystemExit) as exc:  # the base controller failed: the episode ends, as a run
                stepper.stop(exc)
                return self._end(info, seen, terminated=True, stepped=False)
            info["base_command"] = base.copy()
        t_before = self._plant.time
        if not stepper.advance(u):
            return self._end(info, seen, terminated=True, stepped=self._plant.time > t_before)
        if stepper.k >= stepper.steps:
            return self._end(info, seen, terminated=False, stepped=True)
        reward = self._reward(info, stepped=True)
        self._last_obs = self._observe()
        info.update(status=stepper.status, events=list(stepper.events[seen:]))
        return self._last_obs.copy(), reward, False, False, info

    def _end(self, info: dict, seen: int, terminated: bool, stepped: bool) -> tuple[np.ndarray, float, bool, bool, dict]:
        """The last transition of an episode: terminated (the run stopped) or truncated (its end)."""
        self._ended = True
        reward = self._reward(info, stepped)
        self._last_obs = self._final_observation()
        info.update(status=self._stepper.status, events=list(self._stepper.events[seen:]))
        return self._last_obs.copy(), reward, terminated, not terminated, info

    def _reward(self, info: dict, stepped: bool) -> float:
        """The reward of the step (fills ``info``): minus the weighted tracking error after it and
        the internal force of the drive inputs applied (none if the plant did not step)."""
        plant, stepper, (address, offset) = self._plant, self._stepper, self._where
        ref = self.prepared.reference[0]
        k_now = int(round(plant.time / self.ts))
        y = np.asarray(plant.data.qpos[address] + offset, dtype=float)
        w = ref[min(k_now, ref.shape[0] - 1)]
        error = w - y if np.isfinite(y).all() else np.full_like(y, np.inf)
        internal = self._internal_force(stepper.log.qpos[0], stepper.log.force[0]) if stepped else 0.0
        if stepped:
            info.update(command=stepper.log.command[0].copy(), force=stepper.log.force[0].copy())
        info.update(position=y, reference=w.copy(), error=error, internal_force=internal)
        wt, wo, wi = self.weights
        e_xz = float(np.linalg.norm(error[self._metre])) * 1e3
        e_phi = float(np.linalg.norm(error[self._radian])) * 1e3 if self._radian else 0.0
        cost = wt * e_xz + (wo * e_phi if wo else 0.0) + wi * abs(internal)
        return -cost if math.isfinite(cost) else -1e12

    def _internal_force(self, qpos: np.ndarray, force: np.ndarray) -> float:
        """The internal part of the applied drive inputs at the configuration where they start
        acting [N or N m], with the plant's true geometry (as ``runner``'s metrics)."""
        if not np.isfinite(qpos).all():
            return 0.0
        if self._plant.geometry is not None:  # a closed-form true model
            address, offset = self._where
            y = (qpos[address] + offset)[None, :]
            return float(kin.null_directions(self._plant.geometry, y)[0] @ force)
        return float(metrics_mod.internal_force_series(self._plant.true_model, qpos[None, :], force[None, :])[0])

    # ------------------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """The scene from the camera ``front`` (height, width, 3) uint8 (``render_mode="rgb_array"``).

        Raises
        ------
        RuntimeError
            No OpenGL context (one line: set ``MUJOCO_GL=egl`` or ``osmesa`` before importing).
        """
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: make the environment with render_mode='rgb_array'")
            return None
        model = self._plant.model
        if self._renderer is None or self._renderer_model is not model:
            self.close()
            try:
                self._renderer = mujoco.Renderer(model, *self._size)
            except Exception as exc:  # no OpenGL context: say how to get one, in one line
                reason = (str(exc).strip().splitlines() or [""])[0]
                raise RuntimeError(f"rendering needs an OpenGL context: set MUJOCO_GL=egl (or osmesa) before "
                                   f"importing mujoco on a machine without a display ({type(exc).__name__}: "
                                   f"{reason})") from None
            self._renderer_model = model
            self._camera = "front" if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0 else -1
        self._renderer.update_scene(self._plant.data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        """Free the renderer (if any); may be called again."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
