"""Controller comparisons on the shipped scenarios: the paper's claims as this project measures
them, against the decentralised PSD and the PSD with model feedforward (the stronger baseline).
The rows of docs/comparison.md come from ``scenarios.comparison`` and each row's margin is
asserted here on the same runs; each scenario runs in full (they are short) through the same
runner as the command line. Figures measured when the margins were set are in the docstrings.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sliding_star.planners import bending_corridor
from sliding_star.scenarios import comparison, config, runner


def run(name: str, **plant) -> dict:
    scn = config.load(name)
    scn.plant.update(plant)
    prep = runner.prepare(scn)
    result = runner.execute(prep)
    assert not runner.failed(result)
    return {"result": result, "metrics": result.metrics, "prep": prep}


@pytest.fixture(scope="module")
def measured():
    """Every case of ``scenarios.comparison`` run once (as ``python -m sliding_star.scenarios.comparison``)."""
    return comparison.run_cases()


@pytest.mark.parametrize("claim", comparison.CLAIMS, ids=lambda c: f"{c.case}:{c.gpc}-vs-{c.baseline}:{c.metric}")
def test_claim_margin(measured, claim):
    """Each row of docs/comparison.md: the ratio baseline / GPC against its asserted margin."""
    (row,) = [r for r in comparison.evaluate(measured) if r.claim is claim]
    assert row.holds, (claim.claim, row.gpc_value, row.baseline_value, row.ratio, claim.relation, claim.margin)


#: Relative spread a stored figure may have against one measured now, beyond the rounding of its
#: printed digits. Measured across OpenBLAS kernels (default, OPENBLAS_CORETYPE=Prescott,
#: =Haswell): every figure of a settled run agrees to 2.3e-9 relative (1.2e-7 on other machines);
#: the tail mean of the run that does not settle (incremental GPC in the 1 mm carriage-encoder
#: backlash case) is 283.19, 283.34 and 283.19 µm (283-286 µm on other machines, 1.1 %) and
#: 280.6-284.5 µm over five seeds of 0.1 µm encoder noise (1.4 %), while its final error is 59.7,
#: 56.0 and 59.7 µm and 25.0-161.9 µm.
SETTLED_SPREAD, UNSETTLED_SPREAD = 1e-6, 0.03


def _stored_figure(text: str) -> tuple[float, bool, float]:
    """A figure of docs/comparison.md: its value, whether it is marked settled, and half a unit of
    its last printed digit (the rounding of ``comparison._fmt``)."""
    settled = not text.endswith(comparison.UNSETTLED)
    number = text.removesuffix(comparison.UNSETTLED).strip()
    mantissa, _, exponent = number.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return float(number), settled, 0.5 * 10.0 ** (int(exponent or 0) - decimals)


def test_comparison_table_is_current(measured):
    """docs/comparison.md holds the rows the script writes from these runs: the same claims in the
    same order, the same runs marked as not settled, and each figure equal to the one measured now
    within the rounding of its printed digits plus the spread the BLAS kernels give it
    (``SETTLED_SPREAD`` relative for a settled run, ``UNSETTLED_SPREAD`` for the tail statistics of
    one that does not settle)."""
    table = (Path(__file__).resolve().parents[1] / "docs" / "comparison.md").read_text(encoding="utf-8")
    stored = [line.split(" | ") for line in table.splitlines() if line.startswith("| ") and " | >= " in line
              or line.startswith("| ") and " | <= " in line]
    rows = comparison.evaluate(measured)
    assert [cells[0][2:] for cells in stored] == [r.claim.claim for r in rows]
    for cells, row in zip(stored, rows):
        for text, value, settled in ((cells[4], row.gpc_value, row.gpc_settled),
                                     (cells[6], row.baseline_value, row.baseline_settled)):
            figure, marked_settled, rounding = _stored_figure(text)
            assert marked_settled == settled, (row.claim.claim, text, settled)
            spread = SETTLED_SPREAD if settled else UNSETTLED_SPREAD
            assert abs(figure - value) <= rounding + spread * abs(value), (row.claim.claim, text, value)


def test_claims_state_the_final_error_of_settled_runs_only(measured):
    """A run that does not settle ends on one sample of a swing (measured: incremental GPC in the
    1 mm carriage-encoder backlash case ends 59.7, 56.0 and 59.7 µm from the goal under the
    default, Prescott and Haswell kernels, 25.0-161.9 µm over five seeds of 0.1 µm encoder
    noise): no claim states its final error. The flag on runs of the PSD with feedforward:
    under 1 µm encoder noise its |e| over the tail spreads by 0.52 of its mean of 0.71 µm and
    reaches 1.8 µm (not settled); in the backlash case with carriage encoders it spreads by
    1.5e-7 of its mean (settled)."""
    for row in comparison.evaluate(measured):
        if row.claim.metric == "final_error_um":
            assert row.gpc_settled and row.baseline_settled, row.claim.claim
    assert not measured["paper-perturbed"]["psd-ff"]["settled"]
    assert measured["backlash-carriage"]["psd-ff"]["settled"]


def test_paper_experiment_absolute_figures(measured):
    """Measured: RMS gpc-full 0.0242 µm (0.0238 µm with the observer velocity), gpc-incremental
    0.137 µm, psd+gravity 713 µm, psd-ff 0.161 µm; internal force GPC 5e-7 N, psd-ff 0.013 N,
    psd+gravity 7.1 N."""
    m = measured["paper"]
    for label in ("gpc-full", "gpc-incremental", "psd-ff"):
        assert m[label]["rms_error_mm"] <= 0.0002, (label, m[label]["rms_error_mm"])
        assert m[label]["internal_force_rms_N"] <= 0.05, (label, m[label]["internal_force_rms_N"])
    assert m["psd+gravity"]["internal_force_rms_N"] >= 1.0
    cu = [m[label]["copper_loss_J"] for label in m]
    assert max(cu) <= 1.1 * min(cu)  # the same drive effort (16.3-17.1 J)


def test_antagonism_psd_ff_fights_gpc_does_not(measured):
    """Arm 1 is 1 mm longer in the plant: the integrators of both PSDs drive the drives against each
    other (measured 219 N RMS internal force for both, drives saturated; the feedforward is
    internal-force free but the feedback is not); GPC 0.031 N, 7 J against 315 J."""
    m = measured["antagonism"]
    assert m["psd-ff"]["internal_force_rms_N"] >= 10.0
    assert m["psd+gravity"]["internal_force_rms_N"] >= 10.0
    for label in ("gpc-full", "gpc-incremental"):
        assert m[label]["internal_force_rms_N"] <= 0.05, (label, m[label]["internal_force_rms_N"])
        assert m[label]["copper_loss_J"] <= 0.1 * m["psd-ff"]["copper_loss_J"]


def test_offset_free_incremental_against_full_action(measured):
    """Stiction and an unknown payload: the incremental GPC removes the offset, the full-action
    GPC keeps one proportional to the unknown payload (measured: 0.0067 um against 4.47 um at
    0.5 kg, 0.0073 um against 8.82 um at 1.0 kg, a ratio of 1.97; with the backward-difference
    state and qu = 3e-6 it was 33.1 and 48.1 um); psd-ff's integrators remove it too (0.0068 um)."""
    half = measured["offset_free"]
    one = run("offset_free", payload=1.0)["metrics"]
    assert half["gpc-incremental"]["final_error_um"] <= 2.0
    assert half["psd-ff"]["final_error_um"] <= 2.0
    assert one["gpc-incremental"]["final_error_um"] <= 2.0
    assert half["gpc-full"]["final_error_um"] >= 3.0 * max(half["gpc-incremental"]["final_error_um"], 1.0)
    assert one["gpc-full"]["final_error_um"] / half["gpc-full"]["final_error_um"] == pytest.approx(2.0, rel=0.15)


def test_gravity_compensation_holds_the_platform():
    """Measured: max error 0.1 um over 2 s at (0.05, 0.05) m."""
    m = run("gravity_hold")["metrics"]["gravity"]
    assert m["max_error_mm"] <= 0.05


def test_curve_based_planning_is_reached_and_tracked():
    r = run("curve_based_planning")
    traj = r["prep"].trajectory
    scn = r["prep"].scenario
    end = np.array(scn.reference["end"])
    assert np.linalg.norm(traj.position[-1] - end) <= 1e-4
    assert traj.duration == pytest.approx(scn.reference["t_final"], abs=scn.timing["ts"])
    assert np.abs(traj.drive_force).max() <= 150.0
    m = r["metrics"]
    assert m["gpc-incremental"]["rms_error_mm"] <= 0.03
    assert m["gpc-incremental"]["final_error_um"] <= 2.0


def test_range_space_design_is_tracked_inside_its_corridor():
    r = run("range_space_planning")
    v = r["prep"].scenario.reference
    corridor = bending_corridor(half_width=v["half_width"], v_max=v["v_max"], a_max=v["a_max"])
    run_ = r["result"].runs[0]
    lower, upper = corridor.at(run_.t)
    inside = np.all((run_.position >= lower) & (run_.position <= upper))
    assert inside
    assert r["metrics"]["gpc-incremental"]["rms_error_mm"] <= 0.03


def test_floor_table_is_current(measured):
    """docs/comparison.md's settled-floor table: one row per claim on settled errors, its floor as
    ``floors()`` measures it now (printed to 3 significant figures) and both sides' multiples of it
    (printed to 3 significant figures; the settled runs agree across BLAS kernels to 1e-6)."""
    table = (Path(__file__).resolve().parents[1] / "docs" / "comparison.md").read_text(encoding="utf-8")
    part = table.split("## Settled errors against the floor", 1)[1]
    stored = [line.split(" | ") for line in part.splitlines() if line.startswith("| ") and not line.startswith("| claim")]
    floor_um = comparison.floors()
    rows = [r for r in comparison.evaluate(measured) if r.claim.metric in comparison.SETTLED_METRICS]
    assert [cells[0][2:] for cells in stored] == [r.claim.claim for r in rows]
    for cells, row in zip(stored, rows):
        f = floor_um[row.claim.case]
        assert 5.0 <= 1e3 * f <= 8.0  # nanometres: the loops' stretch under gravity (docs/realism.md)
        for text, value in ((cells[1], 1e3 * f), (cells[3], row.gpc_value / f), (cells[5], row.baseline_value / f)):
            assert float(text.rstrip(" |")) == pytest.approx(value, rel=6e-3), (row.claim.claim, text, value)
