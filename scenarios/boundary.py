"""The error boundary of the ``sliding-star`` command: every foreseeable error becomes one line
on stderr and a documented exit status; only a genuine bug prints a traceback, with a line
asking to report it.

Exit status (docs/reliability.md):

* 0 success;
* 1 a run stopped on a numerical failure (its outputs are written and readable);
* 2 bad input: a scenario file, key, value or flag, a budget refused, an output folder that
  exists or is being written by another command (nothing written);
* 3 the operating system refused: a file that cannot be read or written, a read-only or full
  file system, a closed or full output stream, memory exhausted (nothing written);
* 4 a bug in the testbed (a traceback and a request to report it);
* 130 and 143 stopped by SIGINT or SIGTERM (nothing written).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import traceback
import warnings
from typing import Callable

from sliding_star.scenarios import config
from sliding_star.scenarios.budget import LIMITS
from sliding_star.scenarios.outputs import OutputError, os_message
from sliding_star.scenarios.schema import ScenarioError
from sliding_star.scenarios.signals import Interrupted
from sliding_star.errors import SlidingStarError

EXIT_OK, EXIT_FAILED_RUN, EXIT_BAD_INPUT, EXIT_OS, EXIT_BUG = 0, 1, 2, 3, 4

#: Most worker processes of a sweep.
MAX_WORKERS = 256

_REPORT = ("sliding-star: this is a bug in the testbed; please report it with the command line, the scenario "
           "file and the lines above")


def _say(prog: str, message: str) -> None:
    """One line on stderr (a message that would span lines is joined)."""
    line = " ".join(str(message).split("\n"))
    with contextlib.suppress(OSError, ValueError):
        print(f"{prog}: {line}", file=sys.stderr, flush=True)


def tolerant_streams() -> None:
    """Characters the terminal's encoding cannot show (an ASCII terminal and ``µ``) are
    replaced instead of failing."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            with contextlib.suppress(ValueError, OSError):
                reconfigure(errors="backslashreplace")


def _silence_stdout() -> None:
    """Point stdout at /dev/null (after a closed pipe, so that the final flush is quiet)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _in_range(value: float, lo: float, hi: float, lo_open: bool) -> bool:
    return math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi


def check_flags(args: argparse.Namespace) -> None:
    """The numeric flags share the ranges of the scenario keys they override.

    Raises
    ------
    ScenarioError
        Naming the flag and its range.
    """
    duration = config.TIMING.key("duration")
    seed = config.SCENARIO.key("seed")
    checks = (("duration", "--duration", 0.0, duration.hi, True, "seconds"),
              ("seed", "--seed", seed.lo, seed.hi, False, "an integer"),
              ("seeds", "--seeds", 1, LIMITS.sweep_runs, False, "an integer"),
              ("workers", "--workers", 1, MAX_WORKERS, False, "an integer"))
    for attr, flag, lo, hi, lo_open, what in checks:
        value = getattr(args, attr, None)
        if value is not None and not _in_range(float(value), lo, hi, lo_open):
            left = "(" if lo_open else "["
            raise ScenarioError(f"{flag} {value:g}: out of range {left}{lo:g}, {hi:g}] ({what})")


#: Most warnings printed after a command (one line each; the rest counted).
MAX_WARNINGS = 2


def guarded(func: Callable[[argparse.Namespace], int], args: argparse.Namespace, prog: str = "sliding-star") -> int:
    """Run a command; map every foreseeable error to one line on stderr and its exit status.
    Warnings (MuJoCo's among them) are recorded and printed afterwards, one line each."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        code = _guarded(func, args, prog)
    texts = list(dict.fromkeys(f"warning: {w.category.__name__}: {w.message}" for w in caught))
    for text in texts[:MAX_WARNINGS]:
        _say(prog, text)
    if len(texts) > MAX_WARNINGS:
        _say(prog, f"and {len(texts) - MAX_WARNINGS} more warning(s)")
    return code


def _guarded(func: Callable[[argparse.Namespace], int], args: argparse.Namespace, prog: str) -> int:
    """``guarded`` without the warnings.

    Long: one ``except`` clause per error class, in the order of precedence, reads best as one block.
    """
    try:
        check_flags(args)
        code = func(args)
        sys.stdout.flush()  # a full or closed stdout fails here, not at exit
        return code
    except Interrupted as exc:
        _say(prog, f"stopped by {exc}; nothing written")
        return exc.exit_status
    except KeyboardInterrupt:
        _say(prog, "stopped by SIGINT; nothing written")
        return 130
    except OutputError as exc:
        _say(prog, str(exc))
        return EXIT_OS
    except SlidingStarError as exc:
        _say(prog, str(exc))
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        _silence_stdout()
        _say(prog, "standard output was closed (a pipe reader ended); stopped")
        return EXIT_OS
    except OSError as exc:
        if getattr(exc, "filename", None) is None and exc.errno is not None and _stdout_failed():
            _silence_stdout()
            _say(prog, f"standard output: {os_message(exc)}")
        else:
            _say(prog, os_message(exc))
        return EXIT_OS
    except MemoryError:
        _say(prog, "out of memory (see the work budget in docs/reliability.md)")
        return EXIT_OS
    except Exception:  # a genuine bug: the traceback, and a request to report it
        traceback.print_exc()
        _say(prog, _REPORT.removeprefix(f"{prog}: "))
        return EXIT_BUG


def _stdout_failed() -> bool:
    """Standard output cannot be written (full device, closed)."""
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        return True
    return False


__all__ = ["EXIT_BAD_INPUT", "EXIT_BUG", "EXIT_FAILED_RUN", "EXIT_OK", "EXIT_OS", "MAX_WORKERS", "ScenarioError",
           "check_flags", "guarded", "tolerant_streams"]
