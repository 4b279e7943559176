"""Controllers: the API (``controllers.api``) and registry (``controllers.registry``), the GPC
core (``controllers.gpc``), full-action and incremental GPC, the on-line corridor GPC, the PSD
baselines (with and without model feedforward) and gravity compensation.

Importing the package registers ``gpc-full`` (alias ``gpc``), ``gpc-incremental``,
``gpc-corridor``, ``psd``, ``psd-ff``, ``backlash-compensated`` and ``gravity`` (and the
composition ``NAME+gravity``). ``make`` and ``factory`` also resolve installed plug-ins and
``"package.module:factory"`` names (``controllers.plugins``).
"""

from sliding_star.controllers.api import Controller, ReferenceWindow
from sliding_star.controllers.plugins import factory, make
from sliding_star.controllers.registry import available, register
from sliding_star.controllers import backlash, corridor, gpc_controller, gravity, policy, psd, psd_ff  # noqa: F401  (register the controllers)

__all__ = ["Controller", "ReferenceWindow", "available", "factory", "make", "register"]
