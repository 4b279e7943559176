"""The compiled kernels of the controllers, if they were built.

``controllers/c/`` holds the C of the controllers, beside the Python it mirrors: ``_kernels.c``
is compiled into ``sliding_star.controllers._kernels`` (the PSD and the whole GPC step),
``_generic_kernels.c`` into ``sliding_star.controllers._generic_kernels`` (the whole GPC step of
a generic model, on the compiled generic model's C) and
``_riccati_ext.c`` / ``_qp_ext.c`` into ``sliding_star.controllers._riccati`` (the Riccati
recursion of ``riccati.py``) and ``sliding_star.controllers._qp`` (the QP of ``qp.py``) when the
package is installed (``pip install -e .``; see ``setup.py``). The model's kernels are
``sliding_star.model.compiled``. Each kernel transcribes a Python fast path that stays the
readable reference (the list is at the top of each C file); the objects that use one (the GPCs,
the PSD, the generic GPC step) fall back to the Python code, with the same results, when the
module is missing or a kernel declines a case.

The build is optional: without a working C compiler ``pip install`` still succeeds (``setup.py``
skips the extensions with a warning), and everything runs on the reference implementation.
``status_line()`` is the one line the command line prints then.

Attributes
----------
kernels : module or None
    ``sliding_star.controllers._kernels``, or None if it is not built (``missing`` then says why).
riccati_kernel, qp_kernel : module or None
    ``sliding_star.controllers._riccati`` and ``sliding_star.controllers._qp``, or None.
generic_kernels : module or None
    ``sliding_star.controllers._generic_kernels`` (the GPC step of any robot's generic model, on
    the compiled generic model), or None if it is not built or the compiled generic model is not
    available.
missing : str
    Empty if the kernels (the controllers' and the model's) are available, else the import error.
"""

from __future__ import annotations

from sliding_star.model import compiled as model_compiled

try:
    from sliding_star.controllers import _kernels as kernels
    missing = model_compiled.missing
except ImportError as exc:  # not built: no C compiler at install, or a source tree used without installing it
    kernels = None
    missing = (f"sliding_star.controllers._kernels is not built ({exc}); run pip install -e . with a C compiler "
               "to build it")
try:
    from sliding_star.controllers import _riccati as riccati_kernel
except ImportError:
    riccati_kernel = None
try:  # built where the generic model's kernel is; refuses to import where that is not available
    from sliding_star.controllers import _generic_kernels as generic_kernels
except ImportError:
    generic_kernels = None
try:
    from sliding_star.controllers import _qp as qp_kernel
except ImportError:
    qp_kernel = None

__all__ = ["COST", "available", "generic_kernels", "kernels", "missing", "qp_kernel", "riccati_kernel",
           "status_line"]

#: What running without the kernels costs, measured on the paper experiment (same machine, side
#: by side, best of 3, BLAS on one thread): real-time factor of the closed loops with GPC 1.3-1.5
#: instead of 8.0-8.1, with PSD 3.3 instead of 10.4.
COST = "the controllers and the model run on the numpy reference: GPC closed loops about 6x slower, PSD about 3x"


def available() -> bool:
    """Whether the compiled kernels (the model's and the controllers') are built and importable."""
    return kernels is not None and model_compiled.kernels is not None


def status_line() -> str:
    """One line saying that the compiled kernels are off and what that costs; "" when they are on."""
    if available():
        return ""
    which = "sliding_star.controllers._kernels" if kernels is None else "sliding_star.model._kernels"
    return f"compiled kernels are off ({which} not built): {COST}"
