"""The value grammar of ``--param KEY=VALUES``: one axis of a sweep.

* ``KEY`` is ``TABLE.KEY`` with ``TABLE`` any table of a scenario file but ``scenario``,
  ``controllers`` and ``output`` (``plant``, ``timing``, ``reference``, ``disturbance``, ...);
  or ``controllers.LABEL.PARAM`` (a parameter of one controller); or ``controller`` (which
  controller runs: a label of the scenario or a registered name).
* ``VALUES`` are separated by commas outside brackets and quotes; each is a TOML literal
  (``0.5``, ``3``, ``true``, ``"circle"``, ``[1, 1, 1]``), and a bare word that is not one is a
  string (``circle``, ``psd+gravity``). So ``plant.coulomb_friction=[1,1,1],[3,3,3]`` has two
  values.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from typing import Any

from sliding_star.scenarios import config, toml_writer
from sliding_star.scenarios.schema import ScenarioError, Table, did_you_mean

#: Tables whose keys a sweep may vary as ``TABLE.KEY``: every table of a scenario file but
#: ``[scenario]`` (the seed is ``--seeds``), ``[[controllers]]`` (``controller`` and
#: ``controllers.LABEL.PARAM``) and ``[output]`` (``--record``).
SWEEPABLE_TABLES = tuple(t for t in config.TOP_LEVEL if t not in ("scenario", "controllers", "output"))
#: The axis that chooses which controller runs.
CONTROLLER_AXIS = "controller"

_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_+\-./]*$")


@dataclass(frozen=True)
class Axis:
    """One varied key and its values, in the order given.

    Attributes
    ----------
    key : str
        ``"TABLE.KEY"``, ``"controllers.LABEL.PARAM"`` or ``"controller"``.
    values : tuple
        Parsed values (lists as tuples); at least one, no value twice.
    """

    key: str
    values: tuple[Any, ...]

    @property
    def is_controller(self) -> bool:
        """Whether this axis chooses the controller."""
        return self.key == CONTROLLER_AXIS


def split_values(text: str) -> list[str]:
    """Split ``VALUES`` at the commas that are outside brackets, braces and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    i = 0
    while i < len(text):
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 1
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
        i += 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_value(text: str, where: str) -> Any:
    """One value: a TOML literal, or a bare word taken as a string. Lists become tuples."""
    if not text:
        raise ScenarioError(f"{where}: empty value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except ValueError as exc:  # an integer of more digits than Python converts (4300)
        if not isinstance(exc, tomllib.TOMLDecodeError):
            raise ScenarioError(f"{where}: cannot read the value: {str(exc).split(':')[0]}") from None
        if not _BARE_WORD.match(text):
            raise ScenarioError(f"{where}: cannot read {text!r} as a TOML value "
                                "(numbers, true/false, \"strings\", [lists])") from None
        value = text
    return freeze(value)


def parse_param(text: str) -> Axis:
    """``"KEY=VALUES"`` (the argument of ``--param``) → :class:`Axis`.

    Raises
    ------
    ScenarioError
        On a malformed argument, a key outside the sweepable tables, an unreadable or repeated
        value (the message names the ``--param``).
    """
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--param {text!r}: expected KEY=VALUES, e.g. plant.payload=0,0.5,1")
    where = f"--param {key}"
    if key != CONTROLLER_AXIS:
        _check_key(key, where)
    texts = split_values(values)
    if key == CONTROLLER_AXIS:
        parsed = tuple(_unquote(t) for t in texts)
        if any(not p for p in parsed):
            raise ScenarioError(f"{where}: empty controller name")
    else:
        parsed = tuple(parse_value(t, f"{where}={t}") for t in texts)
    seen: list[Any] = []
    for t, v in zip(texts, parsed):
        if any(same_value(v, s) for s in seen):
            raise ScenarioError(f"{where}: value {t} given twice")
        seen.append(v)
    return Axis(key, parsed)


def _check_key(key: str, where: str) -> None:
    """Refuse a ``TABLE.KEY`` outside the sweepable tables or unknown in its table, and a
    malformed ``controllers.LABEL.PARAM``."""
    head, _, rest = key.partition(".")
    if head == "controllers":
        label, _, param = rest.rpartition(".")
        if not label or not param:
            raise ScenarioError(f"{where}: expected controllers.LABEL.PARAM")
    elif head not in SWEEPABLE_TABLES or not rest or "." in rest:
        known = list(SWEEPABLE_TABLES) + ["controllers", CONTROLLER_AXIS]
        raise ScenarioError(f"{where}: expected TABLE.KEY with TABLE one of {', '.join(SWEEPABLE_TABLES)}, "
                            f"controllers.LABEL.PARAM or controller{did_you_mean(head, known)}")
    elif isinstance(table := getattr(config, head.upper(), None), Table):  # not [reference]
        names = [k.name for k in table.keys]
        if rest not in names:
            raise ScenarioError(f"{where}: unknown key of [{head}]{did_you_mean(rest, names)}")


def _unquote(text: str) -> str:
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]
    return text


def same_value(a: Any, b: Any) -> bool:
    """Equal as the schema would see them (``1`` and ``1.0`` are the same number)."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    num = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    if num(a) and num(b):
        return float(a) == float(b)
    return type(a) is type(b) and a == b


def freeze(value: Any) -> Any:
    """Lists as tuples (hashable, immutable axis values), recursively."""
    if isinstance(value, list):
        return tuple(freeze(v) for v in value)
    if isinstance(value, dict):
        return {k: freeze(v) for k, v in value.items()}
    return value


def thaw(value: Any) -> Any:
    """Tuples as lists again (as :mod:`tomllib` gives them), recursively."""
    if isinstance(value, tuple):
        return [thaw(v) for v in value]
    if isinstance(value, dict):
        return {k: thaw(v) for k, v in value.items()}
    return value


def value_text(value: Any) -> str:
    """A cell or a label: strings as they are, everything else as a one-line TOML literal."""
    return value if isinstance(value, str) else toml_writer.literal(value)
