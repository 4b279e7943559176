"""Controllers from anywhere and the plug-in contract: ``module:factory`` names in scenario files
and sweeps, entry points, the listing, one name per controller, made and reset once, a failing
controller's run, diagnostics, the fast model terms and the user-controller example."""

from __future__ import annotations

import json
import os
import runpy
import shlex
import subprocess
import sys
import sysconfig
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.controllers import plugins
from sliding_star.controllers.api import BackwardDifference, ModelTerms, ReferenceWindow
from sliding_star.controllers.gravity import GravityCompensated, GravityCompensation
from sliding_star.scenarios import api, catalogue, cli, config, recording, runner, sweep
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.controllers import compiled
from sliding_star.errors import ParameterError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
PLUGIN = EXAMPLES / "plugin_package"

# A user's module: a gravity hold scaled by ``scale`` (scale 1 is the built-in ``gravity``), one that
# raises a plain RuntimeError at a given step, and counters of factory and reset calls.
USER_MODULE = '''
import numpy as np
from sliding_star.controllers.gravity import GravityCompensation

CALLS = {"factory": 0, "reset": 0}


class Scaled:
    horizon = 1

    def __init__(self, scale):
        self.scale, self.inner, self.k = scale, GravityCompensation(), 0

    def reset(self, model, ts):
        CALLS["reset"] += 1
        self.inner.reset(model, ts)

    def control(self, k, measurement, reference):
        self.k = k
        return self.scale * self.inner.control(k, measurement, reference)

    def diagnostics(self):
        return {"step": float(self.k), "scale": self.scale}


def make_scaled(scale: float = 1.0):
    """A scaled gravity hold.

    Parameters
    ----------
    scale : float
        Factor on the gravity compensation [-].
    """
    CALLS["factory"] += 1
    return Scaled(scale)


class Boom(Scaled):
    def __init__(self, at):
        super().__init__(1.0)
        self.at = at

    def control(self, k, measurement, reference):
        if k == self.at:
            raise RuntimeError("solver diverged\\nsecond line")
        return super().control(k, measurement, reference)


def make_boom(at: int = 50):
    return Boom(at)


def make_bad_reset():
    class Bad(Scaled):
        def reset(self, model, ts):
            raise KeyError("no licence")
    return Bad(1.0)
'''

SCENARIO = '''
[scenario]
name = "{name}"

[reference]
planner = "hold"
position = [0.02, 0.01]

[timing]
duration = 0.3

[output]
dir = "{out}"
figure = false

{controllers}
'''


def _scenario(tmp: Path, controllers_toml: str, name: str = "user", module: str = "user_ctrl") -> Path:
    """A scenario file with a user module ``module``.py beside it (unique name: no import cache)."""
    (tmp / f"{module}.py").write_text(USER_MODULE, encoding="utf-8")
    path = tmp / f"{name}.toml"
    text = SCENARIO.format(name=name, out=(tmp / "runs").as_posix(),
                           controllers=textwrap.dedent(controllers_toml).replace("MODULE", module))
    path.write_text(text, encoding="utf-8")
    return path


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_module_factory_from_a_scenario_file_gets_its_parameters(tmp_path, capsys):
    """scale = 1 gives exactly the forces of the built-in ``gravity`` (the same run to the bit);
    scale = 0.99 holds 1 % too little, so it sags by millimetres (the keyword reached the
    factory)."""
    path = _scenario(tmp_path, '''
        [[controllers]]
        name = "MODULE:make_scaled"
        label = "mine"
        scale = 1.0

        [[controllers]]
        name = "gravity"

        [[controllers]]
        name = "MODULE:make_scaled"
        label = "weak"
        scale = 0.99
        ''', module="user_ctrl_a")
    code, out, err = _run(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"], capsys)
    assert code == 0, err
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())["controllers"]
    assert m["mine"]["rms_error_mm"] == m["gravity"]["rms_error_mm"]
    assert m["mine"]["copper_loss_J"] == m["gravity"]["copper_loss_J"]
    assert m["weak"]["max_error_mm"] > 1.0 > 1e3 * m["mine"]["max_error_mm"]
    resolved = tomllib.loads((tmp_path / "run" / "scenario.toml").read_text(encoding="utf-8"))
    assert [c["name"] for c in resolved["controllers"]] == ["user_ctrl_a:make_scaled", "gravity",
                                                            "user_ctrl_a:make_scaled"]


def test_module_factory_in_a_sweep_varies_its_parameter(tmp_path):
    path = _scenario(tmp_path, '''
        [[controllers]]
        name = "MODULE:make_scaled"
        label = "mine"
        ''', module="user_ctrl_b")
    grid = sweep.expand(sweep.SweepSpec(path, axes=(sweep.parse_param("controllers.mine.scale=0.99,1.0"),)))
    result = sweep.run(grid, sweep.EngineConfig(workers=1))
    rms = [oc.metrics["mine"]["rms_error_mm"] for oc in result.outcomes]
    direct = [api.run(path, {"controllers.mine.scale": s}).metrics["mine"]["rms_error_mm"] for s in (0.99, 1.0)]
    assert rms == direct and rms[0] > 10 * rms[1]


def test_module_factory_errors_are_one_line(tmp_path):
    (tmp_path / "broken_ctrl.py").write_text("1 / 0\n", encoding="utf-8")
    for name, expected in (("no_such_module_xyz:make", "not found on sys.path nor in"),
                           ("user_ctrl_c:missing", "has no 'missing'"),
                           ("user_ctrl_c:make_scaled:x", "expected 'package.module:factory'"),
                           ("user_ctrl_c:make_bad_reset", "set-up raised KeyError"),
                           ("broken_ctrl:make", "importing controller module 'broken_ctrl' raised ZeroDivisionError")):
        path = _scenario(tmp_path, f'[[controllers]]\nname = "{name}"\n', module="user_ctrl_c")
        with pytest.raises(ScenarioError) as exc:
            runner.prepare(config.load(path))
        assert expected in str(exc.value) and "\n" not in str(exc.value)


def test_controller_made_and_reset_once_per_run(tmp_path):
    path = _scenario(tmp_path, '''
        [[controllers]]
        name = "MODULE:make_scaled"
        ''', module="user_ctrl_d")
    scn = config.load(path)  # validation reads the factory's signature, calls nothing
    calls = sys.modules["user_ctrl_d"].CALLS
    assert calls == {"factory": 0, "reset": 0}
    runner.execute(runner.prepare(scn))
    assert calls == {"factory": 1, "reset": 1}


def test_runtime_error_mid_run_fails_only_its_run(tmp_path, capsys):
    """The failing controller's run is marked failed with the message (first line) at its
    time; the others run in full; metrics and recording are written; exit status 1."""
    path = _scenario(tmp_path, '''
        [[controllers]]
        name = "MODULE:make_boom"
        label = "boom"
        at = 50

        [[controllers]]
        name = "gpc-full"
        ''', module="user_ctrl_e")
    out = tmp_path / "run"
    code, _, err = _run(["run", str(path), "--out", str(out), "--quiet"], capsys)
    assert code == 1
    m = json.loads((out / "metrics.json").read_text())["controllers"]
    expected = "failed: controller 'boom' raised RuntimeError at t = 0.100 s: solver diverged"
    assert m["boom"]["status"] == expected and m["boom"]["steps"] == 50
    assert m["gpc-full"]["status"] == "ok" and m["gpc-full"]["steps"] == 150  # 0.3 s at 2 ms
    assert f"boom: {expected}" in err and "second line" not in err
    paths = recording.entity_paths(out / "run.rrd")
    assert recording.controller_path("gpc-full", "error", "norm") in paths


def test_diagnostics_land_in_metrics_and_recording(tmp_path):
    path = _scenario(tmp_path, '''
        [[controllers]]
        name = "MODULE:make_scaled"
        label = "mine"
        ''', module="user_ctrl_f")
    out = tmp_path / "run"
    result = api.run(path, out=out)
    steps = result.steps
    d = json.loads((out / "metrics.json").read_text())["controllers"]["mine"]["diagnostics"]
    assert d["step"] == {"mean": (steps - 1) / 2, "min": 0.0, "max": steps - 1.0, "last": steps - 1.0, "count": steps}
    assert d["scale"]["mean"] == 1.0
    _, values = recording.read_scalar_series(out / "run.rrd", recording.controller_path("mine", "diagnostics", "step"))
    assert np.array_equal(values.reshape(-1), np.arange(steps, dtype=float))
    assert np.array_equal(result["mine"].diagnostics["step"], np.arange(steps, dtype=float))


def _entry_point_dist(tmp: Path) -> Path:
    """A dist-info of the example plug-in, its entry points copied from its pyproject.toml: what
    ``pip install examples/plugin_package`` puts on sys.path, without a build or network."""
    project = tomllib.loads((PLUGIN / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    dist = tmp / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    group = plugins.ENTRY_POINT_GROUP
    lines = [f"[{group}]"] + [f"{k} = {v}" for k, v in project["entry-points"][group].items()]
    (dist / "entry_points.txt").write_text("\n".join(lines) + "\n")
    return tmp


def test_installed_plugin_runs_by_its_entry_point_name(tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(_entry_point_dist(tmp_path)))
    monkeypatch.syspath_prepend(str(PLUGIN / "src"))
    assert "example-task-pid" in plugins.entry_points()
    listed = {c["name"]: c for c in json.loads(catalogue.controllers_json())}
    assert listed["example-task-pid"]["source"].startswith("entry point of sliding-star-example-plugin==0.1.0")
    assert [p["name"] for p in listed["example-task-pid"]["parameters"]] == ["kp", "ki", "kd"]
    assert "[1/s^2]" in listed["example-task-pid"]["parameters"][0]["doc"]
    out = tmp_path / "run"
    code, _, err = _run(["run", str(PLUGIN / "task_pid.toml"), "--duration", "0.2", "--out", str(out), "--quiet"],
                        capsys)
    assert code == 0, err
    m = json.loads((out / "metrics.json").read_text())["controllers"]
    assert set(m) == {"example-task-pid", "gpc-full"}
    assert m["example-task-pid"]["diagnostics"]["force_norm"]["count"] == 100
    assert m["example-task-pid"]["rms_error_mm"] < 1.0


def test_unknown_name_lists_every_kind_and_suggests():
    with pytest.raises(ParameterError, match="did you mean 'gpc'") as exc:
        controllers.make("gcp")
    assert "'package.module:factory'" in str(exc.value)


def test_one_name_per_controller():
    """``gpc`` is an alias: scenario files, tables and metrics say ``gpc-full``."""
    assert "gpc-full" in controllers.available() and "gpc" not in controllers.available()
    assert type(controllers.make("gpc")) is type(controllers.make("gpc-full"))
    assert plugins.canonical("gpc+gravity") == "gpc-full+gravity"
    scn = config.from_raw({"reference": {"planner": "test_trajectory"}, "controllers": [{"name": "gpc", "n": 10}]},
                          ROOT / "x.toml")
    assert scn.controllers == [{"name": "gpc-full", "label": "gpc-full", "params": {"n": 10}}]
    assert [c["label"] for c in runner.prepare(config.load("paper_experiment"), only=["gpc"]).controllers] == ["gpc-full"]
    for path in sorted(config.SCENARIO_DIR.glob("*.toml")):
        for c in config.load(path).controllers:
            assert c["name"].partition("+")[0] in controllers.available(), (path.name, c["name"])


def test_listing_and_version(tmp_path, capsys):
    code, out, _ = _run(["controllers", "--format", "json"], capsys)
    assert code == 0
    listed = {c["name"]: c for c in json.loads(out)}
    gpc = listed["gpc-full"]
    assert gpc["aliases"] == ["gpc"] and gpc["source"] == "built-in (sliding_star.controllers.gpc_controller)"
    n = next(p for p in gpc["parameters"] if p["name"] == "n")
    assert n["default"] == 20 and "[samples]" in n["doc"]
    path = _scenario(tmp_path, '[[controllers]]\nname = "MODULE:make_scaled"\n', module="user_ctrl_g")
    code, out, _ = _run(["controllers", str(path)], capsys)
    assert code == 0 and "user_ctrl_g:make_scaled  [module user_ctrl_g (" in out and "Factor on the gravity" in out
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    out = capsys.readouterr().out
    assert out.startswith("sliding-star ") and "MuJoCo 4." in out and "Rerun 0." in out
    assert ("compiled kernels on" in out) == compiled.available()


def _c_compiler_works(tmp: Path) -> bool:
    """Whether the C compiler a build would use (``CC``, else Python's) compiles a C file."""
    source = tmp / "probe.c"
    source.write_text("int probe(void) { return 1; }\n", encoding="utf-8")
    cc = shlex.split(os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc")
    try:
        done = subprocess.run([*cc, "-c", str(source), "-o", str(tmp / "probe.o")], capture_output=True, timeout=60)
    except OSError:
        return False
    return done.returncode == 0


def test_kernels_are_built_wherever_a_c_compiler_works(tmp_path):
    """The build is optional (setup.py skips what it cannot compile); with a working compiler
    it must have built the kernels, else they are off and ``sliding-star run`` says so."""
    assert (compiled.status_line() == "") == compiled.available()
    if not compiled.available():
        assert compiled.status_line().startswith("compiled kernels are off")
    if not _c_compiler_works(tmp_path):
        pytest.skip(f"no working C compiler ({sysconfig.get_config_var('CC')}, CC={os.environ.get('CC')})")
    assert compiled.available(), compiled.missing
    assert compiled.status_line() == ""


def test_model_terms_match_the_model():
    """The fast form of (3) and (6) against ``RobotModel`` at random states, 1e-12 relative."""
    model = RobotModel.from_mjcf()
    terms = ModelTerms(model)
    rng = np.random.default_rng(3)
    for _ in range(50):
        y, force = rng.uniform(-0.08, 0.08, 2), rng.normal(0.0, 30.0, 2)
        u = model.distribute(y, force)
        assert np.allclose(terms.distribute(y, force), u, rtol=1e-12, atol=1e-12 * np.abs(u).max())
        assert np.allclose(terms.reduced_mass(y), model.reduced_mass(y), rtol=1e-12, atol=0)


def test_velocity_and_window_helpers():
    v = BackwardDifference(0.002)
    assert np.array_equal(v.update([0.1, 0.2]), [0.0, 0.0])  # zero at the first step
    assert np.allclose(v.update([0.1002, 0.1998]), [0.1, -0.1], rtol=1e-9)
    w = ReferenceWindow(np.arange(6.0).reshape(3, 2), np.zeros((3, 2)), np.ones((3, 2)))
    assert np.array_equal(w.sample(1)[0], [0.0, 1.0]) and np.array_equal(w.sample(3)[0], [4.0, 5.0])
    with pytest.raises(ParameterError, match="1 ... 3"):
        w.sample(0)


def test_user_controller_example_and_the_gravity_pitfall():
    """The documented example holds its target to nanometres; composed with ``+gravity`` it would
    compensate gravity twice (distribute already includes it) and sag by millimetres."""
    ns = runpy.run_path(str(EXAMPLES / "user_controller.py"))
    assert ns["main"](steps=400) < 1e-7
    model, plant = RobotModel.from_mjcf(), Plant.from_mjcf(ts=0.002)
    twice = GravityCompensated(ns["make_task_pd"]())
    twice.reset(model, plant.ts)
    plant.reset((0.0, 0.0))
    target = np.array([0.03, 0.02])
    window = ReferenceWindow(target[None, :], np.zeros((1, 2)), np.zeros((1, 2)))
    for k in range(400):
        plant.step(twice.control(k, plant.measure(), window))
    assert np.linalg.norm(plant.platform_position() - target) > 1e-3
    assert isinstance(GravityCompensation(), controllers.Controller)
