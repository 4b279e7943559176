"""Controllers: the API (``controllers.api``) and registry (``controllers.registry``), the GPC
core (``controllers.gpc``), full-action and incremental GPC, the PSD baseline and gravity
compensation.

Importing the package registers ``gpc``, ``gpc-incremental``, ``psd``, ``psd-ff`` and ``gravity`` (and the
composition ``NAME+gravity``).
"""

from controllers.api import Controller, ReferenceWindow
from controllers.registry import available, factory, make, register
from controllers import backlash, gpc_controller, gravity, psd, psd_ff  # noqa: F401  (register the controllers)

__all__ = ["Controller", "ReferenceWindow", "available", "factory", "make", "register"]
