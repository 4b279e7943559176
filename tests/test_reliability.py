"""Reliability of the command and the API: hostile cases by class, the work budget, claimed
output folders (locks, staging, atomic rename), signals, the error boundary's exit statuses, the
resolved scenario's round trip and MuJoCo's warnings."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import mujoco
import pytest

from benchmarks import hostile_cases
from sliding_star.scenarios import boundary, budget, cli, config, metrics, outputs, references, runner, signals
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.scenarios.sweep import TIMING_METRICS, engines
from sliding_star.builders.sliding_star_mjcf import MuJoCoWarning
from sliding_star.model.closed_form import RobotModel

CLI_CASES = hostile_cases.cli_cases()
API_CASES = hostile_cases.api_cases()
EXE = [sys.executable, "-m", "sliding_star.scenarios"]


@pytest.mark.parametrize("case", CLI_CASES, ids=[f"{c.klass}:{c.name}" for c in CLI_CASES])
def test_hostile_command_line(case, tmp_path):
    """Documented exit status, one line on stderr, no traceback, nothing written."""
    outcome = hostile_cases.run_cli_case(case, tmp_path)
    assert outcome.ok, outcome.detail


@pytest.mark.parametrize("name,check", API_CASES, ids=[n for n, _ in API_CASES])
def test_hostile_python_api(name, check):
    """The project's one-line errors for None names, out-of-workspace and non-finite input,
    impossible drive positions, negative window indices."""
    assert check() == ""


def test_hostile_cases_cover_every_class():
    klasses = {c.klass for c in CLI_CASES}
    assert klasses == {"input", "resources", "encoding", "paths", "flags", "plugins"}
    assert len(CLI_CASES) + len(API_CASES) >= 300


def _numeric_keys():
    tables = [config.SCENARIO, config.PLANT, config.SENSORS, config.TIMING, config.DISTURBANCE, config.FAULT,
              config.PAYLOAD_CHANGE, config.OUTPUT]
    keys = [(t.name, k) for t in tables for k in t.keys]
    keys += [(f"reference/{p.name}", k) for p in references.PLANNERS.values() for k in p.keys]
    keys.append(("reference", references.REPEAT))
    return [(t, k) for t, k in keys if k.kind in ("float", "int", "vec2", "vec3", "position", "drives", "points")]


@pytest.mark.parametrize("table,key", _numeric_keys(), ids=[f"{t}.{k.name}" for t, k in _numeric_keys()])
def test_every_numeric_key_has_an_upper_bound(table, key):
    assert key.hi is not None and key.hi < 1e15, f"[{table}].{key.name} has no finite upper bound"


@pytest.mark.parametrize("name", ["paper_experiment", "saturation", "gravity_hold", "backlash"])
def test_reference_duration_estimate_is_an_upper_bound(name):
    """The budget's estimate of a kinematic design's time is within a factor 2 of the planned
    time (the limits hold to that factor; the steps are checked again once planned)."""
    scn = config.load(name)
    model_traj = references.build(scn.reference, _nominal(), scn.timing["ts"], "x")
    est = budget.reference_duration(scn.reference) * scn.reference["repeat"]
    assert 0.5 * model_traj.duration <= est <= 2.0 * model_traj.duration + 0.1


def _nominal():
    return RobotModel.from_mjcf()


def test_budget_refuses_with_the_limit_named(tmp_path, capsys):
    scn = tmp_path / "s.toml"
    scn.write_text(hostile_cases.BASE_TOML.replace('name = "gravity"', 'name = "gpc"\nn = 100000'))
    assert cli.main(["run", str(scn)]) == 2
    err = capsys.readouterr().err
    assert "horizon N: 1e+05 is beyond the limit of 1e+03" in err and err.count("\n") == 1
    assert cli.main(["sweep", str(scn), "--seeds", "1000000000"]) == 2
    assert "--seeds 1e+09: out of range [1, 10000]" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


# ------------------------------------------------------------------------------ output folders
def test_claim_stages_renames_and_cleans_up(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with outputs.claim(out) as c:
        assert c.staging.parent == out.parent and c.staging.name.startswith(f".run.partial-{os.getpid()}-")
        (c.staging / "x.txt").write_text("1")
        assert not out.exists()
        c.commit()
    assert sorted(p.name for p in out.parent.iterdir()) == ["run"]
    assert (out / "x.txt").read_text() == "1"


def test_claim_interrupted_leaves_nothing(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with pytest.raises(KeyboardInterrupt):
        with outputs.claim(out) as c:
            (c.staging / "x.txt").write_text("1")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []  # the parents it created are removed too


def test_second_claim_of_a_folder_is_refused(tmp_path):
    out = tmp_path / "run"
    with outputs.claim(out):
        with pytest.raises(ScenarioError, match="another command is writing"):
            with outputs.claim(out):
                pass
    with outputs.claim(out) as c:  # free again
        (c.staging / "x").write_text("1")
        c.commit()
    with pytest.raises(ScenarioError, match="not empty"):
        with outputs.claim(out):
            pass
    with outputs.claim(out, force=True) as c:
        (c.staging / "y").write_text("2")
        c.commit()
    assert sorted(p.name for p in out.iterdir()) == ["y"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_default_names_are_unique_while_held(tmp_path):
    with outputs.claim(parent=tmp_path, stem="s") as a, outputs.claim(parent=tmp_path, stem="s") as b:
        assert a.path != b.path and b.path.name.startswith(a.path.name)


def test_stale_staging_of_a_dead_process_is_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".run.partial-{int(dead.stdout)}-abc"
    stale.mkdir()
    with outputs.claim(tmp_path / "run"):
        assert not stale.exists()


@pytest.mark.parametrize("name", ["../x", "a/b", ".hidden", "a..b"])
def test_a_scenario_name_is_a_name(name):
    with pytest.raises(ScenarioError, match="is not a name"):
        outputs.check_name(name, "[scenario].name")


def test_a_file_name_becomes_a_safe_name():
    assert outputs.safe_name("my run (2)") == "my_run__2_"
    assert outputs.safe_name("..x") == "x"


# ----------------------------------------------------------------------------- error boundary
def _ns(**kw):
    return type("Args", (), kw)()


@pytest.mark.parametrize("exc,code,needle", [
    (RuntimeError("boom"), 4, "this is a bug"), (OSError(28, "No space left on device", "/x/f"), 3, "/x/f"),
    (MemoryError(), 3, "out of memory"), (BrokenPipeError(32, "Broken pipe"), 3, "closed"),
    (ScenarioError("f: [t].k: bad"), 2, "[t].k"), (signals.Interrupted(signal.SIGTERM), 143, "SIGTERM"),
    (outputs.OutputError("p: read-only"), 3, "read-only")])
def test_boundary_maps_each_error_class(exc, code, needle, capsys):
    def fail(args):
        raise exc
    assert boundary.guarded(fail, _ns()) == code
    err = capsys.readouterr().err
    assert needle in err
    assert ("Traceback" in err) == (code == 4)


def test_warnings_are_one_line_each(capsys):
    def warn(args):
        for i in range(5):
            warnings.warn(f"w{i}", MuJoCoWarning)
        return 0
    assert boundary.guarded(warn, _ns()) == 0
    assert capsys.readouterr().err.splitlines() == [
        "sliding-star: warning: MuJoCoWarning: w0", "sliding-star: warning: MuJoCoWarning: w1",
        "sliding-star: and 3 more warning(s)"]


def test_mujoco_warnings_are_python_warnings_and_no_log_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body>"
                                           "</worldbody></mujoco>")
    data = mujoco.MjData(model)
    data.qvel[:] = float("nan")
    with pytest.warns(MuJoCoWarning, match="Nan, Inf or huge value in QVEL"):
        mujoco.mj_step(model, data)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------- signals
def test_sigterm_raises_interrupted_in_the_block():
    with pytest.raises(signals.Interrupted) as info:
        with signals.handled():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5.0)
    assert info.value.exit_status == 143
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_pool_workers_end_when_the_sweep_is_left_early():
    results = engines.PoolEngine(2).map(time.sleep, [0.0, 60.0, 60.0])
    assert next(results) is None
    results.close()  # as on an error, SIGINT or SIGTERM in the parent
    assert multiprocessing.active_children() == []


def test_sigterm_during_a_run_leaves_nothing(tmp_path):
    """A real process: exit status 143, no run folder, no staging folder, no lock file."""
    (tmp_path / "s.toml").write_text(hostile_cases.BASE_TOML.replace("duration = 0.05", "duration = 60.0"))
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    p = subprocess.Popen(EXE + ["run", "s.toml", "--out", "r"], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    for _ in range(600):  # until the run folder is claimed (its staging folder exists)
        if any(q.name.startswith(".r.partial-") for q in tmp_path.iterdir()):
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 143 and "stopped by SIGTERM" in err and "Traceback" not in err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.toml"]


# ---------------------------------------------------------------------------------- round trip
def _deterministic(metrics: dict) -> dict:
    return {lab: {k: v for k, v in m.items() if k not in TIMING_METRICS} for lab, m in metrics["controllers"].items()}


@pytest.mark.parametrize("name", config.shipped_names())
def test_resolved_scenario_reruns_to_identical_metrics(name, tmp_path):
    """Every shipped scenario (0.1 s of it): the resolved scenario.toml, run again from another
    folder, gives the same metrics."""
    first, second = tmp_path / "a", tmp_path / "b"
    code = cli.main(["run", name, "--duration", "0.1", "--out", str(first), "--quiet"])
    assert code in (0, 1)
    moved = tmp_path / "elsewhere" / "again.toml"
    moved.parent.mkdir()
    moved.write_text((first / "scenario.toml").read_text())
    assert cli.main(["run", str(moved), "--out", str(second), "--quiet"]) == code
    a, b = (json.loads((f / "metrics.json").read_text()) for f in (first, second))
    assert _deterministic(a) == _deterministic(b) and a["steps"] == b["steps"] == 50


def test_resolved_scenario_without_description_and_relative_files_reruns(tmp_path):
    """No description, a trajectory file beside the scenario: the resolved file runs again from
    anywhere."""
    src = tmp_path / "src"
    assert cli.main(["plan", "gravity_hold", "--out", str(src / "plan"), "--quiet"]) == 0
    (src / "s.toml").write_text('[reference]\nplanner = "file"\nfile = "plan/trajectory.npz"\n\n'
                                '[[controllers]]\nname = "gravity"\n')
    assert cli.main(["run", str(src / "s.toml"), "--duration", "0.1", "--out", str(tmp_path / "a"), "--quiet"]) == 0
    moved = tmp_path / "other" / "s.toml"
    moved.parent.mkdir()
    moved.write_text((tmp_path / "a" / "scenario.toml").read_text())
    assert cli.main(["run", str(moved), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    a, b = (json.loads((tmp_path / f / "metrics.json").read_text()) for f in ("a", "b"))
    assert _deterministic(a) == _deterministic(b)


def test_a_recording_that_cannot_be_written_is_exit_3_and_nothing_left(tmp_path, monkeypatch, capsys):
    """The recording's file writer fails (as on a disk that fills during the write)."""
    def failing(result, path, include_timing=True, stream_to=None):
        path.write_bytes(b"partial")
        raise RuntimeError("File-writer thread shut down prematurely")
    monkeypatch.setattr(runner.recording, "write_recording", failing)
    (tmp_path / "s.toml").write_text(hostile_cases.BASE_TOML.replace("record = false", "record = true"))
    assert cli.main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r")]) == 3
    err = capsys.readouterr().err
    assert "run.rrd could not be written" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_metrics_json_is_strict_json_where_a_number_does_not_exist():
    """NaN (a run stopped at its first step, a diagnostic never reported) is written as null."""
    from_metrics = metrics.strict_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": 2}})

    def refuse(name):
        raise ValueError(name)

    assert json.loads(from_metrics, parse_constant=refuse) == {"a": None, "b": [1.0, None], "c": {"d": 2}}


def test_output_folder_refused_where_it_would_replace_a_users_folder(tmp_path, monkeypatch):
    """``check_out`` refuses the working folder, the scenario file's folder, their parents, the
    home folder, the root and an empty name; a new folder beside them is fine."""
    work, scn = tmp_path / "work", tmp_path / "scn" / "deep" / "s.toml"
    work.mkdir()
    scn.parent.mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    refused = {".": "the working folder", str(work) + "/../work": "the working folder",
               "..": "a parent of the working folder", "/": "the root folder", "": "an empty name",
               str(tmp_path / "home"): "the home folder", str(scn.parent): "the scenario file's folder",
               str(tmp_path / "scn"): "a parent of the scenario file's folder"}
    for out, what in refused.items():
        with pytest.raises(ScenarioError, match=what):
            outputs.check_out(out, scn, "run folder")
    for out in ("new", str(scn.parent / "new"), str(tmp_path / "elsewhere")):
        assert outputs.check_out(out, scn) == Path(out)


@pytest.mark.parametrize("label", ["a/b", "..", "x..y", "a\nb", "a\tb", "a\\b", " ", "x" * 101])
def test_labels_that_are_paths_or_hold_control_characters_are_refused(label):
    with pytest.raises(ScenarioError, match="is not a label"):
        config.check_label(label, "w")


@pytest.mark.parametrize("label", ["gpc-full", "psd+gravity", "my pd", "\u00b5-ctrl", "x" * 100])
def test_ordinary_labels_pass(label):
    assert config.check_label(label, "w") == label


def test_range_space_design_work_against_its_definition():
    """The design work of the shipped range-space design: (1 / v_max + 2 v_max / a_max) / ts_design
    design steps (corridor length 1 m) weighted by 1 + (N / 32)^2; and the hostile plan refused."""
    ref = config.load("range_space_planning").reference
    steps = (1.0 / 0.25 + 2 * 0.25 / 1.5) / 0.01
    assert budget.design_work(ref) == pytest.approx(steps * (1 + (25 / 32) ** 2), rel=1e-12)
    hostile = {**ref, "n": 500, "ts_design": 1e-4}
    assert budget.design_work(hostile) == pytest.approx(steps * 100 * (1 + (500 / 32) ** 2), rel=1e-12)
    assert budget.design_work(hostile) > budget.LIMITS.design_work > 50 * budget.design_work(ref)


def test_sighup_is_handled_like_sigterm():
    """SIGHUP raises Interrupted in the main thread (exit 129), so every cleanup runs."""
    assert signal.SIGHUP in signals.HANDLED
    with pytest.raises(signals.Interrupted) as info:
        with signals.handled():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(5.0)  # the handler raises before this ends
    assert info.value.exit_status == 129 and str(info.value) == "SIGHUP"


def test_a_controller_that_exits_fails_alone(tmp_path, capsys):
    """sys.exit(4) in control(): that controller's run failed at the step, the other one ran, both
    written, exit 1 with one line."""
    (tmp_path / "hx_sysexit.py").write_text(
        "import sys\nfrom controllers.gravity import GravityCompensation\n\n\n"
        "class Exits(GravityCompensation):\n    def control(self, k, meas, window):\n        if k == 5:\n"
        "            sys.exit(4)\n        return super().control(k, meas, window)\n\n\n"
        "def make():\n    return Exits()\n")
    scn = tmp_path / "s.toml"
    scn.write_text(hostile_cases.BASE_TOML + '\n[[controllers]]\nname = "hx_sysexit:make"\nlabel = "exits"\n')
    out = tmp_path / "r"
    assert cli.main(["run", str(scn), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err == "sliding-star: exits: failed: controller 'exits' raised SystemExit at t = 0.010 s: 4\n"
    m = json.loads((out / "metrics.json").read_text())["controllers"]
    assert m["exits"]["steps"] == 5 and m["gravity"]["steps"] == 25 and m["gravity"]["status"] == "ok"
