"""Identification of a user's own MJCF file (``sliding-star identify`` on examples/own_robot/rr3.toml
and on the 3-RR written for the tests): the estimates against the plant's own parameters, within
three standard deviations; full-action GPC with the identified model against the nominal; the
identified file names the MJCF file and is refused for another (docs/identification.md has the
numbers).

Kept cheap: one 4 s identification of the template (shared by a module fixture), one 3 s
identification of the test robot and two 2 s GPC runs.
"""

from __future__ import annotations

import shutil
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sliding_star.scenarios import cli, config, runner
from sliding_star.scenarios.identify import command, core, excitation
from sliding_star.scenarios.schema import ScenarioError

sys.path.insert(0, str(Path(__file__).resolve().parent))
import own_robot  # noqa: E402  (the test robot, beside this file)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own_robot"
#: The plant of the template: a payload at the tool and viscous friction on the three drives.
PLANT = 'payload = 0.3\nviscous_friction = [0.5, 0.5, 0.5]\n'
#: 10 urad encoder noise: the standard deviations then cover the model's own error.
SENSORS = "\n[sensors]\nnoise = 1e-5\n"
#: Tolerances of the estimates: payload [kg], viscous friction [N m s/rad] (measured 3e-6, 3e-5).
TOLERANCE = {"payload": 1e-3, "viscous_friction": 5e-3}


def _template(folder: Path, name: str, extra: str = "") -> Path:
    """The template's scenario with the perturbed plant, full-action GPC, ``extra`` appended."""
    text = (EXAMPLE / "rr3.toml").read_text(encoding="utf-8")
    text = text.replace('outputs = ["x", "z"]\n', 'outputs = ["x", "z"]\n' + PLANT, 1)
    head, _, _ = text.partition("[[controllers]]")
    path = folder / f"{name}.toml"
    path.write_text(head + '[[controllers]]\nname = "gpc-full"\n' + extra, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def rr3(tmp_path_factory):
    """``sliding-star identify`` of the template's perturbed plant: its folder and identified.toml."""
    tmp = tmp_path_factory.mktemp("ident_own")
    shutil.copy(EXAMPLE / "rr3.xml", tmp / "rr3.xml")
    path = _template(tmp, "perturbed", SENSORS)
    code = cli.main(["identify", str(path), "--out", str(tmp / "id"), "--quiet", "--duration", "4",
                     "--parameters", "payload,viscous_friction"])
    assert code == 0
    doc = tomllib.loads((tmp / "id" / "identified.toml").read_text(encoding="utf-8"))
    return tmp, doc


def test_the_template_is_identified_within_three_standard_deviations(rr3):
    _, doc = rr3
    p, std, exc = doc["parameters"], doc["std"], doc["excitation"]
    assert set(p) == set(std) == {"payload", "viscous_friction"}
    est = np.array([p["payload"], *p["viscous_friction"]])
    sd = np.array([std["payload"], *std["viscous_friction"]])
    truth = np.array([0.3, 0.5, 0.5, 0.5])
    assert np.all(sd > 0) and np.all(np.abs(est - truth) <= 3.0 * sd), (est, sd)
    assert abs(p["payload"] - 0.3) <= TOLERANCE["payload"]
    assert np.max(np.abs(np.array(p["viscous_friction"]) - 0.5)) <= TOLERANCE["viscous_friction"]
    assert exc["robot"] == "rr3" and Path(exc["file"]).name == "rr3.xml"
    assert 1.0 <= exc["condition_number"] < 20.0  # measured 1.55


def test_gpc_with_the_identified_model_tracks_the_template_better(rr3):
    """Full-action GPC, the plant as [plant] says, the template's 25 mm move: RMS and final error
    <= 0.1x those of the nominal model (measured 0.0011x and 0.0007x)."""
    tmp, _ = rr3
    out = {}
    for tag, extra in (("nominal", ""), ("identified", '\n[model]\nidentified = "id/identified.toml"\n')):
        scn = config.load(_template(tmp, tag, extra))
        out[tag] = runner.execute(runner.prepare(scn, duration=2.0)).metrics["gpc-full"]
        line = runner.model_line(scn, ["gpc-full"])
        assert line.startswith("model: identified (" if extra else "model: nominal rr3"), line
    assert out["identified"]["rms_error_mm"] <= 0.1 * out["nominal"]["rms_error_mm"], out
    assert out["identified"]["final_error_um"] <= 0.1 * out["nominal"]["final_error_um"], out


def test_the_identified_file_is_refused_for_another_file(rr3, tmp_path):
    """The same robot copied under another name is another file: refused when the scenario is read."""
    tmp, _ = rr3
    shutil.copy(EXAMPLE / "rr3.xml", tmp_path / "rr3.xml")
    shutil.copytree(tmp / "id", tmp_path / "id")
    path = _template(tmp_path, "elsewhere", '\n[model]\nidentified = "id/identified.toml"\n')
    with pytest.raises(ScenarioError, match=r"\[excitation\]\.file: made for the MJCF file .*rr3\.xml"):
        config.load(path)
    family = tmp_path / "family.toml"
    family.write_text('[reference]\nplanner = "hold"\nduration = 0.1\n\n[[controllers]]\nname = "gpc-full"\n\n'
                      '[model]\nidentified = "id/identified.toml"\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"\[excitation\]\.robot: made for robot 'rr3'"):
        config.load(family)


def test_a_user_file_takes_its_own_keys_and_names_the_combination(rr3, tmp_path):
    """Keys of the family's robots are refused for a file; payload and the tool body's mass
    scale are the same thing to the data: refused before the experiment, with the combination."""
    tmp, _ = rr3
    scn = config.load(_template(tmp, "keys"))
    with pytest.raises(ScenarioError, match=r"'arm_length_delta' is not a parameter of robot 'rr3'"):
        command.parse_keys(scn, "payload,arm_length_delta")
    with pytest.raises(ScenarioError, match=r"cannot be identified by this experiment apart from .* is identifiable"):
        core.prepare_design(scn, ("payload", "platform_mass_scale"), excitation.ExcitationConfig(candidates=1))


def test_the_test_robot_is_identified(tmp_path):
    """The 3-RR of tests/own_robot.py (tool as a site), other friction per drive: a 3 s experiment
    tracked by PSD with gravity compensation."""
    mjcf = own_robot.write(tmp_path, site=True)
    path = own_robot.scenario(tmp_path, mjcf, extra='payload = 0.2\nviscous_friction = [0.3, 0.4, 0.5]\n',
                              controllers=("psd+gravity",))
    scn = config.load(path)
    ident = core.identify(scn, ("payload", "viscous_friction"), cfg=excitation.ExcitationConfig(duration=3.0))
    p = ident.parameters
    assert abs(p["payload"] - 0.2) < 1e-3  # measured: 1.5e-5 kg
    assert np.max(np.abs(np.array(p["viscous_friction"]) - [0.3, 0.4, 0.5])) < 5e-3  # measured: 3e-5 N m s/rad
    assert ident.validation["rms_identified"] < 0.05 * ident.validation["rms_nominal"]
