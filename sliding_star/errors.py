"""Exceptions raised by the testbed.

Every error carries a one-line message naming what is wrong, so that the command line can print
it as it is and exit with a non-zero status.
"""

from __future__ import annotations


class SlidingStarError(Exception):
    """Base class of every error this testbed raises on purpose."""


class ModelError(SlidingStarError):
    """An MJCF file that cannot be loaded or breaks the naming contract."""


class WorkspaceError(SlidingStarError, ValueError):
    """A platform position outside the reachable, well-conditioned workspace."""


class ParameterError(SlidingStarError, ValueError):
    """A parameter outside its allowed range (names the parameter and the range)."""


class NumericalError(SlidingStarError, ArithmeticError):
    """A simulation or a controller produced non-finite or unstable values."""
