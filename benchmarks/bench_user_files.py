"""What the compiled generic model and the plant's compiled period gain on a user's file beyond
connects from qpos0: a home keyframe in another assembly mode, a loop closed by a weld, a joint
equality, an output site with phi (a weld to the output body) for the outputs x, z.

    python benchmarks/bench_user_files.py [--rounds R] [--json PATH]

Per file (the test 3-RR of ``tests/own_robot.py`` in those variants), timed [us per call], the
Python reference against the compiled path:

- ``evaluate(y, V)`` with the k + 1 velocities of a difference linearization, y moving 0.1 mm
  per call (the loops warm-started from the last configuration);
- the median ``gpc-incremental`` step (N = N_u = 20) over the file's point-to-point scenario;
- the plant period (Ts = 2 ms) under the drive inputs of the scenario's start.

BLAS is pinned to one thread; the fastest of ``--rounds`` batches counts.
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/bench_user_files.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402

import own_robot  # noqa: E402  (the test 3-RR and its variants)
from benchmarks.bench_robots import _best_us  # noqa: E402  (the fastest batch [us per call])
from sliding_star.builders import user_mjcf  # noqa: E402
from sliding_star.model import mjcf_model  # noqa: E402
from sliding_star.model.mjcf_model import GenericModel  # noqa: E402
from sliding_star.scenarios import config, runner  # noqa: E402

#: The variants: MJCF text, the build's outputs, the model's outputs (None: the build's).
VARIANTS = {"home keyframe (other assembly mode)": (own_robot.flipped_home_xml, ["x", "z"], None),
            "weld loop": (own_robot.weld_loop_xml, ["x", "z"], None),
            "joint equality": (own_robot.joint_coupled_xml, ["x", "z"], None),
            "output weld (x, z of a site with phi)": (own_robot.three_rr_xml, ["x", "z", "phi"], ("x", "z"))}
CONTROLLER = {"name": "gpc-incremental", "label": "gpc-incremental", "params": {"n": 20, "n_u": 20}}


def evaluate_us(path: Path, outputs: list[str], model_outputs, compiled: bool, rounds: int) -> float:
    built = user_mjcf.build(path, "tool", outputs)
    gm = GenericModel(built.model, outputs=model_outputs, home=built.home)
    if not compiled:
        gm.use_reference()
    elif gm.compiled is None:
        return float("nan")
    k = gm.n_outputs
    steps = [np.full(k, 1e-4 * i) for i in range(100)]
    velocities = np.vstack([np.full(k, 0.1), np.tril(np.full((k, k), 0.1), -1)])
    count = iter(range(10**9))
    return _best_us(lambda: gm.evaluate(steps[next(count) % 100], velocities), 300, rounds)


def loop_us(folder: Path, path: Path, compiled: bool) -> tuple[float, float]:
    """The median GPC step and the plant period [us] on the file's scenario (``compiled`` False:
    every generic model made on the reference, as before these files ran compiled, the GPC then
    on its fast generic step in Python)."""
    scn = config.load(own_robot.scenario(folder, path, site=True))
    scn.output["record"] = scn.output["figure"] = False
    made = mjcf_model.compiled_model
    if not compiled:  # the controllers make their own copies of the model: none compiled
        mjcf_model.compiled_model = lambda *args, **kwargs: None
    try:
        prep = runner.prepare(scn, only=[scn.controllers[0]["label"]])
        run = runner.run_controller(prep, CONTROLLER)
    finally:
        mjcf_model.compiled_model = made
    plant = runner.new_plant(prep)
    if not compiled:
        plant.compiled = None
    plant.reset(prep.reference[0][0])
    if not compiled:
        plant._period = None
    u = np.zeros(plant.n_drives)
    return float(np.median(run.controller_time) * 1e6), _best_us(lambda: plant.step(u), 200, 3)


def measure(rounds: int) -> dict[str, dict[str, float]]:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for i, (name, (text, outputs, model_outputs)) in enumerate(VARIANTS.items()):
            path = own_robot.write(folder, name=f"variant{i}.xml", text=text())
            row = {}
            for compiled, tag in ((False, "reference"), (True, "compiled")):
                row[f"evaluate_{tag}_us"] = evaluate_us(path, outputs, model_outputs, compiled, rounds)
                if model_outputs is None:
                    row[f"gpc_step_{tag}_us"], row[f"plant_period_{tag}_us"] = loop_us(folder, path, compiled)
            out[name] = row
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    results = measure(args.rounds)
    print(f"{'file':40s} {'evaluate ref/C [us]':>22s} {'GPC step ref/C [us]':>22s} {'plant period py/C [us]':>24s}")
    for name, r in results.items():
        gpc = (f"{r['gpc_step_reference_us']:8.1f} /{r['gpc_step_compiled_us']:8.1f}" if "gpc_step_compiled_us" in r
               else "-")
        plant = (f"{r['plant_period_reference_us']:8.1f} /{r['plant_period_compiled_us']:8.1f}"
                 if "plant_period_compiled_us" in r else "-")
        evaluate = f"{r['evaluate_reference_us']:10.1f} /{r['evaluate_compiled_us']:8.1f}"
        print(f"{name:40s} {evaluate} {gpc:>22s} {plant:>24s}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
