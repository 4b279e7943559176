"""The compiled kernels of the model's fast path, if they were built.

``sliding_star/model/_kernels.c`` is compiled into ``sliding_star.model._kernels`` when the
package is installed (``pip install -e .``; see ``setup.py``): Sliding Star's model (2)-(6) in
closed form and its platform sensor. Each kernel transcribes a Python fast path that stays the
readable reference (``RobotModel``, ``kinematics.ForwardKinematics``), which runs, with the same
results, when the module is missing or a kernel declines a case.

Attributes
----------
kernels : module or None
    ``sliding_star.model._kernels``, or None if it is not built (``missing`` then says why).
missing : str
    Empty if the kernels are available, else the import error.
"""

from __future__ import annotations

try:
    from sliding_star.model import _kernels as kernels
    missing = ""
except ImportError as exc:  # not built: no C compiler at install, or a source tree used without installing it
    kernels = None
    missing = f"sliding_star.model._kernels is not built ({exc}); run pip install -e . with a C compiler to build it"

__all__ = ["kernels", "missing"]
