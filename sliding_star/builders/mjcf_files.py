"""Reading an MJCF file as a user gives it: one-line errors naming the file and the element, the
home configuration, and the residual of every equality constraint at it.

MuJoCo's own errors are several lines (``Error: axis too small in joint`` then ``Element name
'm1', id 0, line 13``); they become one line with the file's name in front:
``robot.xml: cannot load MJCF: axis too small in joint (element 'm1', line 13)``.

The home configuration is the keyframe named ``home`` if the file has one, else ``qpos0``; a
``home`` keyframe whose qpos does not have one value per joint coordinate is refused (MuJoCo pads
a short one with zeros without a word).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.errors import ModelError

__all__ = ["EQUALITY_KINDS", "HOME_KEY", "EqualityResidual", "compile_spec", "compile_with_home", "equality_residuals",
           "mujoco_message", "read_spec"]

#: Name of the keyframe that gives the home configuration.
HOME_KEY = "home"
#: MuJoCo's equality types by the name its MJCF gives them.
EQUALITY_KINDS = {int(mujoco.mjtEq.mjEQ_CONNECT): "connect", int(mujoco.mjtEq.mjEQ_WELD): "weld",
                  int(mujoco.mjtEq.mjEQ_JOINT): "joint", int(mujoco.mjtEq.mjEQ_TENDON): "tendon",
                  int(mujoco.mjtEq.mjEQ_FLEX): "flex"}
#: Rows MuJoCo makes per equality type (the types a loop closure may use).
EQUALITY_ROWS = {"connect": 3, "weld": 6, "joint": 1, "tendon": 1}

_ELEMENT = re.compile(r"Element(?: name '([^']*)')?(?:, id \d+)?(?: '([^']*)')?,? ?(line \d+)?")


def mujoco_message(exc: BaseException) -> str:
    """One line of a MuJoCo error: its first line and the element it names, if any."""
    lines = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    first = re.sub(r"^(XML )?Error:\s*", "", lines[0])
    for line in lines[1:]:
        match = _ELEMENT.match(line)
        if match:
            name, kind, where = match.groups()
            parts = [f"element '{name or kind}'" if (name or kind) else "", where or ""]
            return f"{first} ({', '.join(p for p in parts if p)})"
    return first


def read_spec(path: str | Path) -> mujoco.MjSpec:
    """The MjSpec of an MJCF file; ``ModelError`` (one line naming the file) if it is missing or
    MuJoCo cannot parse it."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: MJCF file not found")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
        raise ModelError(f"{path}: cannot load MJCF: {mujoco_message(exc)}") from None


def compile_spec(spec: mujoco.MjSpec, source: str | Path) -> mujoco.MjModel:
    """The compiled model of a spec; ``ModelError`` naming ``source`` and the element MuJoCo names."""
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"{source}: cannot load MJCF: {mujoco_message(exc)}") from None


def compile_with_home(spec: mujoco.MjSpec, source: str | Path) -> tuple[mujoco.MjModel, np.ndarray, str]:
    """The compiled model of a spec, its home configuration (nq,) and where home came from: the
    keyframe ``home`` (``"keyframe 'home'"``), else qpos0 (``"qpos0"``).

    Raises
    ------
    ModelError
        What ``compile_spec`` refuses, or a ``home`` keyframe whose qpos has another length than
        nq (MuJoCo's compiler pads a short one with zeros: its length is read before).
    """
    given = [np.asarray(k.qpos, dtype=float).ravel().copy() for k in spec.keys if k.name == HOME_KEY]
    model = compile_spec(spec, source)
    if not given:
        return model, np.asarray(model.qpos0, dtype=float).copy(), "qpos0"
    qpos = given[0]
    if qpos.size != model.nq:
        raise ModelError(f"{source}: keyframe '{HOME_KEY}': qpos has {qpos.size} values, the model has "
                         f"nq = {model.nq} joint coordinates (give one value per coordinate)")
    if not np.all(np.isfinite(qpos)):
        raise ModelError(f"{source}: keyframe '{HOME_KEY}': qpos must be finite numbers")
    return model, qpos, f"keyframe '{HOME_KEY}'"


@dataclass(frozen=True)
class EqualityResidual:
    """How far one equality constraint is from holding at a configuration.

    Attributes
    ----------
    name : str
        The equality's name (``#i`` if it has none).
    kind : str
        ``"connect"``, ``"weld"``, ``"joint"``, ...
    distance : float
        Largest translational residual [m] (connect, weld) or the residual of a joint equality
        [m or rad].
    angle : float
        Rotational residual of a weld [rad] (0 for the others).
    """

    name: str
    kind: str
    distance: float
    angle: float = 0.0

    @property
    def worst(self) -> float:
        """The larger of ``distance`` and ``angle`` [m or rad]."""
        return max(self.distance, self.angle)


def equality_residuals(model: mujoco.MjModel, qpos: np.ndarray) -> list[EqualityResidual]:
    """The residual of every active equality at the configuration ``qpos`` (nq,) (MuJoCo's
    ``efc_pos`` of its rows: a connect's gap, a weld's gap and turn, a joint equality's error)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_fwdPosition(model, data)
    out, row = [], 0
    for e in range(model.neq):
        if not data.eq_active[e]:
            continue
        kind = EQUALITY_KINDS.get(int(model.eq_type[e]), "equality")
        if kind not in EQUALITY_ROWS:  # a flex equality: rows of its own count (no loop closure)
            break
        n = EQUALITY_ROWS[kind]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, e) or f"#{e}"
        values = np.asarray(data.efc_pos[row: row + n], dtype=float)
        row += n
        if kind in ("connect", "weld"):
            out.append(EqualityResidual(name, kind, float(np.linalg.norm(values[:3])),
                                        float(np.linalg.norm(values[3:6])) if kind == "weld" else 0.0))
        else:
            out.append(EqualityResidual(name, kind, float(np.abs(values).max(initial=0.0))))
    return out
