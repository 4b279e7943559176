"""The learning environment ``SlidingStar-v0`` (``scenarios.gym_env``) and the policy controller
(``controllers.policy``).

Stated tolerances: the environment with a zero residual on a controller runs the runner's steps
bit for bit (the same stepper: forces, positions, measurements equal exactly), and so does a
policy run as a controller against the same policy in the environment; a seeded reset repeats
an episode exactly; the reward equals minus the weighted error and internal force computed here
independently (``RobotModel.internal_force``) to 1e-9 relative; Gymnasium's checker passes for
every robot with only its advisory warnings (a Box action space not normalised to [-1, 1], an
observation space without bounds). Short scenarios (a 2 cm move) keep the file under 30 s.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gym_policies  # the policies the scenarios below name ("gym_policies:NAME"): the same objects
import own_robot  # the 3-RR written for the tests
import sliding_star  # noqa: F401  (registers SlidingStar-v0)
from sliding_star import planners
from sliding_star.controllers.policy import ObservationLayout, PolicyController
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.scenarios import api, config, gym_env, runner
from sliding_star.scenarios import robot as robot_mod
from sliding_star.scenarios.schema import ScenarioError

ROBOTS = robot_mod.robot_names()  # every robot of the family (sliding-star robots)
RR3 = Path(__file__).resolve().parents[1] / "examples" / "own_robot" / "rr3.xml"
ADVISORY = ("we recommend using a symmetric and normalized space", "minimum value is -infinity",
            "maximum value is infinity")


def _scenario(tmp_path: Path, robot: str, extra: str = "", controllers: str = 'name = "gpc-full"') -> Path:
    """A short scenario of ``robot``: a 2 cm move in its own coordinates (and a turn where it turns), then a hold."""
    move = {"x": 0.02, "y": 0.01, "z": 0.01, "phi": 0.05}  # [m], [rad]
    names = robot_mod.robot(robot).output_names
    start, end = str([0.0] * len(names)), str([move[n] for n in names])
    path = tmp_path / f"{robot}_short.toml"
    path.write_text(f'[plant]\nrobot = "{robot}"\n\n[reference]\nplanner = "point_to_point"\nstart = {start}\n'
                    f'end = {end}\n\n[timing]\nhold = 0.05\n\n{extra}\n[[controllers]]\n{controllers}\n',
                    encoding="utf-8")
    return path


def _episode(env: gymnasium.Env, act, seed: int) -> tuple[list, list]:
    """Run one episode with ``act(obs)``; the observations and the infos."""
    obs, info = env.reset(seed=seed)
    observations, infos, done = [obs], [info], False
    while not done:
        obs, _, terminated, truncated, info = env.step(act(obs))
        observations.append(obs)
        infos.append(info)
        done = terminated or truncated
    return observations, infos


# ------------------------------------------------------------------------------- registration
def test_importing_the_package_registers_the_id_without_importing_the_environment():
    code = ("import sys, sliding_star, gymnasium; spec = gymnasium.spec('SlidingStar-v0'); "
            "print(spec.entry_point, 'sliding_star.scenarios.gym_env' in sys.modules, "
            "'sliding_star.scenarios.runner' in sys.modules, 'sliding_star.controllers' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["sliding_star.scenarios.gym_env:SlidingStarEnv", "False", "False", "False"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_make_by_robot_runs_its_default_scenario(robot):
    env = gymnasium.make("SlidingStar-v0", robot=robot, duration=0.01)
    base = env.unwrapped
    assert base.scenario.name == gym_env.default_scenario(robot) and base.scenario.plant["robot"] == robot
    nu, k = base.nominal.n_drives, base.nominal.n_outputs
    assert env.observation_space.shape == (2 * nu + 2 * k + 3 * 10 * k,)
    np.testing.assert_array_equal(env.action_space.high, base._plant.force_limit)
    np.testing.assert_array_equal(env.action_space.low, -base._plant.force_limit)
    obs, _ = env.reset(seed=0)
    s = base.layout.slices()
    np.testing.assert_array_equal(obs[s["w"]].reshape(10, k), base.prepared.reference[0][1:11])  # w(1) ... w(10)
    np.testing.assert_array_equal(obs[s["q_dot"]], np.zeros(nu))  # runs start at rest: zero at k = 0


# -------------------------------------------------------------------------------- the checker
@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_passes_gymnasiums_checker(tmp_path, robot):
    env = gymnasium.make("SlidingStar-v0", scenario=str(_scenario(tmp_path, robot)), duration=0.05)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)  # rendering: below, in a process with a GL backend
    messages = [str(w.message) for w in caught]
    assert all(any(a in m for a in ADVISORY) for m in messages), messages


_RENDER = """
import sys, numpy as np, gymnasium, sliding_star
from gymnasium.utils.env_checker import check_env
for i, path in enumerate(sys.argv[1:]):
    env = gymnasium.make("SlidingStar-v0", scenario=path, duration=0.02, render_mode="rgb_array", width=64, height=48)
    if i == 0:
        check_env(env.unwrapped)  # its render checks too (a second renderer: one robot is enough)
    env.reset(seed=0)
    img = env.render()
    print(img.shape, img.dtype, int(img.std() > 5))
    env.close()
    env.close()
"""


def test_rgb_array_rendering_headless(tmp_path):
    """``render()`` gives an image of every robot; Gymnasium's render checks pass. Headless: the
    first GL backend of egl, osmesa that makes a context here (skipped if neither does)."""
    files = [str(_scenario(tmp_path, robot)) for robot in ROBOTS]
    for backend in ("egl", "osmesa"):
        out = subprocess.run([sys.executable, "-c", _RENDER, *files], env={**os.environ, "MUJOCO_GL": backend},
                             capture_output=True, text=True)
        if "rendering needs an OpenGL context" not in out.stderr:
            break
    else:
        pytest.skip("no headless OpenGL backend here: neither MUJOCO_GL=egl nor MUJOCO_GL=osmesa makes a context")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split("\n")[:3] == ["(48, 64, 3) uint8 1"] * 3


# --------------------------------------------------------------------- the runner's steps exactly
_EVENTS = "[sensors]\nnoise = 2e-6\n\n[disturbance]\nforce = [30.0, -20.0]\nstart = 0.02\nlength = 0.04\n\n" \
          "[fault]\ndrive = 2\ntime = 0.1\nkind = \"stuck\"\n"


@pytest.mark.parametrize("robot", ROBOTS)
def test_zero_residual_on_a_controller_runs_the_runners_steps(tmp_path, robot):
    """Noise, a disturbance pulse and a drive fault: the same forces and positions bit for bit."""
    path = _scenario(tmp_path, robot, _EVENTS, 'name = "gpc-incremental"\nn = 10')
    scn = config.load(path)
    prep = runner.prepare(scn)
    run = runner.run_controller(prep, prep.controllers[0])
    env = gymnasium.make("SlidingStar-v0", scenario=str(path), residual_on="gpc-incremental")
    _, infos = _episode(env, lambda obs: np.zeros(env.action_space.shape), seed=scn.seed)
    steps = infos[1:]
    assert run.status == "ok" and steps[-1]["status"] == "ok" and len(steps) == len(run.force) == prep.steps
    np.testing.assert_array_equal(np.array([i["force"] for i in steps]), run.force)
    np.testing.assert_array_equal(np.array([i["position"] for i in steps[:-1]]), run.position[1:])
    events = [text for i in steps for _, text in i["events"]]
    assert [text for _, text in run.events] == events and any("drive2" in e for e in events)


def test_a_policy_as_a_controller_runs_as_in_the_environment(tmp_path):
    """The built-in ``policy`` with "gym_policies:toward_reference": the runner's forces equal
    the environment's driven by the same callable; its row is in the metrics beside GPC's."""
    path = _scenario(tmp_path, "sliding_star", "[sensors]\nnoise = 2e-6\n",
                     'name = "policy"\nlabel = "pd-policy"\npolicy = "gym_policies:toward_reference"\n\n'
                     '[[controllers]]\nname = "gpc-full"')
    result = api.run(path)
    run = result["pd-policy"]
    assert run.status == "ok" and set(result.metrics) == {"pd-policy", "gpc-full"}
    assert result.metrics["pd-policy"]["rms_error_mm"] < 1.0  # a 2 cm move tracked, not lost
    env = gymnasium.make("SlidingStar-v0", scenario=str(path))
    _, infos = _episode(env, gym_policies.toward_reference, seed=config.load(path).seed)
    np.testing.assert_array_equal(np.array([i["force"] for i in infos[1:]]), run.force)
    assert gym_policies.toward_reference.resets >= 1  # its reset() called per run


def test_a_residual_policy_on_gpc_is_gpc_when_zero_and_sweeps(tmp_path):
    path = _scenario(tmp_path, "sliding_star", controllers='name = "gpc-full"\n\n[[controllers]]\nname = "policy"\n'
                     'label = "residual"\npolicy = "gym_policies:zero"\nresidual_on = "gpc-full"')
    result = api.run(path)
    np.testing.assert_array_equal(result["residual"].force, result["gpc-full"].force)
    swept = api.run(path, {"controllers.residual.window": 3}, controllers=["residual"])
    np.testing.assert_array_equal(swept["residual"].force, result["gpc-full"].force)  # the window: observation only


# ---------------------------------------------------------------------------- episodes, reward
def test_a_seeded_reset_repeats_the_episode_and_another_seed_changes_the_noise(tmp_path):
    env = gymnasium.make("SlidingStar-v0", scenario=str(_scenario(tmp_path, "star4", "[sensors]\nnoise = 1e-5\n")),
                         residual_on="gpc-full", duration=0.04)
    zero = np.zeros(env.action_space.shape)
    a, b, c = (np.array(_episode(env, lambda obs: zero, seed=s)[0]) for s in (7, 7, 8))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a[:, :4] - c[:, :4]).max() > 1e-6  # the encoders read other noise
    _, first = env.reset(seed=7)
    _, drawn = env.reset()
    assert first["noise_seed"] == 7 and drawn["noise_seed"] != 7


def test_reward_is_minus_the_weighted_error_and_internal_force(tmp_path):
    weights = dict(tracking_weight=2.0, internal_weight=0.5)
    env = gymnasium.make("SlidingStar-v0", scenario=str(_scenario(tmp_path, "sliding_star")), duration=0.03, **weights)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(3)
    base = env.unwrapped
    for _ in range(10):
        qpos = base._plant.data.qpos.copy()
        u = base._plant.saturate(np.array([10.0, -40.0, 25.0]) + rng.normal(0.0, 30.0, 3))
        obs, reward, *_, info = env.step(u)
        g = base._plant.geometry
        y_start = qpos[g.qadr_platform] + g.platform_offset
        internal = np.linalg.norm(RobotModel(g).internal_force(y_start, u))  # independently of the environment
        y_next = base._plant.platform_position()
        error = np.linalg.norm(info["reference"] - y_next) * 1e3  # [mm]
        assert abs(abs(info["internal_force"]) - internal) <= 1e-9 * max(internal, 1.0)
        expected = -(2.0 * error + 0.5 * internal)
        assert abs(reward - expected) <= 1e-9 * abs(expected)


def test_the_abort_error_terminates_and_the_scenarios_end_truncates(tmp_path):
    path = str(_scenario(tmp_path, "sliding_star"))
    env = gymnasium.make("SlidingStar-v0", scenario=path, abort_error=0.001)
    _, infos = _episode(env, lambda obs: np.zeros(3), seed=0)  # no force: the platform falls
    assert "abort_error 1.0 mm" in infos[-1]["status"] and len(infos) < 100
    env = gymnasium.make("SlidingStar-v0", scenario=path, residual_on="gpc-full", duration=0.02)
    obs, reward, terminated, truncated, info = None, 0.0, False, False, {}
    env.reset(seed=0)
    for k in range(10):
        obs, reward, terminated, truncated, info = env.step(np.zeros(3))
    assert (terminated, truncated, info["status"]) == (False, True, "ok")
    with pytest.raises(gymnasium.error.ResetNeeded, match="reset"):
        env.unwrapped.step(np.zeros(3))


# --------------------------------------------------------------------------------- bad input
def test_bad_actions_raise_value_error_naming_the_shape(tmp_path):
    env = gymnasium.make("SlidingStar-v0", scenario=str(_scenario(tmp_path, "star4")), duration=0.02)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(4,\).*got shape \(3,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="4 drive inputs"):
        env.step("push")


@pytest.mark.parametrize("kwargs, match", [
    ({"robot": "hexapod"}, "unknown robot 'hexapod'; known: sliding_star, star4, rotary_platform"),
    ({"scenario": "paper_experimen"}, "paper_experimen: no such scenario"),
    ({"robot": "star4", "scenario": "paper_experiment"}, "runs robot 'sliding_star', not 'star4'"),
    ({"robot": "star4", "mjcf": "x.xml"}, "only Sliding Star runs an MJCF file"),
    ({"robot": "sliding_star", "mjcf": str(RR3), "output_site": "tool", "outputs": ["x", "z"]},
     "not a Sliding Star file but a robot of its own; leave out robot="),
    ({"output_site": "tool"}, "output_site=: a user's MJCF file's keys; give the file as mjcf=PATH"),
    ({"mjcf": str(RR3), "output_site": "nowhere", "outputs": ["x", "z"]}, "the file has no site of that name"),
    ({"mjcf": str(RR3)}, "no platform joint"),
    ({"mjcf": "missing.xml"}, "MJCF file .* not found"),
    ({"residual_on": "gcp"}, "unknown controller 'gcp'"),
    ({"tracking_weight": -1.0}, "tracking_weight must be a finite number >= 0 per mm"),
    ({"window": 0}, "window must be a whole number"),
    ({"render_mode": "depth_array"}, "render_mode must be one of"),
])
def test_bad_arguments_are_one_line_errors(kwargs, match):
    with pytest.raises((ScenarioError, ParameterError), match=match) as exc, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium's own warning of a render mode not declared
        gymnasium.make("SlidingStar-v0", **{"duration": 0.01, **kwargs})
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("policy, match", [
    ("gym_policies", "expected 'package.module:name'"),
    ("no_such_module:f", "module 'no_such_module' not found"),
    ("gym_policies:nothing", "has no 'nothing'"),
    ("gym_policies:not_callable", "is not callable"),
])
def test_bad_policy_names_are_one_line_errors(policy, match):
    with pytest.raises(ParameterError, match=match) as exc:
        PolicyController(policy)
    assert "\n" not in str(exc.value)


def test_a_policy_of_the_wrong_shape_stops_its_run_naming_it(tmp_path):
    path = _scenario(tmp_path, "sliding_star", controllers='name = "policy"\npolicy = "gym_policies:wrong_shape"')
    result = api.run(path)
    assert "policy 'gym_policies:wrong_shape' returned shape (2,), expected (3,)" in result["policy"].status


def test_the_observation_layout():
    layout = ObservationLayout(4, 3, 5)
    s = layout.slices()
    assert layout.size == 2 * 4 + 2 * 3 + 3 * 5 * 3 and s["y"] == slice(8, 11) and s["w_ddot"].stop == layout.size
    units = layout.units(("N m",) * 4, ("m", "m", "rad"))
    assert units["q"] == "rad" and units["w"] == "m, rad" and units["w_ddot"] == "m/s^2, rad/s^2"


def test_the_examples_linear_policy_tracks_as_documented():
    """examples/linear_policy.toml with its stored weights: docs/learning.md's row, to 1 %."""
    path = Path(__file__).resolve().parents[1] / "examples" / "linear_policy.toml"
    m = api.run(path, controllers=["linear-policy"]).metrics["linear-policy"]
    assert m["status"] == "ok"
    assert m["rms_error_mm"] == pytest.approx(0.004785, rel=0.01)
    assert m["internal_force_rms_N"] == pytest.approx(0.6559, rel=0.01)


# ------------------------------------------------------------------------- a user's own MJCF
def _user_env_kwargs(tmp_path: Path, which: str) -> dict:
    """``gymnasium.make`` arguments of a user's robot: the example rr3 (its site ``tool``), the
    tests' 3-RR with the output as a site, or as the platform joints (no output keyword)."""
    if which == "rr3":
        return {"mjcf": str(RR3), "output_site": "tool", "outputs": ["x", "z"]}
    if which == "three_rr_site":
        return {"mjcf": str(own_robot.write(tmp_path, site=True)), "output_site": "tool", "outputs": ("x", "z")}
    return {"mjcf": str(own_robot.write(tmp_path, site=False))}


USERS = ("rr3", "three_rr_site", "three_rr_joints")


@pytest.mark.parametrize("which", USERS)
def test_a_users_mjcf_passes_gymnasiums_checker(tmp_path, which):
    """The file read by the scenario loader (its record, its drives and outputs), the test
    trajectory from home as its reference, Gymnasium's checker with its advisory warnings only."""
    env = gymnasium.make("SlidingStar-v0", duration=0.05, **_user_env_kwargs(tmp_path, which))
    base = env.unwrapped
    assert base.scenario.robot.source is not None and base.scenario.plant["mjcf"] == str(base.scenario.robot.source)
    assert base.nominal.n_drives == 3 and tuple(base.nominal.output_names) == ("x", "z")
    assert env.observation_space.shape == (2 * 3 + 2 * 2 + 3 * 10 * 2,)
    np.testing.assert_array_equal(env.action_space.high, np.full(3, 30.0))  # the files' ctrlrange [N m]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(base, skip_render_check=True)
    messages = [str(w.message) for w in caught]
    assert all(any(a in m for a in ADVISORY) for m in messages), messages


@pytest.mark.parametrize("which", ("rr3", "three_rr_joints"))
def test_a_users_default_reference_is_the_test_trajectory_inside_its_workspace(tmp_path, which):
    """Every sample of the default reference is the test trajectory's (a figure-eight within
    95 mm of home) and inside the nominal model's workspace; incremental GPC tracks it on rr3 to
    0.05 mm (the whole episode: 2007 steps, the figure-eight then its hold)."""
    env = gymnasium.make("SlidingStar-v0", residual_on="gpc-incremental", **_user_env_kwargs(tmp_path, which))
    base = env.unwrapped
    position = base.prepared.reference[0]
    figure = planners.test_trajectory(base.ts).position
    np.testing.assert_array_equal(position, figure)
    assert np.abs(position).max() <= 0.095 + 1e-12
    for y in position[::10]:
        base.nominal.check_workspace(y, "sample")  # raises outside the workspace
    if which != "rr3":
        return  # one episode is enough (the tests' 3-RR tracks as well)
    _, infos = _episode(env, lambda obs: np.zeros(3), seed=0)
    errors = np.array([np.linalg.norm(i["error"]) for i in infos[1:]])
    assert infos[-1]["status"] == "ok" and len(infos) - 1 == base.prepared.steps
    assert errors.max() < 5e-5, errors.max()


def test_a_users_environment_repeats_a_seeded_episode_and_refuses_a_wrong_action(tmp_path):
    """A scenario with sensor noise and ``mjcf=`` (its [plant] mjcf set to the tests' 3-RR): a
    seeded reset repeats the episode exactly, another seed changes the noise; a wrong-shape
    action is the ValueError of the other robots."""
    kwargs = _user_env_kwargs(tmp_path, "three_rr_site")
    scenario = own_robot.scenario(tmp_path, RR3, extra="", name="noisy.toml")  # rr3's file, replaced below
    scenario.write_text(scenario.read_text().replace("[reference]", "[sensors]\nnoise = 1e-5\n\n[reference]"))
    env = gymnasium.make("SlidingStar-v0", scenario=str(scenario), mjcf=kwargs["mjcf"], residual_on="gpc-incremental",
                         duration=0.04)
    base = env.unwrapped
    assert base.scenario.plant["mjcf"] == kwargs["mjcf"] and base.scenario.robot.name == "three_rr"
    assert base.scenario.sensors["noise"] == 1e-5 and tuple(base.scenario.plant["outputs"]) == ("x", "z")
    zero = np.zeros(3)
    a, b, c = (np.array(_episode(env, lambda obs: zero, seed=s)[0]) for s in (7, 7, 8))
    assert a.shape == (21, base.layout.size)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a[:, :3] - c[:, :3]).max() > 1e-6  # the encoders read other noise
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(3,\) \(drive inputs \[N or N m\]\), got shape \(4,\)"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.inf, 0.0]))
    with pytest.raises(ValueError, match="3 drive inputs"):
        env.step("push")


def test_a_sliding_star_file_replaces_the_scenarios_mjcf_as_before():
    """A Sliding Star-contract file: the default scenario with only its [plant].mjcf replaced."""
    path = Path(__file__).resolve().parents[1] / "mjcf" / "sliding_star.xml"
    env = gymnasium.make("SlidingStar-v0", mjcf=str(path), duration=0.01)
    scn, shipped = env.unwrapped.scenario, config.load("paper_experiment")
    assert scn.name == "paper_experiment" and scn.robot.source is None
    assert scn.plant == {**shipped.plant, "mjcf": str(path)} and scn.reference == shipped.reference


def test_a_default_reference_outside_the_workspace_says_how_to_give_another(monkeypatch):
    monkeypatch.setattr(gym_env, "USER_REFERENCE", {"planner": "point_to_point", "end": [0.5, 0.5]})
    with pytest.raises(ScenarioError, match=r"outside the workspace.*give scenario=FILE.toml") as exc:
        gymnasium.make("SlidingStar-v0", **_user_env_kwargs(None, "rr3"))
    assert "\n" not in str(exc.value)
