"""The controller API: one small protocol, the reference window, and the checks every controller shares.

The bottom module of ``controllers``: it imports nothing from the package.

A controller is reset with the nominal ``RobotModel`` and the sampling period Ts, then maps
(step index k, measurement at k, reference window w(k+1 ... k+N)) to the three drive forces
u(k) [N], held by the plant over [k Ts, (k+1) Ts). Controllers see only what the sensors give
(``sliding_star.plant.Measurement``: drive encoders and the platform position computed from
them), never the plant's internal state.

A user's controller plugs in by implementing ``reset`` and ``control`` (and ``horizon``) and
registering a factory (``controllers.registry``)::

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

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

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
    lower, upper : ndarray, shape (N, 2), optional
        A corridor r_a <= y <= r_b around the desired positions over the same samples [m]
        (None: no corridor; a corridor controller keeps its predictions inside).
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None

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


__all__ = ["BACKENDS", "Controller", "FAULT_KINDS", "ReferenceWindow", "check_backend", "check_ts", "notify_fault",
           "window_positions"]

#: Kinds of drive fault a controller can be told about.
FAULT_KINDS = ("zero", "stuck")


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


def check_ts(ts: float) -> float:
    """Validate a sampling period Ts [s] (finite, > 0) and return it as float."""
    if isinstance(ts, bool) or not isinstance(ts, (int, float, np.floating)) or not (np.isfinite(ts) and ts > 0):
        raise ParameterError(f"sampling period Ts must be a number of seconds in (0, inf), got {ts!r}")
    return float(ts)


def window_positions(reference: ReferenceWindow, n: int) -> np.ndarray:
    """w(k+1) ... w(k+N) (N, 2) from a window, holding the last sample if the window is shorter."""
    w = np.asarray(reference.position, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 1:
        raise ParameterError(f"reference window positions must have shape (N, 2), got {w.shape}")
    if w.shape[0] >= n:
        return w[:n]
    return np.vstack([w, np.repeat(w[-1:], n - w.shape[0], axis=0)])


#: Implementations a built-in controller can run on: ``"reference"`` (the equations as the paper
#: states them, in numpy/SciPy), ``"compiled"`` (``sliding_star._kernels``, the same forces to
#: 1e-9) and ``"auto"`` (compiled where the kernels are built and the configuration allows it).
BACKENDS = ("auto", "reference", "compiled")


def check_backend(backend: str) -> str:
    """Validate a ``backend`` option (one of ``BACKENDS``) and return it."""
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return backend
