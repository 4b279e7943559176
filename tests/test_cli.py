"""The ``sliding-star`` command: the default run, bad input, a failing run, plan, list, replay."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scenarios import cli, config, recording

SCENARIOS = config.SCENARIO_DIR
RERUN = str(Path(sys.executable).with_name("rerun"))


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def default_run(tmp_path_factory) -> Path:
    """``sliding-star run`` on the default scenario (paper_experiment), in full."""
    out = tmp_path_factory.mktemp("default") / "run"
    code = cli.main(["run", "--out", str(out), "--quiet"])
    assert code == 0
    return out


def test_default_run_writes_the_run_folder(default_run):
    names = sorted(p.name for p in default_run.iterdir())
    assert names == ["figure.png", "metrics.json", "run.rrd", "scenario.toml"]
    metrics = json.loads((default_run / "metrics.json").read_text())
    assert metrics["scenario"] == "paper_experiment"
    assert set(metrics["controllers"]) == {"gpc-full", "gpc-incremental", "psd+gravity", "psd-ff"}
    assert (default_run / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The resolved scenario is itself a valid scenario that names every table.
    resolved = config.load(default_run / "scenario.toml")
    assert resolved.reference["planner"] == "test_trajectory"
    assert [c["label"] for c in resolved.controllers] == ["gpc-full", "gpc-incremental", "psd+gravity", "psd-ff"]


def test_recording_rms_equals_metrics(default_run):
    rrd = default_run / "run.rrd"
    metrics = json.loads((default_run / "metrics.json").read_text())["controllers"]
    for label, m in metrics.items():
        _, norm = recording.read_scalar_series(rrd, recording.controller_path(label, "error", "norm"))
        rms_mm = float(np.sqrt(np.mean(norm**2))) * 1e3
        assert abs(rms_mm - m["rms_error_mm"]) <= 1e-9 * max(1.0, m["rms_error_mm"])
        assert len(norm) == m["steps"]
    paths = recording.entity_paths(rrd)
    for path in (recording.GUIDES, recording.REFERENCE_PATH,
                 recording.controller_path("gpc-full", "robot", "arms"),
                 recording.controller_path("psd+gravity", "current"),
                 recording.controller_path("gpc-incremental", "internal_force")):
        assert path in paths, path
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr


def test_same_seed_gives_equal_recordings(tmp_path, capsys):
    """Deterministic recordings: with the wall-clock series off, two runs compare equal."""
    scn = tmp_path / "short.toml"
    scn.write_text((SCENARIOS / "offset_free.toml").read_text() + "\n[output]\ntiming = false\n")
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert cli.main(["run", str(scn), "--out", str(out), "--quiet", "--duration", "0.3", "--seed", "7"]) == 0
    cmp = subprocess.run([RERUN, "rrd", "compare", str(outs[0] / "run.rrd"), str(outs[1] / "run.rrd")],
                         capture_output=True, text=True)
    assert cmp.returncode == 0, cmp.stdout + cmp.stderr
    m = [json.loads((o / "metrics.json").read_text())["controllers"] for o in outs]
    for label in m[0]:
        assert m[0][label]["rms_error_mm"] == m[1][label]["rms_error_mm"]


def test_run_prints_the_comparison_table(tmp_path, capsys):
    code, out, err = run_cli(["run", "gravity_hold", "--out", str(tmp_path / "g")], capsys)
    assert code == 0, err
    assert "RMS err [mm]" in out and "gravity" in out and "run folder:" in out
    assert "replay: sliding-star replay" in out
    assert "% of the loops" in out  # the logging overhead is reported (measured in benchmarks/)


def test_controller_subset_and_duration(tmp_path, capsys):
    code, out, err = run_cli(["run", "offset_free", "--controller", "gpc-full", "--duration", "0.2",
                              "--out", str(tmp_path / "s"), "--quiet"], capsys)
    assert code == 0, err
    metrics = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert list(metrics["controllers"]) == ["gpc-full"]
    assert metrics["steps"] == 100


def test_resolved_scenario_outside_the_bmp_runs_again_to_the_same_metrics(tmp_path, capsys):
    """The resolved ``scenario.toml`` is UTF-8 TOML: a description with characters outside the
    Basic Multilingual Plane (written by JSON-style escaping as surrogate pairs, which TOML
    readers refuse) reads back unchanged, and the file runs again to identical metrics."""
    description = "Payload 🤖 on friction 𝜇, 0.5 kg"
    text = (SCENARIOS / "offset_free.toml").read_text(encoding="utf-8")
    original = 'description = "Friction and an unknown 0.5 kg payload'
    assert original in text
    scn = tmp_path / "emoji.toml"
    scn.write_text(text.replace(original, f'description = "{description}'), encoding="utf-8")
    runs = [tmp_path / "first", tmp_path / "again"]
    assert cli.main(["run", str(scn), "--out", str(runs[0]), "--quiet", "--duration", "0.1"]) == 0
    resolved = (runs[0] / "scenario.toml").read_bytes()
    assert "🤖".encode() in resolved and b"\\ud83e" not in resolved.lower()
    again = config.load(runs[0] / "scenario.toml")
    assert again.description.startswith(description)
    assert cli.main(["run", str(runs[0] / "scenario.toml"), "--out", str(runs[1]), "--quiet", "--duration", "0.1"]) == 0
    first, second = (json.loads((r / "metrics.json").read_text())["controllers"] for r in runs)
    assert list(first) == list(second) == ["gpc-incremental", "gpc-full"]
    wall_clock = ("controller_time_median_us", "controller_time_p99_us", "real_time_factor")
    for label in first:
        kept = {k: v for k, v in first[label].items() if k not in wall_clock}
        assert kept == {k: v for k, v in second[label].items() if k not in wall_clock}
        assert len(kept) == 10  # every deterministic metric, compared exactly


# ----------------------------------------------------------------------------------- bad input
def _bad(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


BASE = (SCENARIOS / "gravity_hold.toml").read_text()

BAD_INPUTS = {
    "malformed": ("[plant\npayload = 1", "malformed TOML"),
    "unknown key": (BASE + "\n[plant]\npaylod = 0.5\n", "[plant].paylod: unknown key (did you mean 'payload'?)"),
    "unknown table": (BASE + "\n[plantt]\n", "[plantt]: unknown table (did you mean 'plant'?)"),
    "wrong type": (BASE.replace('duration = 2.0', 'duration = "long"'), "[reference].duration: expected a number"),
    "out of range": (BASE + "\n[plant]\npayload = -1.0\n", "[plant].payload: -1 is out of range [0, 5]"),
    "outside workspace": (BASE.replace("position = [0.05, 0.05]", "position = [0.3, 0.0]"),
                          "[reference]: reference sample 0"),
    "unknown controller": (BASE.replace('name = "gravity"', 'name = "gcp"'), "unknown controller 'gcp' (did you mean 'gpc'?)"),
    "bad parameter": (BASE.replace('name = "gravity"', 'name = "gpc"\nn_o = 40'), "N_o"),
    "unknown parameter": (BASE.replace('name = "gravity"', 'name = "psd"\nkpp = 3.0'), "kpp: unknown parameter (did you mean 'kp'?)"),
    "ts not multiple": (BASE.replace("[timing]", "[timing]\nts = 0.0012"), "[timing].ts: 0.0012 s must be a whole multiple"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_gives_one_line_and_exit_2(tmp_path, capsys, monkeypatch, case):
    text, expected = BAD_INPUTS[case]
    monkeypatch.chdir(tmp_path)
    path = _bad(tmp_path, text)
    code, out, err = run_cli(["run", str(path)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and expected in lines[0], lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "runs").exists()  # no run folder left behind


def test_missing_scenario_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["run", "nope/missing.toml"], capsys)
    assert code == 2 and "nope/missing.toml: scenario file not found" in err
    code, _, err = run_cli(["run", "paper_experimnt"], capsys)
    assert code == 2 and "did you mean 'paper_experiment'" in err
    assert not (tmp_path / "runs").exists()


def test_bad_arguments(capsys):
    code, _, err = run_cli(["run", "--duration", "-1"], capsys)
    assert code == 2 and "--duration" in err
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "--seed", "x"])
    assert exc.value.code == 2


def test_console_script_without_traceback(tmp_path):
    """The installed console script prints one line and exits 2 on bad input."""
    exe = Path(sys.executable).with_name("sliding-star")
    path = _bad(tmp_path, "[plant\n")
    proc = subprocess.run([str(exe), "run", str(path)], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "malformed TOML" in proc.stderr


def test_numerical_blow_up_stops_with_exit_1_and_a_readable_recording(tmp_path, capsys):
    """Absurd PSD gains make the loop diverge: the run stops with a clear message, exit 1,
    and the recording holds every step up to the stop."""
    path = _bad(tmp_path, BASE.replace('name = "gravity"', 'name = "psd"\nkp = 1e9\nki = 0.0\nkd = 0.0'))
    out = tmp_path / "blow"
    code, _, err = run_cli(["run", str(path), "--out", str(out), "--quiet"], capsys)
    assert code == 1
    assert "psd: stopped:" in err and "diverged" in err
    metrics = json.loads((out / "metrics.json").read_text())["controllers"]["psd"]
    assert metrics["status"].startswith("stopped:")
    _, norm = recording.read_scalar_series(out / "run.rrd", recording.controller_path("psd", "error", "norm"))
    assert len(norm) == metrics["steps"] and 0 < metrics["steps"] < 1000
    assert norm[-1] > 0.05  # the last logged step is the one that crossed abort_error


def test_list_and_plan(tmp_path, capsys):
    code, out, _ = run_cli(["list"], capsys)
    assert code == 0
    for name in ("paper_experiment", "offset_free", "antagonism", "gravity_hold",
                 "curve_based_planning", "range_space_planning"):
        assert name in out
    plan_dir = tmp_path / "plan"
    code, out, err = run_cli(["plan", "curve_based_planning", "--out", str(plan_dir)], capsys)
    assert code == 0, err
    assert sorted(p.name for p in plan_dir.iterdir()) == ["plan.rrd", "trajectory.csv", "trajectory.npz"]
    # The saved plan runs again as a reference from a file.
    scn = tmp_path / "again.toml"
    scn.write_text(f'[reference]\nplanner = "file"\nfile = "{plan_dir / "trajectory.npz"}"\n'
                   '[timing]\nhold = 0.1\n[[controllers]]\nname = "gpc-incremental"\n')
    code, _, err = run_cli(["run", str(scn), "--out", str(tmp_path / "again"), "--quiet"], capsys)
    assert code == 0, err


def test_replay_command(default_run, capsys):
    code, out, _ = run_cli(["replay", str(default_run), "--web", "--dry-run"], capsys)
    assert code == 0
    assert out.strip().endswith(f"{default_run / 'run.rrd'} --serve-web")
    code, _, err = run_cli(["replay", str(default_run / "nothing")], capsys)
    assert code == 2 and "no recording found" in err


def test_python_dash_m_scenarios_help():
    proc = subprocess.run([sys.executable, "-m", "scenarios", "run", "--help"], capture_output=True, text=True,
                          env={**os.environ})
    assert proc.returncode == 0 and "--controller" in proc.stdout and "--seed" in proc.stdout


def test_every_shipped_scenario_loads_and_the_docs_are_current():
    for name in config.shipped_names():
        scn = config.load(name)
        assert scn.description, name
    docs = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"
    assert docs.read_text() == config.schema_markdown(), "regenerate: python -m scenarios.config > docs/scenarios.md"
