"""Writing TOML: whole documents and one-line values, both with tomli-w.

:func:`dumps` writes a document (the resolved ``scenario.toml`` of a run) exactly as tomli-w
does; :func:`literal` writes one value on one line (a cell of ``sweep.csv``, a default in
``docs/scenarios.md``, a value in a message), with tomli-w writing every scalar and every key
and the arrays and inline tables kept on the line. Floats are written with ``repr`` (exact),
strings as UTF-8 basic strings, so that :mod:`tomllib` reads back what was written.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import tomli_w

__all__ = ["dumps", "literal"]


def dumps(document: Mapping[str, Any], comment: str = "") -> str:
    """A TOML document.

    Parameters
    ----------
    document : mapping
        Tables (mappings), arrays of tables (lists of mappings) and values, as :mod:`tomllib`
        reads them; tuples are written as arrays.
    comment : str
        Text of a comment line put first (none if empty; one line, no newline).

    Returns
    -------
    str
        The document, ending with a newline.
    """
    head = f"# {comment}\n\n" if comment else ""
    return head + tomli_w.dumps(document)


def literal(value: Any) -> str:
    """One value as a TOML literal on one line: ``0.5``, ``true``, ``"circle"``, ``[1.0, 2.0]``,
    ``{ a = 1 }``.

    Raises
    ------
    TypeError
        If the value has no TOML form (``None``, an object).
    """
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(literal(v) for v in value) + "]"
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {literal(v)}" for k, v in value.items()) + " }"
    line = tomli_w.dumps({"v": value})  # "v = <literal>\n"
    return line[len("v = "):-1]


def _key(name: str) -> str:
    """A key as TOML writes it (bare where it can be, else quoted)."""
    line = tomli_w.dumps({name: 0})  # "<key> = 0\n"
    return line[: -len(" = 0\n")]
