"""Controllers: the API (``controllers.api``) and registry (``controllers.registry``), the GPC
core (``controllers.gpc``), full-action and incremental GPC, the on-line corridor GPC, the PSD
baselines (with and without model feedforward) and gravity compensation.

Importing the package registers ``gpc``, ``gpc-incremental``, ``gpc-corridor``, ``psd``,
``psd-ff``, ``backlash-compensated`` and ``gravity`` (and the composition ``NAME+gravity``).
"""

from controllers.api import Controller, ReferenceWindow
from controllers.registry import available, factory, make, register
from controllers import backlash, corridor, gpc_controller, gravity, psd, psd_ff  # noqa: F401  (register the controllers)

__all__ = ["Controller", "ReferenceWindow", "available", "factory", "make", "register"]
