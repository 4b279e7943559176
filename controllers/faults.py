"""Redistribution of the drive forces over the drives that still work (fault-aware control).

With one drive lost, the distribution (6) over the two remaining drives still actuates the
2-DOF platform fully: with the rows of the failed drives of J = dq/dy = (R^T T)^T set to zero,

    u = J_a (J_a^T J_a)^-1 (F - F_g),      J_a = diag(active) J                          (6)

is the unique set of forces of the active drives producing F (J_a^T J_a is 2 x 2 and regular
as long as the two remaining arms are not parallel, which the workspace check guarantees).
"""

from __future__ import annotations

import numpy as np

from sliding_star.errors import ParameterError

__all__ = ["ActiveDrives"]


class ActiveDrives:
    """Which drives a controller may use; starts with all three.

    Parameters
    ----------
    enabled : bool
        Whether notifications change anything (a controller that is not fault-aware keeps
        all three drives, and so shows what an unaware controller does).
    """

    def __init__(self, enabled: bool = True) -> None:
        if not isinstance(enabled, bool):
            raise ParameterError(f"fault_aware must be true or false, got {enabled!r}")
        self.enabled = enabled
        self.reset()

    def reset(self) -> None:
        """All three drives usable again (a new run)."""
        self.mask = np.ones(3)
        self.faults: list[tuple[int, str]] = []
        self._all_active = True  # kept with the mask: read at every control step

    @property
    def all_active(self) -> bool:
        """Whether every drive is still in use."""
        return self._all_active

    def notify(self, drive: int, kind: str) -> None:
        """Drive ``drive`` (1..3) failed: stop using it (if enabled). Two drives at least remain.

        Raises
        ------
        ParameterError
            On a bad drive number, or when the notification would leave fewer than two drives.
        """
        if isinstance(drive, bool) or drive not in (1, 2, 3):
            raise ParameterError(f"faulty drive must be 1, 2 or 3, got {drive!r}")
        self.faults.append((drive, kind))
        if not self.enabled:
            return
        mask = self.mask.copy()
        mask[drive - 1] = 0.0
        if mask.sum() < 2:
            raise ParameterError("two drives have failed: the 2-DOF platform needs at least two drives")
        self.mask = mask
        self._all_active = False

    def restrict(self, jac: np.ndarray) -> np.ndarray:
        """J_a (3, 2): the drive Jacobian with the rows of failed drives zeroed."""
        return jac if self.all_active else jac * self.mask[:, None]

    def distribute(self, jac: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Forces u (3,) [N] of the active drives with J_a^T u = force (2,) [N], eq. (6)."""
        ja = self.restrict(jac)
        return ja @ np.linalg.solve(ja.T @ ja, np.asarray(force, dtype=float))
