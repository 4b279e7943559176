"""``sliding-star identify SCENARIO --out DIR``: run an identification experiment on the scenario's
plant and write the identified parameters (``identified.toml``) with ``metrics.json``, the
validation figure and the recording of the experiment.

The flags are those of ``run`` where they mean the same (``--out``, ``--force``, ``--quiet``,
``--format json``, ``--seed``, ``--duration``: the experiment's length), and
``--parameters`` (the ``[plant]`` keys to estimate) and ``--controller`` (the tracking one).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

from sliding_star.scenarios import outputs
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.identify import core, excitation, report
from sliding_star.scenarios.identify import model as model_mod
from sliding_star.scenarios.progress import ProgressBar

#: Bytes an identification folder takes at most (figure, recording of the experiment, text).
OUTPUT_BYTES_FIXED, OUTPUT_BYTES_PER_STEP = 1_000_000, 1_500


def parse_keys(scn: Scenario, text: str | None) -> tuple[str, ...]:
    """``--parameters a,b,c`` as ``[plant]`` keys checked against the robot (default: the robot's set);
    a user's own file takes the keys of its ``[plant]`` that the regressor describes."""
    robot = scn.robot
    if text is None:
        return model_mod.default_keys(robot)
    return model_mod.check_keys(robot, [k.strip() for k in text.split(",") if k.strip()])


def run(scn: Scenario, out: Path | None, *, keys: tuple[str, ...], controller: str | None = None,
        duration: float | None = None, seed: int | None = None, quiet: bool = False, force: bool = False,
        fmt: str = "table", stdout: TextIO | None = None) -> Path:
    """Identify, write the folder (all or nothing: ``outputs.claim``) and report; return the folder.

    Parameters
    ----------
    scn : Scenario
    out : Path, optional
        The folder (default ``<output.dir>/<scenario>-identify-<time>``).
    keys : tuple of str
        ``[plant]`` keys to estimate.
    controller : str, optional
        The tracking controller (default the scenario's first).
    duration : float, optional
        The experiment's length [s] (default ``ExcitationConfig.duration``).
    seed : int, optional
        The plant's random seed (default the scenario's).
    quiet, force : bool
    fmt : str
        ``table`` (messages and the table on stdout) or ``json`` (``metrics.json`` alone on stdout).
    stdout : TextIO, optional
        Where the table or the JSON goes (default ``sys.stdout``).
    """
    stdout = stdout or sys.stdout
    info = stdout if fmt == "table" else sys.stderr
    cfg = excitation.ExcitationConfig() if duration is None else excitation.ExcitationConfig(duration=float(duration))
    with outputs.claim(out, parent=Path(scn.output["dir"]), stem=f"{scn.name}-identify", force=force,
                       what="identification folder", scenario=scn.path) as claim:
        claim.require_space(OUTPUT_BYTES_FIXED + OUTPUT_BYTES_PER_STEP * int(cfg.duration / scn.timing["ts"]))
        if not quiet:
            print(f"identify {scn.name} ({scn.plant['robot']}): {', '.join(keys)} from a {cfg.duration:g} s "
                  "experiment", file=info)
        bar = ProgressBar(not quiet)
        ident = core.identify(scn, keys, controller=controller, cfg=cfg, seed=seed, progress=bar)
        bar.close()
        report.write_all(scn, ident, claim.staging, record=scn.output["record"])
        folder = claim.commit()
    if fmt == "json":
        stdout.write((folder / "metrics.json").read_text(encoding="utf-8"))
    if not quiet:
        exc = ident.excitation
        print(f"excitation: {exc.description}; tracked by {ident.experiment.controller}; regressor condition "
              f"number {ident.estimate.condition_number:.3g}", file=info)
        if fmt == "table":
            print("\n" + report.table(scn, ident) + "\n", file=stdout)
        print(f"identification folder: {folder}", *[f"  {n}" for n in report.FILES if (folder / n).exists()],
              f'use it: [model] identified = "{folder / "identified.toml"}"', sep="\n", file=info)
    return folder
