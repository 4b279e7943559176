"""Backlash compensation for motor-side encoders (name ``"backlash-compensated"``).

With the encoders on the motors and a gap g_i in drive i's transmission, the carriage sits at
one end of the gap whenever the motor transmits force: the motor's coordinate relative to the
carriage is +g_i/2 while it pushes along the guide, -g_i/2 while it pulls. Gravity keeps every
transmission loaded at rest, so the carriages rest g_i/2 from where the encoders say, a dead
band no integrator sees. The compensation reads the carriage from the motor encoder and the
sign of the force the drive must transmit to follow the reference, the inverse dynamics (4)-(6)
of w(k+1) (``controllers.psd_ff.feedforward``, gravity included):

    q_c,i = q_m,i - (g_i / 2) tanh(u_ff,i / u_0)

(u_0 smooths the switch where the force changes sign; 1 N by default) and passes the corrected
readings, and the platform position from their forward kinematics, to the controller it wraps.
The sign comes from the reference, not from the controller's output: a correction switched by
the output itself closes a second loop of gain (g/2) Kp / u_0 (about 12 for the PSD at 0.5 mm)
and limit-cycles. While a motor crosses its gap (force reversal) the estimate is off by up to
g_i; at rest and in steady motion it is the carriage position. It needs the gap; with carriage encoders the gap is
inside the loop and nothing is to be corrected (use the controller alone).

It runs on any robot of the model protocol (``sliding_star.model.protocol.Model``): nu drives,
each prismatic (gap [m], force [N]) or rotary (gap [rad] of the driven link, torque [N m]), as
``model.drive_units`` says; "carriage" above is then the driven link.
"""

from __future__ import annotations

import numpy as np

from sliding_star.controllers.api import Controller, ReferenceWindow, notify_fault
from sliding_star.controllers.psd_ff import feedforward
from sliding_star.controllers.registry import make, register
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement

__all__ = ["BacklashCompensated", "DEFAULT_GAP"]

#: The gap of every drive when none is given [m on a prismatic drive, rad on a rotary one].
DEFAULT_GAP = 5e-4


class BacklashCompensated:
    """Correct motor-encoder readings for a known transmission gap, then run ``inner``.

    Parameters
    ----------
    inner : Controller
        The controller that sees the corrected readings.
    gap : float or array_like, shape (nu,)
        Gap g_i per drive [m on a prismatic drive, rad on a rotary one], in [0, 0.01]: one value
        for every drive, or one per drive (the count checked against the robot's in ``reset``).
    u0 : float
        Force (torque) scale of the sign switch [N, N m], > 0.
    """

    def __init__(self, inner: Controller, gap, u0: float = 1.0) -> None:
        try:
            gap = np.array(gap, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"backlash gap must be a number or one number per drive, got {gap!r}") from None
        if gap.ndim > 1 or gap.size == 0 or not np.all(np.isfinite(gap)) or np.any(gap < 0) or np.any(gap > 0.01):
            raise ParameterError(f"backlash gap must be a number or one number per drive in [0, 0.01] (m or rad), "
                                 f"got {gap.tolist()!r}")
        if not (isinstance(u0, (int, float)) and np.isfinite(u0) and u0 > 0):
            raise ParameterError(f"backlash u0 must be a number in (0, inf) N, got {u0!r}")
        self.inner, self.gap, self.u0 = inner, gap, float(u0)
        self.horizon = inner.horizon
        self._model: Model | None = None

    def reset(self, model: Model, ts: float) -> None:
        """Reset the inner controller; the gap broadcast to the robot's nu drives.

        Raises
        ------
        ParameterError
            A gap with one value per drive for another number of drives.
        """
        nu = int(model.n_drives)
        if self.gap.ndim == 1 and self.gap.size != nu:
            raise ParameterError(f"backlash gap has {self.gap.size} values, robot '{model.name}' has {nu} drives "
                                 f"(give one value for all or {nu})")
        self._gap = np.broadcast_to(self.gap, (nu,)).copy()
        self.inner.reset(model, ts)
        self.horizon = self.inner.horizon
        self._model = model

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """The inner controller's forces on the carriage positions estimated from the motors."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        u_ff = feedforward(self._model, *(np.asarray(getattr(reference, name)[0], dtype=float)
                                          for name in ("position", "velocity", "acceleration")))
        q = np.asarray(measurement.q, dtype=float) - 0.5 * self._gap * np.tanh(u_ff / self.u0)
        corrected = Measurement(measurement.t, q, self._model.forward_kinematics(q))
        u = np.asarray(self.inner.control(k, corrected, reference), dtype=float)
        if u.shape != self._gap.shape or not np.all(np.isfinite(u)):
            raise NumericalError(f"controller output must be {self._gap.size} finite drive inputs, got {u!r} at step {k}")
        return u

    def notify_fault(self, drive: int, kind: str) -> None:
        """Forward a drive fault to the wrapped controller."""
        notify_fault(self.inner, drive, kind)


@register("backlash-compensated")
def make_backlash_compensated(controller: str = "gpc-incremental", gap=None, u0: float = 1.0,
                              **params) -> BacklashCompensated:
    """``controller`` (a registered name, ``params`` its parameters) on gap-corrected readings;
    ``gap`` one value for every drive or one per drive [m, rad] (None: ``DEFAULT_GAP`` on every drive)."""
    return BacklashCompensated(make(controller, **params), DEFAULT_GAP if gap is None else gap, u0)
