"""The schema types of scenario files: a key with its type, unit, default and range, a table of
keys, and the validation of one table.

:mod:`scenarios.config` declares the scenario tables with these types and
:mod:`scenarios.references` the planners' keys of ``[reference]``; validation and the Markdown
reference (``docs/scenarios.md``) both come from the same declarations.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sliding_star.scenarios import toml_writer
from sliding_star.errors import SlidingStarError


#: Most points of a ``points`` key.
MAX_POINTS = 10_000
#: Most drives of a robot (the longest ``drives`` list; the robot's own count is checked too).
MAX_DRIVES = 16


class ScenarioError(SlidingStarError, ValueError):
    """A scenario file or value that is wrong (one line: file, key, what was expected)."""


@dataclass(frozen=True)
class Key:
    """One key of a scenario table.

    Attributes
    ----------
    name : str
    kind : str
        ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"vec2"``, ``"vec3"`` (lists of 2 or 3
        numbers), ``"position"`` (a platform position: [x, z] in m, or [x, z, phi] with phi in rad
        on a 3-DOF platform; ``lo``, ``hi`` bound x and z, phi lies in [-pi, pi]; the count is
        checked against the robot by ``scenarios.references``), ``"drives"`` (one number per
        drive of the robot, 3 on Sliding Star; the count is checked by ``scenarios.config``),
        ``"points"`` (a list of [x, z] pairs), ``"names"`` (a list of distinct non-empty strings;
        ``choices`` bound them) or ``"path"``.
    default : Any
        Value when the key is absent; ``None`` for a required key (see ``required``).
    unit : str
    doc : str
    lo, hi : float, optional
        Inclusive bounds of numbers (each element of vectors).
    choices : tuple of str, optional
        Allowed strings.
    required : bool
    positive : bool
        Numbers must be > lo (exclusive lower bound) instead of >= lo.
    min_nonzero : float, optional
        Numbers must be 0 or at least this (a value that 0 switches off, and that below some
        size means nothing physical and breaks the arithmetic, e.g. an encoder resolution).
    """

    name: str
    kind: str
    default: Any
    unit: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    required: bool = False
    positive: bool = False
    min_nonzero: float | None = None

    def describe_range(self) -> str:
        """The allowed values as Markdown: ``[lo, hi]``, ``(lo, hi]``, ``0 or [m, hi]`` or the choices."""
        if self.choices:
            return " \\| ".join(f"`{c}`" for c in self.choices)
        if self.lo is None and self.hi is None:
            return "—"
        lo = "−∞" if self.lo is None else f"{self.lo:g}"
        hi = "∞" if self.hi is None else f"{self.hi:g}"
        left = "(" if self.positive else "["
        if self.min_nonzero is not None:
            return f"0 or [{self.min_nonzero:g}, {hi}]"
        if self.kind == "position":
            return f"{left}{lo}, {hi}]; phi [−π, π]"
        return f"{left}{lo}, {hi}]"

    def check(self, value: Any, where: str) -> Any:
        """Return the value converted to Python/numpy-friendly types, or raise ScenarioError."""
        kind = self.kind

        def fail(expected: str) -> ScenarioError:
            return ScenarioError(f"{where}: expected {expected}, got {value!r}")

        def number(v: Any, what: str) -> float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise fail(what)
            v = float(v)
            if not math.isfinite(v):
                raise fail(f"a finite {what}")
            if self.lo is not None and (v <= self.lo if self.positive else v < self.lo):
                raise ScenarioError(f"{where}: {v:g} is out of range {self.describe_range()}")
            if self.hi is not None and v > self.hi:
                raise ScenarioError(f"{where}: {v:g} is out of range {self.describe_range()}")
            if self.min_nonzero is not None and 0.0 < abs(v) < self.min_nonzero:
                raise ScenarioError(f"{where}: {v:g} is out of range {self.describe_range()}")
            return v

        unit = f" [{self.unit}]" if self.unit else ""
        if kind == "float":
            return number(value, f"a number{unit}")
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise fail("an integer")
            number(value, "an integer")
            return int(value)
        if kind == "bool":
            if not isinstance(value, bool):
                raise fail("true or false")
            return value
        if kind in ("str", "path"):
            if not isinstance(value, str) or not value:
                raise fail("a non-empty string")
            if self.choices and value not in self.choices:
                close = difflib.get_close_matches(value, self.choices, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ScenarioError(f"{where}: {value!r} is not one of {', '.join(self.choices)}{hint}")
            return value
        if kind in ("vec2", "vec3"):
            n = int(kind[-1])
            if not isinstance(value, list) or len(value) != n:
                raise fail(f"a list of {n} numbers{unit}")
            return tuple(number(v, f"a list of {n} numbers{unit}") for v in value)
        if kind == "drives":
            what = f"a list of numbers{unit}, one per drive"
            if not isinstance(value, list) or not 1 <= len(value) <= MAX_DRIVES:
                raise fail(what)
            return tuple(number(v, what) for v in value)
        if kind == "position":
            what = f"a list of 2 numbers (x, z{unit}) or 3 (x, z{unit}, phi [rad]; x, y, z{unit} in space)"
            if not isinstance(value, list) or len(value) not in (2, 3):
                raise fail(what)
            xz = tuple(number(v, what) for v in value[:2])
            if len(value) == 2:
                return xz
            phi = value[2]
            if isinstance(phi, bool) or not isinstance(phi, (int, float)) or not math.isfinite(phi):
                raise fail(what)
            if abs(phi) > math.pi:
                raise ScenarioError(f"{where}: phi = {phi:g} rad is out of range [-pi, pi]")
            return xz + (float(phi),)
        if kind == "names":
            return self._names(value, where)
        if kind == "points":
            if not isinstance(value, list) or not 2 <= len(value) <= MAX_POINTS:
                raise fail(f"a list of 2 to {MAX_POINTS} [x, z] points{unit}")
            out = []
            for p in value:
                if not isinstance(p, list) or len(p) != 2:
                    raise fail(f"a list of [x, z] points{unit}")
                out.append(tuple(number(v, f"[x, z] points{unit}") for v in p))
            return tuple(out)
        raise AssertionError(f"unknown key kind {kind}")

    def _names(self, value: Any, where: str) -> tuple[str, ...]:
        """A ``names`` value: distinct non-empty strings, among ``choices`` if any."""
        if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
            raise ScenarioError(f"{where}: expected a list of names, got {value!r}")
        for v in value:
            if self.choices and v not in self.choices:
                raise ScenarioError(f"{where}: {v!r} is not one of {', '.join(self.choices)}{did_you_mean(v, self.choices)}")
        if len(set(value)) != len(value):
            raise ScenarioError(f"{where}: {value!r} names one twice")
        return tuple(value)


@dataclass(frozen=True)
class Table:
    """A scenario table: its keys and what it is for."""

    name: str
    doc: str
    keys: tuple[Key, ...]

    def key(self, name: str) -> Key:
        """The key called ``name`` (StopIteration if there is none)."""
        return next(k for k in self.keys if k.name == name)


def did_you_mean(name: str, known: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest known name, or an empty string."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_table(table: Table, raw: Any, where: str, extra: tuple[Key, ...] = ()) -> dict[str, Any]:
    """Validate one table's raw TOML values against its keys; fill in the defaults.

    Parameters
    ----------
    table : Table
    raw : dict
        The table as ``tomllib`` read it.
    where : str
        ``"file: [table]"`` prefix of messages.
    extra : tuple of Key
        Further keys allowed here (for example those of the chosen planner).
    """
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: expected a table, got {raw!r}")
    keys = {k.name: k for k in table.keys + extra}
    out: dict[str, Any] = {}
    for name, value in raw.items():
        if name not in keys:
            raise ScenarioError(f"{where}.{name}: unknown key{did_you_mean(name, list(keys))}")
        out[name] = keys[name].check(value, f"{where}.{name}")
    for name, key in keys.items():
        if name not in out:
            if key.required:
                raise ScenarioError(f"{where}.{name}: missing required key ({key.doc})")
            out[name] = key.default
    return out


def markdown_rows(keys: tuple[Key, ...]) -> list[str]:
    """A Markdown table of keys: name, type, unit, default, range, meaning."""
    rows = ["| key | type | unit | default | range | meaning |", "|---|---|---|---|---|---|"]
    for k in keys:
        default = "*required*" if k.required else ("—" if k.default is None else f"`{toml_writer.literal(k.default)}`")
        rows.append(f"| `{k.name}` | {k.kind} | {k.unit or '—'} | {default} | {k.describe_range()} | {k.doc} |")
    return rows
