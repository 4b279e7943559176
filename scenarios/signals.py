"""SIGINT, SIGTERM and SIGHUP handled alike: each one stops the command by raising
:class:`Interrupted` in the main thread, so that every ``finally`` and ``with`` block runs
(staging folders removed, folder locks released, worker processes and the viewer ended).

Child processes are tied to their parent: :func:`die_with_parent` asks the Linux kernel to
send SIGTERM to the calling process when its parent ends, even when the parent is killed
with SIGKILL and cannot clean up.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import multiprocessing
import os
import signal
import sys
from typing import Iterator

#: The signals handled (SIGHUP: the terminal closed), and the exit status of each (128 + signal number).
HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_PR_SET_PDEATHSIG = 1


class Interrupted(KeyboardInterrupt):
    """The command was stopped by SIGINT, SIGTERM or SIGHUP.

    Attributes
    ----------
    signum : int
        The signal received.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_status(self) -> int:
        """128 + the signal number: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP."""
        return 128 + self.signum


class _Handler:
    """Raises :class:`Interrupted` on the first signal; later ones are ignored while the
    command cleans up."""

    def __init__(self) -> None:
        self.received: int | None = None

    def __call__(self, signum: int, frame: object) -> None:
        if self.received is not None:
            return
        self.received = signum
        raise Interrupted(signum)


@contextlib.contextmanager
def handled() -> Iterator[_Handler]:
    """Handle SIGINT, SIGTERM and SIGHUP inside the block (main thread only), restore the previous
    handlers afterwards."""
    handler = _Handler()
    saved = {s: signal.getsignal(s) for s in HANDLED}
    for s in HANDLED:
        signal.signal(s, handler)
    try:
        yield handler
    finally:
        for s, previous in saved.items():
            signal.signal(s, previous)


def die_with_parent(signum: int = signal.SIGTERM) -> None:
    """Have the kernel send ``signum`` to this process when its parent ends (Linux only;
    elsewhere nothing happens)."""
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0)


def worker_signals() -> None:
    """In a worker process: ignore SIGINT and SIGHUP (the parent handles a Ctrl-C or a closed
    terminal and ends its workers), end on SIGTERM, and end with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(signal.SIGTERM)
    parent = multiprocessing.parent_process()
    if parent is not None and not parent.is_alive():  # it ended while this worker started
        os._exit(1)
