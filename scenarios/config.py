"""Scenario files: a declarative schema, validation with clear messages, and its documentation.

A scenario is a TOML file with the tables ``[scenario]``, ``[plant]``, ``[sensors]``,
``[timing]``, ``[reference]``, ``[[controllers]]``, ``[disturbance]``, ``[fault]``,
``[payload_change]``, ``[output]`` and ``[model]``. Every key is declared
once below with its type, unit, default, range and meaning; validation and
``docs/scenarios.md`` are both derived from these declarations, so they cannot drift apart.
A wrong file is refused with one line naming the file, the key and what was expected.
"""

from __future__ import annotations

import inspect
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from sliding_star.controllers.plugins import canonical as canonical_controller
from sliding_star.controllers.plugins import factory as controller_factory
from sliding_star.scenarios import identified as identified_mod
from sliding_star.scenarios import references
from sliding_star.robots import registry
from sliding_star.scenarios import robot as robot_mod
from sliding_star.scenarios.outputs import check_name, safe_name
from sliding_star.scenarios.schema import MAX_DRIVES, Key, ScenarioError, Table, check_table, did_you_mean, markdown_rows
from sliding_star.errors import SlidingStarError

__all__ = ["SCENARIO_DIR", "TOP_LEVEL", "Key", "Scenario", "ScenarioError", "Table", "check_params", "check_table",
           "defaults", "from_raw", "load", "read", "resolve_path", "schema_markdown", "shipped_names"]

#: Folder of the shipped scenario files.
SCENARIO_DIR = Path(__file__).resolve().parent

#: Largest scenario file read [bytes].
MAX_FILE_BYTES = 1_000_000


def check_params(factory: Callable[..., Any], raw: dict[str, Any], where: str) -> dict[str, Any]:
    """Check controller parameters against the factory's signature (names and numbers)."""
    sig = inspect.signature(factory)
    accepts_any = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    names = [n for n, p in sig.parameters.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
    for name, value in raw.items():
        if name not in names and not accepts_any:
            raise ScenarioError(f"{where}.{name}: unknown parameter{did_you_mean(name, names)}; known: {', '.join(names)}")
        default = sig.parameters[name].default if name in sig.parameters else inspect.Parameter.empty
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ScenarioError(f"{where}.{name}: expected true or false, got {value!r}")
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"{where}.{name}: expected a number, got {value!r}")
            if isinstance(default, int) and not isinstance(value, int) and not isinstance(default, float):
                raise ScenarioError(f"{where}.{name}: expected an integer, got {value!r}")
            if not math.isfinite(value):
                raise ScenarioError(f"{where}.{name}: expected a finite number, got {value!r}")
    return dict(raw)


# --------------------------------------------------------------------------------- the schema
SCENARIO = Table("scenario", "What the scenario is.", (
    Key("name", "str", None, "", "Scenario name (default: the file name without .toml)."),
    Key("description", "str", "", "", "One or two sentences shown by `sliding-star list`."),
    Key("seed", "int", 0, "", "Random seed (noise, disturbances); `--seed` overrides it.", lo=0, hi=2**32 - 1),
))

def _plant_doc() -> str:
    """``[plant]``'s description, with the keys only some robots take (from the robot registry)."""
    some = {}
    for r in registry.robots():
        for key in r.plant_keys:
            some.setdefault(key, []).append(r.name)
    every = set(registry.names())
    only = [f"`{k}` ({', '.join(n)})" for k, n in some.items() if set(n) != every]
    return ("The simulated robot: which robot, which MJCF and how it differs from the nominal model, and the "
            "drives' friction. Every key applies to every robot but " + ", ".join(only) + " (`sliding-star robots` "
            "lists each robot's keys; another robot's key with a value other than its default is refused). A "
            "user's own MJCF file (`mjcf` without `robot`, not a Sliding Star file) takes the keys "
            + ", ".join(f"`{k}`" for k in registry.FILE_KEYS) + ". A "
            "per-drive key (type `drives`) has one value per drive of the robot, in the robot's units: on a rotary "
            "drive a force is a torque [N m], a displacement an angle [rad], a stiffness N m/rad.")


PLANT = Table("plant", _plant_doc(), (
    Key("robot", "str", robot_mod.DEFAULT_ROBOT, "", "The robot (`sliding-star robots` lists them with their drives "
        "and DOF); its nominal model is the controllers' model, its generated MJCF the plant.",
        choices=robot_mod.robot_names()),
    Key("mjcf", "path", "scene.xml", "", "MJCF of the plant, a file in `mjcf/` or a path relative to the scenario file: "
        "a Sliding Star MJCF, or any closed-loop MJCF (loops closed by connect, weld or joint equalities, drives its "
        "actuators; without `robot`), the user's own robot and from the same file the controllers' model "
        "(docs/own_robot.md; `sliding-star robots check FILE` first)."),
    Key("output_site", "str", None, "", "A user's MJCF: the site whose coordinates are the outputs (default: the "
        "file's platform joints platform_x, platform_y, platform_z, platform_phi)."),
    Key("outputs", "names", None, "", "A user's MJCF: the outputs, as many as its degrees of freedom: the site's "
        "(or platform's) x, y, z [m] and phi [rad], its turn about -y from home.", choices=("x", "y", "z", "phi")),
    Key("payload", "float", 0.0, "kg", "Mass added at the platform, unknown to the controllers' model.", lo=0.0, hi=5.0),
    Key("arm_length_delta", "drives", (0.0, 0.0, 0.0), "m", "Change of each arm's length in the plant (a calibration error; on the rotary platform the "
        "link to the platform).", lo=-0.02, hi=0.02),
    Key("carriage_mass_scale", "float", 1.0, "", "Factor on the carriage masses (prismatic drives).", lo=0.1, hi=10.0),
    Key("arm_mass_scale", "float", 1.0, "", "Factor on the arm masses (both links of a rotary leg).", lo=0.1, hi=10.0),
    Key("platform_mass_scale", "float", 1.0, "", "Factor on the platform mass.", lo=0.1, hi=10.0),
    Key("viscous_friction", "drives", (0.0, 0.0, 0.0), "N s/m", "Viscous friction on each drive (N m s/rad on a rotary drive).", lo=0.0, hi=500.0),
    Key("coulomb_friction", "drives", (0.0, 0.0, 0.0), "N", "Coulomb friction on each drive (MuJoCo frictionloss; N m on a rotary drive).", lo=0.0, hi=50.0),
    Key("hysteresis_friction", "drives", (0.0, 0.0, 0.0), "N", "Dahl (hysteretic, presliding) friction level F_c of each drive (N m on a "
        "rotary drive); applied on the drive joint at every physics step (sliding_star/plant/effects.py).", lo=0.0, hi=50.0),
    Key("hysteresis_stiffness", "float", 1e6, "N/m", "Presliding stiffness sigma of the Dahl friction: the slope after a reversal "
        "(N m/rad on rotary drives; their drive inertia is about 0.1 kg m^2, so 1e4 to 1e5 N m/rad).", lo=1e3, hi=1e8),
    Key("lugre_static", "drives", (0.0, 0.0, 0.0), "N", "LuGre breakaway (static) friction force F_s of each drive (N m on a rotary "
        "drive); 0: no LuGre friction on that drive. Applied on the drive joint at every physics step "
        "(sliding_star/plant/friction.py).", lo=0.0, hi=50.0),
    Key("lugre_coulomb", "drives", (0.0, 0.0, 0.0), "N", "LuGre Coulomb (sliding) force F_c of each drive, in (0, F_s] where F_s > 0.",
        lo=0.0, hi=50.0),
    Key("lugre_stribeck_velocity", "drives", (1e-3, 1e-3, 1e-3), "m/s", "LuGre Stribeck velocity v_s (rad/s on a rotary drive): the "
        "friction falls from F_s to F_c over about v_s.", lo=1e-5, hi=0.1),
    Key("lugre_stiffness", "drives", (1e6, 1e6, 1e6), "N/m", "LuGre presliding (bristle) stiffness sigma0 (N m/rad on a rotary drive: "
        "at its 0.1 kg m^2 drive inertia at most about 1e5 at the default damping).", lo=1e4, hi=1e7),
    Key("lugre_damping_ratio", "drives", (1.0, 1.0, 1.0), "", "Damping ratio of the LuGre presliding spring on the robot's drive-space "
        "mass m (Sliding Star 2.6 kg, star4 2.5 kg, the rotary platform 0.1 kg m^2): micro-damping sigma1 = ratio * 2 sqrt(sigma0 m); "
        "stiffness and damping too large for the physics step are refused.", lo=0.0, hi=2.0),
    Key("lugre_viscous", "drives", (0.0, 0.0, 0.0), "N s/m", "LuGre viscous coefficient sigma2 (N m s/rad on a rotary drive; only on "
        "drives with F_s > 0).", lo=0.0, hi=500.0),
    Key("backlash", "drives", (0.0, 0.0, 0.0), "m", "Total gap in each drive's transmission (rad on a rotary drive): a motor body "
        "coupled to the carriage (the driven link) through a dead zone of +-gap/2 (mjcf/README.md).", lo=0.0, hi=0.005),
    Key("motor_mass", "float", 0.5, "kg", "Prismatic drives: reflected motor mass on the motor side of the gap (taken from the "
        "carriage; only with backlash).", lo=0.01, hi=1.0),
    Key("motor_inertia", "float", 0.002, "kg m^2", "Rotary drives: reflected rotor inertia on the motor side of the gap (taken "
        "from the driven link's inertia about its centre, 0.00375 kg m^2; only with backlash).", lo=1e-5, hi=0.003),
))

SENSORS = Table("sensors", "The drive encoders (ideal by default). Noise is drawn from a generator seeded by "
                "[scenario].seed: the same seed gives the same run.", (
    Key("resolution", "float", 0.0, "m", "Encoder resolution: readings are rounded to multiples of it (rad on a rotary "
        "drive; 0: exact; at least 1 nm otherwise, finer than any linear encoder).", lo=0.0, hi=1e-3, min_nonzero=1e-9),
    Key("noise", "float", 0.0, "m", "Standard deviation of white Gaussian noise on each encoder reading (rad on a rotary "
        "drive).", lo=0.0, hi=1e-3),
    Key("delay", "int", 0, "samples", "Measurement delay: the controller at step k sees the encoders of step k - delay.", lo=0, hi=20),
    Key("encoder", "str", "carriage", "", "With backlash: encoders on the carriage or driven link (inside the gap: a linear "
        "scale, a joint encoder) or on the motor.",
        choices=("carriage", "motor")),
))

FAULT = Table("fault", "One drive fails during the run (none by default). Controllers with `fault_aware = true` "
              "are told (`notify_fault`) and redistribute over the remaining drives; the others are not.", (
    Key("drive", "int", 0, "", "The drive that fails, 1..nu (nu: the robot's drives, 3 on Sliding Star; 0: no fault).",
        lo=0, hi=MAX_DRIVES),
    Key("time", "float", 0.0, "s", "When it fails.", lo=0.0, hi=3600.0),
    Key("kind", "str", "zero", "", "`zero`: its force drops to zero; `stuck`: its force stays at its value at the fault.",
        choices=("zero", "stuck")),
))

PAYLOAD_CHANGE = Table("payload_change", "The payload at the platform changes at a given time (none by default).", (
    Key("time", "float", 0.0, "s", "When it changes.", lo=0.0, hi=3600.0),
    Key("payload", "float", -1.0, "kg", "Payload from then on (replacing [plant].payload); -1: no change.", lo=-1.0, hi=5.0),
))

TIMING = Table("timing", "Sampling and simulation times.", (
    Key("ts", "float", 0.002, "s", "Control (sampling) period Ts; a whole multiple of dt.", lo=1e-4, hi=0.05),
    Key("dt", "float", 0.0005, "s", "Physics timestep.", lo=1e-5, hi=0.005),
    Key("duration", "float", 0.0, "s", "Simulated time; 0 means the reference's duration plus `hold`.", lo=0.0, hi=3600.0),
    Key("hold", "float", 0.5, "s", "Time simulated after the reference ends (its last sample held).", lo=0.0, hi=3600.0),
    Key("abort_error", "float", 0.05, "m", "A controller's run stops (exit status 1) when its tracking error exceeds this: a diverging loop.", lo=0.0, positive=True, hi=1.0),
))

DISTURBANCE = Table("disturbance", "An external force pulse on the platform (none by default).", (
    Key("force", "vec2", (0.0, 0.0), "N", "Force (x, z) applied at the platform during the pulse.", lo=-500.0, hi=500.0),
    Key("start", "float", 0.0, "s", "Start of the pulse.", lo=0.0, hi=3600.0),
    Key("length", "float", 0.0, "s", "Length of the pulse (0: no disturbance).", lo=0.0, hi=3600.0),
))

OUTPUT = Table("output", "What a run writes.", (
    Key("dir", "path", "runs", "", "Parent folder of run folders (relative to the working directory); `--out` overrides the run folder."),
    Key("record", "bool", True, "", "Write `run.rrd` (Rerun recording)."),
    Key("figure", "bool", True, "", "Write `figure.png` (errors and currents, like the paper's Figure 10)."),
    Key("timing", "bool", True, "", "Log each controller's wall-clock time per step in the recording (the one non-deterministic series)."),
))

CONTROLLER = Table("controllers", "An array of tables `[[controllers]]`, one per controller to compare; "
                   "every other key is a parameter of that controller (see docs/controllers.md).", (
    Key("name", "str", None, "", "Controller: a registered name (`gpc-full`, `gpc-incremental`, `psd+gravity`; "
        "`sliding-star controllers` lists all), an installed plug-in's, or `package.module:factory` (the module "
        "from sys.path or beside the scenario file; the factory gets the other keys as keywords; importing it "
        "runs that module's code).", required=True),
    Key("label", "str", None, "", "Label in tables, plots and entity paths (default: the name); at most 100 "
        "characters, no `/`, `\\`, `..` or control character (a newline)."),
))


# ------------------------------------------------------------------- [model]: the controllers' model
MODEL = Table("model", "The model the controllers and the planners use (the plant stays what `[plant]` says): the "
              "robot's nominal MJCF, or with the parameters an identification estimated applied "
              "(`sliding-star identify`, docs/identification.md).", (
    Key("identified", "path", None, "", "An `identified.toml` written by `sliding-star identify` (relative to the "
        "scenario file): its `[parameters]` are applied to the nominal MJCF. A file with unknown keys, values "
        "outside the `[plant]` ranges or made for another robot is refused. Default: the nominal model."),
))


def check_model(raw: Any, plant: dict[str, Any], path: Path, robot: registry.Robot) -> dict[str, Any]:
    """The ``[model]`` table with its ``identified.toml`` read and checked against the robot.

    Returns
    -------
    dict
        ``identified`` (the file's absolute path, or None) and ``parameters`` (the file's tables,
        ``scenarios.identified.read``; None for the nominal model).

    Raises
    ------
    ScenarioError
        One line naming the file and the key (an unknown key, a value out of range, another robot).
    """
    where = f"{path}: [model]"
    model = check_table(MODEL, raw, where)
    model["parameters"] = None
    if model["identified"] is not None:
        file = Path(model["identified"])
        file = (file if file.is_absolute() else path.parent / file).resolve()
        model["identified"] = str(file)
        model["parameters"] = identified_mod.read(file, robot if robot.source is not None else plant["robot"], PLANT,
                                                  robot.drives, f"{where}.identified")
    return model


@dataclass
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    path : Path
        The file it was read from.
    name, description : str
    seed : int
    plant, timing, reference, disturbance, output : dict
        Validated tables with defaults filled in.
    controllers : list of dict
        Each with ``name``, ``label`` and ``params``.
    robot : registry.Robot
        The record of its robot (a user's file's own, ``scenarios.robot.resolve``).
    """

    path: Path
    name: str
    description: str
    seed: int
    plant: dict[str, Any]
    timing: dict[str, Any]
    reference: dict[str, Any]
    controllers: list[dict[str, Any]]
    disturbance: dict[str, Any]
    output: dict[str, Any]
    raw: dict[str, Any] = field(repr=False, default_factory=dict)
    sensors: dict[str, Any] = field(default_factory=lambda: defaults(SENSORS))
    fault: dict[str, Any] = field(default_factory=lambda: defaults(FAULT))
    payload_change: dict[str, Any] = field(default_factory=lambda: defaults(PAYLOAD_CHANGE))
    model: dict[str, Any] = field(default_factory=lambda: {**defaults(MODEL), "parameters": None})
    robot: registry.Robot | None = None

    def __post_init__(self) -> None:
        if self.robot is None:
            self.robot = robot_mod.robot(self.plant["robot"])

    def where(self, table: str, key: str | None = None) -> str:
        """``"file: [table].key"`` for messages."""
        return f"{self.path}: [{table}]" + (f".{key}" if key else "")


TOP_LEVEL = ("scenario", "plant", "sensors", "timing", "reference", "controllers", "disturbance", "fault",
             "payload_change", "output", "model")


def defaults(table: Table) -> dict[str, Any]:
    """The default values of a table's keys."""
    return {k.name: k.default for k in table.keys}


def resolve_path(name_or_path: str | Path) -> Path:
    """A shipped scenario name (``paper_experiment``) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or len(p.parts) > 1:
        if not p.is_file():
            raise ScenarioError(f"{p}: scenario file not found")
        return p
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if not shipped.is_file():
        names = shipped_names()
        raise ScenarioError(
            f"{name_or_path}: no such scenario{did_you_mean(str(name_or_path), names)}; shipped: {', '.join(names)}"
        )
    return shipped


def shipped_names() -> list[str]:
    """Names of the scenarios shipped in ``scenarios/``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises
    ------
    ScenarioError
        One line naming the file, the key and what was expected.
    """
    raw, path = read(name_or_path)
    return from_raw(raw, path)


def read(name_or_path: str | Path) -> tuple[dict[str, Any], Path]:
    """The tables of a scenario file (``tomllib``'s, not yet validated: ``from_raw`` does) and
    its path.

    Raises
    ------
    ScenarioError
        One line naming the file: not found, too large, not UTF-8 or malformed TOML.
    """
    path = resolve_path(name_or_path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(f"{path}: {size} bytes is too large for a scenario file (at most {MAX_FILE_BYTES})")
        raw = tomllib.loads(path.read_bytes().decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}); a scenario file is UTF-8 TOML") from None
    except ScenarioError:
        raise  # too large (a ValueError too)
    except ValueError as exc:  # an integer of more digits than Python converts (4300)
        raise ScenarioError(f"{path}: malformed TOML: {str(exc).split(':')[0]}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: malformed TOML: nested too deeply") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file: {exc.strerror or exc}") from None
    return raw, path


#: What a controller label may not hold: it names metrics keys, table rows, figure lines and the
#: recording's entity paths (``/`` separates entity path parts).
_LABEL_FORBIDDEN = re.compile(r"[/\\\x00-\x1f\x7f]|\.\.")


def check_label(label: str, where: str) -> str:
    """A controller label: at most 100 characters, no ``/``, ``\\``, ``..`` or control character
    (a newline, a tab), not empty or blank.

    Raises
    ------
    ScenarioError
        Naming the entry and the label.
    """
    if not label.strip() or len(label) > 100 or _LABEL_FORBIDDEN.search(label):
        raise ScenarioError(f"{where}: {label!r} is not a label (at most 100 characters; no '/', '\\', '..' "
                            "or control characters such as a newline)")
    return label


def from_raw(raw: dict[str, Any], path: Path) -> Scenario:
    """Validate the tables of a scenario (``tomllib`` output, or a dict of the same shape) as if
    they had been read from ``path`` (errors name it; relative file references resolve from it).

    Raises
    ------
    ScenarioError
        One line naming the file, the key and what was expected.
    """
    path = Path(path)
    for name in raw:
        if name not in TOP_LEVEL:
            raise ScenarioError(f"{path}: [{name}]: unknown table{did_you_mean(name, list(TOP_LEVEL))}")
    where = lambda t: f"{path}: [{t}]"  # noqa: E731
    meta = check_table(SCENARIO, raw.get("scenario", {}), where("scenario"))
    plant = check_table(PLANT, raw.get("plant", {}), where("plant"))
    timing = check_table(TIMING, raw.get("timing", {}), where("timing"))
    disturbance = check_table(DISTURBANCE, raw.get("disturbance", {}), where("disturbance"))
    output = check_table(OUTPUT, raw.get("output", {}), where("output"))
    sensors = check_table(SENSORS, raw.get("sensors", {}), where("sensors"))
    fault = check_table(FAULT, raw.get("fault", {}), where("fault"))
    payload_change = check_table(PAYLOAD_CHANGE, raw.get("payload_change", {}), where("payload_change"))
    if "payload_change" in raw and payload_change["payload"] < 0:
        raise ScenarioError(f"{where('payload_change')}.payload: missing (the payload from `time` on, 0 to 5 kg)")
    if "fault" in raw and fault["drive"] == 0:
        raise ScenarioError(f"{where('fault')}.drive: missing (the drive that fails, 1..nu)")
    record = robot_mod.resolve(plant, raw.get("plant", {}), path.parent, where("plant"))
    if record.source is not None:
        plant["robot"] = record.name
    check_robot_keys(raw, plant, sensors, fault, path, record)
    model = check_model(raw.get("model", {}), plant, path, record)
    reference = references.check(raw.get("reference"), where("reference"), record.output_names, plant["robot"])
    ratio = timing["ts"] / timing["dt"]
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ScenarioError(f"{where('timing')}.ts: {timing['ts']:g} s must be a whole multiple of dt = {timing['dt']:g} s")
    ctrl_raw = raw.get("controllers")
    if not isinstance(ctrl_raw, list) or not ctrl_raw:
        raise ScenarioError(f"{path}: [[controllers]]: expected at least one controller table")
    controllers = []
    labels: set[str] = set()
    for i, entry in enumerate(ctrl_raw):
        w = f"{path}: [[controllers]][{i}]"
        if not isinstance(entry, dict):
            raise ScenarioError(f"{w}: expected a table, got {entry!r}")
        head = check_table(CONTROLLER, {k: v for k, v in entry.items() if k in ("name", "label")}, w)
        try:  # a "package.module:factory" module is also looked for beside the scenario file
            factory = controller_factory(head["name"], base=path.parent)
        except SlidingStarError as exc:
            raise ScenarioError(f"{w}.name: {exc}") from None
        params = check_params(factory, {k: v for k, v in entry.items() if k not in ("name", "label")}, w)
        name = canonical_controller(head["name"])
        label = check_label(head["label"] or name, f"{w}.label")
        if label in labels:
            raise ScenarioError(f"{w}.label: {label!r} is used twice; give each controller its own label")
        labels.add(label)
        controllers.append({"name": name, "label": label, "params": params})
    return Scenario(
        path=path,
        name=check_name(meta["name"], f"{where('scenario')}.name") if meta["name"] else safe_name(path.stem),
        description=meta["description"],
        seed=meta["seed"],
        plant=plant,
        timing=timing,
        reference=reference,
        controllers=controllers,
        disturbance=disturbance,
        output=output,
        raw=raw,
        sensors=sensors,
        fault=fault,
        payload_change=payload_change,
        model=model,
        robot=record,
    )


def check_robot_keys(raw: dict[str, Any], plant: dict[str, Any], sensors: dict[str, Any], fault: dict[str, Any],
                     path: Path, robot: registry.Robot | None = None) -> None:
    """Refuse the ``[plant]`` keys the robot does not take (``Robot.plant_keys``, given with a
    value other than the default) and a faulty drive beyond the robot's drives; give the
    per-drive keys (kind ``drives``) one value per drive (a default repeated, a given list of any
    other length refused).

    Raises
    ------
    ScenarioError
        One line naming the file, the key and the robot.
    """
    name = plant["robot"]
    robot = robot if robot is not None else robot_mod.robot(name)
    nu = robot.drives
    if fault["drive"] > nu:
        raise ScenarioError(f"{path}: [fault].drive: {fault['drive']} is beyond the {nu} drives of robot {name!r} "
                            f"(1..{nu})")
    for key in PLANT.keys:
        if key.kind != "drives":
            continue
        if key.name not in raw.get("plant", {}):
            plant[key.name] = (key.default[0],) * nu
        elif len(plant[key.name]) != nu:
            raise ScenarioError(f"{path}: [plant].{key.name}: robot {name!r} has {nu} drives, got "
                                f"{len(plant[key.name])} values")
    given = {k: plant[k] for k in raw.get("plant", {})}
    defaults = {k.name: k.default[0] if k.kind == "drives" else k.default for k in PLANT.keys}
    for key in robot.refused_keys(given, defaults):
        others = [repr(r.name) for r in registry.robots() if key in r.plant_keys]
        if key in registry.FILE_KEYS:
            others.append("a user's MJCF file")
        raise ScenarioError(f"{path}: [plant].{key}: applies to robot {', '.join(others)} only, not to "
                            f"robot {name!r} (its keys: {', '.join(robot.plant_keys)})")


def schema_markdown() -> str:
    """The reference of every scenario key, as Markdown (``docs/scenarios.md`` is this text)."""
    lines = [
        "# Scenario files",
        "",
        "A scenario is a TOML file (read with `tomllib`). Shipped scenarios live in `scenarios/`;",
        "`sliding-star list` lists them and `sliding-star run NAME_OR_PATH` runs one. Every key is",
        "optional unless marked *required*; a missing key takes its default. Unknown tables and keys",
        "are errors (with a did-you-mean), and so is any value of the wrong type or out of range:",
        "the message names the file, the key and what was expected, and the command exits with",
        "status 2 before anything is written.",
        "",
        "This page is generated from the declarations in `scenarios/config.py` and",
        "`scenarios/references.py` (`python -m sliding_star.scenarios.config > docs/scenarios.md`); a test",
        "checks that it is current.",
        "",
        "The robot is `[plant].robot` (`sliding-star robots` lists them). A platform position (type",
        "`position`) has as many coordinates as the robot's platform has degrees of freedom: `[x, z]`",
        "[m] on a 2-DOF platform (Sliding Star, `star4`), `[x, z, phi]` with the orientation phi [rad]",
        "on a 3-DOF one (`rotary_platform`); a position with another count is refused, naming the",
        "robot. The paths' own points (`center`, `points`) stay in the plane (x, z); a 3-DOF",
        "platform turns from `phi_start` to `phi_end` along them, planned with the path (20)-(23).",
        "",
    ]

    def table_md(table: Table, title: str) -> None:
        lines.extend([f"## {title}", "", table.doc, ""] + markdown_rows(table.keys) + [""])

    table_md(SCENARIO, "[scenario]")
    table_md(PLANT, "[plant]")
    table_md(SENSORS, "[sensors]")
    table_md(TIMING, "[timing]")
    lines.extend(references.schema_markdown_lines())
    table_md(CONTROLLER, "[[controllers]]")
    table_md(DISTURBANCE, "[disturbance]")
    table_md(FAULT, "[fault]")
    table_md(PAYLOAD_CHANGE, "[payload_change]")
    table_md(OUTPUT, "[output]")
    table_md(MODEL, "[model]")
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    print(schema_markdown(), end="")
