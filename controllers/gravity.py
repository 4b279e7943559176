"""Gravity compensation (section 2.1): alone (registry name ``"gravity"``) or around any controller.

The compensation is the minimum-norm set of drive forces holding the platform against gravity at
the *measured* position, ``u_g = distribute(y, 0)`` from (6) with F = 0, i.e.
``u_g = -J (J^T J)^-1 F_g(y)`` with F_g from (4): it has no internal (antagonistic) part.
``controllers.make("NAME+gravity")`` wraps controller NAME in ``GravityCompensated``.

Faults: ``GravityCompensated`` forwards ``notify_fault`` to the controller it wraps; if that
controller acts on it (``fault_aware``), the compensation is redistributed over the remaining
drives too (``controllers.faults``), otherwise it stays on all of them.

Any robot of the family: the same (6) with the model's k platform coordinates and nu drives
(``model.distribute(y, 0)``, N or N m per drive); ``gravity_compensation`` runs on Sliding Star's
compiled kernel only, but a compiled PSD inside ``GravityCompensated`` (``psd+gravity``, on any
robot) adds the compensation in its own kernel call.
"""

from __future__ import annotations

import math

import numpy as np

from sliding_star.controllers.api import Controller, ReferenceWindow, check_backend, check_ts, notify_fault
from sliding_star.controllers.registry import register, register_composition
from sliding_star.controllers.compiled import missing
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement

__all__ = ["GravityCompensation", "GravityCompensated", "gravity_compensation"]


def gravity_compensation(model: Model, y: np.ndarray, compiled: bool = True) -> np.ndarray:
    """Minimum-norm drive inputs (nu,) [N or N m] holding the platform at y (k,), eqs. (4), (6);
    compiled where ``compiled`` and the model's kernel is built, else the reference."""
    y = np.asarray(y, dtype=float)
    if compiled and model.kernel is not None and y.shape == (2,):  # Sliding Star's kernel, every step
        x, z = y.tolist()
        if math.isfinite(x) and math.isfinite(z):
            u = model.kernel.gravity(x, z)  # eq. (6) with F = 0, compiled; None: out of reach
            if u is not None:
                return u
    k = int(model.n_outputs)
    if y.shape != (k,) or not all(map(math.isfinite, y.tolist())):
        raise NumericalError(f"gravity compensation: measured position must be {k} finite numbers, got {y!r}")
    return model.distribute(y, np.zeros(k))  # eq. (6) with F = 0 (raises what the kernel declines)


class GravityCompensation:
    """Gravity compensation alone: u(k) = distribute(y(k), 0). Horizon 1 (ignores w).

    Parameters
    ----------
    backend : {"auto", "reference", "compiled"}
        ``model.distribute`` or the model's compiled kernel (``"auto"``: where built; Sliding
        Star only).
    """

    horizon = 1

    def __init__(self, backend: str = "auto") -> None:
        self._model: Model | None = None
        self._backend = check_backend(backend)
        #: The backend in use after ``reset``: ``"reference"`` or ``"compiled"``.
        self.backend = ""

    def reset(self, model: Model, ts: float) -> None:
        """Keep the nominal model; Ts [s] is only validated."""
        check_ts(ts)
        self._model = model
        self.backend = _resolve(self._backend, model)

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive inputs (nu,) [N or N m] that hold the platform at the measured position."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        return gravity_compensation(self._model, measurement.y, self.backend == "compiled")


def _resolve(backend: str, model: Model) -> str:
    """``"compiled"`` or ``"reference"`` for a requested backend and the model's kernel."""
    if backend == "compiled" and model.kernel is None:
        raise ParameterError(f"backend 'compiled': {missing or 'the model has no compiled kernel'}")
    return "compiled" if backend != "reference" and model.kernel is not None else "reference"


class GravityCompensated:
    """Wrap a controller and add gravity compensation at the measured position.

    ``u(k) = inner.control(k, measurement, reference) + distribute(y(k), 0)``. An inner
    controller with ``note_applied(u)`` is told the total u(k); one with
    ``gravity_compensated(k, measurement, reference)`` (the compiled PSD) is asked for the total
    in one call first (None: it does not run it, and the sum is formed here).

    The compensation runs on the inner controller's ``backend`` (compiled unless it says
    ``"reference"``).

    Parameters
    ----------
    inner : Controller
        Any controller following the protocol of ``controllers.api``.
    """

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.horizon = inner.horizon
        self._model: Model | None = None

    def reset(self, model: Model, ts: float) -> None:
        """Reset the inner controller and keep the nominal model."""
        self.inner.reset(model, ts)
        self.horizon = self.inner.horizon
        self._model = model
        self._compiled = _resolve("reference" if getattr(self.inner, "backend", "") == "reference" else "auto",
                                  model) == "compiled"
        compiled_inner = getattr(self.inner, "backend", "") == "compiled"  # its kernel adds the compensation itself
        self._fused = getattr(self.inner, "gravity_compensated", None) if compiled_inner else None

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Inner drive forces plus gravity compensation (nu,) [N or N m]."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        if self._fused is not None and (u := self._fused(k, measurement, reference)) is not None:
            return u
        u = np.asarray(self.inner.control(k, measurement, reference), dtype=float)
        nu = int(self._model.n_drives)
        if u.shape != (nu,) or not all(map(math.isfinite, u.tolist())):
            raise NumericalError(f"controller output must be {nu} finite forces in N, got {u!r} at step {k}")
        drives = getattr(self.inner, "drives", None)
        if drives is not None and not drives.all_active:
            y = np.asarray(measurement.y, dtype=float)
            u = u + drives.distribute(self._model.drive_jacobian(y), -self._model.gravity_force(y))  # (6), F = 0
        else:
            u = u + gravity_compensation(self._model, measurement.y, self._compiled)
        note = getattr(self.inner, "note_applied", None)
        if note is not None:  # the inner controller predicts with the forces commanded in all
            note(u)
        return u

    def notify_fault(self, drive: int, kind: str) -> None:
        """Forward a drive fault to the wrapped controller (if it takes notifications)."""
        notify_fault(self.inner, drive, kind)


@register("gravity")
def make_gravity(backend: str = "auto") -> GravityCompensation:
    """Gravity compensation alone; ``backend`` as in ``GravityCompensation``."""
    return GravityCompensation(backend)


register_composition("gravity", GravityCompensated)  # "NAME+gravity"
