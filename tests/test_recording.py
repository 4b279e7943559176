"""The Rerun recording of a run: documented entity paths, values read back, determinism, cost."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc

import sliding_star
from sliding_star.scenarios import recording as rec
from sliding_star.scenarios.recording import run_recording
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.model.kinematics import inverse_kinematics
from sliding_star.plant.plant import FORCE_CONSTANT

DOC = Path(__file__).resolve().parents[1] / "docs" / "recording.md"


def synthetic_result(steps: int = 500, labels=("gpc", "psd"), ts: float = 0.002) -> RunResult:
    """A RunResult with plausible numbers: figure-eight reference, small errors, smooth forces."""
    geom = sliding_star.Geometry.from_model(sliding_star.load_model())
    rng = np.random.default_rng(7)
    t = np.arange(steps) * ts
    s = 2 * np.pi * t / (steps * ts)
    ref = np.stack([0.1 * np.sin(s), 0.05 * np.sin(2 * s)], axis=1)
    runs = []
    for j, label in enumerate(labels):
        amp = 1e-5 * (1 + 4 * j)
        err = amp * np.stack([np.cos(3 * s + j), np.sin(5 * s)], axis=1)
        pos = ref - err
        q = np.array([inverse_kinematics(geom, y) for y in pos])
        force = np.stack([40 * np.sin(s + i) + 15 * (j + 1) for i in range(3)], axis=1)
        runs.append(ControllerRun(
            label=label, name=f"{label}-registry", t=t, reference=ref, position=pos,
            measured=pos + rng.normal(scale=1e-7, size=pos.shape), drive_position=q,
            force_command=force * 1.01, force=force,
            internal_force=5.0 * j * np.sin(4 * s), loop_violation=1e-6 * rng.random(steps),
            controller_time=1e-4 * (1 + rng.random(steps)),
            status="ok" if j == 0 else "stopped: test fault",
            events=[(t[steps // 2], "disturbance on")] if j == 0 else [(t[-1], "fault")],
        ))
    return RunResult(scenario="synthetic", seed=3, ts=ts, geometry=geom, reference_t=t,
                     reference_position=ref, runs=runs)


@pytest.fixture(scope="module")
def result() -> RunResult:
    return synthetic_result()


@pytest.fixture(scope="module")
def rrd(result, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    seconds = rec.write_recording(result, path)
    steps = sum(run.steps for run in result.runs)
    print(f"\nlogging: {seconds * 1e3:.1f} ms for {steps} controller-steps "
          f"= {seconds / steps * 1e6:.1f} us per step")
    return path


def _rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else (shutil.which("rerun") or pytest.skip("no rerun CLI"))


#: The row tags of docs/recording.md (entities of robots that have them) that Sliding Star has.
STAR_TAGS = ("prismatic drives",)
ROW_TAGS = ("prismatic drives", "rotary drives", "turning platform", "in space")


def _documented_paths(labels, tags=STAR_TAGS) -> list[str]:
    """Every entity path of the recording as docs/recording.md lists them, for these labels, with
    the rows tagged for robots that have something (``*rotary drives:*``) only for ``tags``."""
    text = DOC.read_text()
    paths = []
    for line in text.splitlines():
        if line.startswith("| `/"):
            if any(f"*{tag}:*" in line and tag not in tags for tag in ROW_TAGS):
                continue
            p = line.split("`")[1]
            if "{label}" in p:
                paths += [p.replace("{label}", lab) for lab in labels]
            else:
                paths.append(p)
    return paths


def test_documented_entity_paths_are_in_the_file(result, rrd):
    labels = [run.label for run in result.runs]
    documented = _documented_paths(labels)
    assert len(documented) > 15
    found = set(rec.entity_paths(rrd))
    missing = [p for p in documented if p not in found]
    assert not missing, missing
    undocumented = [p for p in found if p not in documented and not p.startswith("/__")]
    assert not undocumented, undocumented


def test_rms_error_from_logged_samples(result, rrd):
    for run in result.runs:
        e = run.error
        expected = np.sqrt(np.mean(np.sum(e**2, axis=1)))
        t, norm = rec.read_scalar_series(rrd, rec.controller_path(run.label, "error", "norm"))
        assert norm.shape == (run.steps,)
        np.testing.assert_allclose(t, run.t, atol=1e-12)
        assert abs(np.sqrt(np.mean(norm**2)) - expected) <= 1e-9
        _, ex = rec.read_scalar_series(rrd, rec.controller_path(run.label, "error", "x"))
        _, ez = rec.read_scalar_series(rrd, rec.controller_path(run.label, "error", "z"))
        assert abs(np.sqrt(np.mean(ex**2 + ez**2)) - expected) <= 1e-9
        np.testing.assert_array_equal(ex, e[:, 0])


def test_errors_in_mm_and_a_reference_point_of_fixed_screen_size(result, rrd):
    """The plotted errors are 1000 times the SI ones (to rounding of the product), and the
    reference point's radius is negative: UI points, the same size at any zoom."""
    for run in result.runs:
        for part in ("x", "z", "norm"):
            _, si = rec.read_scalar_series(rrd, rec.controller_path(run.label, "error", part))
            _, mm = rec.read_scalar_series(rrd, rec.controller_path(run.label, rec.ERROR_MM, part))
            np.testing.assert_allclose(mm, 1e3 * si, rtol=1e-15, atol=0)
    radii = []
    for chunk in rrc.RrdReader(rrd).store().stream().filter(content=rec.REFERENCE_POINT).to_chunks():
        batch = chunk.to_record_batch()
        if chunk.is_static and "Points3D:radii" in batch.schema.names:
            radii += batch.column(batch.schema.names.index("Points3D:radii")).flatten().to_pylist()
    assert radii and all(r < 0 for r in radii), radii


def test_drive_series_read_back(result, rrd):
    run = result.runs[1]
    steps, current = rec.read_scalar_series(rrd, rec.controller_path(run.label, "current"),
                                            timeline="step")
    np.testing.assert_array_equal(steps, np.arange(run.steps))
    np.testing.assert_allclose(current, run.force / FORCE_CONSTANT, rtol=0, atol=1e-15)
    _, force = rec.read_scalar_series(rrd, rec.controller_path(run.label, "force"))
    np.testing.assert_array_equal(force, run.force)
    _, fi = rec.read_scalar_series(rrd, rec.controller_path(run.label, "internal_force"))
    np.testing.assert_array_equal(fi, run.internal_force)
    _, ct = rec.read_scalar_series(rrd, rec.controller_path(run.label, "controller_time"))
    np.testing.assert_array_equal(ct, run.controller_time)
    with pytest.raises(KeyError):
        rec.read_scalar_series(rrd, "/controllers/nobody/error/norm")


def test_rerun_verify_accepts_the_file(rrd):
    out = subprocess.run([_rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_same_result_gives_equal_recordings(result, tmp_path):
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    rec.write_recording(result, a, include_timing=False)
    rec.write_recording(result, b, include_timing=False)
    out = subprocess.run([_rerun_cli(), "rrd", "compare", str(a), str(b)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert rec.controller_path("gpc", "controller_time") not in rec.entity_paths(a)
    # and the comparison is not vacuous: a different result is found different
    other = synthetic_result()
    other.runs[0].position = other.runs[0].position + 1e-6
    c = tmp_path / "c.rrd"
    rec.write_recording(other, c, include_timing=False)
    out = subprocess.run([_rerun_cli(), "rrd", "compare", str(a), str(c)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode != 0


def test_recording_id_is_fixed_by_scenario_seed_and_controllers(result, rrd):
    entry = rrc.RrdReader(rrd).recordings()[0]
    assert entry.recording_id == rec.recording_id("synthetic", 3, ("gpc", "psd"))
    assert entry.application_id == "sliding_star"
    assert rec.recording_id("synthetic", 4, ("gpc", "psd")) != entry.recording_id
    assert rec.recording_id("synthetic", 3, ("gpc",)) != entry.recording_id
    assert rrc.RrdReader(rrd).blueprints(), "default blueprint missing"


def test_failed_write_leaves_no_file(result, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("injected failure")

    monkeypatch.setattr(run_recording, "_log_controller", boom)
    path = tmp_path / "bad.rrd"
    with pytest.raises(RuntimeError, match="injected"):
        rec.write_recording(result, path)
    assert not path.exists()


def test_empty_run_is_recorded(tmp_path):
    res = synthetic_result(steps=30)
    r = res.runs[1]
    for name in ("t", "reference", "position", "measured", "drive_position", "force_command",
                 "force", "internal_force", "loop_violation", "controller_time"):
        setattr(r, name, getattr(r, name)[:0])
    r.events = []
    path = tmp_path / "empty.rrd"
    rec.write_recording(res, path)
    assert rec.controller_path("gpc", "error", "norm") in rec.entity_paths(path)
    assert rec.controller_path("psd", "events") in rec.entity_paths(path)
