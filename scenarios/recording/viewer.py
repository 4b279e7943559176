"""Where a live recording goes: a spawned Rerun viewer, or a running one at a gRPC address.

``sliding-star run --live`` spawns a native viewer (or reuses the one already listening on the
port) and streams the run's recording to it while the recording is written to ``run.rrd``;
``--connect ADDR`` streams to a viewer or a ``rerun --serve-grpc`` / ``--serve-web`` server that
is already running. Addresses follow the Rerun command line: a port ``P`` means
``rerun+http://127.0.0.1:P/proxy``; a URL must use ``rerun://``, ``rerun+http://`` or
``rerun+https://`` and end in ``/proxy``.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path
from urllib.parse import urlparse

import rerun as rr

from sliding_star.errors import ParameterError

__all__ = ["DEFAULT_PORT", "display_available", "rerun_executable", "spawn_viewer", "viewer_url"]

#: Port of the native viewer's gRPC server (Rerun's default).
DEFAULT_PORT = 9876
_SCHEMES = ("rerun", "rerun+http", "rerun+https")


def viewer_url(address: str | int) -> str:
    """The gRPC proxy URL of a viewer given as a port or a URL.

    Raises
    ------
    ParameterError
        If ``address`` is neither a port in 1..65535 nor a ``rerun[+http[s]]://host:port/proxy`` URL.
    """
    text = str(address).strip()
    if text.isdigit():
        port = int(text)
        if not 1 <= port <= 65535:
            raise ParameterError(f"--connect {text}: a port must be in 1..65535")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    url = urlparse(text)
    if url.scheme not in _SCHEMES or not url.netloc or url.path.rstrip("/") != "/proxy":
        raise ParameterError(f"--connect {text!r}: expected a port or a URL like "
                             f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy")
    return text


def rerun_executable() -> str:
    """The ``rerun`` command of this environment (beside the Python executable), else the one on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.is_file() else (shutil.which("rerun") or "rerun")


def display_available() -> bool:
    """Whether a native window can open: always off Linux; on Linux, an X11 or Wayland display is set."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_viewer(port: int = DEFAULT_PORT) -> str:
    """Start a native Rerun viewer listening on ``port`` (or use the one already there) and
    return its gRPC proxy URL.

    Raises
    ------
    ParameterError
        If there is no display to open a window on (use ``--connect`` to a ``--serve-web`` viewer).
    """
    if not display_available():
        raise ParameterError("--live: no display (DISPLAY and WAYLAND_DISPLAY are unset); start "
                             "`rerun --serve-web` and pass --connect 9876 instead")
    rr.spawn(port=port, connect=False, hide_welcome_screen=True, executable_path=rerun_executable())
    return viewer_url(port)
