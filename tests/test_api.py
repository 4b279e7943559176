"""The one-call Python API (``scenarios.api.run``): the same numbers as the command line, overrides
validated like a scenario file, time series as arrays."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sliding_star.scenarios import api, cli
from sliding_star.scenarios.schema import ScenarioError

OVERRIDES = {"plant.payload": 0.5, "controllers.gpc-full.n": 10, "plant.viscous_friction": [1.0, 1.0, 1.0]}


def test_run_gives_the_metrics_of_the_command_line(tmp_path):
    """Overrides through the API and a resolved scenario file through ``sliding-star run`` run the
    same closed loops: identical metrics (the wall-clock ones aside)."""
    result = api.run("paper_experiment", OVERRIDES, duration=0.2, out=tmp_path / "api")
    assert result.scenario.plant["payload"] == 0.5 and result.scenario.plant["viscous_friction"] == (1.0, 1.0, 1.0)
    assert result.scenario.controllers[0]["params"] == {"n": 10}
    assert cli.main(["run", str(tmp_path / "api" / "scenario.toml"), "--duration", "0.2", "--out", str(tmp_path / "cli"),
                     "--quiet"]) == 0
    again = json.loads((tmp_path / "cli" / "metrics.json").read_text())["controllers"]
    for label, m in result.metrics.items():
        for key in ("rms_error_mm", "max_error_mm", "copper_loss_J", "internal_force_rms_N", "steps"):
            assert m[key] == again[label][key], (label, key)
    assert result.labels == ["gpc-full", "gpc-incremental", "psd+gravity", "psd-ff"] and result.failed == []


def test_series_are_arrays_of_the_run():
    result = api.run("paper_experiment", controllers=["gpc-full"], duration=0.1)
    s = result["gpc-full"]
    k = result.steps
    assert k == 50 and s.t.shape == (k,) and s.error.shape == (k, 2) and s.force.shape == (k, 3)
    assert np.allclose(s.t, np.arange(k) * result.ts, rtol=0, atol=1e-15)
    assert np.array_equal(s.error, s.reference - s.position)
    rms = np.sqrt(np.mean(np.sum(s.error**2, axis=1))) * 1e3
    assert result.metrics["gpc-full"]["rms_error_mm"] == pytest.approx(rms, rel=1e-12)
    assert result.folder is None
    with pytest.raises(KeyError, match="this run has gpc-full"):
        result["psd"]


@pytest.mark.parametrize("overrides, expected", [
    ({"plant.paylod": 1.0}, "did you mean 'payload'"),
    ({"plant.payload": 9.0}, "payload"),
    ({"controllers.nope.n": 3}, "no controller labelled 'nope'"),
])
def test_bad_overrides_are_one_line_errors(overrides, expected):
    with pytest.raises(ScenarioError) as exc:
        api.run("paper_experiment", overrides, duration=0.1)
    assert expected in str(exc.value) and "\n" not in str(exc.value) and "--param" not in str(exc.value)


@pytest.mark.parametrize("kwargs,flag", [({"duration": -1}, ["--duration", "-1"]),
                                         ({"duration": float("nan")}, ["--duration", "nan"]),
                                         ({"seed": -1}, ["--seed", "-1"])])
def test_bad_arguments_refused_with_the_command_lines_wording(kwargs, flag, capsys):
    """api.run refuses what ``sliding-star run`` refuses, with the same type and message (the
    flag's name without ``--``), before anything runs."""
    assert cli.main(["run", "gravity_hold", *flag]) == 2
    cli_line = capsys.readouterr().err.strip().removeprefix("sliding-star: --")
    with pytest.raises(ScenarioError) as info:
        api.run("gravity_hold", **kwargs)
    assert str(info.value) == cli_line


@pytest.mark.parametrize("scenario", [None, 3, "", ["gravity_hold"]])
def test_a_scenario_that_is_not_a_name_or_path(scenario):
    with pytest.raises(ScenarioError, match="expected a shipped scenario name, a path to a .toml file, a dict"):
        api.run(scenario)
