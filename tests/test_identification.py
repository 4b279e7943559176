"""Identification of the plant (``sliding-star identify``, ``[model] identified``): the estimates
against the plant's own parameters, the tracking with the identified model, the standard
deviations under encoder noise, and the refusals (docs/identification.md has the numbers).

Kept cheap: one noise-free and one noisy identification of Sliding Star (6 s experiments tracked
by full-action GPC), one of star4 (a 3 s experiment tracked by PSD with gravity compensation)
and two 4 s GPC runs; the refusals stop before any experiment.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sliding_star.scenarios import cli, config, identified, runner
from sliding_star.scenarios.identify import core, estimate, excitation
from sliding_star.scenarios.identify import model as model_mod
from sliding_star.scenarios.schema import ScenarioError

#: The perturbed Sliding Star of the brief's numbers.
PLANT = {"payload": 0.8, "carriage_mass_scale": 1.2, "viscous_friction": [6.0, 6.0, 6.0]}
#: Tolerances of the estimates: payload [kg], carriage_mass_scale [-], viscous friction [N s/m].
TOLERANCE = {"payload": 0.04, "carriage_mass_scale": 0.06, "viscous_friction": 0.6}


def _scenario(tmp: Path, name: str, plant: dict, extra: str = "", controller: str = "gpc-full",
              reference: str = 'planner = "test_trajectory"') -> Path:
    def value(v):
        return "[" + ", ".join(repr(float(x)) for x in v) + "]" if isinstance(v, list) else repr(v)
    lines = ["[plant]"] + [f"{k} = {value(v)}" for k, v in plant.items()]
    text = "\n".join(lines) + f"\n\n[reference]\n{reference}\n\n[[controllers]]\nname = \"{controller}\"\n" + extra
    path = tmp / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def sliding(tmp_path_factory):
    """``sliding-star identify`` of the perturbed Sliding Star, noise-free: its folder and stdout."""
    tmp = tmp_path_factory.mktemp("ident")
    path = _scenario(tmp, "perturbed", PLANT)
    code = cli.main(["identify", str(path), "--out", str(tmp / "id"), "--quiet", "--format", "json"])
    assert code == 0
    return tmp, path


def test_identify_writes_the_folder_and_the_estimates_are_within_tolerance(sliding, capsys):
    tmp, _ = sliding
    folder = tmp / "id"
    assert sorted(p.name for p in folder.iterdir()) == ["figure.png", "identified.toml", "metrics.json", "run.rrd"]
    doc = tomllib.loads((folder / "identified.toml").read_text(encoding="utf-8"))
    assert set(doc) == {"parameters", "std", "excitation"}
    p, std = doc["parameters"], doc["std"]
    assert set(p) == set(std) == {"payload", "carriage_mass_scale", "viscous_friction", "coulomb_friction",
                                  "arm_length_delta"}
    assert abs(p["payload"] - 0.8) <= TOLERANCE["payload"]  # measured: 1e-5 kg
    assert abs(p["carriage_mass_scale"] - 1.2) <= TOLERANCE["carriage_mass_scale"]  # measured: 3e-6
    assert np.max(np.abs(np.array(p["viscous_friction"]) - 6.0)) <= TOLERANCE["viscous_friction"]  # 2e-4 N s/m
    assert np.max(np.abs(p["coulomb_friction"])) < 0.01 and np.max(np.abs(p["arm_length_delta"])) < 1e-6
    exc = doc["excitation"]
    assert exc["robot"] == "sliding_star" and exc["controller"] == "gpc-full" and exc["duration"] == pytest.approx(6.0)
    assert 1.0 <= exc["condition_number"] < 20.0  # measured 4.5: a well-conditioned regressor
    metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["parameters"]["payload"] == pytest.approx(p["payload"], rel=1e-9)
    # The held-out drive forces: the identified model predicts them ~1000x better than the nominal.
    val = metrics["validation"]
    assert val["samples"] > 50 and val["rms_force_error_identified"] < 1e-2 * val["rms_force_error_nominal"]


def test_gpc_with_the_identified_model_tracks_better(sliding):
    """Full-action GPC on the test trajectory, plant as [plant] says: RMS error <= 0.02x and final
    error <= 0.01x those of the nominal model (measured: 0.0023x and 0.0013x; 0.24x RMS before the
    closed form took the identified viscous friction)."""
    tmp, _ = sliding
    nominal_path = _scenario(tmp, "nominal", PLANT)
    ident_path = _scenario(tmp, "identified", PLANT, '\n[model]\nidentified = "id/identified.toml"\n')
    out = {}
    for tag, path in (("nominal", nominal_path), ("identified", ident_path)):
        scn = config.load(path)
        result = runner.execute(runner.prepare(scn))
        out[tag] = result.metrics["gpc-full"]
    assert out["identified"]["rms_error_mm"] <= 0.02 * out["nominal"]["rms_error_mm"], out
    assert out["identified"]["final_error_um"] <= 0.01 * out["nominal"]["final_error_um"], out
    assert runner.model_line(config.load(ident_path), ["gpc-full"]).startswith("model: identified (")
    assert runner.model_line(config.load(nominal_path), ["gpc-full"]) == "model: nominal sliding_star for gpc-full"


def test_estimates_under_encoder_noise_lie_within_three_standard_deviations(tmp_path):
    path = _scenario(tmp_path, "noisy", PLANT, '\n[sensors]\nnoise = 1e-6\n')
    scn = config.load(path)
    ident = core.identify(scn, model_mod.default_keys("sliding_star"))
    for key in ident.keys:
        est, std = np.atleast_1d(ident.parameters[key]), np.atleast_1d(ident.std[key])
        truth = np.broadcast_to(np.asarray(scn.plant[key], dtype=float), est.shape)
        assert np.all(std > 0), (key, std)
        assert np.all(np.abs(est - truth) <= 3.0 * std), (key, est, std, truth)
    assert abs(ident.parameters["payload"] - 0.8) <= TOLERANCE["payload"]


def test_star4_is_identified_with_its_four_drives(tmp_path):
    """A generic robot: star4 with Coulomb friction too, a 3 s experiment tracked by PSD + gravity."""
    plant = {"robot": "star4", "payload": 0.5, "carriage_mass_scale": 1.3, "viscous_friction": [5.0] * 4,
             "coulomb_friction": [1.0] * 4, "arm_length_delta": [0.002, -0.001, 0.0, 0.001]}
    path = _scenario(tmp_path, "star4", plant, controller="psd+gravity",
                     reference='planner = "hold"\nduration = 1.0')
    scn = config.load(path)
    ident = core.identify(scn, model_mod.default_keys("star4"), cfg=excitation.ExcitationConfig(duration=3.0))
    p = ident.parameters
    assert abs(p["payload"] - 0.5) < 0.02 and abs(p["carriage_mass_scale"] - 1.3) < 0.01
    assert np.max(np.abs(np.array(p["viscous_friction"]) - 5.0)) < 0.2  # measured: 0.02 N s/m
    assert np.max(np.abs(np.array(p["coulomb_friction"]) - 1.0)) < 0.05  # measured: 0.01 N
    assert np.max(np.abs(np.array(p["arm_length_delta"]) - plant["arm_length_delta"])) < 1e-6
    assert ident.validation["rms_identified"] < 0.05 * ident.validation["rms_nominal"]
    model = identified.identified_model("star4", p)
    assert model.n_drives == 4 and model.name == "star4"


def test_a_parameter_the_experiment_cannot_identify_is_named_with_the_identifiable_combination(tmp_path):
    """payload and platform_mass_scale both add platform mass: refused before the experiment."""
    scn = config.load(_scenario(tmp_path, "both", PLANT))
    with pytest.raises(estimate.IdentificationError) as err:
        core.prepare_design(scn, ("payload", "platform_mass_scale"), excitation.ExcitationConfig(candidates=1))
    text = str(err.value)
    assert "platform_mass_scale" in text and "payload" in text and "is identifiable" in text
    assert "(platform_mass_scale - 1)" in text and "\n" not in text


def test_rank_check_names_the_combination():
    """Two proportional columns: the second is a combination of the first, with its factor."""
    cols = model_mod.unknowns("sliding_star", ("payload", "platform_mass_scale"))
    w = np.random.default_rng(0).standard_normal((50, 1)) @ np.array([[1.0, 1.8]])
    with pytest.raises(estimate.IdentificationError, match=r"payload \+ 1\.8 x \(platform_mass_scale - 1\)"):
        estimate.identifiability(w, cols)
    assert estimate.identifiability(np.eye(3), model_mod.unknowns("sliding_star", ("viscous_friction",))) == 1.0


def _identified_file(tmp: Path, parameters: str, robot: str = "sliding_star") -> Path:
    path = tmp / "identified.toml"
    path.write_text(f"[parameters]\n{parameters}\n\n[std]\n\n[excitation]\nrobot = \"{robot}\"\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("parameters, robot, needle", [
    ("payload = 0.8\nbacklash = [0.0, 0.0, 0.0]", "sliding_star", "[parameters].backlash: unknown key"),
    ("payload = 9.0", "sliding_star", "[parameters].payload: 9 is out of range"),
    ("viscous_friction = [1.0, 2.0]", "sliding_star", "expected 3 numbers"),
    ("payload = 0.8", "star4", "[excitation].robot: made for robot 'star4'"),
    ("carriage_mass_scale = 1.2", "rotary_platform", "[parameters].carriage_mass_scale: unknown key"),
])
def test_a_bad_identified_file_is_refused_at_load_time(tmp_path, capsys, parameters, robot, needle):
    _identified_file(tmp_path, parameters, robot)
    plant = {"robot": "rotary_platform"} if robot == "rotary_platform" else {}
    path = _scenario(tmp_path, "uses", plant, '\n[model]\nidentified = "identified.toml"\n',
                     reference='planner = "hold"\nduration = 0.1')
    with pytest.raises(ScenarioError, match=needle.replace("[", r"\[").replace(".", r"\.").replace("(", r"\(")):
        config.load(path)
    code = cli.main(["run", str(path), "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "r").exists()


def test_the_identified_model_is_the_nominal_mjcf_with_the_parameters(tmp_path):
    """[model] identified changes the controllers' model only: the plant stays [plant]'s."""
    _identified_file(tmp_path, "payload = 0.8\narm_length_delta = [0.001, 0.0, 0.0]")
    path = _scenario(tmp_path, "uses", {}, '\n[model]\nidentified = "identified.toml"\n',
                     reference='planner = "hold"\nduration = 0.1')
    scn = config.load(path)
    plant_model, _, model = runner.build_models(scn)
    _, _, nominal = runner.build_models(config.load(_scenario(tmp_path, "plain", {}, reference='planner = "hold"\n'
                                                           'duration = 0.1')))
    assert model.geometry.m_platform == pytest.approx(nominal.geometry.m_platform + 0.8, abs=1e-12)
    assert model.geometry.length[0] == pytest.approx(nominal.geometry.length[0] + 0.001, abs=1e-12)
    assert plant_model.body("platform").mass[0] == pytest.approx(nominal.geometry.m_platform, abs=1e-12)
    assert 'identified = "' in runner.resolved_toml(runner.prepare(scn))
