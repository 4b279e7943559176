"""Redistribution of the drive forces over the drives that still work (fault-aware control).

With drives lost, the distribution (6) over the remaining drives still actuates the k-DOF
platform fully as long as at least k of them remain and their rows of J span the platform
coordinates: with the rows of the failed drives of J = dq/dy = (R^T T)^T set to zero,

    u = J_a (J_a^T J_a)^-1 (F - F_g),      J_a = diag(active) J                          (6)

is the minimum-norm set of forces of the active drives producing F (for Sliding Star, with two
drives left, the unique one: J_a^T J_a is 2 x 2 and regular as long as the two remaining arms
are not parallel, which the workspace check guarantees).
"""

from __future__ import annotations

import numpy as np

from sliding_star.controllers.api import check_drive
from sliding_star.errors import ParameterError

__all__ = ["ActiveDrives"]


class ActiveDrives:
    """Which drives a controller may use; starts with all of them.

    Parameters
    ----------
    enabled : bool
        Whether notifications change anything (a controller that is not fault-aware keeps
        all drives, and so shows what an unaware controller does).
    n_drives : int
        Number of drives nu of the robot (3 for Sliding Star).
    n_outputs : int
        Number of platform coordinates k: at least k drives must remain.
    """

    def __init__(self, enabled: bool = True, n_drives: int = 3, n_outputs: int = 2) -> None:
        if not isinstance(enabled, bool):
            raise ParameterError(f"fault_aware must be true or false, got {enabled!r}")
        self.enabled = enabled
        self.n_drives, self.n_outputs = int(n_drives), int(n_outputs)
        self.reset()

    def reset(self) -> None:
        """All drives usable again (a new run)."""
        self.mask = np.ones(self.n_drives)
        self.faults: list[tuple[int, str]] = []
        self._all_active = True  # kept with the mask: read at every control step

    @property
    def all_active(self) -> bool:
        """Whether every drive is still in use."""
        return self._all_active

    def notify(self, drive: int, kind: str) -> None:
        """Drive ``drive`` (1..nu) failed: stop using it (if enabled). At least k drives remain.

        Raises
        ------
        ParameterError
            On a bad drive number, or when the notification would leave fewer than k drives.
        """
        nu, k = self.n_drives, self.n_outputs
        check_drive(drive, nu)
        self.faults.append((drive, kind))
        if not self.enabled:
            return
        mask = self.mask.copy()
        mask[drive - 1] = 0.0
        if mask.sum() < k:
            words = {2: "two", 3: "three"}
            lost = words.get(nu - k + 1, str(nu - k + 1))
            need = words.get(k, str(k))
            raise ParameterError(f"{lost} drives have failed: the {k}-DOF platform needs at least {need} drives")
        self.mask = mask
        self._all_active = False

    def restrict(self, jac: np.ndarray) -> np.ndarray:
        """J_a (nu, k): the drive Jacobian with the rows of failed drives zeroed."""
        return jac if self.all_active else jac * self.mask[:, None]

    def distribute(self, jac: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Forces u (nu,) of the active drives with J_a^T u = force (k,), eq. (6)."""
        ja = self.restrict(jac)
        return ja @ np.linalg.solve(ja.T @ ja, np.asarray(force, dtype=float))
