"""Progress bars of the ``sliding-star`` command (tqdm), on stderr, only on a terminal.

One bar per label (a controller's closed loop, or a whole sweep) with the count, the elapsed time,
the estimated time left and the rate. Nothing is drawn when stdout or stderr is not a terminal
(so a redirected or piped output never holds control characters).
"""

from __future__ import annotations

import sys

from tqdm import tqdm

__all__ = ["ProgressBar", "terminal"]


def terminal() -> bool:
    """Whether both stdout and stderr are terminals."""
    return sys.stdout.isatty() and sys.stderr.isatty()


class ProgressBar:
    """Callable ``bar(label, k, n)``: step ``k`` of ``n`` of the task ``label``.

    Parameters
    ----------
    enabled : bool
        Draw at all (``False`` with ``--quiet``); even then only on a terminal (:func:`terminal`).
    unit : str
        What is counted ("step", "run").
    """

    def __init__(self, enabled: bool, unit: str = "step") -> None:
        self.enabled = enabled and terminal()
        self.unit = unit
        self._bar: tqdm | None = None
        self._label = ""

    def __call__(self, label: str, k: int, n: int) -> None:
        if not self.enabled:
            return
        if self._bar is None or label != self._label:
            self.close()
            self._bar = tqdm(total=n, desc=f"{label:>16}", unit=self.unit, file=sys.stderr, dynamic_ncols=True,
                             leave=True, bar_format="{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                             "[{elapsed} elapsed, {remaining} left, {rate_fmt}]")
            self._label = label
        self._bar.update(k - self._bar.n)
        if k >= n:
            self.close()

    def close(self) -> None:
        """End the current bar (its last state stays on the screen)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
