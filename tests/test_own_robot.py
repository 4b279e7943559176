"""A user's own robot: any closed-loop MJCF from a scenario file (``[plant] mjcf``), its outputs
from platform joints or a site, the checker ``sliding-star robots check``, refusals at load time,
the template of examples/own_robot, and the Python API on it.

The robot is written for these tests (``tests/own_robot.py``: a planar 3-RR mechanism, three
rotary drives, a 2-DOF tool point), not one of the shipped robots. Figures measured when the
bounds were set are in the docstrings.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.model import contract
from sliding_star.plant.plant import Plant
from sliding_star.robots import registry
from sliding_star.scenarios import api, cli, config
from sliding_star.scenarios.recording import reading
from sliding_star.scenarios.schema import ScenarioError

sys.path.insert(0, str(Path(__file__).resolve().parent))
import own_robot  # noqa: E402  (the test robot, beside this file)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own_robot"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The test robot with its tool as a site and as platform joints, and their scenarios."""
    path = tmp_path_factory.mktemp("own")
    for site in (True, False):
        own_robot.scenario(path, own_robot.write(path, site), site)
    return path


# ------------------------------------------------------------------------------ the numbers
@pytest.mark.parametrize("site", [True, False], ids=["site", "platform joints"])
def test_three_rr_tracks_without_internal_force_and_is_offset_free(folder, site):
    """A 25 mm move by incremental GPC at its defaults: RMS error <= 0.05 mm (measured 7.4e-6 mm
    with the output site, 9.7e-6 mm with platform joints), internal torque <= 0.05 N m (3.4e-8,
    8.0e-8 N m); with an unknown 0.3 kg payload a final error <= 2 µm (0.0049 µm, 0.0075 µm: the
    settled floor of the soft loops), the run settled."""
    scn = folder / f"three_rr_{'site' if site else 'joints'}.toml"
    ideal = api.run(scn).metrics["gpc-incremental"]
    assert ideal["status"] == "ok"
    assert ideal["rms_error_mm"] <= 0.05 and ideal["internal_torque_rms_Nm"] <= 0.05, ideal
    loaded = api.run(scn, {"plant.payload": 0.3}).metrics["gpc-incremental"]
    assert loaded["settled"] and loaded["final_error_um"] <= 2.0, loaded
    assert loaded["rms_error_mm"] > 10 * ideal["rms_error_mm"]  # the payload acts on the move


def test_site_and_platform_joints_give_one_mechanism(folder):
    """The output site's robot is the platform joints' with the tool turning with leg 1: the same
    drive positions at the same tool points (the legs' kinematics), DOF and redundancy."""
    site = registry.from_file(folder / "three_rr_site.xml", "tool", ["x", "z"]).nominal_model()
    joints = registry.from_file(folder / "three_rr_joints.xml").nominal_model()
    for y in ([0.0, 0.0], [0.03, -0.02], [-0.05, 0.04]):
        np.testing.assert_allclose(site.inverse_kinematics(np.array(y)), joints.inverse_kinematics(np.array(y)),
                                   atol=1e-12)
    assert site.degrees_of_freedom() == joints.degrees_of_freedom() == 2


def test_a_turning_site_is_the_rotary_platform(tmp_path):
    """Outputs x, z and phi of a site (an output body with hinges, welded to the site): the
    rotary platform's legs with its platform hung on a hinge at leg 1's tip give the rotary
    platform's model (its platform on joints) in the same coordinates - the same drive positions,
    reduced mass (3), gravity force (4) and velocity terms (5) to 1e-9 - and track a move that
    turns it by 0.1 rad."""
    path = own_robot.write(tmp_path, name="turning.xml", text=own_robot.turning_platform_xml())
    mine = registry.from_file(path, "center", ["x", "z", "phi"]).nominal_model()
    shipped = registry.load("rotary_platform").nominal
    home = shipped.inverse_kinematics(np.zeros(3))
    for y, yd in (([0.02, -0.01, 0.1], [0.1, -0.2, 0.5]), ([0.0, 0.03, -0.15], [0.0, 0.1, -0.3])):
        y, yd = np.array(y), np.array(yd)
        np.testing.assert_allclose(mine.inverse_kinematics(y), shipped.inverse_kinematics(y) - home, atol=1e-12)
        a, b = mine.evaluate(y, yd[None, :]), shipped.evaluate(y, yd[None, :])
        for name in ("reduced_mass", "gravity_force", "f"):
            ref = np.asarray(getattr(b, name))
            assert np.abs(np.asarray(getattr(a, name)) - ref).max() <= 1e-9 * np.abs(ref).max(), name
    scn = tmp_path / "turning.toml"
    scn.write_text('[plant]\nmjcf = "turning.xml"\noutput_site = "center"\noutputs = ["x", "z", "phi"]\n'
                   '[reference]\nplanner = "point_to_point"\nstart = [0.0, 0.0, 0.0]\nend = [0.02, 0.015, 0.1]\n'
                   '[[controllers]]\nname = "gpc-incremental"\n')
    m = api.run(scn).metrics["gpc-incremental"]
    assert m["status"] == "ok" and m["rms_error_mm"] <= 0.01 and m["rms_error_phi_mrad"] <= 0.01, m


def test_record_of_a_file(folder):
    """The registry's record of a file: named by its model, the plant keys that apply to any file,
    its drives and outputs; a key of the family's robots is refused for it, naming both."""
    robot = registry.from_file(folder / "three_rr_site.xml", "tool", ["x", "z"])
    assert (robot.name, robot.drives, robot.dof, robot.output_names) == ("three_rr", 3, 2, ("x", "z"))
    assert robot.drive_units == ("N m",) * 3 and robot.plant_keys == registry.FILE_KEYS
    assert 0.01 < robot.drive_mass < 0.2  # kg m^2 at the drives
    text = (folder / "three_rr_site.toml").read_text().replace("[reference]", "arm_length_delta = [0.001, 0, 0]\n"
                                                                "\n[reference]")
    bad = folder / "arm.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match="arm_length_delta: applies to robot 'sliding_star'.* not to robot "
                                            "'three_rr'"):
        config.load(bad)


def test_every_controller_planner_and_effect_runs(folder):
    """Every controller of the family (the two GPCs, both PSDs, gravity compensation, a composition),
    the planners of the plane (test trajectory, curve-based, range-space, a path) and the plant
    effects (LuGre, Dahl, sensors, a notified fault, a payload change, backlash with encoders on
    the driven links: measured RMS 0.24 µm against 0.0074 µm without) run on the file's robot."""
    base = folder / "three_rr_site.toml"
    result = api.run(base, controllers=["gpc-full", "gpc-incremental", "psd", "psd-ff", "gravity", "psd+gravity"],
                     duration=0.3)
    assert result.failed == [] and set(result.labels) == {"gpc-full", "gpc-incremental", "psd", "psd-ff", "gravity",
                                                            "psd+gravity"}
    for reference in ('planner = "test_trajectory"\na = 0.05\nb = 0.04\n',
                      'planner = "path"\nshape = "circle"\nradius = 0.03\n',
                      'planner = "curve_based"\nstart = [-0.02, -0.02]\nend = [0.02, 0.02]\nt_final = 0.4\n',
                      'planner = "range_space"\ncorridor = "l_shaped"\n'):
        scn = own_robot.scenario(folder, folder / "three_rr_site.xml", reference=f"[reference]\n{reference}",
                                 name="planner.toml")
        assert api.run(scn, duration=0.3).failed == [], reference
    effects = {"LuGre": "lugre_static = [1.0, 1.0, 1.0]\nlugre_coulomb = [0.5, 0.5, 0.5]\nlugre_stiffness = [1e4, 1e4, 1e4]\n",
               "Dahl": "hysteresis_friction = [0.2, 0.2, 0.2]\nhysteresis_stiffness = 1e4\nviscous_friction = [0.1, 0.1, 0.1]\n",
               "sensors": "[sensors]\nnoise = 1e-7\ndelay = 1\nresolution = 1e-8\n",
               "fault": "[fault]\ndrive = 3\ntime = 0.1\n", "payload": "[payload_change]\ntime = 0.2\npayload = 0.2\n",
               "backlash": "backlash = [0.002, 0.0, 0.002]\nmotor_inertia = 5e-5\n"}
    ideal = api.run(folder / "three_rr_site.toml", duration=0.5).metrics["gpc-incremental"]["rms_error_mm"]
    for name, extra in effects.items():
        scn = own_robot.scenario(folder, folder / "three_rr_site.xml", extra=extra, name="effect.toml")
        if name in ("fault", "backlash"):
            scn.write_text(scn.read_text() + ("fault_aware = true\n" if name == "fault" else "qu = 3e-5\n"))
        run = api.run(scn, duration=0.5)
        m = run.metrics["gpc-incremental"]
        assert run.failed == [] and m["max_error_mm"] < 0.05, (name, m)
        assert m["rms_error_mm"] != ideal, name  # the effect acts
        if name in ("fault", "payload"):
            assert any(("fault: drive3" if name == "fault" else "payload becomes 0.2 kg") in text
                       for _, text in run.raw.runs[0].events)


def test_python_api_takes_dicts_objects_and_factories(folder):
    """``api.run`` of a dict of tables with a controller object and a factory, and its data frame:
    one row per step and controller, the units in the column names."""
    pd = pytest.importorskip("pandas")
    raw = {"plant": {"mjcf": "three_rr_site.xml", "output_site": "tool", "outputs": ["x", "z"]},
           "reference": {"planner": "point_to_point", "start": [0.0, 0.0], "end": [0.02, 0.015]}}
    result = api.run(raw, base=folder, duration=0.2,
                     controllers=[("mine", controllers.make("gpc-incremental")), lambda: controllers.make("gravity"),
                                  "psd+gravity"])
    assert result.labels == ["mine", "<lambda>", "psd+gravity"] and result.failed == []
    frame = result.to_dataframe()
    assert isinstance(frame, pd.DataFrame) and len(frame) == 3 * result.steps
    for column in ("t [s]", "error x [m]", "position z [m]", "force 3 [N m]", "internal torque [N m]"):
        assert column in frame.columns
    mine = frame[frame["controller"] == "mine"]
    np.testing.assert_array_equal(mine["error z [m]"], result["mine"].error[:, 1])
    with pytest.raises(ScenarioError, match="neither a name nor a controller"):
        api.run(raw, base=folder, controllers=[42])


# ---------------------------------------------------------------------------- the checker
def test_robots_check_reports_the_contract(folder, tmp_path, capsys):
    """``sliding-star robots check``: the contract, DOF and redundancy, a closed home, the gravity
    hold (measured drift 1.5e-8 m), the condition number map (best 1.0 at home), exit 0; JSON for
    scripts."""
    png = tmp_path / "map.png"
    code = cli.main(["robots", "check", str(folder / "three_rr_site.xml"), "--output-site", "tool", "--outputs", "x,z",
                     "--map", str(png), "--format", "json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["usable"] and report["problems"] == []
    assert (report["dof"], report["redundancy"], report["nv"]) == (2, 1, 6)
    assert [d["kind"] for d in report["drives"]] == ["rotary"] * 3 and report["outputs"] == ["x", "z"]
    assert report["home_residual"] <= 1e-12 and report["gravity_hold"]["drift_m"] <= 1e-6
    dist = report["force_distribution"]
    assert dist["poses"] > 500 and dist["condition_best"] == pytest.approx(1.0, abs=0.05)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_robots_check_says_what_to_change(folder, tmp_path, capsys):
    """An open loop and a drive without force: exit 2, each failed point with its fix."""
    text = re.sub(r'(<motor name="drive2" joint="drive2" ctrlrange=")[^"]+', r'\g<1>0 0', own_robot.three_rr_xml())
    text = re.sub(r'<body name="upper3" pos="([^ ]+) ', lambda m: f'<body name="upper3" pos="{float(m.group(1)) + 0.05!r} ',
                  text)
    path = own_robot.write(tmp_path, name="broken.xml", text=text)
    code = cli.main(["robots", "check", str(path), "--output-site", "tool", "--outputs", "x,z"])
    out = capsys.readouterr().out
    assert code == 2 and "NOT usable" in out
    assert "actuator 'drive2': ctrlrange 0 0 (or none) leaves it no force" in out and 'give ctrlrange="-F F"' in out
    found = contract.inspect_file(path, "tool", ["x", "z"])
    assert [p.element for p in found.problems] == ["actuator 'drive2'"]  # the loops are checked once drives are right
    fixed = own_robot.write(tmp_path, name="open.xml", text=text.replace('ctrlrange="0 0"', 'ctrlrange="-30 30"'))
    problems = contract.inspect_file(fixed, "tool", ["x", "z"]).problems
    assert [p.element for p in problems] == ["equality 'loop3'"] and "open by 50 mm at home" in problems[0].what
    assert "closes there, within 0.1 mm" in problems[0].fix


# ---------------------------------------------------------------------------- refusals
def _variant(folder: Path, tmp: Path, change) -> tuple[Path, Path]:
    """A scenario of the test robot whose file (and scenario text) ``change`` edits."""
    xml, toml = change(own_robot.three_rr_xml(), (folder / "three_rr_site.toml").read_text().replace(
        "three_rr_site.xml", "bad.xml"))
    (tmp / "bad.xml").write_text(xml)
    (tmp / "bad.toml").write_text(toml)
    return tmp / "bad.toml", tmp / "run"


BAD = {
    "does not compile": (lambda x, t: (x.replace('<joint name="drive2"/>', '<joint name="drive2" axis="0 0 0"/>'), t),
                         "cannot load MJCF: axis too small in joint (element 'drive2', line"),
    "ball joint in a loop": (lambda x, t: (x.replace('<joint name="elbow2"/>', '<joint name="elbow2" type="ball"/>'), t),
                             "joint 'elbow2': a ball joint inside a loop"),
    "fewer drives than DOF": (lambda x, t: (re.sub(r'<motor name="drive[23]"[^>]+>', "", x), t),
                              "<actuator>: 1 drive(s) for 2 degrees of freedom"),
    "loop open at home": (lambda x, t: (re.sub(r'<site name="tip2" pos="([^ ]+) ', lambda m: f'<site name="tip2" pos="'
                                               f'{float(m.group(1)) + 0.05!r} ', x), t),
                          "equality 'loop2': the loop is open by 50 mm at home"),
    "no such site": (lambda x, t: (x, t.replace('output_site = "tool"', 'output_site = "tcp"')),
                     "output_site 'tcp': the file has no site of that name"),
    "unknown output": (lambda x, t: (x, t.replace('outputs = ["x", "z"]', 'outputs = ["x", "w"]')),
                       "[plant].outputs: 'w' is not one of x, y, z, phi"),
    "outputs not the DOF": (lambda x, t: (x, t.replace('outputs = ["x", "z"]', 'outputs = ["x"]')),
                            "outputs ['x']: 1 output(s), but the mechanism has 2 degree(s) of freedom"),
    "home of the wrong length": (lambda x, t: (x.replace('qpos="0 0 0 0 0 0"', 'qpos="0 0 0"'), t),
                                 "keyframe 'home': qpos has 3 values, the model has nq = 6"),
    "drive without force": (lambda x, t: (re.sub(r'(joint="drive1" ctrlrange=")[^"]+', r'\g<1>0 0', x), t),
                            "actuator 'drive1': ctrlrange 0 0 (or none) leaves it no force in both directions"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_files_are_refused_when_read(folder, tmp_path, capsys, case):
    """Exit 2, one line naming the scenario, the MJCF file, the element and what is wrong; no run folder."""
    change, expected = BAD[case]
    scn, out = _variant(folder, tmp_path, change)
    assert cli.main(["run", str(scn), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert str(scn) in err and (case in ("unknown output",) or "bad.xml" in err), err
    assert not out.exists()


def test_sliding_star_file_with_an_open_loop_is_refused(tmp_path, capsys):
    """A Sliding Star MJCF whose arm 1 tip sits 5 cm off its joint at home: exit 2, naming the loop."""
    text = (ROOT / "mjcf" / "sliding_star.xml").read_text()
    (tmp_path / "scene.xml").write_text((ROOT / "mjcf" / "scene.xml").read_text())
    moved = text.replace('<site name="arm1_tip" pos="0.45 0 0"', '<site name="arm1_tip" pos="0.5 0 0"')
    assert moved != text
    (tmp_path / "sliding_star.xml").write_text(moved)
    (tmp_path / "s.toml").write_text('[plant]\nmjcf = "scene.xml"\n[timing]\nduration = 0.1\n[[controllers]]\nname = "psd+gravity"\n')
    assert cli.main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "equality 'loop1': the loop is open by 50 mm at home" in err, err
    assert not (tmp_path / "run").exists()


# ----------------------------------------------------------------------------- the template
def test_template_end_to_end(tmp_path, capsys):
    """examples/own_robot: the checker passes the template (exit 0); its scenario runs (exit 0: the
    table, the run folder, the recording of the file's robot), plans, sweeps a plant key and
    replays; the run folder's scenario.toml runs again to the same metrics."""
    assert cli.main(["robots", "check", str(EXAMPLE / "rr3.xml"), "--output-site", "tool", "--outputs", "x,z",
                     "--map", str(tmp_path / "map.png")]) == 0
    assert "rr3.xml: usable" in capsys.readouterr().out
    out = tmp_path / "run"
    assert cli.main(["run", str(EXAMPLE / "rr3.toml"), "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())["controllers"]
    assert metrics["gpc-incremental"]["rms_error_mm"] <= 0.05 and metrics["gpc-incremental"]["settled"]
    assert {p.name for p in out.iterdir()} == {"run.rrd", "figure.png", "metrics.json", "scenario.toml"}
    paths = reading.entity_paths(out / "run.rrd")
    assert "/controllers/gpc-incremental/robot/arms" in paths and "/controllers/gpc-incremental/error/z" in paths
    again = tmp_path / "again"
    assert cli.main(["run", str(out / "scenario.toml"), "--out", str(again), "--quiet"]) == 0
    rerun = json.loads((again / "metrics.json").read_text())["controllers"]
    assert rerun["gpc-incremental"]["rms_error_mm"] == metrics["gpc-incremental"]["rms_error_mm"]
    assert cli.main(["plan", str(EXAMPLE / "rr3.toml"), "--out", str(tmp_path / "plan"), "--quiet"]) == 0
    assert cli.main(["sweep", str(EXAMPLE / "rr3.toml"), "--param", "plant.payload=0,0.3", "--param",
                     "controller=gpc-incremental", "--duration", "0.3", "--out", str(tmp_path / "sweep"),
                     "--quiet", "--workers", "1"]) == 0
    rows = (tmp_path / "sweep" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3
    assert cli.main(["replay", str(out), "--dry-run"]) == 0


# ------------------------------------------------------------------------ a 3-D recording
def test_delta4_records_its_path_in_space(tmp_path):
    """The linear delta's run: the platform and the reference drawn in space (x, y, z as logged,
    float32), the y series there, the documented entities of a robot in space."""
    result = api.run("delta4", controllers=["gpc-incremental"], duration=0.6, out=tmp_path / "run")
    run = result.raw.runs[0]
    path = tmp_path / "run" / "run.rrd"
    _, rows = reading.read_component(path, "/controllers/gpc-incremental/robot/platform", "Points3D:positions")
    np.testing.assert_array_equal(np.array([r[0] for r in rows]), run.position.astype(np.float32))
    _, ref = reading.read_component(path, "/robot/reference/path", "LineStrips3D:strips")
    strip = np.array(ref[0][0])
    assert strip.shape[1] == 3 and np.ptp(strip[:, 1]) > 0.07  # the helix turns through y
    _, e_y = reading.read_scalar_series(path, "/controllers/gpc-incremental/error/y")
    np.testing.assert_array_equal(e_y, run.error[:, 1])
    documented = set()
    for line in (ROOT / "docs" / "recording.md").read_text().splitlines():
        tags = ("rotary drives", "turning platform")  # what the linear delta does not have
        if line.startswith("| `/") and not any(f"*{tag}:*" in line for tag in tags):
            documented.add(line.split("`")[1].replace("{label}", "gpc-incremental"))
    found = {p for p in reading.entity_paths(path) if not p.startswith("/__")}
    assert found == documented, (sorted(found - documented), sorted(documented - found))
    plan = tmp_path / "plan"
    assert cli.main(["plan", "delta4", "--out", str(plan), "--quiet"]) == 0
    assert (plan / "plan.png").is_file() and (plan / "trajectory.npz").is_file()


def test_plant_measures_every_kind_of_loop_closure(tmp_path):
    """Loop 2 closed between body anchors, loop 3 between sites: the plant's loop closure is the
    larger of the two gaps as MuJoCo's kinematics put the points (each a few nanometres under
    gravity), at every step."""
    text = re.sub(r'<connect name="loop2" site1="tip2" site2="tool"/>',
                  '<connect name="loop2" body1="lower2" body2="tool_body" anchor="0.27 0 0"/>', own_robot.three_rr_xml())
    path = own_robot.write(tmp_path, name="anchored.xml", text=text)
    robot = registry.from_file(path, "tool", ["x", "z"])
    plant_model, own = robot.plant_models({})
    plant = Plant(plant_model, true_model=robot.true_model(own))
    model, data = plant.model, plant.data
    nominal = robot.nominal_model()
    plant.reset(np.array([0.01, -0.01]))
    for _ in range(5):
        plant.step(nominal.distribute(plant.measure().y, np.zeros(2)))
        anchor = data.xpos[model.body("lower2").id] + data.xmat[model.body("lower2").id].reshape(3, 3) @ [0.27, 0, 0]
        gaps = [np.linalg.norm(anchor - data.xpos[model.body("tool_body").id]),
                np.linalg.norm(data.site_xpos[model.site("tip3").id] - data.site_xpos[model.site("tool").id])]
        assert plant.loop_violation() == pytest.approx(max(gaps), rel=1e-9, abs=1e-15)
        assert 0 < plant.loop_violation() < 1e-7
