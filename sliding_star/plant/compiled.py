"""The plant's control period in one C call, if it was built and the plant fits it.

``sliding_star/plant/_plant_kernels.c`` is compiled into ``sliding_star.plant._plant_kernels``
when the package is installed (``setup.py``, against the headers of the mujoco wheel, as the
compiled generic model): ``Stepper.step`` saturates the drive inputs, applies drive faults, and
runs the period's physics steps (MuJoCo's ``mj_step``, then ``mj_kinematics`` and the loop
closure at each new state), the same operations in the same order as the Python loop of
``Plant.step``, so the states and the loop closure agree to the bit. The Python loop stays the
fallback: where the module is missing (no C compiler, ``SLIDING_STAR_NO_EXTENSIONS=1``), MuJoCo's
library is of another version than the headers it was built with, ``stepper`` gives None (a
loop that is not a ``<connect>`` between two sites is measured from MuJoCo's equality rows, as
``LoopGauge`` does, in C too); the plant also keeps the Python loop
while Dahl or LuGre friction is on (updated in Python at every physics step). MuJoCo's fatal errors
(``mju_error``: an arena too small for the model) inside the C call raise ``mujoco.FatalError``
with MuJoCo's message, as the bindings' ``mj_step`` of the Python loop does (``_mjcf_api.h``:
``guarded``); ``Plant.step`` reports either as a one-line ``NumericalError``.

Attributes
----------
kernels : module or None
    ``sliding_star.plant._plant_kernels`` with MuJoCo's functions loaded, or None (``missing``
    then says why).
missing : str
    Empty if the kernel is available, else the reason.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from sliding_star.model.mjcf_compiled import library_path

try:
    from sliding_star.plant import _plant_kernels as _built
except ImportError as exc:  # not built: no C compiler at install, or a source tree used without installing it
    _built, _reason = None, f"sliding_star.plant._plant_kernels is not built ({exc})"
else:
    _reason = ""

__all__ = ["kernels", "missing", "stepper"]


def _load() -> tuple[Any, str]:
    """The kernel module with MuJoCo's functions taken from its library, or (None, why not)."""
    if _built is None:
        return None, _reason
    path = library_path()
    if path is None:
        return None, "MuJoCo's shared library is not in the mujoco package's folder"
    try:
        _built.load(str(path))
    except ImportError as exc:  # another MuJoCo version than the headers the extension was built with
        return None, str(exc)
    return _built, ""


kernels, missing = _load()


def stepper(model: mujoco.MjModel, data: mujoco.MjData, n_sub: int, pairs: list[tuple[int, int]] | None,
            limit: np.ndarray, rows: list[tuple[int, int, int]] | None = None) -> Any | None:
    """The compiled control period of a plant (``_plant_kernels.Stepper``), or None where the
    Python loop must run.

    Parameters
    ----------
    model : mujoco.MjModel
    data : mujoco.MjData
        The plant's data (stepped in place).
    n_sub : int
        Physics steps per control period.
    pairs : list of (int, int) or None
        The two site ids of each loop's ``<connect>`` (``LoopGauge``'s fast path), or None when
        some loop is closed otherwise.
    limit : ndarray, shape (nu,)
        The drive limits [N or N m].
    rows : list of (int, int, int), optional
        Each loop's first row, number of rows and equality type among MuJoCo's equality rows
        (``LoopGauge.rows``): the loop gap where ``pairs`` is None. Neither: None.
    """
    if kernels is None or (pairs is None and rows is None):
        return None
    limit = np.asarray(limit, dtype=float)
    if pairs is None:
        none = np.zeros(0, dtype=np.intc)
        table = np.array(rows, dtype=np.intc).reshape(-1, 3)
        return kernels.Stepper(model, data, int(n_sub), none, none, limit, table)
    site_a = np.array([a for a, _ in pairs], dtype=np.intc)
    site_b = np.array([b for _, b in pairs], dtype=np.intc)
    return kernels.Stepper(model, data, int(n_sub), site_a, site_b, limit)
