"""Controllers: the API (``controllers.api``) and registry (``controllers.registry``), the GPC
core (``controllers.gpc``), full-action and incremental GPC, the PSD baseline and gravity
compensation.

Importing the package registers ``gpc-full`` (alias ``gpc``), ``gpc-incremental``, ``psd`` and
``gravity`` (and the composition ``NAME+gravity``). ``make`` and ``factory`` also resolve
installed plug-ins and ``"package.module:factory"`` names (``controllers.plugins``).
"""

from controllers.api import Controller, ReferenceWindow
from controllers.plugins import factory, make
from controllers.registry import available, register
from controllers import gpc_controller, gravity, psd  # noqa: F401  (register the controllers)

__all__ = ["Controller", "ReferenceWindow", "available", "factory", "make", "register"]
