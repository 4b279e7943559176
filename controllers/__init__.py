"""Controllers: the API (``api``) and registry (``registry``), the GPC core (``gpc``), full-action
and incremental GPC, the on-line corridor GPC, the PSD baselines (with and without model
feedforward), gravity compensation and a policy (any callable from observation to action) as a
controller; their compiled C in ``c/`` (``compiled``) and its standalone export (``export``).

Importing the package (``sliding_star.controllers``) registers ``gpc-full`` (alias ``gpc``),
``gpc-incremental``, ``gpc-corridor``, ``psd``, ``psd-ff``, ``backlash-compensated``, ``gravity``
and ``policy`` (and the composition ``NAME+gravity``). ``make`` and ``factory`` also resolve installed plug-ins and
``"package.module:factory"`` names (``controllers.plugins``).
"""

from sliding_star.controllers.api import Controller, ReferenceWindow
from sliding_star.controllers.plugins import factory, make
from sliding_star.controllers.registry import available, register
from sliding_star.controllers import backlash, corridor, gpc_controller, gravity, policy, psd, psd_ff  # noqa: F401  (register the controllers)

__all__ = ["Controller", "ReferenceWindow", "available", "factory", "make", "register"]
