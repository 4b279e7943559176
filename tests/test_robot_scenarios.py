"""Scenarios of any robot of the family: ``[plant] robot``, positions with the platform's
coordinates, ``sliding-star robots``, the reference columns (x, z, phi) and the generic runner
and metrics (against independent computations from the logged series)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sliding_star.planners import kinematic, paths
from sliding_star.robots import registry
from sliding_star.scenarios import api, budget, cli, config, references, runner
from sliding_star.scenarios import metrics as metrics_mod
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.plant.plant import FORCE_CONSTANT, WINDING_RESISTANCE
from sliding_star.builders.generators import build_model


CONTROLLER = '[[controllers]]\nname = "robot_plant:make_preload_pd"\n'


def _load(tmp_path: Path, text: str) -> config.Scenario:
    path = tmp_path / "s.toml"
    path.write_text(text + ("" if "[[controllers]]" in text else CONTROLLER))
    return config.load(path)


def _refused(tmp_path: Path, text: str) -> str:
    with pytest.raises(ScenarioError) as exc:
        _load(tmp_path, text)
    message = str(exc.value)
    assert "\n" not in message
    return message


# ------------------------------------------------------------------------------ configuration
def test_robot_defaults_to_sliding_star_and_unknown_names_the_known(tmp_path):
    assert _load(tmp_path, "").plant["robot"] == "sliding_star"
    message = _refused(tmp_path, '[plant]\nrobot = "star5"\n')
    assert "[plant].robot" in message and "sliding_star, star4, rotary_platform" in message
    assert "did you mean 'star4'" in message


def test_keys_of_other_robots_are_refused(tmp_path):
    message = _refused(tmp_path, '[plant]\nrobot = "star4"\nmjcf = "other.xml"\n')
    star4 = registry.info("star4")
    assert f"[plant].mjcf: applies to robot 'sliding_star', a user's MJCF file only, not to robot 'star4' (its keys: " \
           f"{', '.join(star4.plant_keys)})" in message
    assert "[plant].carriage_mass_scale: applies to robot 'sliding_star', 'star4', 'delta4' only, not to robot " \
           "'rotary_platform'" in _refused(tmp_path, '[plant]\nrobot = "rotary_platform"\ncarriage_mass_scale = 2.0\n')
    assert "[plant].motor_inertia" in _refused(tmp_path, '[plant]\nmotor_inertia = 0.001\n')
    # defaults written out (a resolved scenario) and the keys of every robot are accepted
    scn = _load(tmp_path, '[plant]\nrobot = "star4"\npayload = 0.5\nplatform_mass_scale = 2.0\nmotor_inertia = 0.002\n'
                'arm_length_delta = [0, 0, 0, 0]\nbacklash = [0.001, 0, 0, 0.001]\nlugre_static = [3, 3, 3, 3]\n'
                'lugre_coulomb = [2, 2, 2, 2]\n[sensors]\nencoder = "motor"\n')
    assert scn.plant["payload"] == 0.5 and scn.plant["backlash"] == (0.001, 0.0, 0.0, 0.001)


def test_per_drive_keys_have_one_value_per_drive(tmp_path):
    assert ("[plant].viscous_friction: robot 'sliding_star' has 3 drives, got 2 values"
            in _refused(tmp_path, "[plant]\nviscous_friction = [1.0, 2.0]\n"))
    for key in ("coulomb_friction", "hysteresis_friction", "lugre_static", "lugre_stiffness", "backlash"):
        value = config.PLANT.key(key).default[0]
        assert f"[plant].{key}: robot 'star4' has 4 drives, got 3 values" in _refused(
            tmp_path, f'[plant]\nrobot = "star4"\n{key} = [{value}, {value}, {value}]\n')
    assert "[plant].lugre_coulomb: robot 'rotary_platform' has 4 drives, got 5 values" in _refused(
        tmp_path, '[plant]\nrobot = "rotary_platform"\nlugre_coulomb = [0.0, 0.0, 0.0, 0.0, 0.0]\n')
    assert _load(tmp_path, '[plant]\nrobot = "star4"\n').plant["arm_length_delta"] == (0.0,) * 4
    assert _load(tmp_path, "[plant]\narm_length_delta = [0.001, 0, 0]\n").plant["arm_length_delta"] == (0.001, 0.0, 0.0)


def test_faulty_drive_is_checked_against_the_robots_drives(tmp_path):
    assert "beyond the 3 drives of robot 'sliding_star'" in _refused(tmp_path, "[fault]\ndrive = 4\ntime = 1.0\n")
    scn = _load(tmp_path, '[plant]\nrobot = "star4"\n[fault]\ndrive = 4\ntime = 1.0\n')
    assert scn.fault["drive"] == 4


@pytest.mark.parametrize("text, expected", [
    ('[plant]\nrobot = "rotary_platform"\n[reference]\nplanner = "point_to_point"\nstart = [0.0, 0.0]\n',
     "[reference].start: robot 'rotary_platform' has a 3-DOF platform: expected 3 coordinates (x, z [m], phi [rad]), got 2"),
    ('[reference]\nplanner = "hold"\nposition = [0.0, 0.0, 0.1]\n',
     "[reference].position: robot 'sliding_star' has a 2-DOF platform: expected 2 coordinates (x, z [m]), got 3"),
    ('[reference]\nplanner = "curve_based"\nend = [0.05]\n', "[reference].end: expected a list of 2 numbers"),
    ('[plant]\nrobot = "rotary_platform"\n[reference]\nplanner = "hold"\nposition = [0.0, 0.0, 4.0]\n',
     "phi = 4 rad is out of range [-pi, pi]"),
    ('[reference]\nphi_end = 0.3\n', "[reference].phi_end: robot 'sliding_star' has a 2-DOF platform (x, z)"),
    ('[plant]\nrobot = "rotary_platform"\n[reference]\nplanner = "range_space"\n',
     "'range_space' plans (x, z) only; robot 'rotary_platform' has a 3-DOF platform"),
])
def test_position_keys_have_the_platforms_coordinates(tmp_path, text, expected):
    assert expected in _refused(tmp_path, text)


def test_default_positions_get_phi_zero_on_a_3dof_platform(tmp_path):
    scn = _load(tmp_path, '[plant]\nrobot = "rotary_platform"\n[reference]\nplanner = "point_to_point"\n'
                'end = [0.03, 0.02, 0.3]\n')
    assert scn.reference["start"] == (0.0, 0.0, 0.0) and scn.reference["end"] == (0.03, 0.02, 0.3)


# ------------------------------------------------------------------------------- robots command
def test_robots_command_json_and_table(capsys):
    assert cli.main(["robots", "--format", "json"]) == 0
    records = json.loads(capsys.readouterr().out)
    by_name = {r["name"]: r for r in records}
    assert set(by_name) == {"sliding_star", "star4", "rotary_platform", "delta4"}
    for name, r in by_name.items():
        assert set(r) >= {"name", "drives", "dof", "description", "outputs", "drive_units"}
        gm = GenericModel(build_model(name), name)  # MuJoCo's nv - rank Phi_s = the record's count
        assert (r["dof"], r["drives"]) == (gm.degrees_of_freedom(), gm.n_drives)
        assert r["default_scenario"] in config.shipped_names() and "robot" in r["plant_keys"]
        assert len(r["outputs"]) == r["dof"] and len(r["drive_units"]) == r["drives"]
    assert (by_name["star4"]["drives"], by_name["star4"]["dof"]) == (4, 2)
    assert by_name["rotary_platform"]["outputs"] == ["x", "z", "phi"]
    assert set(by_name["rotary_platform"]["drive_units"]) == {"N m"}
    assert (by_name["delta4"]["drives"], by_name["delta4"]["outputs"]) == (4, ["x", "y", "z"])
    assert cli.main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["robot", "drives", "dof"]
    assert lines[3].split()[:4] == ["rotary_platform", "4", "3", "x,"]


# ------------------------------------------------------------------------------- reference columns
def test_platform_columns_carry_the_orientation():
    traj = kinematic.plan_kinematic(paths.Line((0.0, 0.0), (0.02, 0.01)), kinematic.KinematicConfig(
        ts=0.002, v_max=0.2, a_max=2.0, psi_initial=-0.1, psi_final=0.25, omega_max=1.0, alpha_max=10.0))
    pos, vel, acc = references.platform_columns(traj, ("x", "z", "phi"))
    assert pos.shape == vel.shape == acc.shape == (len(traj), 3)
    np.testing.assert_array_equal(pos, np.column_stack([traj.position, traj.psi]))
    np.testing.assert_array_equal(vel[:, 2], traj.psi_rate)
    np.testing.assert_array_equal(acc[:, :2], traj.acceleration)
    np.testing.assert_allclose((pos[0, 2], pos[-1, 2]), (-0.1, 0.25), rtol=0, atol=1e-15)
    two = references.platform_columns(kinematic.plan_kinematic(paths.Line((0.0, 0.0), (0.02, 0.01)),
                                                               kinematic.KinematicConfig(v_max=0.2, a_max=2.0)), ("x", "z"))
    assert two[0].shape[1] == 2
    with pytest.raises(ScenarioError, match="turns the platform"):
        references.platform_columns(traj, ("x", "z"))


@pytest.fixture(scope="module")
def rotary_reference():
    """The shipped rotary_platform scenario and its reference."""
    scn = config.load("rotary_platform")
    return scn, references.build(scn.reference, GenericModel(build_model("rotary_platform")), scn.timing["ts"], "x")


def test_rotary_platform_scenario_turns_the_platform_by_0_4_rad(rotary_reference):
    scn, traj = rotary_reference
    phi = references.platform_columns(traj, ("x", "z", "phi"))[0][:, 2]
    assert phi.max() - phi.min() == pytest.approx(0.4, abs=1e-12)  # at least 0.3 rad
    assert scn.controllers[0]["name"] == "gpc-full" and {c["name"] for c in scn.controllers} >= {
        "gpc-full", "gpc-incremental", "psd+gravity"}


@pytest.mark.parametrize("reference", [
    "",  # the scenario's figure-eight while turning by 0.4 rad
    '[reference]\nplanner = "point_to_point"\nstart = [0.0, 0.0, -0.3]\nend = [0.001, 0.0, 0.3]\nomega_max = 0.5\n',
])
def test_budget_estimates_a_turning_reference_within_a_factor_2(tmp_path, reference, rotary_reference):
    """The work budget's duration estimate holds for a rotation (here the point-to-point move is
    timed by the rotation alone: 0.6 rad at 0.5 rad/s)."""
    scn, traj = rotary_reference
    if reference:
        text = (config.SCENARIO_DIR / "rotary_platform.toml").read_text()
        scn = _load(tmp_path, text[: text.index("[reference]")] + reference + text[text.index("[[controllers]]"):])
        traj = references.build(scn.reference, GenericModel(build_model("rotary_platform")), scn.timing["ts"], "x")
    estimate = budget.reference_duration(scn.reference)
    assert 0.5 * traj.duration <= estimate <= 2.0 * traj.duration
    if reference:
        assert traj.duration > 1.2  # 0.6 rad / 0.5 rad/s, longer than the 1 mm translation


# ------------------------------------------------------------------------------ runner and metrics
@pytest.mark.parametrize("name, preload", [("star4", 10.0), ("rotary_platform", 1.0)])
def test_generic_runner_and_metrics(tmp_path, name, preload):
    """Closed loop on each robot: shapes, the internal preload measured with the plant's own model,
    copper loss, per-coordinate and orientation errors against the logged series."""
    scn = tmp_path / "s.toml"
    phi = "phi_start = -0.1\nphi_end = 0.2\n" if name == "rotary_platform" else ""
    scn.write_text(f'[plant]\nrobot = "{name}"\n[timing]\nduration = 0.2\n[reference]\nplanner = "test_trajectory"\n'
                   f'a = 0.05\nb = 0.03\nlaps = 1\nv_max = 0.3\na_max = 5.0\n{phi}'
                   f'[[controllers]]\nname = "robot_plant:make_preload_pd"\nlabel = "pd"\npreload = {preload}\n')
    prep = runner.prepare(config.load(scn))
    pd = prep.built["pd"]
    runner.execute(prep)
    assert pd.unchecked == 0  # every window the runner gives is marked checked
    result = api.run(scn)
    k, nu = registry.info(name).dof, registry.info(name).drives
    run, m = result.raw.runs[0], result.metrics["pd"]
    assert run.status == "ok" and run.steps == 100
    assert run.position.shape == run.reference.shape == (100, k) and run.force.shape == (100, nu)
    # the preload is the whole internal force: J^T n = 0 with the nominal model, and nominal = true
    np.testing.assert_allclose(run.internal_force, preload, rtol=1e-6)
    unit_key = "internal_torque_rms_Nm" if name == "rotary_platform" else "internal_force_rms_N"
    assert m[unit_key] == pytest.approx(preload, rel=1e-6)
    constant = 5.0 if name == "rotary_platform" else FORCE_CONSTANT
    copper = sum(WINDING_RESISTANCE * (ui / constant) ** 2 * 0.002 for row in run.force for ui in row)
    assert m["copper_loss_J"] == pytest.approx(copper, rel=1e-12)
    error = run.reference - run.position
    assert m["rms_error_mm"] == pytest.approx(1e3 * np.sqrt(np.mean(error[:, 0] ** 2 + error[:, 1] ** 2)), rel=1e-12)
    assert m["max_error_z_mm"] == pytest.approx(1e3 * np.abs(error[:, 1]).max(), rel=1e-12)
    assert m["rms_error_mm"] < 1.0 and m["max_loop_violation_um"] < 1.0
    if name == "rotary_platform":
        assert m["rms_error_phi_mrad"] == pytest.approx(1e3 * np.sqrt(np.mean(error[:, 2] ** 2)), rel=1e-12)
        assert m["final_error_phi_mrad"] == pytest.approx(1e3 * abs(error[-1, 2]), rel=1e-12)
        assert run.reference[-1, 2] > run.reference[0, 2]  # the platform turns
    else:
        assert "rms_error_phi_mrad" not in m


def test_internal_force_series_against_an_explicit_null_space():
    """The generic internal force on Sliding Star's generated model equals the projection on
    the null direction of the closed form's J^T (one direction: nu - k = 1)."""
    model = GenericModel(build_model("sliding_star"))
    rng = np.random.default_rng(3)
    ys = rng.uniform(-0.05, 0.05, (5, 2))
    qpos = np.array([model.joint_coordinates(y) for y in ys])
    force = rng.uniform(-100.0, 100.0, (5, 3))
    got = metrics_mod.internal_force_series(model, qpos, force)
    for y, u, value in zip(ys, force, got):
        j = model.drive_jacobian(y)
        n = np.cross(j[:, 0], j[:, 1])
        assert value == pytest.approx(abs(n @ u) / np.linalg.norm(n), rel=1e-9)


def test_run_folder_of_another_robot_reruns_to_the_same_metrics(tmp_path, capsys):
    """``sliding-star run`` on the rotary platform: metrics.json with the orientation keys, and the
    resolved scenario.toml (only the keys of every robot in [plant]) runs again to the same numbers."""
    scn = tmp_path / "s.toml"
    scn.write_text('[plant]\nrobot = "rotary_platform"\npayload = 0.2\n[reference]\nplanner = "point_to_point"\n'
                   'start = [0.0, 0.0, 0.0]\nend = [0.01, 0.01, 0.3]\nv_max = 0.2\na_max = 2.0\n'
                   '[timing]\nduration = 0.1\n[[controllers]]\nname = "robot_plant:make_preload_pd"\n')
    runs = [tmp_path / "a", tmp_path / "b"]
    assert cli.main(["run", str(scn), "--out", str(runs[0]), "--quiet"]) == 0
    resolved = config.load(runs[0] / "scenario.toml")
    per_drive = {k.name: (k.default[0],) * 4 for k in config.PLANT.keys if k.kind == "drives"}
    assert resolved.plant == {**config.defaults(config.PLANT), **per_drive, "robot": "rotary_platform", "payload": 0.2}
    assert resolved.reference["end"] == (0.01, 0.01, 0.3)
    assert cli.main(["run", str(runs[0] / "scenario.toml"), "--out", str(runs[1]), "--quiet"]) == 0
    first, second = (json.loads((r / "metrics.json").read_text())["controllers"] for r in runs)
    wall = ("controller_time_median_us", "controller_time_p99_us", "real_time_factor")
    kept = [{k: v for k, v in m["robot_plant:make_preload_pd"].items() if k not in wall} for m in (first, second)]
    assert kept[0] == kept[1]
    assert {"rms_error_phi_mrad", "max_error_phi_mrad", "final_error_phi_mrad", "internal_torque_rms_Nm"} <= set(kept[0])
    assert "internal_force_rms_N" not in kept[0]
    assert cli.main(["run", str(scn), "--out", str(tmp_path / "c"), "--force"]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("controller"))
    assert "φ RMS" in lines[head] and "int. τ RMS" in lines[head] and "[mrad]" in lines[head + 1]
    assert max(len(line) for line in lines[head:head + 4]) <= 100
