"""Controllers from anywhere: registered names, installed plug-ins, and ``module:factory`` names.

A controller name (in ``controllers.make``, scenario files, sweeps) is resolved in this order:

1. ``"package.module:factory"`` (a colon): ``factory`` in that module, called with the entry's
   parameters as keywords. The module is imported from ``sys.path`` (installed packages,
   ``PYTHONPATH``); if it is not found there and a base folder is given (a scenario file's
   folder), it is imported from that folder: ``package/module.py`` or ``module.py`` beside the
   scenario file. The folder is on ``sys.path`` only while the module is imported.
2. A name registered in this process (``controllers.registry.register``; the built-ins).
3. An entry point of the group ``sliding_star.controllers`` of an installed distribution: the
   entry point's name is the controller's name, its object the factory, e.g. in the plug-in's
   ``pyproject.toml``::

       [project.entry-points."sliding_star.controllers"]
       my-pd = "my_package.pd:make_pd"

Any of them may end in ``+gravity`` (``controllers.gravity.GravityCompensated`` around it).

Parameters of a factory are read from its signature (names, defaults); their meaning, units and
ranges from its numpydoc docstring: a ``Parameters`` section, or a first line saying
"parameters as in ``SomeClass``" where ``SomeClass`` (in the factory's module) documents them in
its ``Attributes`` section, as the built-ins do.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
import inspect
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sliding_star.controllers.api import Controller
from sliding_star.controllers import registry
from sliding_star.errors import ParameterError

__all__ = ["ENTRY_POINT_GROUP", "ControllerInfo", "ParameterInfo", "catalogue", "canonical", "describe",
           "entry_points", "factory", "make", "parameter_docs"]

#: The entry-point group installed plug-ins declare their controller factories in.
ENTRY_POINT_GROUP = "sliding_star.controllers"


def entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    """The controller entry points of every installed distribution, by name (lower case)."""
    return {ep.name.lower(): ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _import(module: str) -> Any:
    """``importlib.import_module``, with any error of the module's own code as one line."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError:
        raise
    except Exception as exc:  # the user's module itself is broken: say where, in one line
        raise ParameterError(f"importing controller module {module!r} raised {type(exc).__name__}: {exc}") from None


def _import_module(module: str, base: Path | None) -> Any:
    """Import ``module`` from ``sys.path``, else from the folder ``base`` (only during the import)."""
    try:
        return _import(module)
    except ModuleNotFoundError as exc:
        if base is None or not (exc.name == module or module.startswith(f"{exc.name}.")):
            raise ParameterError(f"controller module {module!r} not found on sys.path ({exc})") from None
    folder = str(Path(base).resolve())
    sys.path.insert(0, folder)
    try:
        return _import(module)
    except ModuleNotFoundError as exc:
        raise ParameterError(f"controller module {module!r} not found on sys.path nor in {folder} "
                             f"({exc})") from None
    finally:
        sys.path.remove(folder)


def _module_factory(spec: str, base: Path | None) -> registry.Factory:
    """The factory named by ``"package.module:factory"``."""
    module, _, attr = spec.partition(":")
    if not module or not attr or not all(p.isidentifier() for p in module.split(".") + attr.split(".")):
        raise ParameterError(f"controller {spec!r}: expected 'package.module:factory' (Python names)")
    obj: Any = _import_module(module, base)
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ParameterError(f"controller {spec!r}: module {module!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ParameterError(f"controller {spec!r}: {attr!r} is not callable")
    return obj


def _base_name(name: str) -> str:
    if not isinstance(name, str) or not name:
        raise ParameterError(f"controller name must be a non-empty string, got {name!r}")
    return name.partition("+")[0]


def canonical(name: str) -> str:
    """The one name of a controller: aliases replaced by the registered name (``"gpc"`` ->
    ``"gpc-full"``), the rest (module names, entry points, ``+gravity``) unchanged."""
    base, plus, extra = name.partition("+")
    return registry.canonical(base) + plus + extra


def factory(name: str, base: Path | str | None = None) -> registry.Factory:
    """The factory of a controller name (the part before any ``+gravity``).

    Parameters
    ----------
    name : str
        ``"package.module:factory"``, a registered name or alias, or an entry point's name.
    base : Path, optional
        Folder a ``module:factory`` module is also looked for in (a scenario file's folder).

    Raises
    ------
    ParameterError
        Unknown name (with a did-you-mean), a module or factory not found, or an entry point
        that fails to load.
    """
    head = _base_name(name)
    registry.split(name)  # an unknown composition fails here
    if ":" in head:
        return _module_factory(head, Path(base) if base is not None else None)
    if registry.is_registered(head):
        return registry.factory(head)
    plugins = entry_points()
    if head in plugins:
        try:
            return plugins[head].load()
        except Exception as exc:  # a broken plug-in: say which and why, in one line
            raise ParameterError(f"controller {head!r}: entry point {plugins[head].value!r} failed to load: "
                                 f"{type(exc).__name__}: {exc}") from None
    known = registry.available() + sorted(plugins)
    close = difflib.get_close_matches(head, known + registry.aliases(), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ParameterError(f"unknown controller {head!r}{hint}; known: {', '.join(known)}, "
                         "or 'package.module:factory'")


def make(name: str, base: Path | str | None = None, **params: Any) -> Controller:
    """Make a controller by any name ``factory`` resolves, with its parameters as keywords.

    Raises
    ------
    ParameterError
        As ``factory``, or parameters the factory does not take.
    """
    make_one = factory(name, base)
    _, wrapper = registry.split(name)
    try:
        ctrl = make_one(**params)
    except TypeError as exc:
        raise ParameterError(f"controller {name!r}: {exc}") from None
    return wrapper(ctrl) if wrapper is not None else ctrl


@dataclass(frozen=True)
class ParameterInfo:
    """One parameter of a controller factory.

    Attributes
    ----------
    name : str
    default : Any
        The default value (``inspect.Parameter.empty`` rendered as None with ``required``).
    required : bool
    doc : str
        Type, meaning, unit and range as the docstring states them ("" if undocumented).
    """

    name: str
    default: Any
    required: bool
    doc: str


@dataclass(frozen=True)
class ControllerInfo:
    """A controller as ``sliding-star controllers`` lists it.

    Attributes
    ----------
    name : str
        The name a scenario file takes.
    aliases : tuple of str
        Other names of the same controller.
    source : str
        ``"built-in (module)"``, ``"registered (module)"`` or ``"entry point dist==version (value)"``.
    summary : str
        First line of the factory's docstring.
    parameters : tuple of ParameterInfo
    error : str
        Why an entry point could not be loaded ("" when it could).
    """

    name: str
    aliases: tuple[str, ...]
    source: str
    summary: str
    parameters: tuple[ParameterInfo, ...]
    error: str = ""


_SECTION = re.compile(r"^\s*(Parameters|Attributes)\s*\n\s*-{3,}\s*\n(.*?)(?:\n\s*\n\s*\w[\w ]*\n\s*-{3,}|\Z)", re.S | re.M)
_AS_IN = re.compile(r"as\s+in\s+``(\w+)``", re.I)


def _numpydoc_entries(doc: str) -> dict[str, str]:
    """``{name: "type: description"}`` from the Parameters/Attributes section of a docstring
    (names listed together, ``kp, ki : float``, share the entry)."""
    match = _SECTION.search(inspect.cleandoc(doc or ""))
    if not match:
        return {}
    kinds: dict[str, str] = {}
    texts: dict[str, list[str]] = {}
    names: list[str] = []
    for line in match.group(2).splitlines():
        if line and not line[0].isspace() and ":" in line:
            head, _, kind = line.partition(":")
            names = [n.strip() for n in head.split(",")]
            for n in names:
                kinds[n], texts[n] = kind.strip(), []
        elif line.strip():
            for n in names:
                texts[n].append(line.strip())
    return {n: "; ".join(part for part in (kinds[n], " ".join(texts[n])) if part) for n in kinds}


def parameter_docs(make_one: registry.Factory) -> tuple[ParameterInfo, ...]:
    """The parameters of a factory: names and defaults from its signature, documentation from
    its docstring (or the class its docstring says the parameters are "as in")."""
    doc = inspect.getdoc(make_one) or ""
    entries = _numpydoc_entries(doc)
    ref = _AS_IN.search(doc)
    if ref:
        target = getattr(sys.modules.get(getattr(make_one, "__module__", ""), None), ref.group(1), None)
        entries = {**_numpydoc_entries(inspect.getdoc(target) or ""), **entries}
    try:
        sig = inspect.signature(make_one)
    except (TypeError, ValueError):
        return ()
    out = []
    for p in sig.parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        required = p.default is p.empty
        out.append(ParameterInfo(p.name, None if required else p.default, required, entries.get(p.name, "")))
    return tuple(out)


def _info(name: str, make_one: registry.Factory, source: str, aliases: tuple[str, ...] = ()) -> ControllerInfo:
    summary = (inspect.getdoc(make_one) or "").split("\n\n")[0].replace("\n", " ")
    return ControllerInfo(name, aliases, source, summary, parameter_docs(make_one))


def describe(name: str, base: Path | str | None = None) -> ControllerInfo:
    """A ``ControllerInfo`` of any name ``factory`` resolves (e.g. ``"package.module:factory"``,
    whose source is the module's file).

    Raises
    ------
    ParameterError
        As ``factory``.
    """
    head = _base_name(name)
    for info in catalogue():
        if head == info.name or head in info.aliases:
            return info
    make_one = factory(head, base)
    module = sys.modules.get(getattr(make_one, "__module__", ""), None)
    where = getattr(module, "__file__", None) or "?"
    return _info(head, make_one, f"module {head.partition(':')[0]} ({where})")


def catalogue() -> list[ControllerInfo]:
    """Every controller this process can make by name: the registered ones (built-in or
    registered by an imported module), then the installed entry points (a plug-in that fails
    to load is listed with the reason)."""
    out = []
    for name in registry.available():
        make_one = registry.factory(name)
        module = getattr(make_one, "__module__", "?")
        kind = "built-in" if module.startswith("sliding_star.controllers.") else "registered"
        out.append(_info(name, make_one, f"{kind} ({module})", registry.aliases_of(name)))
    for name, ep in sorted(entry_points().items()):
        if registry.is_registered(name):
            continue  # a registered name wins over an entry point of the same name
        dist = f"{ep.dist.name}=={ep.dist.version}" if ep.dist is not None else "?"
        source = f"entry point of {dist} ({ep.value})"
        try:
            out.append(_info(name, ep.load(), source))
        except Exception as exc:  # listed, not fatal: the listing shows every plug-in
            out.append(ControllerInfo(name, (), source, "", (), f"{type(exc).__name__}: {exc}"))
    return out
