"""The whole surface on a user's own MJCF: the template of examples/own_robot (rr3.xml, a 3-RR
mechanism with three rotary drives, outputs x, z of its tool site) under every registered
controller and every planner of its plane, on-line range-space control (``gpc-corridor``) and the
gap-aware backlash compensation, and the commands ``plan``, ``sweep`` and ``replay``.

Figures measured when the bounds were set are in the docstrings.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from sliding_star import controllers
from sliding_star.errors import ParameterError
from sliding_star.robots import registry
from sliding_star.scenarios import api, cli, config, references, runner

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own_robot"
PLANT = {"mjcf": "rr3.xml", "output_site": "tool", "outputs": ["x", "z"]}
MOVE = {"planner": "point_to_point", "start": [0.0, 0.0], "end": [0.02, 0.015], "v_max": 0.2, "a_max": 2.0}
#: A corridor of the template's plane: 40 mm along x, then 30 mm up, +-0.4 mm wide, at 0.1 m/s.
CORRIDOR = {"planner": "corridor", "corridor": "polyline", "points": [[0.0, 0.0], [0.04, 0.0], [0.04, 0.03]],
            "half_width": 0.0004, "v_max": 0.1, "a_max": 1.0}
HOLD = {"planner": "hold", "position": [0.0, 0.0], "duration": 0.3}
#: A 20 N push down on the output point for 0.2 s, in the first straight.
PUSH = {"force": [0.0, -20.0], "start": 0.3, "length": 0.2}
#: Controllers of the registry that need a file of the user's: the reason.
NEEDS_A_FILE = {"policy": "runs a trained policy given by its file (`policy = \"PATH\"`): nothing to run without one"}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A copy of the template (rr3.xml and rr3.toml) in a folder of the tests."""
    path = tmp_path_factory.mktemp("rr3")
    for name in ("rr3.xml", "rr3.toml"):
        shutil.copy(EXAMPLE / name, path / name)
    return path


def _finite(metrics: dict) -> bool:
    """Every number of a controller's metrics is finite (the timings included)."""
    return all(math.isfinite(v) for v in metrics.values() if isinstance(v, (int, float)) and not isinstance(v, bool))


def _worst_margin(result: api.RunResult, raw: dict, base: Path) -> dict[str, float]:
    """Per controller, the smallest distance [m] of the true output to the corridor's bounds over
    the run (negative: outside by that much)."""
    scn = config.from_raw(raw, base / "corridor.toml")
    lower, upper = runner.prepare(scn).trajectory.corridor(("x", "z"))
    out = {}
    for run in result.raw.runs:
        k = np.minimum(np.arange(run.steps), len(lower) - 1)
        out[run.label] = float(np.min(np.minimum(run.position - lower[k], upper[k] - run.position)))
    return out


# ------------------------------------------------------------------------------ gpc-corridor
@pytest.mark.parametrize("robot", ["rr3", "star4"])
def test_corridor_gpc_keeps_a_user_robot_inside_its_corridor(folder, robot):
    """The corridor GPC on the template (and on star4) through a 0.8 mm wide corridor under a 20 N
    push: the true output stays inside (worst margin >= 0; measured +162 µm on rr3, +108 µm on
    star4), the same GPC tracking the centre leaves it (measured -191 µm, -2.4 mm)."""
    plant = PLANT if robot == "rr3" else {"robot": robot}
    raw = {"plant": plant, "reference": CORRIDOR, "disturbance": PUSH,
           "controllers": [{"name": "gpc-corridor"}, {"name": "gpc-corridor", "label": "centre", "keep_corridor": False}]}
    result = api.run(raw, base=folder, duration=0.6)
    assert result.failed == []
    margin = _worst_margin(result, raw, folder)
    print(f"\n[measured] {robot}: worst margin corridor {margin['gpc-corridor'] * 1e6:.1f} um, "
          f"centre {margin['centre'] * 1e6:.1f} um")
    assert margin["gpc-corridor"] >= 0.0 and result.metrics["gpc-corridor"]["corridor_violation_um"] == 0.0
    assert margin["centre"] < -50e-6  # the push throws the centre tracking out


@pytest.mark.parametrize("robot", ["rotary_platform", "delta4"])
def test_corridor_bounds_x_and_z_of_a_turning_or_spatial_platform(folder, robot):
    """On a platform with phi or y the corridor bounds x and z (phi, y unbounded, held at 0 by the
    centre): no violation (measured 0 on both, the centre tracking out by 187 µm, 1.8 mm)."""
    raw = {"plant": {"robot": robot}, "reference": CORRIDOR, "disturbance": PUSH,
           "controllers": [{"name": "gpc-corridor"}]}
    m = api.run(raw, base=folder, duration=0.8).metrics["gpc-corridor"]
    assert m["status"] == "ok" and m["corridor_violation_um"] == 0.0, m


# ------------------------------------------------------------------------------ backlash
def test_backlash_compensation_on_rotary_drives_of_a_user_file(folder):
    """0.5 mrad of backlash in each rotary drive of the template (its drives given a reflected rotor
    inertia of 0.003 kg m^2 as armature, the motor's), encoders on the motors: the gap-aware
    correction around psd-ff (u0 = 0.05 N m, the template's torques being small) lowers the RMS
    error against plain psd-ff by far (measured 0.0092 mm against 0.107 mm, ratio 0.087; final
    error 0.06 µm against 81 µm, the dead band gone)."""
    text = (folder / "rr3.xml").read_text()
    for i in (1, 2, 3):
        text = text.replace(f'<joint name="drive{i}"/>', f'<joint name="drive{i}" armature="0.003"/>')
    (folder / "rr3_geared.xml").write_text(text)
    raw = {"plant": {**PLANT, "mjcf": "rr3_geared.xml", "backlash": [0.0005] * 3, "motor_inertia": 0.003},
           "sensors": {"encoder": "motor"}, "reference": MOVE, "timing": {"hold": 1.5},
           "controllers": [{"name": "psd-ff"}, {"name": "backlash-compensated", "label": "compensated",
                                                "controller": "psd-ff", "gap": 0.0005, "u0": 0.05}]}
    m = api.run(raw, base=folder).metrics
    ratio = m["compensated"]["rms_error_mm"] / m["psd-ff"]["rms_error_mm"]
    print(f"\n[measured] backlash RMS ratio compensated / psd-ff {ratio:.3f}")
    assert m["psd-ff"]["status"] == m["compensated"]["status"] == "ok"
    assert ratio < 0.3 and m["compensated"]["final_error_um"] < 0.1 * m["psd-ff"]["final_error_um"], m


def test_backlash_gap_count_is_checked_against_the_drives(folder):
    """A gap of one value per drive for another number of drives: one line naming both counts."""
    ctrl = controllers.make("backlash-compensated", controller="psd-ff", gap=[1e-4, 1e-4])
    model = registry.from_file(folder / "rr3.xml", "tool", ["x", "z"]).nominal_model()
    with pytest.raises(ParameterError, match="backlash gap has 2 values, robot 'rr3' has 3 drives"):
        ctrl.reset(model, 0.01)


# ------------------------------------------------------------------------------ the surface
def _controller_entry(name: str) -> dict:
    """A scenario's entry for a registered controller (the wrappers around psd-ff)."""
    if name == "backlash-compensated":
        return {"name": name, "controller": "psd-ff", "gap": 0.0}
    return {"name": name}


@pytest.mark.parametrize("name", [n for n in controllers.available() if n not in NEEDS_A_FILE])
def test_every_registered_controller_runs_on_the_template(folder, name):
    """Every controller of the registry (``policy`` excepted: ``NEEDS_A_FILE``) runs 0.3 s of the
    template's move (the corridor GPC in its corridor, gravity compensation holding home) to finite
    metrics."""
    reference = {"gpc-corridor": CORRIDOR, "gravity": HOLD}.get(name, MOVE)  # gravity: no feedback, it holds
    raw = {"plant": PLANT, "reference": reference, "controllers": [_controller_entry(name)]}
    result = api.run(raw, base=folder, duration=0.3)
    assert result.failed == [], result.failed
    (m,) = result.metrics.values()
    assert m["status"] == "ok" and _finite(m) and m["max_error_mm"] < 1.0, m


PLANAR = {
    "test_trajectory": {"a": 0.05, "b": 0.04},
    "curve_based": {"start": [-0.02, -0.02], "end": [0.02, 0.02], "t_final": 0.4},
    "range_space": {"corridor": "l_shaped"},
    "corridor": {"corridor": "bending"},
    "point_to_point": {"start": [0.0, 0.0], "end": [0.02, 0.015]},
    "path": {"shape": "circle", "radius": 0.03},
    "hold": {"position": [0.01, 0.0], "duration": 0.3},
}


def test_planner_list_is_complete():
    """Every planner is in the surface test, or applies to a platform in space only (helix), or
    is the file a plan writes (``file``, run by the ``plan`` test)."""
    assert set(references.PLANNERS) == set(PLANAR) | {"helix", "file"}


@pytest.mark.parametrize("planner", sorted(PLANAR))
def test_every_planner_of_the_plane_runs_on_the_template(folder, planner):
    """Every planner of the plane makes the template's reference, tracked 0.3 s by incremental GPC
    to finite metrics."""
    raw = {"plant": PLANT, "reference": {"planner": planner, **PLANAR[planner]},
           "controllers": [{"name": "gpc-incremental"}]}
    result = api.run(raw, base=folder, duration=0.3)
    assert result.failed == [], result.failed
    assert _finite(result.metrics["gpc-incremental"])


def test_helix_is_refused_at_load_time(folder, capsys):
    """The helix plans in space (x, y, z); the template moves in its plane: exit 2, one line."""
    scn = folder / "helix.toml"
    scn.write_text('[plant]\nmjcf = "rr3.xml"\noutput_site = "tool"\noutputs = ["x", "z"]\n'
                   '[reference]\nplanner = "helix"\n[[controllers]]\nname = "gpc-incremental"\n')
    assert cli.main(["run", str(scn), "--out", str(folder / "helix_run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'helix' plans in space" in err[0], err
    assert not (folder / "helix_run").exists()


def test_plan_sweep_and_replay_on_the_template(folder):
    """``plan`` writes the reference (and it runs again as planner = "file"), ``sweep`` over a
    [plant] key (payload) and the controller, ``replay`` of the run's recording: each exits 0 and
    the metrics are finite."""
    scn = folder / "rr3.toml"
    plan = folder / "plan"
    assert cli.main(["plan", str(scn), "--out", str(plan), "--quiet"]) == 0
    assert (plan / "trajectory.csv").exists() and (plan / "plan.rrd").exists()
    raw = {"plant": PLANT, "reference": {"planner": "file", "file": str(plan / "trajectory.csv")},
           "controllers": [{"name": "gpc-incremental"}]}
    assert _finite(api.run(raw, base=folder, duration=0.3).metrics["gpc-incremental"])
    sweep = folder / "sweep"
    assert cli.main(["sweep", str(scn), "--param", "plant.payload=0,0.2", "--param", "controller=psd-ff,gpc-incremental",
                     "--duration", "0.3", "--workers", "1", "--out", str(sweep), "--quiet"]) == 0
    head, *rows = [line.split(",") for line in (sweep / "sweep.csv").read_text().strip().splitlines()]
    assert len(rows) == 4 and "internal_torque_rms_Nm" in head and "internal_force_rms_N" not in head
    first = head.index("steps")
    assert all(math.isfinite(float(v)) for row in rows for v in row[first:]), rows
    run = folder / "run"
    assert cli.main(["run", str(scn), "--out", str(run), "--quiet", "--duration", "0.3"]) == 0
    assert (run / "run.rrd").exists()
    assert cli.main(["replay", str(run), "--dry-run"]) == 0
