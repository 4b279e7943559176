"""Hostile cases against the ``sliding-star`` command and the Python API, by class, each with
the behaviour docs/reliability.md promises: the exit status, at most one line on stderr for an
error (no traceback), nothing written (or, for a run that stopped, everything written), and a
refusal within a second.

:func:`cli_cases` lists cases run in-process (``scenarios.cli.main``), plug-in controllers that
exit, print or end their sweep worker among them; :func:`api_cases` the Python API's;
``benchmarks/hostile.py`` adds the cases that need a process of their own (closed or full
output streams, an ASCII terminal, a file size limit, ``replay --web``'s ports, signals, a
killed sweep worker, concurrent runs).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sliding_star import controllers
from sliding_star.controllers.api import ReferenceWindow
from sliding_star.planners import test_trajectory
from sliding_star.scenarios import api, cli, config, references
from sliding_star.scenarios.schema import Key, Table
from sliding_star.model import kinematics as kin
from sliding_star.errors import SlidingStarError
from sliding_star.model.closed_form import RobotModel
from sliding_star.plant.plant import Measurement

#: A small valid scenario (gravity compensation holding a point for 0.05 s).
BASE_TOML = """[scenario]
description = "hostile base"

[reference]
planner = "hold"
position = [0.0, 0.0]
duration = 0.05

[timing]
hold = 0.0

[output]
record = false
figure = false

[[controllers]]
name = "gravity"
"""


@dataclass
class CliCase:
    """One command line against files written into a fresh folder.

    Attributes
    ----------
    klass : str
        The class of the case (``input``, ``resources``, ``encoding``, ``paths``, ``flags``, ...).
    name : str
    argv : list of str
        Arguments of ``sliding-star`` (``{tmp}`` is the case's folder).
    files : dict of str to bytes
        Files to write into the case's folder first.
    code : int
        Expected exit status.
    needle : str
        Text the error line must hold ("" for none).
    written : bool
        The command may write into the folder (a success, or a run that stopped).
    creates : tuple of str
        Files the command must have written (paths under the case's folder).
    stdout : callable, optional
        ``stdout(text)``: what is wrong with the command's standard output ("" if nothing).
    """

    klass: str
    name: str
    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    code: int = 2
    needle: str = ""
    written: bool = False
    creates: tuple[str, ...] = ()
    stdout: Callable[[str], str] | None = None


@dataclass
class Outcome:
    """What a case did and whether it behaved as documented."""

    klass: str
    name: str
    ok: bool
    seconds: float
    detail: str = ""


def _toml_with(table: str, key: str, literal: str, planner: str | None = None) -> bytes:
    """The base scenario with ``[table].key = literal`` (and the planner of ``[reference]``)."""
    lines = BASE_TOML.splitlines()
    if table == "reference":
        body = [f'planner = "{planner}"'] + ([f"{key} = {literal}"] if key != "planner" else [])
        ref = "\n".join(["[reference]"] + body)
        text = BASE_TOML.replace('[reference]\nplanner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05', ref)
        if planner != "hold":
            text = text.replace("[timing]\nhold = 0.0", "[timing]\nhold = 0.0\nduration = 0.05")
        return text.encode()
    if f"[{table}]" in lines:
        i = lines.index(f"[{table}]")
        end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("[")), len(lines))
        lines[i + 1:end] = [ln for ln in lines[i + 1:end] if not ln.startswith(f"{key} = ")]
        lines.insert(i + 1, f"{key} = {literal}")
        return ("\n".join(lines) + "\n").encode()
    return (BASE_TOML + f"\n[{table}]\n{key} = {literal}\n").encode()


def bad_literals(key: Key) -> list[tuple[str, str]]:
    """(what, TOML literal) of values that a key must refuse."""
    out: list[tuple[str, str]] = []
    num = {"float": True, "int": True}.get(key.kind, False)
    if num:
        out += [("string", '"x"'), ("bool", "true"), ("nan", "nan"), ("inf", "inf"), ("array", "[1]")]
        if key.hi is not None:
            out.append(("above range", repr(float(key.hi) * 10 + 1) if key.kind == "float" else str(int(key.hi) + 1)))
            out.append(("huge", "1e308" if key.kind == "float" else "9223372036854775807"))
        if key.lo is not None:
            lo = key.lo - 1 if not key.positive else key.lo
            out.append(("below range", repr(float(lo)) if key.kind == "float" else str(int(math.floor(lo)))))
        if key.kind == "int":
            out.append(("fraction", "1.5"))
    elif key.kind == "bool":
        out += [("integer", "1"), ("string", '"yes"')]
    elif key.kind in ("str", "path"):
        out += [("integer", "3"), ("empty", '""'), ("array", '["a"]')]
        if key.choices:
            out.append(("not a choice", '"nope"'))
    elif key.kind in ("vec2", "vec3", "position", "drives"):
        n = {"position": 2, "drives": 3}.get(key.kind) or int(key.kind[-1])  # on Sliding Star: (x, z), 3 drives
        out += [("short", "[0.0]"), ("string", '"x"'), ("nan element", "[" + ", ".join(["nan"] * n) + "]"),
                ("long", "[" + ", ".join(["0.0"] * (n + 1)) + "]")]
        if key.hi is not None:
            out.append(("above range", "[" + ", ".join([repr(float(key.hi) * 10 + 1)] * n) + "]"))
    elif key.kind == "points":
        out += [("one point", "[[0.0, 0.0]]"), ("3-D points", "[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]"),
                ("string", '"x"')]
    return out


def _schema_cases() -> list[CliCase]:
    """Every key of every table, with every value it must refuse."""
    tables: list[tuple[Table, str | None]] = [(t, None) for t in (
        config.SCENARIO, config.PLANT, config.SENSORS, config.TIMING, config.DISTURBANCE, config.FAULT,
        config.PAYLOAD_CHANGE, config.OUTPUT)]
    tables += [(Table("reference", "", p.keys), name) for name, p in references.PLANNERS.items()]
    cases = []
    for table, planner in tables:
        for key in table.keys:
            for what, literal in bad_literals(key):
                where = f"[{table.name}]" + (f" ({planner})" if planner else "")
                cases.append(CliCase("input", f"{where}.{key.name} {what}", ["run", "{tmp}/s.toml"],
                                     {"s.toml": _toml_with(table.name, key.name, literal, planner)},
                                     needle=key.name))
    return cases


def _structure_cases() -> list[CliCase]:
    """Unknown tables and keys, wrong shapes, controllers."""
    def scn(text: str) -> dict[str, bytes]:
        return {"s.toml": text.encode()}
    base = BASE_TOML
    ctrl = base.replace('[[controllers]]\nname = "gravity"\n', "")
    cases = [
        ("unknown table", base + "\n[plnt]\npayload = 1.0\n", "plnt"),
        ("unknown key", base.replace("hold = 0.0", "hold = 0.0\nhodl = 1.0"), "hodl"),
        ("table as number", "plant = 3\n" + base, "plant"),
        ("no controllers", ctrl, "controllers"),
        ("controllers a table", ctrl + "\n[controllers]\nname = \"gpc\"\n", "controllers"),
        ("unknown controller", ctrl + '\n[[controllers]]\nname = "gcp"\n', "gcp"),
        ("controller name a number", ctrl + "\n[[controllers]]\nname = 3\n", "name"),
        ("unknown composition", ctrl + '\n[[controllers]]\nname = "gpc+magic"\n', "magic"),
        ("unknown parameter", ctrl + '\n[[controllers]]\nname = "psd"\nkpp = 1.0\n', "kpp"),
        ("parameter a string", ctrl + '\n[[controllers]]\nname = "psd"\nkp = "x"\n', "kp"),
        ("parameter nan", ctrl + '\n[[controllers]]\nname = "psd"\nkp = nan\n', "kp"),
        ("horizon zero", ctrl + '\n[[controllers]]\nname = "gpc"\nn = 0\n', "horizon"),
        ("horizon fraction", ctrl + '\n[[controllers]]\nname = "gpc"\nn = 1.5\n', "n"),
        ("label twice", base + '\n[[controllers]]\nname = "gravity"\n', "label"),
        ("ts not a multiple of dt", base.replace("hold = 0.0", "hold = 0.0\nts = 0.0021"), "ts"),
        ("unknown planner", base.replace('planner = "hold"', 'planner = "teleport"'), "teleport"),
        ("planner key of another planner", base.replace("duration = 0.05", "duration = 0.05\nlaps = 2"), "laps"),
        ("reference outside the workspace", base.replace("position = [0.0, 0.0]", "position = [0.9, 0.9]"),
         "workspace"),
        ("trajectory file missing", base.replace('planner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05',
                                                 'planner = "file"\nfile = "none.csv"'), "none.csv"),
        ("mjcf missing", base + '\n[plant]\nmjcf = "none.xml"\n', "none.xml"),
        ("fault without drive", base + "\n[fault]\ntime = 0.01\n", "drive"),
        ("payload change without payload", base + "\n[payload_change]\ntime = 0.01\n", "payload"),
        ("lugre coulomb above static", base + "\n[plant]\nlugre_static = [1.0, 1.0, 1.0]\n"
         "lugre_coulomb = [2.0, 2.0, 2.0]\n", "lugre"),
        ("repeat of an open reference", base.replace('planner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05',
                                                     'planner = "point_to_point"\nrepeat = 2'), "repeat"),
        ("duplicate key (malformed)", base.replace("hold = 0.0", "hold = 0.0\nhold = 1.0"), "malformed"),
        ("unterminated string", base.replace('"hostile base"', '"hostile base'), "malformed"),
        ("nested too deeply", "x = " + "[" * 5000 + "]" * 5000 + "\n", "nested"),
        ("empty file", "", "controllers"),
    ]
    return [CliCase("input", n, ["run", "{tmp}/s.toml"], scn(t), needle=nd) for n, t, nd in cases]


def _resource_cases() -> list[CliCase]:
    """Work beyond the budget: refused at once, before anything is built."""
    base = BASE_TOML
    tt = base.replace('planner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05', 'planner = "test_trajectory"\n{}')
    ctrl = base.replace('[[controllers]]\nname = "gravity"\n', "")
    rows = [
        ("tiny v_max", tt.format("v_max = 1e-7"), ["run"], "reference samples"),
        ("tiny a_max and v_max", tt.format("v_max = 1e-6\na_max = 1e-6"), ["run"], "reference samples"),
        ("100 laps slowly", tt.format("laps = 100\nv_max = 0.001"), ["run"], "reference samples"),
        ("repeat 100000", tt.format("repeat = 100000"), ["run"], "reference samples"),
        ("plan 1e9 samples", tt.format("v_max = 2.5e-7"), ["plan"], "reference samples"),
        ("hold an hour at 0.1 ms", base.replace("duration = 0.05", "duration = 3600.0").replace(
            "hold = 0.0", "hold = 0.0\nts = 0.0001\ndt = 0.0001"), ["run"], "samples"),
        ("physics steps", base.replace("hold = 0.0", "hold = 0.0\nduration = 3600.0\ndt = 0.00001\nts = 0.002"),
         ["run"], "steps"),
        ("GPC N = 1e5", ctrl + '\n[[controllers]]\nname = "gpc"\nn = 100000\n', ["run"], "horizon"),
        ("GPC N = 5000", ctrl + '\n[[controllers]]\nname = "gpc-incremental"\nn = 5000\n', ["run"], "horizon"),
        ("curve-based design horizon", base.replace('planner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05',
                                                    'planner = "curve_based"\nt_final = 60.0\nts_design = 0.002'),
         ["plan"], "horizon"),
        ("many controllers for an hour", base.replace("hold = 0.0", "hold = 0.0\nduration = 3600.0") + "".join(
            f'\n[[controllers]]\nname = "gravity"\nlabel = "g{i}"\n' for i in range(3)), ["run"], "logged"),
        ("sweep 1e9 runs", base, ["sweep", "--seeds", "1000000000"], "--seeds"),
        ("sweep grid too large", base, ["sweep", "--param", "plant.payload=" + ",".join(
            f"{i / 1000:g}" for i in range(0, 200)), "--param", "sensors.delay=" + ",".join(map(str, range(21))),
            "--seeds", "5"], "runs"),
        ("sweep of long runs", base.replace("hold = 0.0", "hold = 0.0\nduration = 3600.0"),
         ["sweep", "--seeds", "200"], "sweep"),
    ]
    return [CliCase("resources", n, [cmd[0], "{tmp}/s.toml", *cmd[1:]], {"s.toml": t.encode()}, needle=nd)
            for n, t, cmd, nd in rows]


def _encoding_cases() -> list[CliCase]:
    """Files that are not UTF-8 TOML, and files that are not files."""
    text = BASE_TOML
    rows = [
        ("binary", bytes(range(256)) * 4, "UTF-8"),
        ("UTF-16", text.encode("utf-16"), "UTF-8"),
        ("latin-1 description", text.replace("hostile base", "caf\u00e9").encode("latin-1"), "UTF-8"),
        ("NUL byte", text.encode().replace(b"hostile", b"host\x00ile"), "malformed"),
        ("UTF-8 BOM", b"\xef\xbb\xbf" + text.encode(), "malformed"),
        ("too large", text.encode() + b"#" * 1_100_000 + b"\n", "too large"),
        ("surrogate escape", text.replace("hostile base", "\\ud800").encode(), "malformed"),
        ("control character", text.replace("hostile base", "a\x07b").encode(), "malformed"),
    ]
    cases = [CliCase("encoding", n, ["run", "{tmp}/s.toml"], {"s.toml": b}, needle=nd) for n, b, nd in rows]
    cases.append(CliCase("encoding", "a folder named .toml", ["run", "{tmp}/d.toml"], {"d.toml/x": b""},
                         needle="not found"))
    cases.append(CliCase("encoding", "missing file", ["run", "{tmp}/none.toml"], needle="not found"))
    cases.append(CliCase("encoding", "replay a non-recording", ["replay", "{tmp}/s.toml", "--dry-run"],
                         {"s.toml": text.encode()}, code=0, written=True))
    return cases


def _path_cases() -> list[CliCase]:
    """Names that are paths, and output folders that cannot be written."""
    def named(name: str) -> dict[str, bytes]:
        return {"s.toml": BASE_TOML.replace('description = "hostile base"', f'name = "{name}"').encode()}
    cases = [CliCase("paths", f"name {n!r}", ["run", "{tmp}/s.toml"], named(n), needle="not a name")
             for n in ("../escape", "a/b", "/abs", ".hidden", "..", "x" * 101, "sp ace", "tab\\there", "a\\\\b")]
    ok = {"s.toml": BASE_TOML.encode(), "afile": b"x", "full/keep": b"x"}
    rows = [
        ("--out under a file", ["--out", "{tmp}/afile/run"], 3, "file"),
        ("--out is a file", ["--out", "{tmp}/afile"], 3, "file"),
        ("--out in /proc", ["--out", "/proc/sliding-star-run"], 3, "/proc"),
        ("--out in /sys", ["--out", "/sys/sliding-star-run"], 3, "/sys"),
        ("--out not empty", ["--out", "{tmp}/full"], 2, "not empty"),
        ("--out the working folder", ["--out", "{tmp}"], 2, "working folder"),
        ("output.dir under a file", ["--out", "{tmp}/afile/x/y"], 3, "file"),
    ]
    cases += [CliCase("paths", n, ["run", "{tmp}/s.toml", *a], ok, code=c, needle=nd) for n, a, c, nd in rows]
    cases += [CliCase("paths", f"plan {n}", ["plan", "{tmp}/s.toml", *a], ok, code=c, needle=nd)
              for n, a, c, nd in rows[:5]]
    cases += [CliCase("paths", f"sweep {n}", ["sweep", "{tmp}/s.toml", "--workers", "1", *a], ok, code=c, needle=nd)
              for n, a, c, nd in rows[:5]]
    cases.append(CliCase("paths", "--out not empty with --force", ["run", "{tmp}/s.toml", "--out", "{tmp}/full",
                                                                   "--force", "--quiet"], ok, code=0, written=True))
    cases.append(CliCase("paths", "default folder", ["run", "{tmp}/s.toml", "--quiet"],
                         {"s.toml": BASE_TOML.replace("record = false", 'record = false\ndir = "{tmp}/runs"').encode()},
                         code=0, written=True))
    return cases


def _out_cases() -> list[CliCase]:
    """Output folders that would replace the folders a user works in (refused even with --force)."""
    files = {"s.toml": BASE_TOML.encode(), "keep.txt": b"x", "a/b/s.toml": BASE_TOML.encode()}
    rows = [
        ("--out . --force", ["{tmp}/s.toml", "--out", ".", "--force"], "the working folder"),
        ("--out .. --force", ["{tmp}/s.toml", "--out", "..", "--force"], "a parent of the working folder"),
        ("--out / --force", ["{tmp}/s.toml", "--out", "/", "--force"], "the root folder"),
        ("--out ''", ["{tmp}/s.toml", "--out", ""], "empty name"),
        ("--out the home folder --force", ["{tmp}/s.toml", "--out", str(Path.home()), "--force"], "home folder"),
        ("--out the scenario file's folder --force", ["{tmp}/a/b/s.toml", "--out", "{tmp}/a/b", "--force"],
         "the scenario file's folder"),
        ("--out a parent of the scenario file's folder --force", ["{tmp}/a/b/s.toml", "--out", "{tmp}/a", "--force"],
         "a parent of the scenario file's folder"),
    ]
    cases = [CliCase("paths", f"{cmd} {n}", [cmd, *a] + (["--workers", "1"] if cmd == "sweep" else []), files,
                     needle=nd) for cmd in ("run", "plan", "sweep") for n, a, nd in rows]
    return cases


#: A plug-in controller (a module beside the scenario file): gravity compensation that does
#: ``{action}`` at step ``at``.
_PLUGIN = """import os
import sys

from sliding_star.controllers.gravity import GravityCompensation
{module_code}

class Plug(GravityCompensation):
    def __init__(self, at):
        super().__init__()
        self.at = at

    def control(self, k, meas, window):
        u = super().control(k, meas, window)
        if k == self.at:
            {action}
        return u


def make(at: int = 3):
    {factory_code}
    return Plug(at)
"""


def _plugin_files(module: str, action: str = "pass", module_code: str = "", factory_code: str = "pass",
                  extra: str = "") -> dict[str, bytes]:
    """A scenario with gravity compensation and the plug-in ``module`` (label ``plug``)."""
    code = _PLUGIN.format(action=action, module_code=module_code, factory_code=factory_code)
    scn = BASE_TOML + f'\n[[controllers]]\nname = "{module}:make"\nlabel = "plug"\n{extra}'
    return {"s.toml": scn.encode(), f"{module}.py": code.encode()}


def _json_alone(text: str) -> str:
    try:
        json.loads(text)
    except ValueError as exc:
        return f"stdout is not JSON alone ({exc}): {text[:80]!r}"
    return ""


def _csv_alone(text: str) -> str:
    widths = {ln.count(",") for ln in text.splitlines()}
    return "" if text and len(widths) == 1 and "says" not in text else f"stdout is not CSV alone: {text[:80]!r}"


def _plugin_cases() -> list[CliCase]:
    """Plug-in controllers that exit, return nonsense, print or end their worker process: each
    is that controller's failure (or nothing at all), never the command's."""
    run = ["run", "{tmp}/s.toml", "--out", "{tmp}/r", "--quiet"]
    sweep = ["sweep", "{tmp}/s.toml", "--workers", "1", "--out", "{tmp}/sw", "--quiet"]
    made = ("r/metrics.json", "r/scenario.toml")
    talk = 'print("plug-in says hello")'
    return [
        CliCase("plugins", "sys.exit(0) in control()", run, _plugin_files("hx_exit0", "sys.exit(0)"), code=1,
                needle="SystemExit", written=True, creates=made),
        CliCase("plugins", "sys.exit(5) in control()", run, _plugin_files("hx_exit5", "sys.exit(5)"), code=1,
                needle="SystemExit", written=True, creates=made),
        CliCase("plugins", "control() returns a list of strings", run,
                _plugin_files("hx_strings", "return ['a', 'b', 'c']"), code=1, needle="not drive forces",
                written=True, creates=made),
        CliCase("plugins", "sys.exit(3) in the factory", run, _plugin_files("hx_factory", factory_code="sys.exit(3)"),
                needle="SystemExit"),
        CliCase("plugins", "sys.exit(5) in control(), sweep", sweep, _plugin_files("hx_sweep_exit", "sys.exit(5)"),
                code=1, needle="SystemExit", written=True, creates=("sw/sweep.csv", "sw/sweep.json")),
        CliCase("plugins", "os._exit(5) in a sweep worker", sweep + ["--param", "controllers.plug.at=3,1000000"],
                _plugin_files("hx_os_exit", "os._exit(5)"), code=1, needle="worker process ended with status 5",
                written=True, creates=("sw/sweep.csv", "sw/timing.csv")),
        CliCase("plugins", "prints, --format json", ["run", "{tmp}/s.toml", "--out", "{tmp}/r", "--format", "json"],
                _plugin_files("hx_print_json", talk, module_code=talk, factory_code=talk), code=0, written=True,
                stdout=_json_alone),
        CliCase("plugins", "prints, --format csv", ["run", "{tmp}/s.toml", "--out", "{tmp}/r", "--format", "csv"],
                _plugin_files("hx_print_csv", talk, module_code=talk, factory_code=talk), code=0, written=True,
                stdout=_csv_alone),
    ]


def _hardening_input_cases() -> list[CliCase]:
    """Integers beyond Python's conversion limit, labels that are paths or hold newlines, a
    range-space design beyond the budget, ``replay --web`` flags."""
    digits = "1" * 5000
    base, ctrl = BASE_TOML, BASE_TOML.replace('[[controllers]]\nname = "gravity"\n', "")
    label = lambda text: {"s.toml": (ctrl + f'\n[[controllers]]\nname = "gravity"\nlabel = {text}\n').encode()}  # noqa: E731
    rs = base.replace('planner = "hold"\nposition = [0.0, 0.0]\nduration = 0.05',
                      'planner = "range_space"\nn = 500\nts_design = 0.0001').replace(
        "hold = 0.0", "hold = 0.0\nts = 0.0001\ndt = 0.0001")
    rrd = {"r/run.rrd": b"x", "s.toml": base.encode()}
    cases = [
        CliCase("input", "5000-digit integer in a float key", ["run", "{tmp}/s.toml"],
                {"s.toml": (base + f"\n[plant]\npayload = {digits}\n").encode()}, needle="malformed"),
        CliCase("input", "5000-digit integer in --param", ["sweep", "{tmp}/s.toml", "--param", f"plant.payload={digits}"],
                {"s.toml": base.encode()}, needle="plant.payload"),
    ]
    cases += [CliCase("input", f"label {what}", ["run", "{tmp}/s.toml"], label(text), needle="not a label")
              for what, text in (("with /", '"a/b"'), ("..", '".."'), ("with a newline", '"a\\nb"'),
                                 ("with a tab", '"a\\tb"'), ("blank", '" "'))]
    cases += [CliCase("resources", f"range_space n = 500 at ts = dt = ts_design = 1e-4 ({cmd})", [cmd, "{tmp}/s.toml"],
                      {"s.toml": rs.encode()}, needle="design work") for cmd in ("run", "plan")]
    cases += [
        CliCase("flags", "replay --web --bind not-an-address", ["replay", "{tmp}/r", "--web", "--bind", "x"], rrd,
                needle="--bind"),
        CliCase("flags", "replay --web --port 70000", ["replay", "{tmp}/r", "--web", "--port", "70000"], rrd,
                needle="--port"),
        CliCase("flags", "replay --port without --web", ["replay", "{tmp}/r", "--port", "9000"], rrd, needle="--web"),
        CliCase("flags", "replay --web binds 127.0.0.1 by default", ["replay", "{tmp}/r", "--web", "--dry-run"], rrd,
                code=0, stdout=lambda t: "" if "--bind 127.0.0.1" in t else f"not bound to 127.0.0.1: {t!r}"),
    ]
    return cases


def _flag_cases() -> list[CliCase]:
    """Flags out of the ranges of the keys they override, and bad grammar."""
    f = {"s.toml": BASE_TOML.encode()}
    rows = [
        (["run", "--duration", "0"], "--duration"), (["run", "--duration", "-1"], "--duration"),
        (["run", "--duration", "nan"], "--duration"), (["run", "--duration", "inf"], "--duration"),
        (["run", "--duration", "1e9"], "--duration"), (["run", "--duration", "3601"], "--duration"),
        (["run", "--duration", "x"], "--duration"), (["run", "--seed", "-1"], "--seed"),
        (["run", "--seed", "99999999999999999999"], "--seed"), (["run", "--seed", "1.5"], "--seed"),
        (["run", "--controller", "nope"], "nope"), (["run", "--bogus"], "bogus"),
        (["sweep", "--seeds", "0"], "--seeds"), (["sweep", "--seeds", "-3"], "--seeds"),
        (["sweep", "--seeds", "10001"], "--seeds"), (["sweep", "--workers", "0"], "--workers"),
        (["sweep", "--workers", "100000"], "--workers"), (["sweep", "--engine", "slurm"], "engine"),
        (["sweep", "--record", "all"], "record"), (["sweep", "--address", "x:1"], "--address"),
        (["sweep", "--param", "nokey"], "param"), (["sweep", "--param", "plant.payload="], "payload"),
        (["sweep", "--param", "plant.payload=[1,"], "payload"), (["sweep", "--param", "plant.nope=1"], "nope"),
        (["sweep", "--param", "plant.payload=9"], "payload"), (["sweep", "--param", "plant.payload=1,1"], "twice"),
        (["sweep", "--param", "controller=nope"], "nope"), (["sweep", "--param", "scenario.name=x"], "scenario"),
        (["sweep", "--duration", "0"], "--duration"), (["plan", "--bogus"], "bogus"),
    ]
    cases = [CliCase("flags", " ".join(a), [a[0], "{tmp}/s.toml", *a[1:]], f, needle=nd) for a, nd in rows]
    cases += [CliCase("flags", "unknown global flag", ["--frobnicate"], needle="frobnicate"),
              CliCase("flags", "unknown command", ["fly"], needle="fly"),
              CliCase("flags", "unknown shipped scenario", ["run", "paper_experimnt"], needle="did you mean"),
              CliCase("flags", "replay missing", ["replay", "{tmp}/none"], needle="no recording")]
    return cases


def cli_cases() -> list[CliCase]:
    """Every in-process command-line case, by class."""
    return (_schema_cases() + _structure_cases() + _resource_cases() + _encoding_cases() + _path_cases()
            + _out_cases() + _flag_cases() + _hardening_input_cases() + _plugin_cases())


def _listing(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def run_cli_case(case: CliCase, tmp: Path) -> Outcome:
    """Run one case in ``tmp`` (its working folder) and judge it."""
    tmp.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data.replace(b"{tmp}", str(tmp).encode()))
    before = _listing(tmp)
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    t0 = time.perf_counter()
    try:
        os.chdir(tmp)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main(argv)
            except SystemExit as exc:  # argparse's own exits
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(cwd)
    seconds = time.perf_counter() - t0
    text = err.getvalue()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    problems = []
    if code != case.code:
        problems.append(f"exit {code}, expected {case.code}")
    if "Traceback" in text:
        problems.append("traceback")
    if case.code != 0 and len(lines) != 1:
        problems.append(f"{len(lines)} lines on stderr")
    if case.needle and case.needle.lower() not in text.lower():
        problems.append(f"stderr lacks {case.needle!r}")
    if not case.written and _listing(tmp) != before:
        problems.append(f"wrote {sorted(_listing(tmp) - before)[:3]}")
    problems += [f"did not write {name}" for name in case.creates if not (tmp / name).is_file()]
    if case.stdout is not None and case.stdout(out.getvalue()):
        problems.append(case.stdout(out.getvalue()))
    if case.klass == "resources" and seconds > 1.0:
        problems.append(f"refused after {seconds:.2f} s")
    detail = "; ".join(problems) + (f" | {lines[0][:160]}" if lines else "")
    return Outcome(case.klass, case.name, not problems, seconds, detail)


# ----------------------------------------------------------------------------------- Python API
def _expect(exc_type: type[BaseException], fn: Callable[[], Any]) -> Callable[[], str]:
    def check() -> str:
        try:
            value = fn()
        except exc_type as exc:
            return "" if isinstance(exc, SlidingStarError) and "\n" not in str(exc) else f"unclear error {exc!r}"
        except Exception as exc:  # noqa: BLE001 - the wrong error type is what is reported
            return f"raised {type(exc).__name__}: {exc}"
        return f"returned {value!r}"
    return check


def _expect_text(fn: Callable[[], Any], text: str) -> Callable[[], str]:
    """A check that ``fn`` raises the project's one-line error holding ``text``."""
    def check() -> str:
        problem = _expect(SlidingStarError, fn)()
        if problem:
            return problem
        try:
            fn()
        except SlidingStarError as exc:
            return "" if text in str(exc) else f"message {str(exc)!r} lacks {text!r}"
        return "raised nothing the second time"
    return check


def _api_run_cases() -> list[tuple[str, Callable[[], str]]]:
    """``scenarios.api.run`` with bad arguments: the command line's error type and wording."""
    rows = [
        ("api.run(None)", lambda: api.run(None), "scenario None"),
        ("api.run(3)", lambda: api.run(3), "scenario 3"),
        ("api.run duration=-1", lambda: api.run("gravity_hold", duration=-1), "duration -1: out of range (0, 3600]"),
        ("api.run duration=nan", lambda: api.run("gravity_hold", duration=float("nan")),
         "duration nan: out of range (0, 3600]"),
        ("api.run duration=inf", lambda: api.run("gravity_hold", duration=float("inf")), "duration inf: out of range"),
        ("api.run duration=0", lambda: api.run("gravity_hold", duration=0), "duration 0: out of range"),
        ("api.run duration='1'", lambda: api.run("gravity_hold", duration="1"), "duration '1'"),
        ("api.run seed=-1", lambda: api.run("gravity_hold", seed=-1), "seed -1: out of range"),
        ("api.run seed=1.5", lambda: api.run("gravity_hold", seed=1.5), "seed 1.5"),
        ("api.run controllers='gpc'", lambda: api.run("gravity_hold", controllers="gpc"), "controllers 'gpc'"),
        ("api.run out=''", lambda: api.run("gravity_hold", out=""), "empty name"),
        ("api.run out='.'", lambda: api.run("gravity_hold", out="."), "the working folder"),
        ("api.run out='/'", lambda: api.run("gravity_hold", out="/"), "the root folder"),
    ]
    return [(n, _expect_text(fn, text)) for n, fn, text in rows]


def api_cases() -> list[tuple[str, Callable[[], str]]]:
    """(name, check) of Python API cases; a check returns "" when the API behaved as documented."""
    model = RobotModel.from_mjcf()
    geom = model.geometry
    ref = test_trajectory(ts=0.002)
    meas = Measurement(t=0.0, q=kin.inverse_kinematics(geom, np.zeros(2)), y=np.zeros(2))
    nan_meas = Measurement(t=0.0, q=np.full(3, np.nan), y=np.full(2, np.nan))

    def control(name: str, w: np.ndarray, m: Measurement = meas) -> Callable[[], Any]:
        def go() -> Any:
            c = controllers.make(name)
            c.reset(model, 0.002)
            n = c.horizon
            return c.control(0, m, ReferenceWindow(np.tile(w, (n, 1)), np.zeros((n, 2)), np.zeros((n, 2))))
        return go

    err = SlidingStarError
    cases: list[tuple[str, Callable[[], str]]] = [
        ("make(None)", _expect(err, lambda: controllers.make(None))),
        ("make(3)", _expect(err, lambda: controllers.make(3))),
        ("make('')", _expect(err, lambda: controllers.make(""))),
        ("make unknown", _expect(err, lambda: controllers.make("gcp"))),
        ("make bad composition", _expect(err, lambda: controllers.make("gpc+x"))),
        ("make bad parameter", _expect(err, lambda: controllers.make("gpc", nn=3))),
        ("make horizon 0", _expect(err, lambda: controllers.make("gpc", n=0))),
        ("window(-1)", _expect(err, lambda: ref.window(-1, 5))),
        ("window(1.5)", _expect(err, lambda: ref.window(1.5, 5))),
        ("window N = 0", _expect(err, lambda: ref.window(0, 0))),
        ("FK of impossible drives", _expect(err, lambda: kin.forward_kinematics(geom, np.ones(3)))),
        ("FK of far drives", _expect(err, lambda: kin.forward_kinematics(geom, np.full(3, 10.0)))),
        ("FK of NaN drives", _expect(err, lambda: kin.forward_kinematics(geom, np.full(3, np.nan)))),
        ("FK of 2 drives", _expect(err, lambda: kin.forward_kinematics(geom, np.zeros(2)))),
        ("IK out of reach", _expect(err, lambda: kin.inverse_kinematics(geom, np.array([1.0, 1.0])))),
        ("workspace NaN", _expect(err, lambda: model.check_workspace(np.array([np.nan, 0.0])))),
    ]
    for name in ("gpc", "gpc-incremental", "psd", "psd+gravity", "gpc+gravity"):
        cases += [
            (f"{name} reference outside", _expect(err, control(name, np.array([1.0, 1.0])))),
            (f"{name} reference NaN", _expect(err, control(name, np.array([np.nan, 0.0])))),
            (f"{name} reference inf", _expect(err, control(name, np.array([np.inf, 0.0])))),
            (f"{name} measurement NaN", _expect(err, control(name, np.zeros(2), nan_meas))),
        ]
    return cases + _api_run_cases()


def run_api_case(name: str, check: Callable[[], str]) -> Outcome:
    """Run one API case and judge it."""
    t0 = time.perf_counter()
    problem = check()
    return Outcome("api", name, not problem, time.perf_counter() - t0, problem)
