"""Tail statistics of the error, the settled flag, and how the run table shows them and small
values (scenarios.metrics.tail_statistics, scenarios.report)."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

from sliding_star.scenarios import metrics, report

TS = 0.002
N_TAIL = round(metrics.TAIL_WINDOW / TS)  # 250 samples


def _with_tail(tail: np.ndarray, before: float = 1.0) -> np.ndarray:
    """|e| [m]: one second of ``before`` (outside the window), then ``tail``."""
    return np.concatenate([np.full(round(1.0 / TS), before), tail])


def test_tail_statistics_cover_the_last_half_second_only():
    """A constant 300 µm over the last 0.5 s after 1 m before it: mean, RMS and max are 300 µm,
    the spread zero, settled."""
    s = metrics.tail_statistics(_with_tail(np.full(N_TAIL, 300e-6)), TS)
    for key in ("tail_mean_error_um", "tail_rms_error_um", "tail_max_error_um"):
        assert s[key] == pytest.approx(300.0, rel=1e-12), key
    assert s["tail_std_error_um"] <= 1e-9 and s["settled"] is True


def test_a_limit_cycle_is_not_settled_and_its_statistics_are_those_of_the_swing():
    """|e| = m + a sin(2 pi f t) over whole periods: mean m, RMS sqrt(m^2 + a^2 / 2), max m + a,
    spread a / sqrt(2); with m = 285 µm and a = 250 µm (a swing between 35 and 535 µm, the
    backlash limit cycle's size) the spread is 0.62 of the mean: not settled. The same swing of
    a = 20 µm (spread 0.05 of the mean) is settled."""
    t = np.arange(N_TAIL) * TS
    m = 285e-6
    for a, settled in ((250e-6, False), (20e-6, True)):
        s = metrics.tail_statistics(_with_tail(m + a * np.sin(2 * np.pi * 10.0 * t)), TS)
        assert s["tail_mean_error_um"] == pytest.approx(m * 1e6, rel=1e-9)
        assert s["tail_rms_error_um"] == pytest.approx(math.sqrt(m**2 + a**2 / 2) * 1e6, rel=1e-9)
        assert s["tail_std_error_um"] == pytest.approx(a / math.sqrt(2) * 1e6, rel=1e-9)
        assert s["tail_max_error_um"] == pytest.approx((m + a) * 1e6, rel=1e-3)
        assert s["settled"] is settled, a


def test_the_threshold_and_the_floor():
    """Settled exactly when spread <= 0.1 mean, or when |e| stays within 1 µm over the tail: a
    two-level tail (half at m - d, half at m + d) has spread d; a decay from 0.9 µm to 5 nm
    (spread 1.6 of its mean) is within the floor."""
    m = 100e-6
    for d, settled in ((0.099 * m, True), (0.101 * m, False)):
        tail = np.r_[np.full(N_TAIL // 2, m - d), np.full(N_TAIL // 2, m + d)]
        assert metrics.tail_statistics(_with_tail(tail), TS)["settled"] is settled, d
    decay = 0.9e-6 * np.exp(-np.arange(N_TAIL) * TS / 0.03) + 5e-9
    s = metrics.tail_statistics(_with_tail(decay), TS)
    assert s["tail_std_error_um"] > 1.0 * s["tail_mean_error_um"] and s["settled"] is True
    assert metrics.tail_statistics(_with_tail(decay * 2.0), TS)["settled"] is False  # 1.8 µm: above it


def test_a_run_shorter_than_the_window_uses_all_of_it():
    err = np.array([1e-6, 3e-6])
    s = metrics.tail_statistics(err, TS)
    assert s["tail_mean_error_um"] == pytest.approx(2.0) and s["tail_std_error_um"] == pytest.approx(1.0)


def test_significant_figures_of_small_values():
    """Four significant figures in at most eight characters, never ``0.0000`` for a small value."""
    cases = {2.012e-5: "2.012e-5", 1.6123e-4: "1.612e-4", 0.02571: "0.02571", 0.7134: "0.7134",
             1.5056: "1.506", 209.94: "209.9", 1111.1: "1111", 5.163e-7: "5.163e-7", 0.0: "0"}
    for value, text in cases.items():
        assert report.significant(value) == text, value
    for value in np.geomspace(1e-9, 9.9999e9, 400):
        text = report.significant(float(value))
        assert len(text) <= 8 and float(text) == pytest.approx(value, rel=5e-4), (value, text)


def _row(rms_mm: float, settled: bool = True, status: str = "ok") -> dict:
    row = {k: 1.0 for k in metrics.COLUMNS}
    row.update(rms_error_mm=rms_mm, max_error_mm=rms_mm, final_error_um=2.5e-3, internal_force_rms_N=5.163e-7,
               controller_time_median_us=12345.0, real_time_factor=123.4, tail_mean_error_um=283.2,
               tail_std_error_um=152.7, tail_max_error_um=506.2, settled=settled, status=status, steps=10)
    return row


def test_table_shows_20_nm_and_marks_a_run_that_did_not_settle():
    rows = {"a" * 20: _row(2.0e-5), "swinging": _row(0.313, settled=False), "stopped": _row(0.1, status="stopped: x")}
    text = report.table(rows)
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= report.TABLE_WIDTH, text
    first = lines[3].split()
    assert first[1:3] == ["2e-5", "2e-5"] and "0.0000" not in text
    assert lines[4].startswith("swinging~ ") and lines[5].startswith("stopped* ")
    notes = " ".join(line.strip() for line in lines[7:])
    assert "~ swinging: not settled" in notes and "283.2 µm" in notes and "0.54 of the mean" in notes
    assert "* stopped: stopped: x" in notes
    assert "~" not in lines[3] and "~" not in "".join(report.table({"x": _row(0.1)}).splitlines()[3])


def test_table_stays_within_100_characters_with_the_widest_cells():
    """Labels of 20 characters and every small quantity in scientific notation."""
    row = _row(1.234e-5, settled=False)
    row.update(final_error_um=1.234e-5, internal_force_rms_N=1.234e-7)
    text = report.table({"b" * 20: row, "c" * 25: _row(0.1)})
    assert max(len(line) for line in text.splitlines()) <= report.TABLE_WIDTH, text


def test_wide_table_and_csv_have_the_tail_statistics_in_full_precision():
    rows = {"swinging": _row(0.313, settled=False)}
    head = report.table(rows, wide=True).splitlines()[0]
    for name in ("tail mean", "tail RMS", "tail max", "tail std"):
        assert name in head
    (parsed,) = csv.DictReader(io.StringIO(report.csv_text(rows)))
    assert parsed["settled"] == "False" and float(parsed["tail_std_error_um"]) == 152.7
    assert float(parsed["rms_error_mm"]) == 0.313
