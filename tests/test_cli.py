"""The ``sliding-star`` command: the default run, bad input, a failing run, plan, list, replay."""

from __future__ import annotations

import argparse
import csv
import fcntl
import io
import json
import os
import pty
import signal
import socket
import struct
import subprocess
import sys
import termios
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc

from sliding_star.planners.trajectory import Trajectory
from sliding_star.scenarios import cli, config, recording
from sliding_star.scenarios.recording import viewer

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
    assert "RMS err" in out and "[mm]" in out and "gravity" in out and "run folder:" in out
    assert "replay: sliding-star replay" in out
    assert "% of the loops" in out  # the logging overhead is reported (measured in benchmarks/)


def _table_lines(out: str) -> list[str]:
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("controller"))
    end = next(i for i in range(start, len(lines)) if not lines[i].strip())
    return lines[start:end]


def test_default_table_fits_100_columns_and_wide_shows_every_metric(tmp_path, capsys):
    """The default table of the default scenario (labels up to 15 characters) is at most 100
    characters wide; --wide adds the columns left out (copper loss, loop closure, p99 time)."""
    code, out, err = run_cli(["run", "--duration", "0.2", "--out", str(tmp_path / "n")], capsys)
    assert code == 0, err
    narrow = _table_lines(out)
    assert len(narrow) == 3 + 4  # header, units, rule, four controllers
    assert max(len(line) for line in narrow) <= 100, narrow
    code, out, err = run_cli(["run", "--duration", "0.2", "--wide", "--out", str(tmp_path / "w")], capsys)
    assert code == 0, err
    wide = _table_lines(out)
    assert "Cu loss" in wide[0] and "loop viol" in wide[0] and "ctrl p99" in wide[0]
    assert "Cu loss" not in narrow[0]


def test_run_format_json_and_csv_put_only_data_on_stdout(tmp_path, capsys):
    """--format json prints metrics.json itself and nothing else on stdout; --format csv one row per
    controller whose numbers read back to the metrics exactly; the messages go to stderr."""
    code, out, err = run_cli(["run", "offset_free", "--duration", "0.2", "--format", "json", "--out",
                              str(tmp_path / "j")], capsys)
    assert code == 0, err
    assert json.loads(out) == json.loads((tmp_path / "j" / "metrics.json").read_text())
    assert "run folder:" in err and "scenario offset_free" in err
    code, out, err = run_cli(["run", "offset_free", "--duration", "0.2", "--format", "csv", "--out",
                              str(tmp_path / "c")], capsys)
    assert code == 0, err
    rows = list(csv.DictReader(io.StringIO(out)))
    metrics = json.loads((tmp_path / "c" / "metrics.json").read_text())["controllers"]
    assert [r["controller"] for r in rows] == list(metrics)
    for row in rows:
        m = metrics[row["controller"]]
        assert int(row["steps"]) == m["steps"] == 100 and row["status"] == m["status"]
        for key in ("rms_error_mm", "max_error_mm", "copper_loss_J", "real_time_factor"):
            assert float(row[key]) == m[key]
    assert "run folder:" in err


def test_bare_call_prints_the_usage(capsys):
    code, out, _ = run_cli([], capsys)
    assert code == 0
    assert out.startswith("usage: sliding-star") and "run" in out and "replay" in out


def test_every_command_has_a_description_examples_and_help_texts():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) >= {"run", "sweep", "list", "plan", "replay"}
    for name, p in sub.choices.items():
        assert p.description and len(p.description) > 40, name
        assert p.epilog and p.epilog.startswith("example"), name
        for action in p._actions:
            assert action.help, (name, action.dest)


def test_live_needs_a_display_and_connect_a_valid_address(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    for args, expected in ((["--live"], "--connect"), (["--connect", "localhost"], "expected a port or a URL"),
                           (["--connect", "70000"], "1..65535")):
        code, _, err = run_cli(["run", "gravity_hold", "--out", str(tmp_path / "x"), *args], capsys)
        assert code == 2 and expected in err and err.count("\n") == 1, err
        assert not (tmp_path / "x").exists()
    assert viewer.viewer_url("9876") == "rerun+http://127.0.0.1:9876/proxy"
    assert viewer.viewer_url("rerun+http://10.0.0.2:9000/proxy") == "rerun+http://10.0.0.2:9000/proxy"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_connect_streams_the_recording_to_a_running_server(tmp_path, capsys):
    """A Rerun gRPC server (``rerun --serve-grpc --save``) started here receives, through
    --connect, every entity of the run's recording and the whole error series."""
    port, saved = _free_port(), tmp_path / "received.rrd"
    # Its own process group: the ``rerun`` script runs the viewer binary as a child, ended with it.
    server = subprocess.Popen([RERUN, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port), "--save",
                               str(saved)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        for _ in range(100):  # until it listens
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        out = tmp_path / "run"
        code, _, err = run_cli(["run", "gravity_hold", "--duration", "0.2", "--connect", str(port), "--out", str(out),
                                "--quiet"], capsys)
        assert code == 0, err
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a streamed file has no footer; read it chunk by chunk
        chunks = rrc.RrdReader(saved).stream().to_chunks()
    received = {c.entity_path for c in chunks}
    assert received >= set(recording.entity_paths(out / "run.rrd"))
    norm = recording.controller_path("gravity", "error", "norm")
    assert sum(c.num_rows for c in chunks if c.entity_path == norm and not c.is_static) == 100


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
    original = 'description = "Stiction and an unknown 0.5 kg payload'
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
        assert len(kept) == 19  # every deterministic metric (per-coordinate errors, tail statistics, settled)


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
    assert sorted(p.name for p in plan_dir.iterdir()) == ["plan.png", "plan.rrd", "trajectory.csv", "trajectory.npz"]
    assert (plan_dir / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # plan.rrd holds the saved trajectory's speed, acceleration and designed drive forces exactly.
    traj = Trajectory.load(plan_dir / "trajectory.npz")
    rrd = plan_dir / "plan.rrd"
    t, speed = recording.read_scalar_series(rrd, recording.PLAN_SPEED)
    np.testing.assert_allclose(t, traj.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(speed, np.linalg.norm(traj.velocity, axis=1), rtol=0, atol=1e-15)
    _, acc = recording.read_scalar_series(rrd, recording.PLAN_ACCELERATION)
    np.testing.assert_array_equal(acc, traj.acceleration)
    _, force = recording.read_scalar_series(rrd, recording.PLAN_DRIVE_FORCE)
    np.testing.assert_array_equal(force, traj.drive_force)
    assert recording.REFERENCE_PATH in recording.entity_paths(rrd)
    # The saved plan runs again as a reference from a file.
    scn = tmp_path / "again.toml"
    scn.write_text(f'[reference]\nplanner = "file"\nfile = "{plan_dir / "trajectory.npz"}"\n'
                   '[timing]\nhold = 0.1\n[[controllers]]\nname = "gpc-incremental"\n')
    code, _, err = run_cli(["run", str(scn), "--out", str(tmp_path / "again"), "--quiet"], capsys)
    assert code == 0, err


def test_replay_command(default_run, capsys):
    code, out, _ = run_cli(["replay", str(default_run), "--web", "--dry-run"], capsys)
    assert code == 0
    cmd = out.split()
    assert cmd[1:3] == [str(default_run / "run.rrd"), "--serve-web"]
    # This machine only, on the web viewer's default port; the gRPC port a free one, not the HTTP one.
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and cmd[cmd.index("--web-viewer-port") + 1] == "9090"
    assert 0 < int(cmd[cmd.index("--port") + 1]) < 65536 and cmd[cmd.index("--port") + 1] != "9090"
    code, out, _ = run_cli(["replay", str(default_run), "--web", "--bind", "0.0.0.0", "--port", "0", "--dry-run"],
                           capsys)
    cmd = out.split()
    assert code == 0 and cmd[cmd.index("--bind") + 1] == "0.0.0.0" and cmd[cmd.index("--web-viewer-port") + 1] != "0"
    code, _, err = run_cli(["replay", str(default_run / "nothing")], capsys)
    assert code == 2 and "no recording found" in err


def test_replay_web_on_a_chosen_port_in_use_is_one_line_exit_2(default_run, capsys):
    """--port N that another server holds: the value given is unusable, bad input."""
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        code, out, err = run_cli(["replay", str(default_run), "--web", "--port", str(port)], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"--bind 127.0.0.1 --port {port}: cannot serve the web viewer there: in use" in err
    assert "choose another --port" in err


def test_replay_web_on_the_default_port_held_by_another_viewer_is_the_os_error_exit(default_run, capsys,
                                                                                       monkeypatch):
    """No --port, and another viewer holds the default one: one line, the OS-error exit 3."""
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        monkeypatch.setattr(viewer, "DEFAULT_WEB_PORT", port)
        code, out, err = run_cli(["replay", str(default_run), "--web"], capsys)
    assert code == 3 and out == "" and err.count("\n") == 1
    assert f"--bind 127.0.0.1 --port {port}: cannot serve the web viewer there: in use" in err


@pytest.mark.parametrize("args,needle", [(["--bind", "localhost"], "--bind 'localhost': not an IP address"),
                                         (["--port", "-1"], "--port -1: a port must be in 0..65535")])
def test_replay_web_bad_address(default_run, capsys, args, needle):
    code, _, err = run_cli(["replay", str(default_run), "--web", *args], capsys)
    assert code == 2 and needle in err and err.count("\n") == 1


def test_stdout_closed_is_the_os_error_exit(tmp_path):
    """Started with stdout closed (``>&-``): the first print fails with status 3 and one line."""
    proc = subprocess.run([sys.executable, "-m", "sliding_star.scenarios", "list"], stderr=subprocess.PIPE, text=True,
                          preexec_fn=lambda: os.close(1), cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr == "sliding-star: standard output is closed (>&-): nothing can be printed\n"


def test_replay_without_a_display_points_to_web(default_run, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    code, out, err = run_cli(["replay", str(default_run)], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and f"sliding-star replay {default_run} --web" in err


def test_python_dash_m_scenarios_help():
    proc = subprocess.run([sys.executable, "-m", "sliding_star.scenarios", "run", "--help"], capture_output=True, text=True,
                          env={**os.environ})
    assert proc.returncode == 0 and "--controller" in proc.stdout and "--seed" in proc.stdout


def test_every_shipped_scenario_loads_and_the_docs_are_current():
    for name in config.shipped_names():
        scn = config.load(name)
        assert scn.description, name
    docs = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"
    assert docs.read_text() == config.schema_markdown(), "regenerate: python -m sliding_star.scenarios.config > docs/scenarios.md"


def _run_in_pty(args: list[str]) -> str:
    """Run the console script with stdout and stderr on a pseudo-terminal (100 columns); its output."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 100, 0, 0))
    exe = Path(sys.executable).with_name("sliding-star")
    proc = subprocess.Popen([str(exe), *args], stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    chunks = []
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the terminal closed with the process
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    assert proc.wait(timeout=120) == 0
    return b"".join(chunks).decode("utf-8", errors="replace")


def test_progress_bar_on_a_terminal_only(tmp_path):
    """On a terminal each controller gets a bar with its count, elapsed time and time left; with
    stdout and stderr redirected there is no bar and no carriage return anywhere."""
    shown = _run_in_pty(["run", "offset_free", "--duration", "0.2", "--out", str(tmp_path / "tty")])
    for label in ("gpc-incremental", "gpc-full"):
        assert any(label in line and "100/100" in line and "elapsed" in line and "left" in line
                   for line in shown.replace("\r", "\n").splitlines()), shown
    exe = Path(sys.executable).with_name("sliding-star")
    proc = subprocess.run([str(exe), "run", "offset_free", "--duration", "0.2", "--out", str(tmp_path / "pipe")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stdout + proc.stderr and "elapsed" not in proc.stderr
