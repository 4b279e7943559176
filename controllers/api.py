"""The controller API: one small protocol, the reference window, and the checks every controller shares.

The bottom module of ``controllers``: it imports nothing from the package.

A controller is reset with the nominal model and the sampling period Ts, then maps (step index
k, measurement at k, reference window w(k+1 ... k+N)) to the nu drive inputs u(k) [N or N m],
held by the plant over [k Ts, (k+1) Ts). The nominal model is a ``sliding_star.model.protocol.Model``:
Sliding Star's closed form (``sliding_star.model.closed_form.RobotModel``: k = 2 platform
coordinates, nu = 3 drives) or the model of any robot of the family
(``sliding_star.model.mjcf_model.GenericModel``: k platform coordinates (x, z) or (x, z, phi),
nu drives); a controller uses the protocol only. Controllers see only what the sensors give
(``sliding_star.plant.plant.Measurement``: drive encoders and the platform position computed from
them), never the plant's internal state.

A user's controller plugs in by implementing ``reset`` and ``control`` (and ``horizon``) and
naming its factory: ``"package.module:factory"`` in a scenario file, an entry point of the group
``sliding_star.controllers``, or ``controllers.registry.register`` (``controllers.plugins``)::

    def make_my_pd(kp: float = 1e4, kd: float = 200.0):
        return MyPD(kp, kd)

The contract a run keeps (``scenarios.runner``):

- The factory is called and ``reset`` is called exactly once per run, before the first step,
  with the nominal model and Ts; an exception there is bad input (one line, nothing written).
- ``control`` is called for k = 0, 1, ..., K-1 in order. The window holds w(k+1) ... w(k+N):
  ``reference.position[0]`` is w(k+1), the sample *after* the one the measurement is taken at
  (``ReferenceWindow.sample``); past the end of the reference its last sample is held. The
  window's arrays are read-only views: copy before changing them. The runner checks every
  reference sample against the nominal workspace before the run and marks its windows
  ``checked``; a controller may skip its own check of such a window (the GPC does: on a robot
  without a closed form the check is a loop closure per step).
- Any exception ``control`` raises stops that controller's run only, marked failed with a one-line
  reason (``"failed: controller 'x' raised RuntimeError at t = ... s: ..."``); the other
  controllers run and are written, and the command exits with status 1.
- Diagnostics (optional): a controller with a ``diagnostics()`` method is asked after every
  ``control`` for a dict of named finite scalars (e.g. ``{"iterations": 7.0, "cost": 1.2e-3}``;
  names of letters, digits, ``_``, ``-``, ``.``); each name becomes a series (NaN at the steps
  it was not reported) in ``ControllerRun.diagnostics``, its summary (mean, min, max, last,
  count) in ``metrics.json`` under ``diagnostics``, and a time series
  ``/controllers/<label>/diagnostics/<name>`` in the recording.
- Velocities are not measured: the built-in controllers use the backward difference of the
  measured position, y'(k) = (y(k) - y(k-1)) / Ts, zero at k = 0 (runs start at rest);
  ``BackwardDifference`` below is that estimate.
- ``model.at(y)`` gives the model terms a controller needs every step (``ModelPoint``: f, g,
  the distribution (6), the acceleration, the inverse dynamics) from one evaluation, Sliding
  Star's compiled kernel where it is built: about 20 times cheaper than the ``RobotModel``
  methods, which stay the readable reference. ``ModelTerms`` below asks for two of them.

Drive faults (optional): a controller that also has ``notify_fault(drive, kind)`` is told by the
runner, at the sampling instant a drive fails, which drive (1..nu) and how (``"zero"``: its force
dropped to zero; ``"stuck"``: its force froze). Use ``notify_fault(controller, drive, kind)``
below to call it; controllers without the method simply run on, unaware.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from sliding_star.errors import ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement


@dataclass(frozen=True, slots=True)
class ReferenceWindow:
    """Desired values over a controller's horizon: samples k+1 ... k+N.

    Attributes
    ----------
    position : ndarray, shape (N, k)
        w(k+1) ... w(k+N), platform coordinates [m, rad] (k = the model's ``n_outputs``).
    velocity : ndarray, shape (N, k)
        Desired velocities [m/s, rad/s].
    acceleration : ndarray, shape (N, k)
        Desired accelerations [m/s^2, rad/s^2].
    lower, upper : ndarray, shape (N, k), optional
        A corridor r_a <= y <= r_b around the desired positions over the same samples [m]
        (None: no corridor; a corridor controller keeps its predictions inside).
    checked : bool
        Every position sample is known to be finite and inside the nominal model's workspace:
        the runner checks the whole reference so before a run and sets it, and a controller may
        then skip its own per-step check of the window. Default False: check.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    checked: bool = False

    def __len__(self) -> int:
        return int(self.position.shape[0])

    def sample(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """w(k+j), its velocity and acceleration, each (k,), for j = 1 ... N (row j - 1).

        Raises
        ------
        ParameterError
            If j is not in 1 ... len(window).
        """
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 1 <= j <= len(self):
            raise ParameterError(f"window sample j must be an integer in 1 ... {len(self)}, got {j!r}")
        return self.position[j - 1], self.velocity[j - 1], self.acceleration[j - 1]


@runtime_checkable
class Controller(Protocol):
    """What every controller implements.

    Attributes
    ----------
    horizon : int
        Number N of future reference samples the controller wants in each window (>= 1).
    """

    horizon: int

    def reset(self, model: Model, ts: float) -> None:
        """Prepare a run with the nominal model and the sampling period Ts [s]."""

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive inputs u(k) (nu,) [N or N m] from the measurement at step k and w(k+1 ... k+N)."""


__all__ = ["BACKENDS", "BackwardDifference", "Controller", "FAULT_KINDS", "ModelTerms", "ReferenceWindow",
           "check_backend", "check_drive", "check_ts", "notify_fault", "window_positions"]

class BackwardDifference:
    """The velocity estimate of the built-in controllers: y'(k) = (y(k) - y(k-1)) / Ts, zero at
    the first call after ``reset`` (runs start at rest).

    Parameters
    ----------
    ts : float
        Sampling period Ts [s], > 0.
    """

    def __init__(self, ts: float) -> None:
        self.ts = check_ts(ts)
        self._prev: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous position (the next ``update`` returns zero)."""
        self._prev = None

    def update(self, y: np.ndarray) -> np.ndarray:
        """The velocity (k,) [m/s, rad/s] at the measured position y (k,) [m, rad] of this step."""
        y = np.array(y, dtype=float)
        v = np.zeros_like(y) if self._prev is None else (y - self._prev) / self.ts
        self._prev = y
        return v


class ModelTerms:
    """The model terms a controller needs every step, from one evaluation of the model at y.

    ``RobotModel.reduced_mass`` and ``RobotModel.distribute`` are the readable reference (about
    130 µs a call); here the same numbers (to rounding) come from ``model.at(y)``: on Sliding
    Star one pass of its compiled kernel (a few µs), without the kernels or on any other robot
    the model's own evaluation (which raises ``WorkspaceError`` out of reach).

    Parameters
    ----------
    model : Model
        The nominal model given to ``reset``.
    """

    def __init__(self, model: Model) -> None:
        self.model = model

    def reduced_mass(self, y: np.ndarray) -> np.ndarray:
        """R^T M R (k, k) at y (k,), eq. (3)."""
        return self.model.at(y).reduced_mass

    def distribute(self, y: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Minimum-norm drive inputs u (nu,) for the resultant F (k,) at y, eq. (6):
        u = J (J^T J)^-1 (F - F_g), which includes the gravity compensation (F = 0 holds)."""
        return np.array(self.model.at(y).distribute(np.asarray(force, dtype=float).tolist()))


#: Kinds of drive fault a controller can be told about.
FAULT_KINDS = ("zero", "stuck")


def check_drive(drive: int, n_drives: int | None = None) -> None:
    """Raise ``ParameterError`` unless ``drive`` is a whole number in 1 ... n_drives (>= 1 if
    ``n_drives`` is None)."""
    top = None if n_drives is None else int(n_drives)
    if (isinstance(drive, bool) or not isinstance(drive, (int, np.integer)) or drive < 1
            or (top is not None and drive > top)):
        span = "a whole number >= 1" if top is None else "1, 2 or 3" if top == 3 else f"a whole number in 1 ... {top}"
        raise ParameterError(f"faulty drive must be {span}, got {drive!r}")


def notify_fault(controller: object, drive: int, kind: str, n_drives: int | None = None) -> bool:
    """Tell ``controller`` of a drive fault if it has ``notify_fault``; return whether it had.

    Parameters
    ----------
    drive : int
        The failed drive, 1 ... nu.
    kind : str
        One of ``FAULT_KINDS``.
    n_drives : int, optional
        The robot's number of drives nu (``model.n_drives``): drives above it are refused here;
        without it the controller checks the upper end.

    Raises
    ------
    ParameterError
        If ``drive`` is not a whole number in 1 ... nu or ``kind`` not one of ``FAULT_KINDS``.
    """
    check_drive(drive, n_drives)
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


def window_positions(reference: ReferenceWindow, n: int, k: int = 2) -> np.ndarray:
    """w(k+1) ... w(k+N) (N, k) from a window, holding the last sample if the window is shorter
    (k: the model's number of platform coordinates)."""
    w = np.asarray(reference.position, dtype=float)
    if w.ndim != 2 or w.shape[1] != k or w.shape[0] < 1:
        raise ParameterError(f"reference window positions must have shape (N, {k}), got {w.shape}")
    if w.shape[0] >= n:
        return w[:n]
    return np.vstack([w, np.repeat(w[-1:], n - w.shape[0], axis=0)])


#: Implementations a built-in controller can run on: ``"reference"`` (the equations as the paper
#: states them, in numpy/SciPy), ``"compiled"`` (``sliding_star.controllers._kernels``, the same forces to
#: 1e-9) and ``"auto"`` (compiled where the kernels are built and the configuration allows it).
BACKENDS = ("auto", "reference", "compiled")


def check_backend(backend: str) -> str:
    """Validate a ``backend`` option (one of ``BACKENDS``) and return it."""
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return backend
