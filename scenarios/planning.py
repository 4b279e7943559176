"""``sliding-star plan``: design a scenario's reference only, save it and record it.

The folder gets ``trajectory.csv`` and ``trajectory.npz`` (``planners.Trajectory.save``; a
scenario can run them again with ``planner = "file"``), ``plan.png`` (the path, the speed, the
acceleration and the nominal drive forces over time, like the paper's Figures 2, 4 and 6) and
``plan.rrd``, the same in a Rerun recording (Sliding Star: the recording draws its geometry).
The drive forces are the designed ones of a dynamic design, else the inverse dynamics (5)-(6) of
the nominal model along the reference, on any robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sliding_star.planners import effort, inverse_dynamics
from sliding_star.scenarios import budget, outputs, recording, references, runner
from sliding_star.scenarios.config import Scenario
from sliding_star.scenarios.plan_figure import write_plan_figure
from sliding_star.plant.plant import closed_form


@dataclass(frozen=True)
class PlanOutput:
    """What ``plan`` wrote: the folder, its files and a one-line summary."""

    folder: Path
    files: list[Path]
    summary: str


def plan(scn: Scenario, out: Path | None = None, force: bool = False) -> PlanOutput:
    """Build the scenario's reference and write it into a new folder.

    Parameters
    ----------
    scn : Scenario
    out : Path, optional
        Output folder (default ``<output.dir>/<scenario>-plan-<time>``); must not hold files.
    force : bool
        Replace ``out`` if it holds files.
    """
    budget.check_reference(scn)
    ts = scn.timing["ts"]
    with outputs.claim(out, parent=Path(scn.output["dir"]), stem=f"{scn.name}-plan", force=force,
                       what="plan folder") as claim:  # before the design: a bad --out is found at once
        plant_model, own_model, nominal = runner.build_models(scn)
        traj = references.build(scn.reference, nominal, ts, scn.where("reference"), base=scn.path.parent)
        drive_force = traj.drive_force if traj.drive_force is not None else inverse_dynamics(nominal, traj)[1]
        geometry = closed_form(scn.robot.true_model(own_model))  # Sliding Star: the recording draws it
        force_limit = geometry.force_limit if geometry is not None else nominal.force_limit
        title = f"{scn.name} — planned reference ({scn.reference['planner']}), Ts = {ts * 1e3:g} ms"
        tmp = claim.staging
        traj.save(tmp / "trajectory.csv")
        traj.save(tmp / "trajectory.npz")
        units = "N m" if set(nominal.drive_units) == {"N m"} else "N"
        write_plan_figure(traj, drive_force, force_limit, title, tmp / "plan.png", drive_unit=units)
        recording.write_plan_recording(f"{scn.name}-plan", scn.seed, traj, drive_force,
                                       geometry if geometry is not None else plant_model, tmp / "plan.rrd")
        out = claim.commit()
    speed = np.linalg.norm(traj.velocity, axis=1)
    acc = np.linalg.norm(traj.acceleration, axis=1)
    summary = (f"{len(traj)} samples, {traj.duration:.3f} s, peak speed {speed.max():.3f} m/s, "
               f"peak acceleration {acc.max():.2f} m/s^2")
    summary += f", peak drive force {float(np.max(np.abs(drive_force))):.1f} {units}"
    if traj.force is not None:
        summary += f", effort {effort(traj.force, ts):.3f} N^2 s"
    return PlanOutput(folder=out, files=sorted(out.iterdir()), summary=summary)
