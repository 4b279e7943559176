"""The PNG figure of a run (errors and drive currents over time, like the paper's Figure 10)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import sliding_star
from sliding_star.scenarios.figure import build_figure, error_scale, event_groups, write_figure
from sliding_star.scenarios.runlog import ControllerRun, RunResult
from sliding_star.model.kinematics import inverse_kinematics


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


def test_error_scale_is_linear_within_the_ratio_and_log_beyond():
    """Peaks 1.414e-2 mm and 7.07e-2 mm (5x): one linear scale; 1.414e-2 and 1.414 mm (100x): one
    log scale from a hundredth of the smaller peak to 1.5 times the larger."""
    assert error_scale(synthetic_result(error_scale=(1e-5, 5e-5)).runs) is None
    runs = synthetic_result(error_scale=(1e-5, 1e-3)).runs
    peaks = [float(np.max(np.hypot(r.error[:, 0], r.error[:, 1]))) * 1e3 for r in runs]
    lo, hi = error_scale(runs)
    assert lo == pytest.approx(min(peaks) / 100, rel=1e-12)
    assert hi == pytest.approx(1.5 * max(peaks), rel=1e-12)


def test_figure_axes_are_shared_and_titled_for_currents():
    """Every column on the same error and current scales (linear and log), and the title names
    what is plotted."""
    for scales, kind in (((1e-5, 5e-5), "linear"), ((1e-5, 1e-3), "log")):
        fig = build_figure(synthetic_result(error_scale=scales))
        axes = fig.axes
        err_axes, cur_axes = axes[0:2], axes[2:4]
        assert {ax.get_yscale() for ax in err_axes} == {kind}
        assert err_axes[0].get_ylim() == err_axes[1].get_ylim()
        assert cur_axes[0].get_ylim() == cur_axes[1].get_ylim()
        assert "drive currents" in fig.get_suptitle() and "control actions" not in fig.get_suptitle()


def test_event_marks_do_not_overlap():
    """Events 1 % of the time axis apart share a number; the numbers drawn do not overlap and
    every event is listed with its time under the column."""
    result = synthetic_result()
    t_end = float(result.runs[0].t[-1])
    times = [0.30, 0.31, 0.32, 0.40, 0.45, 0.80]
    result.runs[0].events = [(f * t_end, f"event at {f:.2f}") for f in times]
    groups = event_groups(result.runs[0].events, t_end)
    assert [len(g) for _, g in groups] == [3, 1, 1, 1]  # 0.30-0.32 within 3 %; 0.40, 0.45, 0.80 apart
    fig = build_figure(result)
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    marks = [t for t in fig.axes[0].texts if t.get_text().isdigit()]
    assert [m.get_text() for m in marks] == ["1", "2", "3", "4"]
    boxes = [m.get_window_extent(renderer) for m in marks]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert not boxes[i].overlaps(boxes[j]), (i, j)
    listing = fig.axes[2].get_xlabel()
    for f in times:
        assert f"t = {f * t_end:.3f} s  event at {f:.2f}" in listing
