"""The compiled kernels of the fast paths, if they were built.

``sliding_star/_kernels.c`` is compiled into ``sliding_star._kernels`` when the package is
installed (``pip install -e .``; see ``setup.py``). Each kernel transcribes a Python fast path
that stays the readable reference (the list is at the top of ``_kernels.c``); the objects that
use one (``RobotModel``, ``kinematics.ForwardKinematics``, the GPCs, the PSD) fall back to the
Python code, with the same results, when the module is missing or a kernel declines a case.

The build is optional: without a working C compiler ``pip install`` still succeeds (``setup.py``
skips the extensions with a warning), and everything runs on the reference implementation.
``status_line()`` is the one line the command line prints then.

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
except ImportError as exc:  # not built: no C compiler at install, or a source tree used without installing it
    kernels = None
    missing = f"sliding_star._kernels is not built ({exc}); run pip install -e . with a C compiler to build it"

__all__ = ["COST", "available", "kernels", "missing", "status_line"]

#: What running without the kernels costs, measured on the paper experiment (same machine, side
#: by side, best of 3, BLAS on one thread): real-time factor of the closed loops with GPC 1.3-1.5
#: instead of 8.0-8.1, with PSD 3.3 instead of 10.4.
COST = "the controllers and the model run on the numpy reference: GPC closed loops about 6x slower, PSD about 3x"


def available() -> bool:
    """Whether the compiled kernels are built and importable."""
    return kernels is not None


def status_line() -> str:
    """One line saying that the compiled kernels are off and what that costs; "" when they are on."""
    if kernels is not None:
        return ""
    return f"compiled kernels are off (sliding_star._kernels not built): {COST}"
