"""Recordings and figures of every robot of the family: the drawing from the MuJoCo model against
MuJoCo's own kinematics, the entities and values read back, the figure's panels."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios import recording as rec
from sliding_star.scenarios.figure import build_figure
from sliding_star.plant.plant import TORQUE_CONSTANT
from sliding_star.scenarios.plan_figure import build_plan_figure
from sliding_star.scenarios.recording import run_robot
from sliding_star.scenarios.recording.robot_drawing import RobotDrawing
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders import generators as robots
from sliding_star.errors import ModelError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.model.kinematics import Geometry, inverse_kinematics
from sliding_star.plant.plant import FORCE_CONSTANT

DOC = Path(__file__).resolve().parents[1] / "docs" / "recording.md"
ROW_TAGS = ("prismatic drives", "rotary drives", "turning platform", "in space")
#: The tagged rows of docs/recording.md that each robot has.
TAGS = {"sliding_star": ("prismatic drives",), "star4": ("prismatic drives",),
        "rotary_platform": ("rotary drives", "turning platform"), "delta4": ("prismatic drives", "in space")}
TS = 0.002
STEPS = 120


def robot_result(name: str, labels=("gpc", "psd")) -> RunResult:
    """A run-like result of robot ``name``: a reference y(t) (x, z and, on a turning platform, phi up
    to 0.3 rad), true positions a little off it, the joint coordinates of the true positions with
    the loops closed by the generic model's Newton method, and smooth drive inputs."""
    model = robots.build_model(name)
    gm = GenericModel(model)
    t = np.arange(STEPS) * TS
    s = 2 * np.pi * t / (STEPS * TS)
    coords = [0.05 * np.sin(s), 0.03 * np.sin(2 * s)] + ([0.3 * np.sin(s)] if gm.n_outputs == 3 else [])
    ref = np.stack(coords, axis=1)
    runs = []
    for j, label in enumerate(labels):
        err = 1e-5 * (1 + 4 * j) * np.stack([np.cos(3 * s + j + i) for i in range(gm.n_outputs)], axis=1)
        pos = ref - err
        qpos, guess = [], None
        for y in pos:
            guess = gm.joint_coordinates(y, guess)
            qpos.append(guess)
        qpos = np.array(qpos)
        force = np.stack([10 * np.sin(s + i) + 3 * (j + 1) for i in range(gm.n_drives)], axis=1)
        run = ControllerRun(label=label, name=f"{label}-registry", t=t, reference=ref, position=pos, measured=pos,
                            drive_position=qpos[:, gm.drive_index], force_command=force * 1.01, force=force,
                            internal_force=np.zeros(STEPS), loop_violation=np.full(STEPS, 1e-9),
                            controller_time=np.full(STEPS, 1e-5), events=[(t[STEPS // 2], "payload added")])
        run.qpos = qpos  # the runner's joint coordinates per step
        runs.append(run)
    result = RunResult(scenario=f"{name}_test", seed=1, ts=TS, geometry=None, reference_t=t, reference_position=ref,
                       runs=runs)
    result.plant_model = model
    return result


@pytest.fixture(scope="module", params=["star4", "rotary_platform"])
def recorded(request, tmp_path_factory):
    result = robot_result(request.param)
    path = tmp_path_factory.mktemp(request.param) / "run.rrd"
    rec.write_recording(result, path)
    return request.param, result, path


def _documented_paths(labels, tags) -> list[str]:
    paths = []
    for line in DOC.read_text().splitlines():
        if not line.startswith("| `/") or any(f"*{tag}:*" in line and tag not in tags for tag in ROW_TAGS):
            continue
        p = line.split("`")[1]
        paths += [p.replace("{label}", lab) for lab in labels] if "{label}" in p else [p]
    return paths


def _split_ends(links: np.ndarray, expected: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Assert that one end of each link (K, n, 2, 3) is at ``expected`` (K, n, 3) to ``tol``; return
    the other ends (K, n, 3). (MuJoCo orients a capsule's axis as it likes.)"""
    dist = np.linalg.norm(links - expected[:, :, None, :], axis=-1)  # (K, n, 2)
    near = np.argmin(dist, axis=-1)
    assert np.take_along_axis(dist, near[..., None], axis=-1).max() <= tol
    return np.take_along_axis(links, (1 - near)[..., None, None], axis=2)[:, :, 0]


def _xz_to_xyz(points: np.ndarray) -> np.ndarray:
    out = np.zeros(points.shape[:-1] + (3,))
    out[..., 0], out[..., 2] = points[..., 0], points[..., 1]
    return out


@pytest.mark.parametrize("name", ["shipped", *robots.ROBOTS])
def test_drawing_equals_mujoco_kinematics(name):
    """The vectorised kinematics (the planar recursion and the general 3-D one) give MuJoCo's
    body positions, geom centres and box orientations at 40 random configurations to 1e-12."""
    model = mjcf.load_model() if name == "shipped" else robots.build_model(name)
    drawing = RobotDrawing(model)
    assert drawing.planar == (name != "delta4")  # the linear delta moves in space: the general recursion
    general = RobotDrawing(model)
    general.planar = False
    qpos = model.qpos0 + np.random.default_rng(3).uniform(-0.4, 0.4, (40, model.nq))
    fast, slow = drawing.frames(qpos), general.frames(qpos)
    pos, _ = drawing.body_poses(qpos)
    data = mujoco.MjData(model)
    boxes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX and model.geom_bodyid[g]]
    links = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
             and model.geom_bodyid[g] not in (0, drawing.platform_body)]
    for k in range(qpos.shape[0]):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(pos[k], data.xpos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.links[k].mean(axis=1), data.geom_xpos[links], rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.box_centers[k], data.geom_xpos[boxes], rtol=0, atol=1e-12)
        for b, g in enumerate(boxes):
            x, y, z, w = fast.box_quaternions[k, b]
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, np.array([w, x, y, z]))
            np.testing.assert_allclose(mat, data.geom_xmat[g], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.links, slow.links, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.box_centers, slow.box_centers, rtol=0, atol=1e-12)


def test_guides_and_bases_from_the_model():
    """Prismatic drives: a guide per drive over its joint range (Sliding Star: p0 + q e for q at the
    range ends, the closed form); rotary drives: a base per drive at its joint axis."""
    model = mjcf.load_model()
    geometry = Geometry.from_model(model)
    drawing = RobotDrawing(model)
    expected = np.stack([_xz_to_xyz(geometry.p0 + geometry.drive_range[:, :1] * geometry.e),
                         _xz_to_xyz(geometry.p0 + geometry.drive_range[:, 1:] * geometry.e)], axis=1)
    np.testing.assert_allclose(drawing.guides, expected, rtol=0, atol=1e-12)
    assert drawing.bases.shape == (0, 3)
    rotary = RobotDrawing(robots.build_model("rotary_platform"))
    p = robots.ROBOTS["rotary_platform"]
    angles = np.radians(p.leg_angles)
    expected = p.base_radius * np.stack([np.cos(angles), np.zeros(4), np.sin(angles)], axis=1)
    np.testing.assert_allclose(rotary.bases, expected, rtol=0, atol=1e-12)
    assert rotary.guides.shape == (0, 2, 3)
    assert RobotDrawing(robots.build_model("star4")).guides.shape == (4, 2, 3)


def test_a_model_without_platform_joints_is_refused():
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" type="slide"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="platform joints"):
        RobotDrawing(model)


def test_entities_of_each_robot_are_the_documented_ones(recorded):
    name, result, path = recorded
    documented = set(_documented_paths([r.label for r in result.runs], TAGS[name]))
    found = {p for p in rec.entity_paths(path) if not p.startswith("/__")}
    assert found == documented, (sorted(found - documented), sorted(documented - found))


def test_drawn_robot_equals_the_logged_positions(recorded):
    """The platform point is the logged y (x, z) stored as float32; every arm ends at a carriage
    hinge or base and at the platform's anchor, and a turning platform's outline passes through its
    anchors turned by the logged phi (float32 rounding: 1e-7 m)."""
    name, result, path = recorded
    params = robots.ROBOTS[name]
    for run in result.runs:
        t, rows = rec.read_component(path, rec.controller_path(run.label, "robot", "platform"), "Points3D:positions")
        np.testing.assert_allclose(t, run.t, rtol=0, atol=1e-12)
        drawn = np.array([r[0] for r in rows])
        np.testing.assert_array_equal(drawn, _xz_to_xyz(run.position).astype(np.float32))
        _, arms = rec.read_component(path, rec.controller_path(run.label, "robot", "arms"), "LineStrips3D:strips")
        arms = np.array(arms)
        if name == "star4":  # carriage hinge -> platform point
            assert arms.shape == (run.steps, 4, 2, 3)
            hinges = _split_ends(arms, np.repeat(_xz_to_xyz(run.position)[:, None], 4, axis=1))
            _, boxes = rec.read_component(path, rec.controller_path(run.label, "robot", "carriages"),
                                          "Boxes3D:centers")
            np.testing.assert_allclose(np.array(boxes), hinges, rtol=0, atol=1e-7)
            continue
        phi = run.position[:, 2]
        angles = np.radians(params.leg_angles)
        local = params.anchor_radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (4, 2)
        turned = np.stack([np.cos(phi)[:, None] * local[:, 0] - np.sin(phi)[:, None] * local[:, 1],
                           np.sin(phi)[:, None] * local[:, 0] + np.cos(phi)[:, None] * local[:, 1]], axis=-1)
        anchors = _xz_to_xyz(run.position[:, None, :2] + turned)  # (K, 4, 3)
        assert arms.shape == (run.steps, 8, 2, 3)  # upper and lower link of each leg
        base = _xz_to_xyz(params.base_radius * np.stack([np.cos(angles), np.sin(angles)], axis=1))
        elbow_up = _split_ends(arms[:, 0::2], np.broadcast_to(base, anchors.shape))  # upper links from the bases
        elbow_low = _split_ends(arms[:, 1::2], anchors)  # lower links to the anchors
        np.testing.assert_allclose(elbow_up, elbow_low, rtol=0, atol=1e-7)  # the elbows meet
        _, outline = rec.read_component(path, rec.controller_path(run.label, "robot", "platform_outline"),
                                        "LineStrips3D:strips")
        outline = np.array([o[0] for o in outline])  # one strip per step: centre, anchors 1-4, anchor 1
        np.testing.assert_allclose(outline[:, 0], _xz_to_xyz(run.position), rtol=0, atol=1e-7)
        np.testing.assert_allclose(outline[:, 1:5], anchors, rtol=0, atol=1e-7)
        np.testing.assert_allclose(outline[:, 5], anchors[:, 0], rtol=0, atol=1e-7)


def test_series_per_coordinate_and_per_drive(recorded):
    name, result, path = recorded
    for run in result.runs:
        for i, coord in enumerate(("x", "z", "phi")[: run.position.shape[1]]):
            _, e = rec.read_scalar_series(path, rec.controller_path(run.label, "error", coord))
            np.testing.assert_array_equal(e, run.error[:, i])
            _, y = rec.read_scalar_series(path, rec.controller_path(run.label, "position", coord))
            np.testing.assert_array_equal(y, run.position[:, i])
            _, w = rec.read_scalar_series(path, f"{rec.REFERENCE}/{coord}")
            np.testing.assert_array_equal(w, result.reference_position[:, i])
        if name == "rotary_platform":
            _, mrad = rec.read_scalar_series(path, rec.controller_path(run.label, rec.ERROR_MRAD, "phi"))
            np.testing.assert_allclose(mrad, 1e3 * run.error[:, 2], rtol=1e-15, atol=0)
        constant = TORQUE_CONSTANT if name == "rotary_platform" else FORCE_CONSTANT
        _, current = rec.read_scalar_series(path, rec.controller_path(run.label, "current"))
        np.testing.assert_allclose(current, run.force / constant, rtol=0, atol=1e-15)
        _, norm = rec.read_scalar_series(path, rec.controller_path(run.label, "error", "norm"))
        np.testing.assert_array_equal(norm, np.hypot(run.error[:, 0], run.error[:, 1]))
        _, force = rec.read_scalar_series(path, rec.controller_path(run.label, "force"))
        assert force.shape == (run.steps, 4)
        np.testing.assert_array_equal(force, run.force)
        _, q = rec.read_scalar_series(path, rec.controller_path(run.label, "drive_position"))
        np.testing.assert_array_equal(q, run.drive_position)


def test_recording_properties_name_the_robot(recorded):
    name, _, path = recorded
    run = rec.read_properties(path)["run"]
    assert run["robot"] == name
    turns = name == "rotary_platform"
    assert run["outputs"] == (["x", "z", "phi"] if turns else ["x", "z"])
    assert run["output_units"] == (["m", "m", "rad"] if turns else ["m", "m"])
    assert run["drive_units"] == ["N m" if turns else "N"] * 4


def test_rerun_verifies_a_rotary_recording(tmp_path):
    path = tmp_path / "run.rrd"
    rec.write_recording(robot_result("rotary_platform", labels=("gpc",)), path)
    exe = Path(sys.executable).with_name("rerun")
    if not exe.exists():
        pytest.skip("no rerun CLI")
    out = subprocess.run([str(exe), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("name,rows,unit", [("star4", 2, "drive current [A]"),
                                            ("rotary_platform", 3, "drive current [A]")])
def test_figure_panels_per_robot(name, rows, unit):
    """Star4: errors and four currents; rotary platform: errors, the orientation error in mrad and
    four drive currents (torque / k_T); one column per controller."""
    result = robot_result(name, labels=("gpc", "psd", "other"))
    fig = build_figure(result)
    assert len(fig.axes) == rows * 3
    grid = np.array(fig.axes).reshape(rows, 3)
    assert grid[-1, 0].get_ylabel() == unit
    assert all(len(ax.get_lines()) >= 4 for ax in grid[-1])  # a line per drive (and zero / limit lines)
    drive_lines = [ln for ln in grid[-1, 0].get_lines() if ln.get_label().startswith("drive")]
    assert len(drive_lines) == 4
    if name == "rotary_platform":
        assert grid[1, 0].get_ylabel() == "orientation error [mrad]"
        (line,) = [ln for ln in grid[1, 0].get_lines() if ln.get_label() == r"$e_\varphi$"]
        np.testing.assert_allclose(line.get_ydata(), 1e3 * result.runs[0].error[:, 2], rtol=1e-15)
        assert "mrad" in grid[0, 0].get_title()


def test_plan_figure_and_recording_of_a_turning_reference(tmp_path):
    t = np.arange(200) * TS
    zeros = np.zeros((200, 2))
    psi = 0.3 * np.sin(2 * np.pi * t / t[-1])
    traj = Trajectory(t=t, position=zeros, velocity=zeros, acceleration=zeros, psi=psi,
                      psi_rate=np.gradient(psi, TS), psi_acceleration=np.gradient(np.gradient(psi, TS), TS))
    torque = np.stack([np.sin(t + i) for i in range(4)], axis=1)
    fig = build_plan_figure(traj, torque, np.full(4, 40.0), "turn", drive_unit="N m")
    assert len(fig.axes) == 5  # path, velocity, acceleration, rotation, drives
    assert fig.axes[-1].get_ylabel() == "rotation [rad, rad/s]"
    path = tmp_path / "plan.rrd"
    rec.write_plan_recording("turn-plan", 1, traj, torque, robots.build_model("rotary_platform"), path)
    paths = rec.entity_paths(path)
    assert rec.BASES in paths and rec.GUIDES not in paths
    _, angle = rec.read_scalar_series(path, rec.PLAN_ANGLE)
    np.testing.assert_array_equal(angle, psi)
    _, u = rec.read_scalar_series(path, rec.PLAN_DRIVE_FORCE)
    np.testing.assert_array_equal(u, torque)


def test_sliding_star_drawn_from_its_model_as_from_its_geometry():
    """The generic drawing of Sliding Star (its MuJoCo model and joint coordinates) equals the closed
    form of its geometry that its recordings use: carriages at p0 + q e (1e-12 m) turned onto their
    guides (1e-9: the MJCF's rounded numbers; a box turned by 180 deg is the same box), arms from the
    carriage hinges to the platform point (1e-12 m)."""
    model = mjcf.load_model()
    geometry = Geometry.from_model(model)
    rng = np.random.default_rng(5)
    position = rng.uniform(-0.1, 0.1, (30, 2))
    q = np.array([inverse_kinematics(geometry, y) for y in position])
    hinge = geometry.p0[None] + q[:, :, None] * geometry.e[None]
    qpos = np.zeros((30, model.nq))
    qpos[:, geometry.qadr_drive] = q
    qpos[:, geometry.qadr_platform] = position - geometry.platform_offset
    d = position[:, None, :] - hinge
    qpos[:, geometry.qadr_arm] = np.arctan2(d[..., 1], d[..., 0]) - geometry.phi_offset
    run = ControllerRun(label="c", name="c", t=np.arange(30) * TS, reference=position, position=position,
                        measured=position, drive_position=q, force_command=np.zeros((30, 3)), force=np.zeros((30, 3)),
                        internal_force=np.zeros(30), loop_violation=np.zeros(30), controller_time=np.zeros(30))
    result = RunResult(scenario="s", seed=0, ts=TS, geometry=geometry, reference_t=run.t, reference_position=position,
                       runs=[run])
    closed, _ = run_robot._star_frames(result, run)
    generic = RobotDrawing(model).frames(qpos)
    np.testing.assert_allclose(generic.box_centers, closed.box_centers, rtol=0, atol=1e-12)
    for a, b in zip(generic.box_quaternions[0], closed.box_quaternions[0]):  # the same box: axes up to their sign
        ra, rb = np.zeros(9), np.zeros(9)
        mujoco.mju_quat2Mat(ra, np.roll(a, 1))
        mujoco.mju_quat2Mat(rb, np.roll(b, 1))
        np.testing.assert_allclose(np.abs(ra.reshape(3, 3).T @ rb.reshape(3, 3)), np.eye(3), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.sort(generic.links, axis=2), np.sort(closed.links, axis=2), rtol=0, atol=1e-12)


def test_drives_through_motor_sites_are_force_drives():
    """A plant with backlash pushes motor bodies through site transmissions: still three force
    drives [N], each with its guide (the motor's slide over its gap), none taken for a hinge."""
    model = mjcf.load_model(perturbation=mjcf.Perturbation(backlash=(0.0005, 0.0005, 0.0005)))
    assert all(int(t) == int(mujoco.mjtTrn.mjTRN_SITE) for t in model.actuator_trntype)
    drawing = RobotDrawing(model)
    assert drawing.drive_units == ("N", "N", "N")
    assert drawing.guides.shape == (3, 2, 3) and drawing.bases.shape == (0, 3)
    np.testing.assert_allclose(np.linalg.norm(drawing.guides[:, 1] - drawing.guides[:, 0], axis=1), 0.0005,
                               rtol=1e-9)
