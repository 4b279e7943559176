"""The PNG figure of a run (errors and drive currents over time, like the paper's Figure 10)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import sliding_star
from scenarios.figure import write_figure
from scenarios.runlog import ControllerRun, RunResult
from sliding_star.kinematics import inverse_kinematics


def synthetic_result(steps: int = 500, labels=("gpc", "psd"), ts: float = 0.002,
                     error_scale=(1e-5, 5e-5)) -> RunResult:
    geom = sliding_star.Geometry.from_model(sliding_star.load_model())
    t = np.arange(steps) * ts
    s = 2 * np.pi * t / (steps * ts)
    ref = np.stack([0.1 * np.sin(s), 0.05 * np.sin(2 * s)], axis=1)
    runs = []
    for j, label in enumerate(labels):
        err = error_scale[j % len(error_scale)] * np.stack([np.cos(3 * s), np.sin(5 * s)], axis=1)
        pos = ref - err
        q = np.array([inverse_kinematics(geom, y) for y in pos])
        force = np.stack([40 * np.sin(s + i) + 10 for i in range(3)], axis=1)
        runs.append(ControllerRun(
            label=label, name=label, t=t, reference=ref, position=pos, measured=pos,
            drive_position=q, force_command=force, force=force, internal_force=np.zeros(steps),
            loop_violation=np.zeros(steps), controller_time=np.full(steps, 1e-4),
            events=[(t[steps // 3], "payload added")],
        ))
    return RunResult(scenario="synthetic", seed=1, ts=ts, geometry=geom, reference_t=t,
                     reference_position=ref, runs=runs)


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert data.rstrip(b"\x00")[-8:-4] == b"IEND", "truncated PNG"
    return width, height


def test_figure_is_a_sensible_png(tmp_path):
    path = tmp_path / "figure.png"
    write_figure(synthetic_result(), path)
    width, height = _png_size(path)
    assert 900 <= width <= 3000 and 500 <= height <= 1500, (width, height)
    assert 20_000 < path.stat().st_size < 2_000_000


def test_figure_is_deterministic(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    result = synthetic_result()
    write_figure(result, a)
    write_figure(result, b)
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("labels,scales", [
    (("only",), (1e-5,)),                              # one controller
    (("gpc_full", "gpc_inc", "psd"), (1e-5, 2e-5, 1e-3)),  # error scales differ: own axes
])
def test_figure_layouts(tmp_path, labels, scales):
    path = tmp_path / "figure.png"
    write_figure(synthetic_result(labels=labels, error_scale=scales), path)
    width, height = _png_size(path)
    assert width > 400 * len(labels) and height > 500


def test_figure_with_an_empty_and_a_stopped_run(tmp_path):
    result = synthetic_result()
    r = result.runs[1]
    for name in ("t", "reference", "position", "measured", "drive_position", "force_command",
                 "force", "internal_force", "loop_violation", "controller_time"):
        setattr(r, name, getattr(r, name)[:0])
    r.status = "non-finite control at step 0"
    result.runs[0].status = "stopped: MuJoCo instability"
    path = tmp_path / "figure.png"
    write_figure(result, path)
    _png_size(path)
