"""The controller API: one small protocol, a reference window type and a registry.

A controller is reset with the nominal ``RobotModel`` and the sampling period Ts, then maps
(step index k, measurement at k, reference window w(k+1 ... k+N)) to the three drive forces
u(k) [N], held by the plant over [k Ts, (k+1) Ts). Controllers see only what the sensors give
(``sliding_star.plant.Measurement``: drive encoders and the platform position computed from
them), never the plant's internal state.

A user's controller plugs in by implementing ``reset`` and ``control`` (and ``horizon``) and
registering a factory::

    from controllers import register

    @register("my-pd")
    def make_my_pd(kp: float = 1e4, kd: float = 200.0):
        return MyPD(kp, kd)

Drive faults (optional): a controller that also has ``notify_fault(drive, kind)`` is told by the
runner, at the sampling instant a drive fails, which drive (1..3) and how (``"zero"``: its force
dropped to zero; ``"stuck"``: its force froze). Use ``notify_fault(controller, drive, kind)``
below to call it; controllers without the method simply run on, unaware.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from sliding_star.errors import ParameterError
from sliding_star.model import RobotModel
from sliding_star.plant import Measurement


@dataclass(frozen=True, slots=True)
class ReferenceWindow:
    """Desired values over a controller's horizon: samples k+1 ... k+N.

    Attributes
    ----------
    position : ndarray, shape (N, 2)
        w(k+1) ... w(k+N), platform positions [m].
    velocity : ndarray, shape (N, 2)
        Desired velocities [m/s].
    acceleration : ndarray, shape (N, 2)
        Desired accelerations [m/s^2].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __len__(self) -> int:
        return int(self.position.shape[0])


@runtime_checkable
class Controller(Protocol):
    """What every controller implements.

    Attributes
    ----------
    horizon : int
        Number N of future reference samples the controller wants in each window (>= 1).
    """

    horizon: int

    def reset(self, model: RobotModel, ts: float) -> None:
        """Prepare a run with the nominal model and the sampling period Ts [s]."""

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive forces u(k) (3,) [N] from the measurement at step k and w(k+1 ... k+N)."""


#: Kinds of drive fault a controller can be told about.
FAULT_KINDS = ("zero", "stuck")


@runtime_checkable
class FaultAware(Protocol):
    """Optional extension of ``Controller``: being told of a drive fault."""

    def notify_fault(self, drive: int, kind: str) -> None:
        """Drive ``drive`` (1..3) has failed in the way ``kind`` (one of ``FAULT_KINDS``)."""


def notify_fault(controller: object, drive: int, kind: str) -> bool:
    """Tell ``controller`` of a drive fault if it has ``notify_fault``; return whether it had.

    Raises
    ------
    ParameterError
        If ``drive`` is not 1, 2 or 3 or ``kind`` not one of ``FAULT_KINDS``.
    """
    if isinstance(drive, bool) or drive not in (1, 2, 3):
        raise ParameterError(f"faulty drive must be 1, 2 or 3, got {drive!r}")
    if kind not in FAULT_KINDS:
        raise ParameterError(f"fault kind must be one of {FAULT_KINDS}, got {kind!r}")
    method = getattr(controller, "notify_fault", None)
    if not callable(method):
        return False
    method(drive, kind)
    return True


Factory = Callable[..., Controller]
_REGISTRY: dict[str, Factory] = {}


def register(name: str) -> Callable[[Factory], Factory]:
    """Decorator registering a controller factory under ``name`` (lower case, no '+')."""
    if not name or "+" in name or name != name.lower():
        raise ParameterError(f"controller name must be lower case without '+', got {name!r}")

    def deco(factory: Factory) -> Factory:
        _REGISTRY[name] = factory
        return factory

    return deco


def available() -> list[str]:
    """Names of the registered controllers (a '+gravity' suffix composes gravity compensation)."""
    return sorted(_REGISTRY)


def factory(name: str) -> Factory:
    """The factory registered for ``name`` (the part before any ``+gravity``).

    Raises
    ------
    ParameterError
        Unknown name (with a did-you-mean) or an unknown composition.
    """
    base, plus, extra = name.partition("+")
    if plus and extra != "gravity":
        raise ParameterError(f"unknown controller composition {name!r}: only 'NAME+gravity' is defined")
    if base not in _REGISTRY:
        close = difflib.get_close_matches(base, available(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"unknown controller {base!r}{hint}; known: {', '.join(available())}")
    return _REGISTRY[base]


def make(name: str, **params: Any) -> Controller:
    """Make a controller by name.

    ``"NAME+gravity"`` wraps controller NAME with gravity compensation (``GravityCompensated``).

    Parameters
    ----------
    name : str
        Registered name, optionally with ``+gravity``.
    **params
        Parameters of the controller's factory.

    Raises
    ------
    ParameterError
        Unknown name (with a did-you-mean) or parameters the factory does not take.
    """
    make_one = factory(name)
    try:
        ctrl = make_one(**params)
    except TypeError as exc:
        raise ParameterError(f"controller {name!r}: {exc}") from None
    if name.endswith("+gravity"):
        from controllers.gravity import GravityCompensated

        ctrl = GravityCompensated(ctrl)
    return ctrl
