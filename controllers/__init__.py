"""Controllers: the API and registry (``controllers.base``), the GPC core (``controllers.gpc``),
full-action and incremental GPC, the PSD baseline and gravity compensation.

Importing the package registers ``gpc``, ``gpc-incremental``, ``psd`` and ``gravity``.
"""

from controllers.base import Controller, ReferenceWindow, available, factory, make, register
from controllers import gpc_full, gpc_incremental, gravity, psd  # noqa: F401  (register the controllers)

__all__ = ["Controller", "ReferenceWindow", "available", "make", "register"]
