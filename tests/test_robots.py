"""The robot family by name: registry, plant and nominal models, perturbations, written MJCF."""

from __future__ import annotations

import pickle

import mujoco
import numpy as np
import pytest

from sliding_star.robots import registry as family
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders import generators as robots
from sliding_star.errors import ModelError, ParameterError
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.builders.sliding_star_mjcf import MJCF_DIR
from sliding_star.model.closed_form import RobotModel

EXPECTED = {"sliding_star": (3, 2, "prismatic"), "star4": (4, 2, "prismatic"), "rotary_platform": (4, 3, "rotary")}


@pytest.mark.parametrize("name", list(EXPECTED))
def test_registry_matches_mujoco(name):
    info = family.info(name)
    assert (info.drives, info.dof, info.drive_kind) == EXPECTED[name]
    assert info.description.endswith(".") and info.description.count(". ") == 0
    loaded = family.load(name)
    gm = GenericModel(loaded.plant_model, name)
    assert gm.degrees_of_freedom() == info.dof == len(info.output_names)  # nv - rank Phi_s
    assert gm.output_names == info.output_names and gm.n_drives == info.drives
    assert set(gm.drive_units) == {"N" if info.drive_kind == "prismatic" else "N m"}
    assert loaded.nominal.n_drives == info.drives and loaded.nominal.n_outputs == info.dof
    assert family.info(name).as_dict()["drives"] == info.drives


def test_sliding_star_loads_the_shipped_scene_and_closed_form():
    loaded = family.load("sliding_star")
    shipped = mjcf.load_model()
    for field in ("body_pos", "body_mass", "body_inertia", "site_pos", "qpos0", "eq_solref", "jnt_range"):
        np.testing.assert_array_equal(getattr(loaded.plant_model, field), getattr(shipped, field))
    assert isinstance(loaded.nominal, RobotModel) and isinstance(loaded.true_model, RobotModel)
    p = mjcf.Perturbation(arm_length_delta=(0.001, 0.0, 0.0), payload=0.5, backlash=(0.001, 0.0, 0.0))
    np.testing.assert_array_equal(family.load("sliding_star", p).plant_model.body_mass,
                                  mjcf.load_model(None, p).body_mass)
    true = family.load("sliding_star", {"arm_length_delta": (0.001, 0.0, 0.0)}).true_model
    np.testing.assert_allclose(true.geometry.length, [0.451, 0.45, 0.45], atol=1e-12)


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_generated_plant_is_the_written_scene(name):
    loaded = family.load(name)
    written = GenericModel.from_mjcf(MJCF_DIR / "robots" / f"{name}_scene.xml").model
    m = loaded.plant_model
    assert m.camera("front").id >= 0 and m.light("key").id >= 0
    for field in ("body_pos", "body_mass", "body_inertia", "site_pos", "qpos0", "actuator_ctrlrange"):
        np.testing.assert_allclose(getattr(m, field), getattr(written, field), rtol=5e-6, atol=1e-6,
                                   err_msg=field)  # the files: 6 significant digits
    assert isinstance(loaded.nominal, GenericModel)
    np.testing.assert_array_equal(loaded.nominal.model.body_mass, robots.build_model(name).body_mass)


def test_perturbations_of_generated_robots():
    base = family.load("star4")
    loaded = family.load("star4", family.RobotPerturbation(arm_length_delta=(0.001, 0.0, 0.0, 0.0), payload=0.5,
                                                           viscous_friction=2.0))
    m, m0 = loaded.plant_model, base.plant_model
    assert m.site("arm1_tip").pos[0] == pytest.approx(m0.site("arm1_tip").pos[0] + 0.001, abs=1e-15)
    assert m.site("arm2_tip").pos[0] == m0.site("arm2_tip").pos[0]
    assert m.body("platform").mass[0] == pytest.approx(m0.body("platform").mass[0] + 0.5, abs=1e-15)
    np.testing.assert_allclose(m.dof_damping[loaded.nominal.drive_index], 2.0)
    # The true model sees the longer arm: its drive 1 sits 1 mm x L / sqrt(L^2 - d^2) further out.
    y = np.zeros(2)
    dq = loaded.true_model.inverse_kinematics(y) - loaded.nominal.inverse_kinematics(y)
    assert abs(dq[0]) == pytest.approx(0.001 * 0.45 / np.sqrt(0.45**2 - 0.2**2), rel=1e-3)
    np.testing.assert_allclose(dq[1:], 0.0, atol=1e-12)
    rotary = family.load("rotary_platform", {"arm_length_delta": 0.001, "platform_mass_scale": 1.2,
                                             "backlash": [0.0, 0.0, 0.0], "motor_mass": 0.5})
    assert rotary.plant_model.site("leg3_tip").pos[0] == pytest.approx(0.351, abs=1e-12)
    assert rotary.plant_model.body("platform").mass[0] == pytest.approx(1.2, abs=1e-12)


def test_refusals_name_the_robot():
    with pytest.raises(ParameterError, match="robot 'star4': perturbation backlash needs 1 or 4 values"):
        family.load("star4", {"backlash": [0.001, 0.0, 0.0]})
    with pytest.raises(ParameterError, match="robot 'rotary_platform': perturbation motor_mass does not apply"):
        family.load("rotary_platform", {"motor_mass": 0.3})
    with pytest.raises(ParameterError, match="robot 'rotary_platform': perturbation motor_inertia 0.01 kg m\\^2 must be below"):
        family.load("rotary_platform", {"backlash": 0.001, "motor_inertia": 0.01})
    with pytest.raises(ParameterError, match="robot 'rotary_platform'.*carriage_mass_scale"):
        family.load("rotary_platform", family.RobotPerturbation(carriage_mass_scale=1.1))
    with pytest.raises(ParameterError, match="robot 'star4'.*1 or 4 values"):
        family.load("star4", {"arm_length_delta": [0.001, 0.0, 0.0]})
    with pytest.raises(ParameterError, match="unknown perturbation 'gap'"):
        family.load("star4", {"gap": 1.0})
    with pytest.raises(ModelError, match="unknown robot 'hexapod'"):
        family.load("hexapod")
    with pytest.raises(ParameterError, match="arm_length_delta"):
        family.RobotPerturbation(arm_length_delta=0.2)


def test_written_mjcf_files_are_the_generator_output(tmp_path):
    for params in robots.ROBOTS.values():
        robot, scene = robots.write_mjcf(params, tmp_path)
        for path in (robot, scene):
            assert path.read_text() == (MJCF_DIR / "robots" / path.name).read_text(), path.name


@pytest.mark.parametrize("name", list(EXPECTED))
def test_record_drive_mass_is_the_drive_space_mass_at_home(name):
    """``Robot.drive_mass`` (the LuGre spring's mass) against the generalized eigenvalues of the
    reduced mass (3) and J_q^T J_q at home: within 5 % of each (measured: Sliding Star 2.609 kg,
    star4 2.502 kg, the rotary platform 0.095 and 0.106 kg m^2)."""
    robot, nominal = family.info(name), family.load(name).nominal
    y, j = np.zeros(robot.dof), nominal.drive_jacobian(np.zeros(robot.dof))
    values = np.linalg.eigvals(np.linalg.solve(j.T @ j, nominal.reduced_mass(y))).real
    assert np.all(np.abs(values / robot.drive_mass - 1.0) <= 0.06), values
    assert robot.drive_units == tuple(nominal.drive_units) and robot.output_units == tuple(nominal.output_units)


@pytest.mark.parametrize("name", ["star4", "rotary_platform"])
def test_backlash_of_a_generated_robot(name):
    """A motor body per drive with a gap, as on Sliding Star: the motor joint's range is the
    gap, the actuator acts on the motor's site, the mass (inertia) on the drive stays the same;
    the true model (the rigid twin) has the plant's coordinates and the nominal drive Jacobian."""
    gaps = (0.001, 0.0, 0.002, 0.0)
    loaded = family.load(name, {"backlash": gaps})
    m, nominal, true = loaded.plant_model, loaded.nominal, loaded.true_model
    assert m.nq == nominal.model.nq + 2 and true.model.nq == m.nq
    np.testing.assert_allclose(m.joint("motor1").range, [-0.0005, 0.0005])
    np.testing.assert_allclose(m.joint("motor3").range, [-0.001, 0.001])
    assert int(m.actuator("drive1").trntype[0]) == int(mujoco.mjtTrn.mjTRN_SITE)
    assert int(m.actuator("drive2").trntype[0]) == int(mujoco.mjtTrn.mjTRN_JOINT)
    base = family.load(name).plant_model
    if name == "star4":
        assert m.body("carriage1").mass[0] + m.body("motor1").mass[0] == pytest.approx(base.body("carriage1").mass[0])
    else:  # the rotor inertia about the axis moves from the link to the motor body
        axis = 1  # body y = the hinge axis
        total = m.body("upper1").inertia[axis] + m.body("motor1").inertia[axis]
        assert total == pytest.approx(base.body("upper1").inertia[axis], rel=1e-12)
    y = np.full(nominal.n_outputs, 0.01)
    np.testing.assert_allclose(true.drive_jacobian(y), nominal.drive_jacobian(y), atol=1e-12)
    np.testing.assert_allclose(true.reduced_mass(y), nominal.reduced_mass(y), rtol=1e-9, atol=1e-12)
    s = true.joint_coordinates(y)
    assert s[m.joint("motor1").qposadr[0]] == 0.0 and s.size == m.nq


@pytest.mark.parametrize("name", list(EXPECTED))
def test_nominal_models_pickle(name):
    nominal = family.load(name).nominal
    other = pickle.loads(pickle.dumps(nominal))
    y = np.full(nominal.n_outputs, 0.01)
    velocities = np.full((2, nominal.n_outputs), 0.2)
    if isinstance(nominal, GenericModel):
        fresh = GenericModel(nominal.model, name)
        a, b = fresh.evaluate(y, velocities), other.evaluate(y, velocities)
        np.testing.assert_array_equal(a.f, b.f)
        np.testing.assert_array_equal(a.s, b.s)
    np.testing.assert_array_equal(nominal.distribute(y, np.zeros_like(y)), other.distribute(y, np.zeros_like(y)))
