"""Compensation of a measurement delay by prediction (both GPC controllers, option ``delay``).

A reading d samples old gives X(k-d), not X(k). The controller knows the inputs it designed
since, so it predicts the present state with its model before the criterion, the standard
compensation of a known dead time in predictive control:

    X̂(k) = A^d X(k-d) + sum_{j=1..d} A^(d-j) B v(k-d+j-1)                              (10)-(11)

with (A, B) the model (10) (or (14) for the incremental GPC) linearized at the delayed state
and v the designed inputs. By default (``delay=None``) d is the age of each reading, from its
time stamp ``Measurement.t`` against the controller's own clock
(d = round(((k - k0) Ts - (t - t0)) / Ts), k0 and t0 those of the first step after ``reset``):
d = 0 on a plant without delay, which then runs exactly as without compensation. ``delay=0``
switches the compensation off; an integer d > 0 assumes a fixed delay (in the first d steps of
a run: the number of steps so far, as a sensor that repeats its first reading gives).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from sliding_star.errors import NumericalError

__all__ = ["MAX_DELAY", "DelayCompensation"]

#: Largest measurement delay compensated [samples] (the sensors' documented range).
MAX_DELAY = 20


class DelayCompensation:
    """The designed inputs of the last ``MAX_DELAY`` steps and the age of each reading.

    Parameters
    ----------
    delay : int or None
        Fixed delay [samples] in [0, MAX_DELAY], or None: from the time stamps.
    ts : float
        Sampling period [s].
    nu : int
        Number of designed inputs per step.
    """

    def __init__(self, delay: int | None, ts: float, nu: int) -> None:
        self.delay, self.ts, self.nu = delay, ts, nu
        self._designed: deque[np.ndarray] = deque(maxlen=MAX_DELAY)  # v(k-20) ... v(k-1)
        self._clock0: tuple[int, float] | None = None  # (k0, t0) of the first step
        #: Age d [samples] of the reading of the current step (set by ``update``).
        self.age = 0

    def update(self, k: int, t: float) -> int:
        """Set and return the age d of the reading taken at t [s], used at step k.

        Raises
        ------
        NumericalError
            If the time stamps give an age outside [0, MAX_DELAY] (a clock that does not
            match the steps).
        """
        if self.delay is not None:  # fixed; before d steps the first reading is the oldest
            self.age = min(self.delay, len(self._designed))
            return self.age
        if self._clock0 is None:
            self._clock0 = (int(k), float(t))
        k0, t0 = self._clock0
        lag = ((k - k0) * self.ts - (t - t0)) / self.ts
        if not (math.isfinite(lag) and -0.5 < lag < MAX_DELAY + 0.5):
            raise NumericalError(f"GPC: the measurement at step {k} is {lag:.3g} samples old by its time stamp "
                                 f"t = {t!r} s (expected 0 ... {MAX_DELAY}); pass delay = d explicitly")
        self.age = int(round(lag))
        return self.age

    def record(self, designed: np.ndarray) -> None:
        """Keep the inputs designed at this step (nu,)."""
        self._designed.append(designed)

    @property
    def latest(self) -> np.ndarray | None:
        """The inputs designed at the last step (nu,), or None before the first."""
        return self._designed[-1] if self._designed else None

    def inputs_since(self) -> np.ndarray:
        """The inputs designed since the reading (d, nu), oldest first; zeros for the steps
        before the first (the run started at rest)."""
        past = np.zeros((self.age, self.nu))
        since = list(self._designed)[-self.age:] if self.age else []
        if since:
            past[self.age - len(since):] = since
        return past

    def present_state(self, a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
        """X̂(k) from the state X(k-d) of the reading and the inputs designed since."""
        for v in self.inputs_since():
            x = a @ x + b @ v  # X(j+1) = A X(j) + B v(j), eq. (10), self-inserted as in (11)
        return x
