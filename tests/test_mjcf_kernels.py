"""The compiled generic model (``sliding_star.model._mjcf_kernels``) against its Python reference.

Every output of ``GenericModel.evaluate``, ``acceleration`` and ``forward_configuration`` on the
compiled path must equal the reference's (the same model with the compiled path off) to 1e-12
relative (of the largest entry of each output), on star4, rotary_platform, delta4, the MJCF of
Sliding Star and a user's file whose outputs are a site's (its output body: a connect to the
site, the slides of negligible mass), at random reachable points: cold (far apart: Newton from qpos0), along paths with
the controllers' warm starts and guesses, with zero and non-zero velocities, and on the
variants the kernel handles besides (loops closed between body anchors, damped drives; a user's
file with a home keyframe in the other assembly mode, a loop closed by a weld, a joint equality).
Where a weld or a joint equality closes a loop, both take Phi_s' s' by the same central
difference of MuJoCo's Phi_s, whose rounding (~1e-16 in Phi_s over the step, ~1e-13 relative)
follows the last bit of the joint velocity s' = R y' (numpy's matrix product against the
kernel's loop): there the velocity terms agree to ``RTOL_DIFFERENCES``. Where the reference
raises, the kernel declines (None) and the model raises the reference's error.
No timing here (``benchmarks/model_candidates.py``).
"""

from __future__ import annotations

import os
import pickle
import shlex
import subprocess
import sysconfig
from pathlib import Path

import sys

import mujoco
import numpy as np
import pytest

from sliding_star import mjcf
from sliding_star.builders import user_mjcf
from sliding_star.builders import generators as robots
from sliding_star.errors import NumericalError, WorkspaceError
from sliding_star.model import mjcf_compiled
from sliding_star.model.mjcf_model import GenericModel

RTOL = 1e-12
#: The velocity terms' tolerance where Phi_s' s' is taken by differences (module docstring).
RTOL_DIFFERENCES = 1e-10
FIELDS = ("s", "reduced_mass", "g", "drive_jacobian", "gravity_force", "f")
SLIDING_STAR_MJCF = Path(mjcf.__file__).parent / "robots" / "sliding_star.xml"
built = pytest.mark.skipif(mjcf_compiled.kernels is None, reason=f"not built: {mjcf_compiled.missing}")


sys.path.insert(0, str(Path(__file__).resolve().parent))
import own_robot  # noqa: E402  (a user's 3-RR, written for the tests)


#: The user's files besides the template (MJCF text, output site, the build's outputs, the
#: model's outputs): a home keyframe in the other assembly mode, a loop closed by a weld, a joint
#: equality, the output site with phi (a weld to the output body) for the outputs x, z, and the
#: turning platform's site with x, z, phi.
USER_VARIANTS = {"three_rr flipped home": (own_robot.flipped_home_xml, "tool", ["x", "z"], None),
                 "three_rr weld loop": (own_robot.weld_loop_xml, "tool", ["x", "z"], None),
                 "three_rr joint equality": (own_robot.joint_coupled_xml, "tool", ["x", "z"], None),
                 "three_rr output weld": (own_robot.three_rr_xml, "tool", ["x", "z", "phi"], ("x", "z")),
                 "turning platform phi": (own_robot.turning_platform_xml, "center", ["x", "z", "phi"], None)}


def load(name: str, folder: Path | None = None) -> tuple[mujoco.MjModel, dict]:
    """A robot's model and the GenericModel options it needs (home, outputs)."""
    if name == "sliding_star.xml":
        return mujoco.MjModel.from_xml_path(str(SLIDING_STAR_MJCF)), {}
    if name == "three_rr site":
        return user_mjcf.build(own_robot.write(folder, True), "tool", ["x", "z"]).model, {}
    if name in USER_VARIANTS:
        text, site, outputs, model_outputs = USER_VARIANTS[name]
        built_file = user_mjcf.build(own_robot.write(folder, name=name.replace(" ", "_") + ".xml", text=text()),
                                     site, outputs)
        options = {"home": built_file.home} | ({} if model_outputs is None else {"outputs": model_outputs})
        return built_file.model, options
    return robots.build_model(name), {}


def pair(model: mujoco.MjModel, name: str = "MJCF", **options) -> tuple[GenericModel, GenericModel]:
    """The model on its compiled path and the same model on the Python reference."""
    compiled, reference = GenericModel(model, name, **options), GenericModel(model, name, **options)
    reference._compiled = None
    return compiled, reference


def close(a, b, rtol: float = RTOL) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and float(np.abs(a - b).max(initial=0.0)) <= rtol * max(float(np.abs(b).max(initial=0.0)), 1e-300)


def reachable(gm: GenericModel, rng, count: int, radius: float = 0.06) -> list[np.ndarray]:
    """Platform positions in a disk (orientation within +-0.2 rad; in space a ball) that pass the
    workspace check."""
    out = []
    while len(out) < count:
        y = np.zeros(gm.n_outputs)
        angle, r = rng.uniform(0, 2 * np.pi), radius * np.sqrt(rng.uniform())
        y[:2] = r * np.array([np.cos(angle), np.sin(angle)])
        if "phi" in gm.output_names:
            y[2] = rng.uniform(-0.2, 0.2)
        elif y.size == 3:
            y[2] = rng.uniform(-radius, radius)
        try:
            gm.check_workspace(y)
        except WorkspaceError:
            continue
        out.append(y)
    return out


def velocities(rng, k: int) -> np.ndarray:
    """A difference linearization's rows: y', a zero row (f = 0 exactly), components zeroed, a small probe."""
    yd = rng.uniform(-0.5, 0.5, k)
    return np.vstack([yd, np.zeros(k), yd * np.triu(np.ones(k), 1)[0], np.full(k, 1e-3)])


def assert_same_evaluation(a, b, rtol_f: float = RTOL) -> None:
    for field in FIELDS:
        assert close(getattr(a, field), getattr(b, field), rtol_f if field == "f" else RTOL), field
    assert np.all(a.f[1] == 0.0)


@pytest.fixture(scope="module", params=["star4", "rotary_platform", "delta4", "sliding_star.xml", "three_rr site",
                                        *USER_VARIANTS])
def robot(request, tmp_path_factory):
    model, options = load(request.param, tmp_path_factory.mktemp("own"))
    return request.param, model, options


def velocity_tolerance(model: mujoco.MjModel) -> float:
    """``RTOL``, or ``RTOL_DIFFERENCES`` where not every loop is a connect (module docstring)."""
    return RTOL if GenericModel(model)._points is not None else RTOL_DIFFERENCES


def _c_compiler_works(tmp: Path) -> bool:
    source = tmp / "probe.c"
    source.write_text("int probe(void) { return 1; }\n", encoding="utf-8")
    cc = shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")
    try:
        done = subprocess.run([*cc, "-c", str(source), "-o", str(tmp / "probe.o")], capture_output=True, timeout=60)
    except OSError:
        return False
    return done.returncode == 0


def test_kernel_is_built_wherever_a_c_compiler_works(tmp_path):
    """The build is optional; with a working C compiler on a POSIX system it must be there."""
    if os.name != "posix" or not _c_compiler_works(tmp_path):
        pytest.skip("no working C compiler, or not a POSIX system")
    assert mjcf_compiled.kernels is not None, mjcf_compiled.missing
    assert mjcf_compiled.missing == ""


@built
def test_every_robot_of_the_family_runs_compiled(robot):
    name, model, options = robot
    assert GenericModel(model, name, **options)._compiled is not None


@built
def test_evaluate_equals_the_reference_cold(robot):
    """Points further apart than the warm radius: both close the loops from qpos0 every call."""
    name, model, options = robot
    compiled, reference = pair(model, name, **options)
    rng = np.random.default_rng(1)
    for y in reachable(reference, rng, 15):
        v = velocities(rng, y.size)
        assert_same_evaluation(compiled.evaluate(y, v), reference.evaluate(y, v), velocity_tolerance(model))


@built
def test_evaluate_and_acceleration_along_a_path_with_warm_starts(robot):
    """A controller's calls along a path in 0.1 mm (0.1 mrad) steps: acceleration at the new y
    (the velocity estimate), then evaluate at the same y with the last s as the guess."""
    name, model, options = robot
    compiled, reference = pair(model, name, **options)
    rng = np.random.default_rng(2)
    start = reachable(reference, rng, 1, radius=0.03)[0]
    guesses = [None, None]
    u = reference.distribute(start, rng.normal(0.0, 20.0, start.size))  # not at rest: y'' = 0 would be rounding
    for i in range(60):
        y = start + 1e-4 * i * np.linspace(1.0, -0.5, start.size)
        yd = rng.uniform(-0.3, 0.3, y.size) * (i % 5 != 0)  # now and then at rest
        assert close(compiled.acceleration(y, yd, u), reference.acceleration(y, yd, u), velocity_tolerance(model))
        v = velocities(rng, y.size)
        ev = [gm.evaluate(y, v, g) for gm, g in zip((compiled, reference), guesses)]
        assert_same_evaluation(*ev, velocity_tolerance(model))
        guesses = [e.s for e in ev]


@built
def test_acceleration_equals_the_reference(robot):
    name, model, options = robot
    compiled, reference = pair(model, name, **options)
    rng = np.random.default_rng(3)
    for y in reachable(reference, rng, 15):
        yd = rng.uniform(-0.5, 0.5, y.size)
        u = rng.uniform(-1, 1, model.nu) * model.actuator_ctrlrange[:, 1]
        for v in (yd, np.zeros_like(yd)):
            assert close(compiled.acceleration(y, v, u), reference.acceleration(y, v, u), velocity_tolerance(model))


@built
def test_forward_kinematics_equals_the_reference(robot):
    """The drive positions of reachable points, cold (from qpos0), along a path with the last
    solution as the guess (warm starts), and slightly inconsistent (a least-squares fit)."""
    name, model, options = robot
    compiled, reference = pair(model, name, **options)
    rng = np.random.default_rng(4)
    for y in reachable(reference, rng, 10):
        q = reference.inverse_kinematics(y)
        assert close(compiled.forward_configuration(q), reference.forward_configuration(q))
        inconsistent = q + rng.normal(0.0, 1e-6, q.size)
        assert close(compiled.forward_configuration(inconsistent), reference.forward_configuration(inconsistent))
    start = reachable(reference, rng, 1, radius=0.03)[0]
    guesses = [None, None]
    for i in range(40):
        q = reference.inverse_kinematics(start + 2e-5 * i)
        s = [gm.forward_configuration(q, g) for gm, g in zip((compiled, reference), guesses)]
        assert close(s[0], s[1])
        assert close(compiled.forward_kinematics(q, s[0]), reference.forward_kinematics(q, s[1]))
        guesses = s


@built
def test_body_anchored_loops_and_damped_drives_run_compiled():
    """<connect> between body anchors (not sites: no site residual in the forward kinematics) and
    damped, armatured drives (the passive forces change with the velocity) on the compiled path."""
    spec = robots.build_spec(robots.ROBOTS["star4"])
    for i in range(1, 5):
        eq = spec.equality(f"loop{i}")
        eq.objtype, eq.name1, eq.name2 = mujoco.mjtObj.mjOBJ_BODY, f"arm{i}", "platform"
        eq.data[:3] = [0.45, 0.0, 0.0]  # the arm tip in the arm's frame
    anchored = spec.compile()
    damped = robots.build_model("star4")
    drives = GenericModel(damped).drive_index
    damped.dof_damping[drives], damped.dof_armature[drives] = 8.0, 0.2
    rng = np.random.default_rng(5)
    for model in (anchored, damped):
        compiled, reference = pair(model)
        assert compiled._compiled is not None
        for y in reachable(reference, rng, 5):
            v = velocities(rng, y.size)
            assert_same_evaluation(compiled.evaluate(y, v), reference.evaluate(y, v))
            u = rng.uniform(-1, 1, model.nu) * 10.0
            assert close(compiled.acceleration(y, v[0], u), reference.acceleration(y, v[0], u))
            q = reference.inverse_kinematics(y)
            assert close(compiled.forward_configuration(q), reference.forward_configuration(q))


@built
def test_the_kernel_declines_where_the_reference_raises():
    """Out of reach, impossible or non-finite drive positions: the kernel returns None and the
    model raises what the reference raises."""
    compiled, reference = pair(load("star4")[0])
    kernel = compiled._compiled
    far = np.array([1.0, 1.0])
    assert kernel.evaluate(far, np.zeros((1, 2)), None) is None
    assert kernel.acceleration(far, np.zeros(2), np.zeros(4)) is None
    for gm in (compiled, reference):
        with pytest.raises(NumericalError, match="do not close|singular|non-finite"):
            gm.evaluate(far, np.zeros((1, 2)))
    q = reference.inverse_kinematics(np.array([0.01, 0.02]))
    impossible = q + np.array([0.2, 0.0, 0.0, 0.0])  # one drive 200 mm off the others' loops
    assert kernel.forward(impossible, None) is None
    with pytest.raises(WorkspaceError, match="impossible together"):
        compiled.forward_configuration(impossible)
    assert kernel.forward(np.array([np.nan, 0.0, 0.0, 0.0]), None) is None
    with pytest.raises(NumericalError, match="finite drive positions"):
        compiled.forward_configuration(np.array([np.nan, 0.0, 0.0, 0.0]))
    assert kernel.forward(q[:3], None) is None  # the wrong number of drives
    assert kernel.evaluate(np.array([0.01, np.inf]), np.zeros((1, 2)), None) is None
    # After declining, the next calls give the reference's numbers again.
    y = np.array([0.01, 0.02])
    assert_same_evaluation(compiled.evaluate(y, np.array([[0.1, 0.2], [0.0, 0.0]])),
                           reference.evaluate(y, np.array([[0.1, 0.2], [0.0, 0.0]])))


@built
def test_models_outside_the_kernel_run_the_reference():
    """A non-square closure (more kept rows than other coordinates): no compiled model."""
    gm = GenericModel(load("star4")[0])
    args = (gm.model, gm._rows, gm.platform_index, gm.drive_index, gm._ne)
    assert mjcf_compiled.compiled_model(*args, None, False, 4) is not None  # Phi_s' s' by differences
    assert mjcf_compiled.compiled_model(gm.model, gm._rows[:-1], *args[2:], gm._points, False, 4) is None


@built
def test_welds_joint_equalities_and_homes_run_compiled(tmp_path):
    """A loop closed by a weld, a joint equality, a home keyframe other than qpos0 and an output
    site with phi (a weld to the output body): compiled; the joint-coupled file is the template's
    mechanism (the same kinematics and gravity force); with phi among the outputs the rows are
    not square (the reference runs)."""
    path = own_robot.write(tmp_path, True)
    turning = user_mjcf.build(path, "tool", ["x", "z", "phi"])
    assert GenericModel(turning.model, outputs=("x", "z"), home=turning.home).compiled is not None
    assert GenericModel(turning.model, home=turning.home).compiled is None  # 10 rows, 9 other coordinates
    text = own_robot.three_rr_xml().replace('qpos="0 0 0 0 0 0"', 'qpos="0.001 0 0 0 0 0"')
    moved = user_mjcf.build(own_robot.write(tmp_path, name="moved.xml", text=text), "tool", ["x", "z"])
    assert GenericModel(moved.model, home=moved.home).compiled is not None  # the closures start from home
    coupled = own_robot.write(tmp_path, name="coupled.xml", text=own_robot.joint_coupled_xml())
    joint = user_mjcf.build(coupled, "tool", ["x", "z"])
    plain = user_mjcf.build(path, "tool", ["x", "z"])
    a, b = GenericModel(joint.model, home=joint.home), GenericModel(plain.model)
    assert a.compiled is not None and b.compiled is not None
    y, v = np.array([0.02, -0.01]), np.array([[0.2, -0.1]])
    np.testing.assert_allclose(a.inverse_kinematics(y), b.inverse_kinematics(y), atol=1e-12)
    np.testing.assert_allclose(a.gravity_force(y), b.gravity_force(y), rtol=1e-10)
    np.testing.assert_allclose(a.evaluate(y, v).f, b.evaluate(y, v).f, rtol=1e-9)  # by differences vs exact


@built
def test_the_compiled_closures_start_from_home(tmp_path):
    """A home keyframe in the other assembly mode: the compiled model closes the loops there
    (every elbow flipped against the closure from qpos0), with the reference's numbers."""
    model, options = load("three_rr flipped home", tmp_path)
    compiled, reference = pair(model, **options)
    from_qpos0 = GenericModel(model)
    assert compiled.compiled is not None
    elbows = np.array([model.jnt_qposadr[model.joint(f"elbow{i}").id] for i in (1, 2, 3)])
    for y in (np.array([0.01, -0.02]), np.zeros(2)):
        s, s0 = compiled.joint_coordinates(y), from_qpos0.joint_coordinates(y)
        ev = compiled.evaluate(y, np.zeros((1, 2)))
        assert close(ev.s, reference.evaluate(y, np.zeros((1, 2))).s)
        assert np.all(np.abs(ev.s[elbows] - s0[elbows]) > 1.0) and close(ev.s, s)
        q = reference.inverse_kinematics(y)
        assert close(compiled.forward_configuration(q), reference.forward_configuration(q))


@built
def test_a_pickled_model_runs_compiled_with_the_same_numbers():
    compiled, reference = pair(load("rotary_platform")[0], "rotary_platform")
    copy = pickle.loads(pickle.dumps(compiled))
    assert copy._compiled is not None
    y, v = np.array([0.01, -0.02, 0.05]), np.array([[0.1, 0.0, -0.2], [0.0, 0.0, 0.0]])
    assert_same_evaluation(copy.evaluate(y, v), reference.evaluate(y, v))
