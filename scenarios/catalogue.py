"""What this installation has: the versions behind a run, every controller it can make and
every robot it can run.

``sliding-star --version`` prints ``version_text()``; ``sliding-star controllers`` prints
``controllers_text()`` (or ``controllers_json()`` with ``--format json``); ``sliding-star
robots`` prints ``robots_text()`` (or ``robots_json()``).
"""

from __future__ import annotations

import importlib.metadata
import json
from typing import Any

from sliding_star.controllers import plugins
from sliding_star.robots import registry
from sliding_star.scenarios.config import Scenario
from sliding_star.controllers import compiled
__all__ = ["controllers_json", "controllers_records", "controllers_text", "robots_json", "robots_records",
           "robots_text", "version_text", "versions"]


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def versions() -> dict[str, str]:
    """Versions of the project, MuJoCo and Rerun, and whether the compiled kernels are built."""
    return {"sliding-star": _version("sliding-star"), "mujoco": _version("mujoco"),
            "rerun-sdk": _version("rerun-sdk"),
            "compiled kernels": "on" if compiled.available() else "off"}


def version_text() -> str:
    """``sliding-star 0.1.0 (MuJoCo 4.0.0, Rerun 0.41.0, compiled kernels on)``."""
    v = versions()
    return (f"sliding-star {v['sliding-star']} (MuJoCo {v['mujoco']}, Rerun {v['rerun-sdk']}, "
            f"compiled kernels {v['compiled kernels']})")


def _default_text(p: plugins.ParameterInfo) -> str:
    return "(required)" if p.required else "none" if p.default is None else repr(p.default)


def infos(scenario: Scenario | None = None) -> list[plugins.ControllerInfo]:
    """Every registered and installed controller, then those only ``scenario`` names (its
    ``package.module:factory`` controllers)."""
    out = plugins.catalogue()
    known = {i.name for i in out} | {a for i in out for a in i.aliases}
    for entry in scenario.controllers if scenario is not None else ():
        head = entry["name"].partition("+")[0]
        if head not in known:
            out.append(plugins.describe(head, base=scenario.path.parent))
            known.add(head)
    return out


def controllers_records(scenario: Scenario | None = None) -> list[dict[str, Any]]:
    """Every controller (``infos``) as a JSON-ready dict: name, aliases, source, summary,
    parameters, error."""
    out = []
    for info in infos(scenario):
        params = [{"name": p.name, "default": p.default if not p.required else None, "required": p.required,
                   "doc": p.doc} for p in info.parameters]
        out.append({"name": info.name, "aliases": list(info.aliases), "source": info.source,
                    "summary": info.summary, "parameters": params, "error": info.error})
    return out


def controllers_json(scenario: Scenario | None = None) -> str:
    """``controllers_records()`` as JSON text (defaults that are not JSON types as their repr)."""
    return json.dumps(controllers_records(scenario), indent=2, default=repr)


def controllers_text(scenario: Scenario | None = None) -> str:
    """A listing for people: per controller its name, source and each parameter's default and
    documentation (type, meaning, unit, range)."""
    lines = []
    for info in infos(scenario):
        alias = f" (alias {', '.join(info.aliases)})" if info.aliases else ""
        lines.append(f"{info.name}{alias}  [{info.source}]")
        if info.summary:
            lines.append(f"    {info.summary}")
        if info.error:
            lines.append(f"    cannot be loaded: {info.error}")
        width = max([len(p.name) for p in info.parameters] + [4])
        for p in info.parameters:
            lines.append(f"    {p.name.ljust(width)}  = {_default_text(p):<10}  {p.doc}".rstrip())
        lines.append("")
    lines.append("Also: 'package.module:factory' (a factory in your own module, imported from sys.path or "
                 "beside the scenario file); 'NAME+gravity' adds gravity compensation.")
    return "\n".join(lines)


def robots_records() -> list[dict[str, Any]]:
    """Every robot a scenario can name (``[plant].robot``), from the robot registry, as a
    JSON-ready dict: name, drives, dof, description, outputs, output_units, drive_units, drive_kind,
    default_scenario and the ``[plant]`` keys it takes."""
    return [{k: v for k, v in r.as_dict().items() if k != "output_names"} for r in registry.robots()]


def robots_json() -> str:
    """``robots_records()`` as JSON text."""
    return json.dumps(robots_records(), indent=2)


def robots_text() -> str:
    """A table for people: name, drives, DOF, platform coordinates, drive unit, default scenario,
    description; then the ``[plant]`` keys only some robots take."""
    records = robots_records()
    rows = [(r["name"], str(r["drives"]), str(r["dof"]), ", ".join(r["outputs"]), "/".join(sorted(set(r["drive_units"]))),
             r["default_scenario"], r["description"]) for r in records]
    head = ("robot", "drives", "dof", "outputs", "drive", "scenario", "description")
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(head[:-1])]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)) + "  " + cells[-1]  # noqa: E731
    every = set.intersection(*(set(r["plant_keys"]) for r in records))
    own = [f"  {r['name']}: " + ", ".join(k for k in r["plant_keys"] if k not in every) for r in records]
    return "\n".join([line(head)] + [line(row) for row in rows]
                     + ["", "A scenario names one with [plant] robot = \"NAME\" (default sliding_star). Every [plant] key "
                        "applies to every robot, in its units (N m and rad on rotary drives), but these:"] + own)
