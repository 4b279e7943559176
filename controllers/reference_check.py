"""A per-step check of a reference window for predictive controllers: finite, and every sample
that enters the window inside the workspace.

Sliding Star (a model with ``geometry``, ``ReachCheck``): an arm of length L_i on a guide through
p0_i along e_i reaches a point y only if the distance of y from the guide's line,
|(y - p0_i) x e_i|, is at most L_i. The check costs a few microsecond. Any other robot
(``WorkspaceCheck``): the model's own ``check_workspace`` (the loops close, the drives stay in
their ranges, the drive Jacobian is well conditioned), which costs what that model call costs.
Both check the whole window at the first call, then only the sample that enters it, the last
(in a window that slides by one sample per step every sample is the last one once).
"""

from __future__ import annotations

import math

import numpy as np

from sliding_star.errors import NumericalError, WorkspaceError
from sliding_star.model.kinematics import Geometry

__all__ = ["ReachCheck", "WorkspaceCheck", "reference_check"]


def reference_check(model, who: str) -> "ReachCheck | WorkspaceCheck":
    """The check for a nominal model: ``ReachCheck`` on Sliding Star's geometry where the model
    has one, else ``WorkspaceCheck`` on the model's ``check_workspace``."""
    geometry = getattr(model, "geometry", None)
    return ReachCheck(geometry, who) if geometry is not None else WorkspaceCheck(model, who)


class ReachCheck:
    """Check reference windows against the reach of one geometry's arms.

    Parameters
    ----------
    geometry : Geometry
        The nominal geometry (guide points p0 (3, 2), directions e (3, 2), arm lengths (3,) [m]).
    who : str
        The controller, for messages.
    """

    def __init__(self, geometry: Geometry, who: str) -> None:
        p0, e, length = (np.asarray(a, dtype=float) for a in (geometry.p0, geometry.e, geometry.length))
        self._legs = tuple(zip(p0[:, 0].tolist(), p0[:, 1].tolist(), e[:, 0].tolist(), e[:, 1].tolist(),
                               length.tolist()))
        self.who = who
        self._seen = False

    def reachable(self, x: float, z: float) -> bool:
        """Whether every arm reaches the point (x, z) [m] from some position on its guide."""
        for px, pz, ex, ez, length in self._legs:
            if abs((x - px) * ez - (z - pz) * ex) > length:
                return False
        return True

    def __call__(self, w: np.ndarray, k: int) -> None:
        """Raise unless the window positions ``w`` (N, 2) [m] at step ``k`` are finite and within
        reach: the whole window at the first call, then the sample entering it (the last).

        Raises
        ------
        NumericalError
            A non-finite sample.
        WorkspaceError
            A sample out of reach of an arm.
        """
        x, z = w[-1].tolist()
        if self._seen and math.isfinite(x + z) and self.reachable(x, z):
            return
        for x, z in w.tolist():
            if not math.isfinite(x + z):
                raise NumericalError(f"{self.who}: the reference window at step {k} holds non-finite positions")
            if not self.reachable(x, z):
                raise WorkspaceError(f"{self.who}: reference ({x:.4f}, {z:.4f}) m at step {k} is outside the "
                                     "workspace: an arm cannot reach it")
        self._seen = True


class WorkspaceCheck:
    """Check reference windows (N, k) with a model's ``check_workspace`` (any robot).

    Parameters
    ----------
    model : Model
        The nominal model (``check_workspace(y, what)`` raises ``WorkspaceError``).
    who : str
        The controller, for messages.
    """

    def __init__(self, model, who: str) -> None:
        self._model = model
        self.who = who
        self._last: list[float] | None = None  # the last sample checked

    def _check(self, y: list[float], k: int) -> None:
        if not math.isfinite(sum(y)):
            raise NumericalError(f"{self.who}: the reference window at step {k} holds non-finite positions")
        if y == self._last:  # a held sample (a rest, the end of the reference): checked already
            return
        try:
            self._model.check_workspace(np.array(y), f"reference at step {k}")
        except WorkspaceError as exc:
            raise WorkspaceError(f"{self.who}: {exc}") from None
        self._last = y

    def __call__(self, w: np.ndarray, k: int) -> None:
        """Raise unless the window positions ``w`` (N, k) at step ``k`` are finite and inside the
        workspace: the whole window at the first call, then the sample entering it (the last).

        Raises
        ------
        NumericalError
            A non-finite sample.
        WorkspaceError
            A sample outside the workspace (the model's message).
        """
        if self._last is not None:
            self._check(w[-1].tolist(), k)
            return
        for y in w.tolist():
            self._check(y, k)
