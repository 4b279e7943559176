"""Every plant effect on every robot: incremental GPC's tracking with and without it.

    python -m benchmarks.effects_table [--hold S] [--robot NAME] [--write]

Per robot of the registry and per effect (``EFFECTS``, in the robot's units: N or N m, m or rad),
a point-to-point move (``MOVE``: 50 mm at 0.2 m/s, 2 m/s^2; the rotary platform also turns by
0.1 rad) held for ``--hold`` seconds, run by ``gpc-incremental`` (default settings but where the
effect's row says) on the plant without the effect and with it: the RMS error over the run and
the tail statistics of ``scenarios/metrics.py`` (mean of |e| over the last 0.5 s). The same
move and controller on the same robot with and without the effect, so each row shows what the
effect alone does. ``--write`` replaces the table in docs/realism.md (between its markers); the
tests (tests/test_robot_effects.py) run the same scenarios, shorter.
"""

from __future__ import annotations

import os

os.environ.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse  # noqa: E402
import sys  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

if __package__ in (None, ""):  # python benchmarks/effects_table.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sliding_star.robots import registry  # noqa: E402
from sliding_star.scenarios import config, runner  # noqa: E402

#: The move of every robot: from home (0) to this end in each of its platform coordinates [m, rad].
MOVE = {"x": 0.04, "y": 0.02, "z": 0.03, "phi": 0.1}
CONTROLLER = "gpc-incremental"
#: docs/realism.md: the generated table lies between these lines.
BEGIN, END = "<!-- effects table: begin -->", "<!-- effects table: end -->"
DOC = Path(__file__).resolve().parents[1] / "docs" / "realism.md"


@dataclass(frozen=True)
class Effect:
    """One plant effect as scenario tables, per kind of drive.

    Attributes
    ----------
    name : str
    prismatic, rotary : dict
        The scenario tables that switch it on (``{"plant": {...}, "sensors": {...}, ...}``) on a
        robot with prismatic drives [N, m] and with rotary drives [N m, rad]; a per-drive value is
        given once and repeated for every drive (``per_drive``), or as a function of nu.
    params : dict
        Controller parameters of the run with the effect.
    baseline : dict, optional
        Those of the run without it (default: ``params``; a delay compensation, say, only where
        there is a delay).
    note : str
        The settings, for the table: the prismatic drives' and, after ``" | "``, the rotary
        drives' (one text: both alike).
    """

    name: str
    prismatic: dict[str, dict[str, Any]]
    rotary: dict[str, dict[str, Any]]
    params: dict[str, Any] = field(default_factory=dict)
    note: str = ""
    baseline: dict[str, Any] | None = None

    @property
    def baseline_params(self) -> dict[str, Any]:
        return self.params if self.baseline is None else self.baseline

    def settings(self, robot: registry.Robot) -> str:
        """The row's settings on ``robot`` (its kind of drive's half of ``note``)."""
        prismatic, _, rotary = self.note.partition(" | ")
        return prismatic if robot.prismatic or not rotary else rotary

    def tables(self, robot: registry.Robot) -> dict[str, dict[str, Any]]:
        """The effect's tables for ``robot``, per-drive values as lists of its drives."""
        raw = self.prismatic if robot.prismatic else self.rotary
        out: dict[str, dict[str, Any]] = {}
        for table, keys in raw.items():
            out[table] = {k: (v(robot.drives) if callable(v) else v) for k, v in keys.items()}
        return out


def per_drive(value: float) -> Any:
    """A per-drive key with ``value`` on every drive."""
    return lambda n: [value] * n


def first_drive(value: float) -> Any:
    """A per-drive key with ``value`` on drive 1 and 0 on the others."""
    return lambda n: [value] + [0.0] * (n - 1)


#: The effects, in the units of each kind of robot.
EFFECTS: tuple[Effect, ...] = (
    Effect("LuGre friction",
           {"plant": {"lugre_static": per_drive(3.0), "lugre_coulomb": per_drive(2.0)}},
           {"plant": {"lugre_static": per_drive(1.0), "lugre_coulomb": per_drive(0.7), "lugre_stiffness": per_drive(1e4)}},
           note="F_s, F_c = 3, 2 N, σ0 = 1e6 N/m | F_s, F_c = 1, 0.7 N m, σ0 = 1e4 N m/rad"),
    Effect("Dahl hysteresis",
           {"plant": {"hysteresis_friction": per_drive(3.0)}},
           {"plant": {"hysteresis_friction": per_drive(1.0), "hysteresis_stiffness": 1e5}},
           note="F_c = 3 N, σ = 1e6 N/m | F_c = 1 N m, σ = 1e5 N m/rad"),
    Effect("backlash, motor encoders",
           {"plant": {"backlash": per_drive(0.0005)}, "sensors": {"encoder": "motor"}},
           {"plant": {"backlash": per_drive(0.0005)}, "sensors": {"encoder": "motor"}},
           params={"qu": 3e-5}, note="gap 0.5 mm | gap 0.5 mrad"),
    Effect("backlash, carriage/link encoders",
           {"plant": {"backlash": per_drive(0.0005)}},
           {"plant": {"backlash": per_drive(0.0005)}},
           params={"qu": 3e-5}, note="gap 0.5 mm | gap 0.5 mrad"),
    Effect("encoder resolution",
           {"sensors": {"resolution": 1e-5}}, {"sensors": {"resolution": 3e-5}},
           note="10 µm | 30 µrad"),
    Effect("encoder noise",
           {"sensors": {"noise": 1e-6}}, {"sensors": {"noise": 3e-6}},
           note="σ = 1 µm, seed 7 | σ = 3 µrad, seed 7"),
    Effect("measurement delay",
           {"sensors": {"delay": 3}}, {"sensors": {"delay": 3}},
           params={"delay": 3}, baseline={}, note="3 samples, compensated (without: no delay, no compensation)"),
    Effect("payload change",
           {"payload_change": {"time": 0.5, "payload": 1.0}}, {"payload_change": {"time": 0.5, "payload": 0.5}},
           note="0 → 1 kg at 0.5 s | 0 → 0.5 kg at 0.5 s"),
    Effect("drive fault",
           {"fault": {"drive": 1, "time": 0.2, "kind": "zero"}}, {"fault": {"drive": 1, "time": 0.2, "kind": "zero"}},
           note="drive 1 to zero at 0.2 s, the controller not told"),
    Effect("drive fault, controller notified",
           {"fault": {"drive": 1, "time": 0.2, "kind": "zero"}}, {"fault": {"drive": 1, "time": 0.2, "kind": "zero"}},
           params={"fault_aware": True}, note="drive 1 to zero at 0.2 s"),
    Effect("arm/link length error",
           {"plant": {"arm_length_delta": first_drive(0.001)}}, {"plant": {"arm_length_delta": first_drive(0.001)}},
           note="+1 mm on leg 1"),
)


def effect(name: str) -> Effect:
    """The effect called ``name``."""
    return next(e for e in EFFECTS if e.name == name)


def scenario(robot: str, fx: Effect | None, hold: float = 1.0, params: dict[str, Any] | None = None) -> config.Scenario:
    """The point-to-point scenario of ``robot`` with the effect ``fx`` (None: the plant without it)
    and ``gpc-incremental`` (the effect's parameters, or ``params``)."""
    record = registry.info(robot)
    start, end = [0.0] * record.dof, [MOVE[name] for name in record.output_names]
    tables = fx.tables(record) if fx is not None else {}
    plant = {"robot": robot, **tables.get("plant", {})}
    controller = {"name": CONTROLLER, **(params if params is not None else (fx.params if fx is not None else {}))}
    raw = {"scenario": {"name": f"{robot}-effect", "seed": 7}, "plant": plant,
           "reference": {"planner": "point_to_point", "start": start, "end": end, "v_max": 0.2, "a_max": 2.0},
           "timing": {"hold": hold}, "output": {"record": False, "figure": False}, "controllers": [controller],
           **{k: v for k, v in tables.items() if k != "plant"}}
    return config.from_raw(raw, Path(f"{robot}-effect.toml"))


def run(robot: str, fx: Effect | None, hold: float = 1.0, params: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run ``scenario``; return the status, the RMS error [µm] and the tail statistics [µm]."""
    scn = scenario(robot, fx, hold, params)
    result = runner.execute(runner.prepare(scn))
    m = result.metrics[CONTROLLER]
    return {"status": m["status"], "rms_um": m["rms_error_mm"] * 1e3, "tail_mean_um": m["tail_mean_error_um"],
            "tail_max_um": m["tail_max_error_um"], "final_um": m["final_error_um"]}


def measure(robots: tuple[str, ...], hold: float = 1.0) -> list[dict[str, Any]]:
    """One row per robot and effect: the runs without and with the effect."""
    rows = []
    for robot in robots:
        for fx in EFFECTS:
            rows.append({"effect": fx.name, "robot": robot, "note": fx.settings(registry.info(robot)), "params": fx.params,
                         "without": run(robot, None, hold, fx.baseline_params), "with": run(robot, fx, hold)})
            print(f"{robot:16s} {fx.name:34s} {rows[-1]['without']['rms_um']:10.3f} {rows[-1]['with']['rms_um']:10.3f} "
                  f"{rows[-1]['without']['tail_mean_um']:10.4f} {rows[-1]['with']['tail_mean_um']:10.4f}", flush=True)
    return rows


def _number(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def markdown(rows: list[dict[str, Any]], hold: float) -> str:
    """The rows as the Markdown table of docs/realism.md."""
    lines = [f"Measured with `python -m benchmarks.effects_table --hold {hold:g} --write` (point-to-point "
             "move, then the hold; tail = the last 0.5 s; |e| of (x, z)):", "",
             "| effect | robot | settings | controller | RMS without → with [µm] | tail mean without → with [µm] |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        ctrl = CONTROLLER + ("".join(f", {k} = {v}" for k, v in r["params"].items()))
        a, b = r["without"], r["with"]
        status = "" if b["status"] == "ok" else f" ({b['status'].split(':')[0]})"
        lines.append(f"| {r['effect']} | {r['robot']} | {r['note']} | {ctrl} | {_number(a['rms_um'])} → "
                     f"{_number(b['rms_um'])}{status} | {_number(a['tail_mean_um'])} → {_number(b['tail_mean_um'])} |")
    return "\n".join(lines)


def write(text: str, doc: Path = DOC) -> None:
    """Replace the table between ``BEGIN`` and ``END`` in ``doc``."""
    old = doc.read_text(encoding="utf-8")
    head, rest = old.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold", type=float, default=1.0, help="hold after the move [s]")
    parser.add_argument("--robot", action="append", choices=registry.names(), help="only this robot (repeatable)")
    parser.add_argument("--write", action="store_true", help="write the table into docs/realism.md")
    args = parser.parse_args(argv)
    rows = measure(tuple(args.robot or registry.names()), args.hold)
    text = markdown(rows, args.hold)
    print(text)
    if args.write:
        write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
