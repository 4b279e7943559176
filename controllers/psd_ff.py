"""PSD with model feedforward (name ``"psd-ff"``): the baseline an industrial drive would be.

    u(k) = sat( u_ff(k) + PID(e(k)) )

The feedback is the PSD of ``controllers.psd`` (same tuning, same anti-windup, which here sees
the sum) on the per-drive references IK(w(k)) of the present sample: the feedforward already
moves the platform towards w(k+1), and a feedback on IK(w(k+1)) - q(k) would see the motion of
one period, about 1.2 mm at 0.6 m/s, as an error and push ahead of the reference. The feedforward is the inverse dynamics
of the reference through the nominal model (4)-(6), gravity included: with the reference
position, velocity and acceleration w, w', w'' taken at the middle of the period the force is
held over (the mean of samples k and k+1),

    F_ff = g(w)^-1 (w'' - f(w, w'))          from (5)  y'' = f(y, y') + g(y) F
    u_ff = distribute(w, F_ff)               (6): minimum norm, gravity included, no preload

so on the nominal plant the feedback only corrects what the model and the hold miss. The
feedforward has no internal (antagonistic) part; the feedback, acting per drive, may have one.
Backends: on Sliding Star's compiled kernel (``backend`` "auto" or "compiled", with the
feedback's default ``velocity="difference"``) the whole step is one call of
``sliding_star.controllers._kernels.PSD.step_feedforward`` (the same forces as the reference to
rounding); else, and where the kernel declines a step, the reference route below in numpy. Any
robot of the family: the same with the model's k platform coordinates and nu drives
(``model.at`` once per step), on the reference route.
"""

from __future__ import annotations

import numpy as np

from sliding_star.controllers.api import ReferenceWindow, check_ts
from sliding_star.controllers.psd import PSD, PSDConfig
from sliding_star.controllers.registry import register
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model.protocol import Model
from sliding_star.plant.plant import Measurement

__all__ = ["PSDFeedforward", "feedforward"]


def feedforward(model: Model, w: np.ndarray, wd: np.ndarray, wdd: np.ndarray) -> np.ndarray:
    """Drive forces (nu,) of the inverse dynamics of (w, w', w'') (each (k,)), eqs. (4)-(6).

    From ``model.at(w, [w'])``: on the compiled closed form of the model terms where the kernels
    are built (a few µs), else the model's own evaluation; the same forces to rounding.
    """
    point = model.at(w, [wd])
    force = point.inverse_dynamics(wd, wdd)  # eq. (5): F = g^-1 (y'' - f)
    return np.array(point.distribute(force), dtype=float)  # eq. (6), gravity included


class PSDFeedforward:
    """PSD feedback plus the nominal model's inverse dynamics of the reference (horizon 1).

    Parameters
    ----------
    config : PSDConfig or None
        The feedback's parameters (``backend`` must allow the reference route).
    """

    horizon = 1

    def __init__(self, config: PSDConfig | None = None) -> None:
        config = config if config is not None else PSDConfig()
        self.feedback = PSD(config)
        self.config = config
        self._model: Model | None = None
        #: The backend in use after ``reset`` (the feedback's): ``"reference"`` or ``"compiled"``.
        self.backend = ""

    def reset(self, model: Model, ts: float) -> None:
        """Reset the feedback; forget the previous reference sample."""
        check_ts(ts)
        self.feedback.reset(model, ts)
        self.backend = self.feedback.backend
        self._model = model
        self._prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def integrator(self) -> np.ndarray:
        """The feedback's integrator states (nu,)."""
        return self.feedback.integrator

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """Drive forces u(k) (nu,): feedforward of the reference over [k Ts, (k+1) Ts) plus PSD."""
        if self._model is None:
            raise ParameterError("controller used before reset(model, ts)")
        nxt = (reference.position[0], reference.velocity[0], reference.acceleration[0])
        prev = self._prev if self._prev is not None else nxt  # runs start at rest on the reference
        self._prev = nxt
        if self.backend == "compiled" and (u := self.feedback.feedforward_step(measurement, prev, nxt)) is not None:
            return u
        prev, nxt = ([np.asarray(a, dtype=float) for a in sample] for sample in (prev, nxt))
        mid = [0.5 * (a + b) for a, b in zip(prev, nxt)]
        u_ff = feedforward(self._model, *mid)
        if not np.all(np.isfinite(u_ff)):
            raise NumericalError(f"psd-ff: non-finite feedforward at step {k}")
        return self.feedback.control_with_offset(k, measurement, reference, u_ff, target=(prev[0], prev[1]))


@register("psd-ff")
def make_psd_ff(
    omega: float | None = 100.0,
    mass: float | None = None,
    kp: float | None = None,
    ki: float | None = None,
    kd: float | None = None,
    t_f: float | None = None,
    anti_windup: bool = True,
    velocity: str = "difference",
    backend: str = "auto",
) -> PSDFeedforward:
    """PSD with model feedforward; parameters of the feedback as in ``PSDConfig``."""
    return PSDFeedforward(PSDConfig(omega=omega, mass=mass, kp=kp, ki=ki, kd=kd, t_f=t_f, anti_windup=anti_windup,
                                    velocity=velocity, backend=backend))
