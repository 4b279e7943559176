"""The compiled kernels of the fast paths, if they were built.

``sliding_star/_kernels.c`` is compiled into ``sliding_star._kernels`` when the package is
installed (``pip install -e .``; see ``setup.py``). Each kernel transcribes a Python fast path
that stays the readable reference (the list is at the top of ``_kernels.c``); the objects that
use one (``RobotModel``, ``kinematics.ForwardKinematics``, the GPCs, the PSD) fall back to the
Python code, with the same results, when the module is missing or a kernel declines a case.

Attributes
----------
kernels : module or None
    ``sliding_star._kernels``, or None if it is not built (``missing`` then says why).
missing : str
    Empty if the kernels are available, else the import error.
"""

from __future__ import annotations

try:
    from sliding_star import _kernels as kernels
    missing = ""
except ImportError as exc:  # not built: a source tree used without installing it
    kernels = None
    missing = f"sliding_star._kernels is not built ({exc}); run pip install -e . to build it"

__all__ = ["kernels", "missing"]
