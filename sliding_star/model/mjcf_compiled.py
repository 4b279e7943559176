"""The compiled generic model, if it was built and the model fits it.

``sliding_star/model/_mjcf_kernels.c`` is compiled into ``sliding_star.model._mjcf_kernels`` when
the package is installed (``setup.py``, against the headers of the mujoco wheel): the
evaluations of ``GenericModel`` that a controller and the platform sensor call every step
(``evaluate``, ``acceleration``, ``forward_configuration``), each in one C call on MuJoCo's own
functions, with the same steps, LAPACK routines, warm starts and home configuration as the
Python reference (``sliding_star.model.mjcf_model``, ``closure``; loops closed by connects, welds
or joint equalities, Phi_s' s' by the same differences where not every loop is a connect), which
stays the fallback: where the module is missing, MuJoCo's library is of another version than the
headers it was built with, or the model is outside what the kernel handles (more loop rows than
coordinates to close them, a sparse constraint Jacobian), ``compiled_model`` gives None; where a
kernel call declines (a point out of reach, input it does not expect) the reference runs it.

Attributes
----------
kernels : module or None
    ``sliding_star.model._mjcf_kernels`` with MuJoCo's functions loaded, or None (``missing``
    then says why).
missing : str
    Empty if the kernels are available, else the reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sliding_star.model.closure import (CLOSURE_TOLERANCE, JACOBIAN_STEP, MAX_NEWTON_ITERATIONS, MAX_WARM_ITERATIONS,
                                          STEP_TOLERANCE, WARM_RADIUS, _site_rows, light_position_stage)
from sliding_star.model.kinematics import FK_MISS_LIMIT
from sliding_star.model.terms import SINGULAR_GAIN, PointEvaluation

try:
    from sliding_star.model import _mjcf_kernels as _built
except ImportError as exc:  # not built: no C compiler at install, or a source tree used without installing it
    _built, _reason = None, f"sliding_star.model._mjcf_kernels is not built ({exc})"
else:
    _reason = ""

__all__ = ["compiled_model", "kernels", "library_path", "missing"]


def library_path() -> Path | None:
    """MuJoCo's shared library in the mujoco package's folder (the one its bindings loaded)."""
    folder = Path(mujoco.__file__).parent
    names = [f"libmujoco.so.{mujoco.__version__}", f"libmujoco.{mujoco.__version__}.dylib"]
    found = [folder / n for n in names if (folder / n).is_file()]
    found += sorted(folder.glob("libmujoco*.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    return found[0] if found else None


def _load() -> tuple[Any, str]:
    """The kernel module with MuJoCo's functions taken from its library, or (None, why not)."""
    if _built is None:
        return None, _reason
    path = library_path()
    if path is None:
        return None, f"MuJoCo's shared library is not in {Path(mujoco.__file__).parent}"
    try:
        _built.load(str(path))
    except ImportError as exc:  # another MuJoCo version than the headers the extension was built with
        return None, str(exc)
    return _built, ""


kernels, missing = _load()


def compiled_model(model: mujoco.MjModel, rows: np.ndarray, platform: np.ndarray, drive: np.ndarray, ne: int,
                   points: tuple[np.ndarray, np.ndarray, np.ndarray] | None, velocity_passive: bool,
                   keep: int, home: np.ndarray | None = None) -> Any | None:
    """The compiled generic model of ``model`` (``_mjcf_kernels.Model``, with its own two MjData:
    evaluations and forward kinematics), or None where the reference must run.

    Parameters
    ----------
    model : mujoco.MjModel
    rows : ndarray of int, shape (m,)
        The kept rows of MuJoCo's equality rows (``GenericModel``: not identically zero).
    platform, drive : ndarray of int
        qpos indices of the platform coordinates (k,) and of the drives (nu,).
    ne : int
        Number of equality rows MuJoCo makes.
    points : (bodies, sites, anchors) or None
        The connected points, two per ``<connect>`` (``GenericModel._connect_points``); None
        when a weld or a joint equality closes a loop (Phi_s' s' is then taken by differences,
        ``GenericModel.phi_dot_sd_difference``).
    velocity_passive : bool
        Whether MuJoCo's passive forces change with the velocity.
    keep : int
        Number of recent configurations kept for warm starts.
    home : ndarray, shape (nq,), optional
        Where a loop closure without a guess starts (default ``qpos0``).
    """
    if kernels is None or rows.size != model.nv - platform.size or mujoco.mj_isSparse(model):
        return None
    none = np.zeros(0, dtype=int)
    bodies, sites, anchors = (none, none, np.zeros((0, 3))) if points is None else points
    pairs = _site_rows(model, rows)
    first, second = (None, None) if pairs is None else pairs
    tolerances = (CLOSURE_TOLERANCE, STEP_TOLERANCE, WARM_RADIUS, SINGULAR_GAIN, FK_MISS_LIMIT, JACOBIAN_STEP)
    return kernels.Model(model, mujoco.MjData(model), mujoco.MjData(model), PointEvaluation, rows, platform, drive,
                         bodies, sites, np.asarray(anchors, dtype=float).reshape(-1, 3), model.body_rootid[bodies],
                         first, second, ne, light_position_stage(model), velocity_passive, tolerances,
                         (MAX_NEWTON_ITERATIONS, MAX_WARM_ITERATIONS, keep),
                         np.array(model.qpos0 if home is None else home, dtype=float))
