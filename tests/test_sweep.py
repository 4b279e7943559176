"""``sliding-star sweep``: grid expansion and validation, the process pool (1 and 2 workers give
the same table), the table against direct runner runs, recordings, and Ray (skipped without it).

Short runs (``--duration``) keep this file to a few seconds of simulation; most of its time is
starting worker processes.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sliding_star.scenarios import cli, config, recording, runner, sweep
from sliding_star.scenarios.config import ScenarioError
from sliding_star.scenarios.sweep import engines

RERUN = str(Path(sys.executable).with_name("rerun"))
DURATION = 0.1  # s: 50 control steps per run

# offset_free has gpc-incremental and gpc-full; psd+gravity is only registered.
PARAMS = ["plant.payload=0,0.5", "controller=gpc-incremental,psd+gravity"]
SEEDS = 2


def _spec(params=PARAMS, seeds=SEEDS, scenario="offset_free") -> sweep.SweepSpec:
    return sweep.SweepSpec(scenario=scenario, axes=tuple(sweep.parse_param(p) for p in params),
                           seeds=seeds, duration=DURATION)


def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


@pytest.fixture(scope="module")
def pool_1(tmp_path_factory) -> sweep.SweepResult:
    """The small sweep on a pool of 1 worker, from Python, nothing written."""
    return sweep.run(sweep.expand(_spec()), sweep.EngineConfig(workers=1))


@pytest.fixture(scope="module")
def cli_2(tmp_path_factory) -> tuple[Path, str]:
    """The same sweep from the command line on 2 workers, one recording per run."""
    out = tmp_path_factory.mktemp("sweep") / "s"
    args = ["sweep", "offset_free", "--seeds", str(SEEDS), "--duration", str(DURATION), "--workers", "2",
            "--record", "each", "--out", str(out)]
    for p in PARAMS:
        args += ["--param", p]
    buf = io.StringIO()
    old, sys.stdout = sys.stdout, buf
    try:
        code = cli.main(args)
    finally:
        sys.stdout = old
    assert code == 0
    return out, buf.getvalue()


# ------------------------------------------------------------------------------ parsing, grid
def test_values_are_toml_literals_and_commas_in_lists_do_not_split():
    assert sweep.split_values("0,0.5, 1") == ["0", "0.5", "1"]
    assert sweep.split_values("[1,1,1],[3,3,3]") == ["[1,1,1]", "[3,3,3]"]
    assert sweep.split_values('"a,b",[[0,0],[1,1]]') == ['"a,b"', "[[0,0],[1,1]]"]
    axis = sweep.parse_param("plant.coulomb_friction=[1,1,1],[3,3.5,3]")
    assert axis.key == "plant.coulomb_friction" and axis.values == ((1, 1, 1), (3, 3.5, 3))
    assert sweep.parse_param("reference.shape=circle,\"lemniscate\"").values == ("circle", "lemniscate")
    assert sweep.parse_param("timing.hold=true,2").values == (True, 2)
    assert sweep.parse_param("controller=gpc,psd+gravity").values == ("gpc", "psd+gravity")
    assert sweep.parse_param("controllers.gpc-full.n=10,20").key == "controllers.gpc-full.n"


BAD_PARAMS = {
    "no =": ("plant.payload", "expected KEY=VALUES"),
    "unknown table": ("plantt.payload=1", "did you mean 'plant'?"),
    "output table": ("output.record=false", "expected TABLE.KEY with TABLE one of plant,"),
    "unknown key": ("plant.paylod=1", "--param plant.paylod: unknown key of [plant] (did you mean 'payload'?)"),
    "unreadable": ("plant.payload=[1,2", "cannot read '[1,2' as a TOML value"),
    "empty value": ("plant.payload=0,,1", "empty value"),
    "repeated value": ("plant.payload=1,1.0", "value 1.0 given twice"),
    "controllers key": ("controllers.n=1", "expected controllers.LABEL.PARAM"),
}


@pytest.mark.parametrize("case", list(BAD_PARAMS))
def test_bad_param_syntax(case):
    text, expected = BAD_PARAMS[case]
    with pytest.raises(ScenarioError) as exc:
        sweep.parse_param(text)
    assert expected in str(exc.value) and "\n" not in str(exc.value)


def test_grid_order_and_validated_values():
    grid = sweep.expand(_spec(["plant.payload=0,0.5,1", "controller=gpc-full,psd+gravity",
                               "controllers.gpc-full.n=10,20"], seeds=2))
    assert len(grid.runs) == 3 * 2 * 2 * 2 and [r.index for r in grid.runs] == list(range(24))
    # First axis slowest, seed fastest; values as the schema validated them (0 -> 0.0).
    first = [(dict(r.values)["plant.payload"], dict(r.values)["controller"], dict(r.values)["controllers.gpc-full.n"],
              r.seed) for r in grid.runs[:5]]
    assert first == [(0.0, "gpc-full", 10, 0), (0.0, "gpc-full", 10, 1), (0.0, "gpc-full", 20, 0),
                     (0.0, "gpc-full", 20, 1), (0.0, "psd+gravity", 10, 0)]
    assert isinstance(first[0][0], float)
    scn = grid.runs[2].scenario
    assert scn.plant["payload"] == 0.0 and scn.plant["lugre_coulomb"] == (2.0, 2.0, 2.0)  # kept from the file
    assert scn.controllers == [{"name": "gpc-full", "label": "gpc-full", "params": {"n": 20}}]
    assert grid.runs[4].scenario.controllers == [{"name": "psd+gravity", "label": "psd+gravity", "params": {}}]
    assert grid.runs[-1].scenario.plant["payload"] == 1.0
    assert grid.base.path == config.resolve_path("offset_free") and scn.path == grid.base.path
    # No axis: one point; without --seeds, the scenario's own seed.
    plain = sweep.expand(sweep.SweepSpec("offset_free"))
    assert len(plain.runs) == 1 and plain.runs[0].seed == plain.base.seed
    assert [c["label"] for c in plain.runs[0].scenario.controllers] == ["gpc-incremental", "gpc-full"]


def test_vector_values_and_other_tables():
    grid = sweep.expand(_spec(["plant.coulomb_friction=[1,1,1],[3,3,3]", "reference.v_max=0.2",
                               "timing.ts=0.001", "disturbance.force=[0,-5]"], seeds=1))
    scn = grid.runs[1].scenario
    assert scn.plant["coulomb_friction"] == (3.0, 3.0, 3.0)
    assert scn.reference["v_max"] == 0.2 and scn.timing["ts"] == 0.001 and scn.disturbance["force"] == (0.0, -5.0)


BAD_GRIDS = {
    "out of range": (["plant.payload=0,-1"], "offset_free.toml: [plant].payload: -1 is out of range [0, 5] "
                     "(--param plant.payload=-1)"),
    "wrong length": (["plant.coulomb_friction=[1,1,1],[3,3]"],
                     "[plant].coulomb_friction: robot 'sliding_star' has 3 drives, got 2 values"),
    "wrong type": (["reference.v_max=fast"], "[reference].v_max: expected a number [m/s], got 'fast'"),
    "unknown planner key": (["reference.radius=0.1"], "[reference].radius: unknown key"),
    "ts not multiple": (["timing.ts=0.0012"], "[timing].ts: 0.0012 s must be a whole multiple"),
    "combination": (["timing.ts=0.002,0.001", "timing.dt=0.0004"],  # each alone is fine
                    "[timing].ts: 0.001 s must be a whole multiple of dt = 0.0004 s (--param timing.ts=0.001, "
                    "timing.dt=0.0004)"),
    "unknown controller": (["controller=gcp"], "--param controller=gcp: not a controller of"),
    "ambiguous label": (["controllers.gpc.n=10"], "no controller labelled 'gpc'"),
    "unknown parameter": (["controllers.gpc-full.m=10"], "[[controllers]][1].m: unknown parameter; known: n,"),
    "twice": (["plant.payload=1", "plant.payload=2"], "--param plant.payload: given twice"),
}


@pytest.mark.parametrize("case", list(BAD_GRIDS))
def test_bad_grid_point(case):
    params, expected = BAD_GRIDS[case]
    with pytest.raises(ScenarioError) as exc:
        sweep.expand(_spec(params, seeds=1))
    assert expected in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    assert "sliding-star-sweep-" not in str(exc.value)  # the temporary file is never named


CLI_BAD = {
    "bad value": (["--param", "plant.payload=-1"], "[plant].payload: -1 is out of range"),
    "bad key": (["--param", "plant.paylod=1"], "did you mean 'payload'?"),
    "seeds": (["--seeds", "0"], "--seeds 0: out of range [1, 10000]"),
    "workers": (["--workers", "0"], "--workers 0: out of range [1, 256]"),
    "address without ray": (["--address", "auto"], "--address: only with --engine ray"),
    # Found by runner.prepare in a worker: the sweep stops and leaves nothing behind.
    "outside workspace": (["--param", "reference.end=[0.06,0.04],[0.3,0.0]", "--workers", "1"],
                          "reference sample"),
}


@pytest.mark.parametrize("case", list(CLI_BAD))
def test_cli_bad_input_exit_2_nothing_written(tmp_path, monkeypatch, capsys, case):
    args, expected = CLI_BAD[case]
    monkeypatch.chdir(tmp_path)
    code = cli.main(["sweep", "offset_free", "--duration", "0.05", *args])
    out, err = capsys.readouterr()
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []  # no sweep folder, no partial folder


def test_ray_missing_is_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(engines, "ray", None)  # as when `import ray` failed
    monkeypatch.chdir(tmp_path)
    code = cli.main(["sweep", "gravity_hold", "--engine", "ray", "--duration", "0.05"])
    _, err = capsys.readouterr()
    assert code == 2 and "Ray is not installed" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------ results
def test_pool_with_1_and_2_workers_gives_the_same_table(pool_1, cli_2):
    out, printed = cli_2
    text = (out / "sweep.csv").read_text()
    assert sweep.csv_text(pool_1.rows()) == text
    rows = _rows(text)
    assert len(rows) == 2 * 2 * SEEDS  # one controller per run here
    assert [int(r["run"]) for r in rows] == list(range(len(rows)))
    head = list(rows[0])
    assert head[:4] == ["run", "seed", "plant.payload", "controller"]
    for k in sweep.TIMING_METRICS:
        assert k not in head
    assert set(sweep.table_metrics()) <= set(head)
    timing = _rows((out / "timing.csv").read_text())
    assert len(timing) == len(rows) and set(sweep.TIMING_METRICS) <= set(timing[0])
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["axes"]["plant.payload"] == ["0.0", "0.5"] and manifest["seeds"] == [0, 1]
    assert manifest["timing"]["workers"] == 2
    assert "plant.payload  controller" in printed and "sweep folder:" in printed and "runs/" in printed


def test_table_equals_direct_runner_runs(pool_1):
    """Each (point, seed 0) run again with runner.prepare/execute on a variant built by hand."""
    base = config.load("offset_free")
    by_label = {c["label"]: c for c in base.controllers}
    rows = _rows(sweep.csv_text(pool_1.rows()))
    checked = 0
    for row in rows:
        if row["seed"] != "0":
            continue
        label = row["controller"]
        entry = by_label.get(label, {"name": label, "label": label, "params": {}})
        scn = dataclasses.replace(base, plant={**base.plant, "payload": float(row["plant.payload"])},
                                  controllers=[entry])
        result = runner.execute(runner.prepare(scn, duration=DURATION, seed=0))
        m = result.metrics[label]
        assert row["status"] == m["status"] and int(row["steps"]) == m["steps"] == 50
        for key in sweep.table_metrics():
            assert float(row[key]) == m[key], (label, key)  # exact: repr round-trips
        checked += 1
    assert checked == 4


def test_one_recording_per_run(pool_1, cli_2):
    out, _ = cli_2
    folders = sorted(p.name for p in (out / "runs").iterdir())
    assert folders == [f"{i:04d}" for i in range(len(pool_1.grid.runs))]
    rows = pool_1.rows()
    for name in ("0000", "0007"):
        folder = out / "runs" / name
        assert sorted(p.name for p in folder.iterdir()) == ["metrics.json", "run.rrd", "scenario.toml"]
        row = rows[int(name)]
        metrics = json.loads((folder / "metrics.json").read_text())["controllers"][row["controller"]]
        assert metrics["rms_error_mm"] == row["rms_error_mm"]
        _, norm = recording.read_scalar_series(folder / "run.rrd",
                                               recording.controller_path(row["controller"], "error", "norm"))
        assert len(norm) == row["steps"]
        # The run folder's scenario.toml runs again as it is.
        again = config.load(folder / "scenario.toml")
        assert again.plant["payload"] == row["plant.payload"]


def test_summary_recording(pool_1, tmp_path):
    path = tmp_path / "summary.rrd"
    sweep.write_summary_recording(pool_1, path)
    rows = pool_1.rows()
    for label in ("gpc-incremental", "psd+gravity"):
        runs, rms = recording.read_scalar_series(path, recording.sweep_path(recording.SWEEP_METRICS, "rms_error_mm", label),
                                                 timeline=recording.TIMELINE_RUN)
        want = [(r["run"], r["rms_error_mm"]) for r in rows if r["controller"] == label]
        assert list(runs) == [w[0] for w in want] and list(rms) == [w[1] for w in want]
    _, payload = recording.read_scalar_series(path, recording.sweep_path(recording.SWEEP_PARAMS, "plant.payload"),
                                              timeline=recording.TIMELINE_RUN)
    assert list(payload) == [0.0] * 4 + [0.5] * 4
    paths = recording.entity_paths(path)
    assert recording.SWEEP_DOC in paths and recording.SWEEP_RUNS in paths
    verify = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr


def test_failed_run_exit_1_and_status_in_the_table(tmp_path, capsys):
    out = tmp_path / "f"
    code = cli.main(["sweep", "gravity_hold", "--param", "controller=psd", "--param", "controllers.psd.kp=1e9",
                     "--param", "controllers.psd.ki=0.0", "--param", "controllers.psd.kd=0.0", "--workers", "1",
                     "--duration", "2.0", "--out", str(out), "--quiet"])
    _, err = capsys.readouterr()
    assert code == 1 and "run 0 psd: stopped:" in err and "diverged" in err
    row = _rows((out / "sweep.csv").read_text())[0]
    assert row["status"].startswith("stopped:") and 0 < int(row["steps"]) < 1000


def test_workers_have_one_blas_thread():
    seen = sweep.probe_workers(sweep.EngineConfig(workers=2), tasks=4)
    for s in seen:
        assert s["env"] == dict(sweep.BLAS_ENV)
        assert all(n == 1 for n in s["blas"].values()), s  # empty where threadpoolctl is absent
    assert len({s["pid"] for s in seen}) <= 2


def test_ray_gives_the_same_table_as_the_pool(pool_1):
    pytest.importorskip("ray", reason="Ray is not installed (optional extra: pip install -e '.[ray]')")
    result = sweep.run(sweep.expand(_spec()), sweep.EngineConfig(engine="ray", workers=2))
    assert sweep.csv_text(result.rows()) == sweep.csv_text(pool_1.rows())


def _ends_its_worker_on_1(i: int) -> int:
    """A task of the pool tests: ``10 i``, except that item 1 ends its worker process (status 7)."""
    if i == 1:
        os._exit(7)
    return 10 * i


@pytest.mark.parametrize("workers", [1, 2])
def test_a_dead_worker_fails_its_item_only(workers):
    """The item whose worker process dies is given to ``crashed`` with the worker's status, once,
    whatever the number of workers; every other item's result comes back."""
    eng = engines.PoolEngine(workers)
    got = list(eng.map(_ends_its_worker_on_1, [0, 1, 2, 3], crashed=lambda i, why: (i, why)))
    assert sorted(g for g in got if isinstance(g, int)) == [0, 20, 30]
    assert [g for g in got if not isinstance(g, int)] == [(1, "its worker process ended with status 7")]
    with pytest.raises(engines.BrokenProcessPool):  # without ``crashed``, as a plain pool
        list(engines.PoolEngine(1).map(_ends_its_worker_on_1, [1]))


def test_sweep_worker_dies_the_others_finish_exit_1(tmp_path, capsys):
    """A plug-in that calls os._exit at one grid point: that point's row failed, the other
    point's row as in a sweep without it, the tables written, exit 1 and one line."""
    (tmp_path / "hx_dies.py").write_text(
        "import os\nfrom controllers.gravity import GravityCompensation\n\n\n"
        "class Dies(GravityCompensation):\n    def __init__(self, at):\n        super().__init__()\n"
        "        self.at = at\n\n    def control(self, k, meas, window):\n        if k == self.at:\n"
        "            os._exit(9)\n        return super().control(k, meas, window)\n\n\n"
        "def make(at: int = 3):\n    return Dies(at)\n")
    scn = tmp_path / "s.toml"
    scn.write_text('[reference]\nplanner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05\n[timing]\nhold = 0.0\n'
                   '[[controllers]]\nname = "hx_dies:make"\nlabel = "dies"\n')
    out = tmp_path / "sw"
    code = cli.main(["sweep", str(scn), "--param", "controllers.dies.at=2,1000000", "--workers", "1", "--out",
                     str(out), "--quiet"])
    _, err = capsys.readouterr()
    assert code == 1 and err == "sliding-star: run 0 dies: failed: its worker process ended with status 9 during this run\n"
    rows = _rows((out / "sweep.csv").read_text())
    assert [r["status"] for r in rows] == ["failed: its worker process ended with status 9 during this run", "ok"]
    assert rows[0]["rms_error_mm"] == "nan" and int(rows[1]["steps"]) == 25
