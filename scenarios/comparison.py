"""The paper's claims measured against the baselines: the table of docs/comparison.md.

``python -m sliding_star.scenarios.comparison`` runs the cases below (shipped scenarios, some with a plant or
sensor change or extra controllers), evaluates every claim and rewrites docs/comparison.md;
tests/test_comparisons.py asserts each row's margin on the same runs. Every claim compares a
GPC figure with a baseline figure of one metric; ``margin`` is the ratio baseline / GPC that
the row asserts (``at_least``: the ratio is at least ``margin``, the GPC better by that factor;
``at_most``: the ratio is at most ``margin``, the baseline is as good or better: the claim does
not hold against that baseline).

A claim states the final error (``final_error_um``) only of runs that settle
(``scenarios.metrics.tail_statistics``); where a run does not settle, its last sample is one
sample of a swing that the BLAS kernel's rounding or the noise seed moves by several times, and
the claim states the mean of |e| over the tail (``tail_mean_error_um``), which they move by
1-1.5 %. The table marks the figures of a run that did not settle with ``~``.
"""

from __future__ import annotations

import argparse
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from sliding_star.scenarios import config, floor, runner
from sliding_star.scenarios.metrics import SETTLED_FLOOR, SETTLED_SPREAD, TAIL_WINDOW

__all__ = ["CASES", "CLAIMS", "SETTLED_METRICS", "Case", "Claim", "Row", "evaluate", "floors", "render", "run_cases"]


@dataclass(frozen=True)
class Case:
    """A scenario run for the comparison.

    Attributes
    ----------
    scenario : str
        Shipped scenario name.
    plant, sensors : dict
        Keys changed from the scenario file.
    extra : tuple of (name, label, params)
        Controllers added to the scenario's own.
    note : str
        How the run differs from the shipped scenario (for the table).
    only : tuple of str
        Labels of the controllers that run (default: all of them).
    params : dict
        Label -> parameters changed from the scenario file's for that controller.
    """

    scenario: str
    plant: dict = field(default_factory=dict)
    sensors: dict = field(default_factory=dict)
    extra: tuple = ()
    note: str = ""
    only: tuple = ()
    params: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One claim: the GPC label, the baseline label, the metric and the asserted margin."""

    claim: str
    case: str
    gpc: str
    baseline: str
    metric: str
    relation: str  # "at_least" or "at_most"
    margin: float


@dataclass(frozen=True)
class Row:
    """A claim with its measured figures and whether each run settled."""

    claim: Claim
    gpc_value: float
    baseline_value: float
    gpc_settled: bool = True
    baseline_settled: bool = True

    @property
    def ratio(self) -> float:
        """Baseline / GPC (inf when the GPC figure is 0)."""
        return self.baseline_value / self.gpc_value if self.gpc_value > 0 else float("inf")

    @property
    def holds(self) -> bool:
        """Whether the asserted margin holds on these figures."""
        if self.claim.relation == "at_least":
            return self.ratio >= self.claim.margin
        return self.ratio <= self.claim.margin


_FF = ("psd-ff", "psd-ff", {})
_OBS = ("gpc", "gpc-full-observer", {"velocity": "observer"})
#: Antagonism runs are holds: the GPCs run with qu = 3e-6 (scenarios/antagonism.toml says why).
_HOLD_QU = {"gpc-incremental": {"qu": 3e-6}}
CASES: dict[str, Case] = {
    "paper": Case("paper_experiment", extra=(_OBS,), note="+ full-action GPC with the observer velocity"),
    "paper-perturbed": Case("paper_experiment", plant={"payload": 0.5}, sensors={"noise": 1e-6}, extra=(_OBS,),
                            note="+ 0.5 kg payload unknown to the model, 1 µm encoder noise, + gpc-full-observer"),
    "antagonism": Case("antagonism", extra=(("gpc-incremental", "gpc-incremental-qu7e-7", {"qu": 7e-7}),),
                       note="(GPCs at qu = 3e-6), + incremental GPC at its tracking default qu = 7e-7"),
    "offset_free": Case("offset_free", extra=(_FF,), note="+ psd-ff"),
    "backlash-motor": Case("backlash"),
    "backlash-carriage": Case("backlash", plant={"backlash": [0.001] * 3}, sensors={"encoder": "carriage"},
                              extra=(_FF, ("gpc-incremental", "gpc-incremental-difference",
                                           {"velocity": "difference", "qu": 3e-5})),
                              note="1 mm gap, encoders on the carriages, + psd-ff, incremental GPC on the backward "
                                   "difference"),
    "star4": Case("star4", extra=(_FF,), note="+ psd-ff"),
    "star4-antagonism": Case("star4", plant={"arm_length_delta": [0.001, 0.0, 0.0, 0.0]}, extra=(_FF,),
                             only=("gpc-incremental", "psd+gravity", "psd-ff"), params=_HOLD_QU,
                             note="arm 1 1 mm longer than the model's, GPC at qu = 3e-6, + psd-ff"),
    "rotary": Case("rotary_platform", extra=(_FF,), note="+ psd-ff"),
    "rotary-antagonism": Case("rotary_platform", plant={"arm_length_delta": [0.001, 0.0, 0.0, 0.0]}, extra=(_FF,),
                              only=("gpc-incremental", "psd+gravity", "psd-ff"), params=_HOLD_QU,
                              note="link 1 1 mm longer than the model's, GPC at qu = 3e-6, + psd-ff"),
    "delta4": Case("delta4", extra=(_FF,), note="+ psd-ff"),
    "delta4-payload": Case("delta4", plant={"payload": 0.5}, only=("gpc-full", "gpc-incremental"),
                           note="0.5 kg payload unknown to the model"),
    "delta4-antagonism": Case("delta4", plant={"arm_length_delta": [0.001, 0.0, 0.0, 0.0]}, extra=(_FF,),
                              only=("gpc-incremental", "psd+gravity", "psd-ff"), params=_HOLD_QU,
                              note="arm 1 1 mm longer than the model's, GPC at qu = 3e-6, + psd-ff"),
}

_T = "Tracking the test trajectory"
_S, _R, _D = "Four-drive star", "Rotary platform (x, z, phi)", "Linear delta (x, y, z)"
#: The same claims on the other robots of the family (their default scenarios).
ROBOT_CLAIMS: tuple[Claim, ...] = (
    Claim(f"{_S}: GPC better than decentralised PSD", "star4", "gpc-incremental", "psd+gravity", "rms_error_mm",
          "at_least", 20.0),
    Claim(f"{_S}: GPC better than PSD with feedforward", "star4", "gpc-incremental", "psd-ff",
          "rms_error_mm", "at_least", 3.0),
    Claim(f"{_S}, 1 mm arm error: PSD's drives fight, GPC's do not", "star4-antagonism", "gpc-incremental",
          "psd+gravity", "internal_force_rms_N", "at_least", 200.0),
    Claim(f"{_S}, 1 mm arm error: PSD with feedforward fights too", "star4-antagonism", "gpc-incremental",
          "psd-ff", "internal_force_rms_N", "at_least", 200.0),
    Claim(f"{_R}: GPC better than decentralised PSD", "rotary", "gpc-incremental", "psd+gravity", "rms_error_mm",
          "at_least", 20.0),
    Claim(f"{_R}: GPC better than decentralised PSD in orientation", "rotary", "gpc-incremental", "psd+gravity",
          "rms_error_phi_mrad", "at_least", 20.0),
    Claim(f"{_R}: GPC better than PSD with feedforward", "rotary", "gpc-incremental", "psd-ff",
          "rms_error_mm", "at_least", 3.0),
    Claim(f"{_R}, 1 mm link error: PSD's drives fight, GPC's do not", "rotary-antagonism", "gpc-incremental",
          "psd+gravity", "internal_torque_rms_Nm", "at_least", 200.0),
    Claim(f"{_R}, 1 mm link error: PSD with feedforward fights too", "rotary-antagonism", "gpc-incremental",
          "psd-ff", "internal_torque_rms_Nm", "at_least", 200.0),
    Claim(f"{_D}: GPC better than decentralised PSD on the helix", "delta4", "gpc-incremental", "psd+gravity",
          "rms_error_mm", "at_least", 20.0),
    Claim(f"{_D}: PSD with feedforward as good as GPC on the helix, both within 20 nm (does not hold)", "delta4",
          "gpc-incremental", "psd-ff", "rms_error_mm", "at_most", 1.0),
    Claim(f"{_D}, unknown 0.5 kg payload: incremental GPC offset-free; full-action GPC keeps an offset",
          "delta4-payload", "gpc-incremental", "gpc-full", "final_error_um", "at_least", 100.0),
    Claim(f"{_D}, 1 mm arm error: PSD's drives fight, GPC's do not", "delta4-antagonism", "gpc-incremental",
          "psd+gravity", "internal_force_rms_N", "at_least", 200.0),
    Claim(f"{_D}, 1 mm arm error: PSD with feedforward fights too", "delta4-antagonism", "gpc-incremental",
          "psd-ff", "internal_force_rms_N", "at_least", 200.0),
)
CLAIMS: tuple[Claim, ...] = (
    Claim(f"{_T}: GPC better than decentralised PSD", "paper", "gpc-incremental", "psd+gravity", "rms_error_mm",
          "at_least", 20.0),
    Claim(f"{_T}: full-action GPC better than decentralised PSD", "paper", "gpc-full", "psd+gravity",
          "rms_error_mm", "at_least", 20.0),
    Claim(f"{_T}: full-action GPC better than PSD with model feedforward", "paper", "gpc-full",
          "psd-ff", "rms_error_mm", "at_least", 4.0),
    Claim(f"{_T}: full-action GPC with the observer velocity better than PSD with feedforward",
          "paper", "gpc-full-observer", "psd-ff", "rms_error_mm", "at_least", 4.0),
    Claim(f"{_T}: incremental GPC at least as good as PSD with feedforward", "paper", "gpc-incremental",
          "psd-ff", "rms_error_mm", "at_least", 1.0),
    Claim(f"{_T}, payload and noise: incremental GPC better than PSD with feedforward", "paper-perturbed",
          "gpc-incremental", "psd-ff", "rms_error_mm", "at_least", 4.0),
    Claim(f"{_T}, payload and noise: full-action GPC better than PSD with feedforward",
          "paper-perturbed", "gpc-full", "psd-ff", "rms_error_mm", "at_least", 1.5),
    Claim(f"{_T}, payload and noise: full-action GPC with the observer better than PSD with feedforward",
          "paper-perturbed", "gpc-full-observer", "psd-ff", "rms_error_mm", "at_least", 1.5),
    Claim("Same drive effort as PSD (copper loss within 10 %)", "paper", "gpc-incremental", "psd-ff",
          "copper_loss_J", "at_most", 1.1),
    Claim("No internal force from the distribution (6); decentralised PSD preloads", "paper", "gpc-incremental",
          "psd+gravity", "internal_force_rms_N", "at_least", 1e3),
    Claim("No internal force; PSD with feedforward preloads less, still more than GPC", "paper", "gpc-incremental",
          "psd-ff", "internal_force_rms_N", "at_least", 1e3),
    Claim("Antagonism under a 1 mm arm error: PSD's drives fight, GPC's do not", "antagonism", "gpc-incremental",
          "psd+gravity", "internal_force_rms_N", "at_least", 200.0),
    Claim("Antagonism under a 1 mm arm error: PSD with feedforward fights too", "antagonism", "gpc-incremental",
          "psd-ff", "internal_force_rms_N", "at_least", 200.0),
    Claim("Antagonism: the fight costs energy", "antagonism", "gpc-incremental", "psd-ff", "copper_loss_J",
          "at_least", 10.0),
    Claim("Antagonism at the tracking default qu: the 0.6 mm step read at the start saturates the drives for a few "
          "ms, still far from a fight", "antagonism", "gpc-incremental-qu7e-7", "psd-ff", "internal_force_rms_N",
          "at_least", 30.0),
    Claim("Offset-free: incremental GPC removes friction and payload offsets; full-action GPC keeps one",
          "offset_free", "gpc-incremental", "gpc-full", "final_error_um", "at_least", 5.0),
    Claim("Offset-free: PSD with feedforward removes the offsets too (no advantage, does not hold)",
          "offset_free", "gpc-incremental", "psd-ff", "final_error_um", "at_most", 2.0),
    Claim("Backlash 1 mm, carriage encoders: incremental GPC removes it, as PSD with feedforward does (no "
          "advantage)", "backlash-carriage", "gpc-incremental", "psd-ff", "tail_mean_error_um", "at_most", 2.0),
    Claim("Backlash 1 mm, carriage encoders: the state estimate removes the backward difference's limit cycle",
          "backlash-carriage", "gpc-incremental", "gpc-incremental-difference", "tail_mean_error_um", "at_least",
          1e3),
    Claim("Backlash 0.5 mm, motor encoders: a dead band for every controller; the gap-aware correction removes it",
          "backlash-motor", "gpc-incremental-compensated", "psd-ff", "tail_mean_error_um", "at_least", 1e3),
    *ROBOT_CLAIMS,
)


def run_cases(names: list[str] | None = None) -> dict[str, dict[str, dict]]:
    """Run the cases (all, or ``names``) without recordings; metrics per case and label."""
    out = {}
    for name in names if names is not None else list(CASES):
        case = CASES[name]
        scn = _scenario(case)
        scn.output["record"] = False
        scn.output["figure"] = False
        scn.controllers = list(scn.controllers) + [dict(name=n, label=lab, params=p) for n, lab, p in case.extra]
        if case.only:
            scn.controllers = [c for c in scn.controllers if c["label"] in case.only]
        scn.controllers = [{**c, "params": {**c["params"], **case.params.get(c["label"], {})}}
                           for c in scn.controllers]
        result = runner.execute(runner.prepare(scn))
        if runner.failed(result):
            raise RuntimeError(f"comparison case {name!r} failed: {[r.status for r in result.runs]}")
        out[name] = result.metrics
    return out


#: Metrics of settled errors: their claims are also stated against the settled floor.
SETTLED_METRICS = ("final_error_um", "tail_mean_error_um")


def _scenario(case: Case) -> config.Scenario:
    """The case's scenario with its plant and sensor changes."""
    scn = config.load(case.scenario)
    scn.plant.update(case.plant)
    scn.sensors.update(case.sensors)
    return scn


def floors(names: list[str] | None = None) -> dict[str, float]:
    """The settled floor [µm] (``scenarios.floor.settled_floor``) of every case (all, or ``names``)
    that a claim on settled errors uses."""
    wanted = {c.case for c in CLAIMS if c.metric in SETTLED_METRICS}
    return {name: floor.settled_floor(runner.prepare(_scenario(CASES[name]))) * 1e6
            for name in (names if names is not None else list(CASES)) if name in wanted}


def evaluate(metrics: dict[str, dict[str, dict]]) -> list[Row]:
    """Every claim whose case is in ``metrics``, with its figures."""
    rows = []
    for c in CLAIMS:
        if c.case in metrics:
            gpc, base = metrics[c.case][c.gpc], metrics[c.case][c.baseline]
            rows.append(Row(c, float(gpc[c.metric]), float(base[c.metric]), bool(gpc.get("settled", True)),
                            bool(base.get("settled", True))))
    return rows


def _fmt(v: float) -> str:
    return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"


#: Marks the figure of a run that did not settle.
UNSETTLED = "~"


def _figure(v: float, settled: bool) -> str:
    return _fmt(v) + ("" if settled else f" {UNSETTLED}")


def render(rows: list[Row], floor_um: dict[str, float] | None = None) -> str:
    """docs/comparison.md from the rows, and the settled floor [µm] per case (``floors``) for the
    claims on settled errors."""
    lines = [
        "# The paper's claims against the baselines",
        "",
        "Generated by `python -m sliding_star.scenarios.comparison` from runs of the shipped scenarios (the case",
        "column says what differs); `tests/test_comparisons.py` asserts every margin on the same runs.",
        "Baselines: `psd+gravity`, decentralised PID per drive with gravity compensation (the paper's",
        "comparison); `psd-ff`, the same PID with the inverse dynamics of the reference through the",
        "nominal model (4)-(6) as feedforward, what an industrial drive would run (docs/controllers.md).",
        "Margin: the asserted bound on the ratio baseline / GPC of the metric (>= : GPC better by at least",
        "that factor; <= : the baseline as good or better, the claim does not hold against it).",
        "",
        "| claim | case | metric | GPC | GPC figure | baseline | baseline figure | ratio | margin asserted |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c = r.claim
        case = CASES[c.case]
        where = f"`{case.scenario}`" + (f" {case.note}" if case.note else "")
        sign = ">=" if c.relation == "at_least" else "<="
        lines.append(f"| {c.claim} | {where} | {c.metric} | {c.gpc} | {_figure(r.gpc_value, r.gpc_settled)} | "
                     f"{c.baseline} | {_figure(r.baseline_value, r.baseline_settled)} | {_fmt(r.ratio)} | "
                     f"{sign} {_fmt(c.margin)} |")
    notes = ("Metrics as in the README's run table (errors against the true platform position; internal force "
             "with the plant's true geometry; copper loss Σ 2 Ω i² Ts). `tail_mean_error_um`: the mean of the "
             f"error |e| over the last {TAIL_WINDOW:g} s of the run. {UNSETTLED}: the run did not settle (over that "
             f"tail the spread of |e| is more than {SETTLED_SPREAD:g} of its mean and |e| exceeds "
             f"{SETTLED_FLOOR:g} µm, `scenarios/metrics.py`): its final error is one sample of a swing, so the "
             "claims state its tail mean.")
    lines += ["", *textwrap.wrap(notes, width=98), ""]
    settled = [r for r in rows if r.claim.metric in SETTLED_METRICS and r.claim.case in (floor_um or {})]
    if settled:
        text = ("Settled errors are measured against the true platform, which under gravity rests a few "
                "nanometres from where the drives' kinematics put it: the soft loop closures stretch "
                "(docs/realism.md, \"The settled floor\"; `scenarios.floor.settled_floor`). No controller that "
                "sees the drives ends materially closer than that floor (the floor is measured in a hold at the "
                "goal with the plant's own gravity compensation; a run that ends on it reads 0.98-1.01, the "
                "loads at its end differ a little). Each claim on settled errors, with both sides as multiples "
                "of the floor of its case (1.0: on the floor):")
        lines += ["## Settled errors against the floor", "", *textwrap.wrap(text, width=98), "",
                  "| claim | floor [nm] | GPC | GPC / floor | baseline | baseline / floor |",
                  "|---|---|---|---|---|---|"]
        for r in settled:
            f = floor_um[r.claim.case]
            lines.append(f"| {r.claim.claim} | {1e3 * f:.3g} | {r.claim.gpc} | {_fmt(r.gpc_value / f)} | "
                         f"{r.claim.baseline} | {_fmt(r.baseline_value / f)} |")
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run every case and write the table (default docs/comparison.md)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "comparison.md")
    args = parser.parse_args(argv)
    rows = evaluate(run_cases())
    args.out.write_text(render(rows, floors()), encoding="utf-8")
    for r in rows:
        print(f"{'ok  ' if r.holds else 'FAIL'} {r.claim.claim}: {_fmt(r.gpc_value)} vs {_fmt(r.baseline_value)}")
    return 0 if all(r.holds for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
