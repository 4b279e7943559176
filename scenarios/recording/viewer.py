"""Where a live recording goes: a spawned Rerun viewer, or a running one at a gRPC address.

``sliding-star run --live`` spawns a native viewer (or reuses the one already listening on the
port) and streams the run's recording to it while the recording is written to ``run.rrd``;
``--connect ADDR`` streams to a viewer or a ``rerun --serve-grpc`` / ``--serve-web`` server that
is already running. Addresses follow the Rerun command line: a port ``P`` means
``rerun+http://127.0.0.1:P/proxy``; a URL must use ``rerun://``, ``rerun+http://`` or
``rerun+https://`` and end in ``/proxy``.

``sliding-star replay --web`` serves the web viewer on one address (127.0.0.1 unless ``--bind``
says otherwise): the HTTP port ``--port`` (default 9090) and a free port of the same address
for the viewer's gRPC server (:func:`web_viewer`).
"""

from __future__ import annotations

import errno
import ipaddress
import os
import shutil
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, urlparse

import rerun as rr

from sliding_star.scenarios.outputs import OutputError
from sliding_star.errors import ParameterError

__all__ = ["DEFAULT_BIND", "DEFAULT_PORT", "DEFAULT_WEB_PORT", "WebViewer", "display_available", "rerun_executable",
           "spawn_viewer", "viewer_url", "web_viewer"]

#: Port of the native viewer's gRPC server (Rerun's default).
DEFAULT_PORT = 9876
#: Address and HTTP port of ``replay --web`` (this machine only; Rerun's own default binds 0.0.0.0).
DEFAULT_BIND = "127.0.0.1"
DEFAULT_WEB_PORT = 9090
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


@dataclass(frozen=True)
class WebViewer:
    """How ``replay --web`` serves a recording.

    Attributes
    ----------
    command : list of str
        The ``rerun`` command line.
    url : str
        The address to open in a browser.
    """

    command: list[str]
    url: str


def _bound(bind: str, port: int, chosen: bool = False) -> socket.socket:
    """A TCP socket bound to (bind, port), not listening.

    Raises
    ------
    ParameterError
        If ``chosen`` (the user asked for this port with ``--port``) and the port is in use: pick
        another one.
    OutputError
        If the operating system refuses the address or the port otherwise (the default port in use,
        no permission).
    """
    family = socket.AF_INET6 if ipaddress.ip_address(bind).version == 6 else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.bind((bind, port))
    except OSError as exc:
        sock.close()
        in_use = exc.errno == errno.EADDRINUSE
        reason = "in use (another viewer or server holds it)" if in_use else (exc.strerror or str(exc))
        message = f"--bind {bind} --port {port}: cannot serve the web viewer there: {reason}"
        if in_use and chosen:
            raise ParameterError(message + "; choose another --port (0: a free one)") from None
        raise OutputError(message) from None
    return sock


def web_viewer(rrd: Path, bind: str = DEFAULT_BIND, port: int | None = None) -> WebViewer:
    """The command serving ``rrd`` in the web viewer on ``bind:port`` and the address to open.

    The gRPC server the page reads from gets a free port of the same address. Both ports are
    checked here, before the viewer starts.

    Parameters
    ----------
    rrd : Path
        The recording.
    bind : str
        IP address to listen on (``127.0.0.1``: this machine only; ``0.0.0.0`` or ``::``: every
        network interface).
    port : int or None
        HTTP port of the web viewer, 0..65535 (0: a free one); None: ``DEFAULT_WEB_PORT``.

    Raises
    ------
    ParameterError
        If ``bind`` is not an IP address, ``port`` is out of range, or the port asked for is in use
        (bad input: exit 2).
    OutputError
        If the default port is in use (another viewer holds it) or the address cannot be bound
        (the OS-error exit).
    """
    chosen = port is not None
    port = DEFAULT_WEB_PORT if port is None else port
    try:
        address = ipaddress.ip_address(bind)
    except ValueError:
        raise ParameterError(f"--bind {bind!r}: not an IP address (e.g. 127.0.0.1, or 0.0.0.0 for every "
                             "interface)") from None
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ParameterError(f"--port {port!r}: a port must be in 0..65535 (0: a free one)")
    with _bound(bind, port, chosen) as web, _bound(bind, 0) as grpc:  # free now; released for the viewer to take
        web_port, grpc_port = web.getsockname()[1], grpc.getsockname()[1]
    host = socket.gethostname() if address.is_unspecified else (f"[{bind}]" if address.version == 6 else bind)
    command = [rerun_executable(), str(rrd), "--serve-web", "--bind", bind, "--web-viewer-port", str(web_port),
               "--port", str(grpc_port)]
    url = f"http://{host}:{web_port}?url=" + quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return WebViewer(command, url)
