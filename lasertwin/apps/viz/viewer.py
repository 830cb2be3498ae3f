"""Live Rerun viewers: check that one listens at a ``--connect`` URL, start one for ``--spawn``,
each bounded by a timeout, so that a run without a viewer ends at once with a
:class:`lasertwin.exceptions.ViewerError` instead of waiting for ever.

Rerun's own gRPC sink retries an absent viewer without end and its flush ignores Ctrl-C, so the
checks are made here, before the first byte is logged: a TCP connection to the URL's host and
port (:data:`CONNECT_TIMEOUT_S`), and for ``--spawn`` a display to draw on and a viewer that
listens within :data:`SPAWN_TIMEOUT_S`.  At the end of a run the stream is flushed with
:data:`FLUSH_TIMEOUT_S`.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from typing import Any

from lasertwin.exceptions import ViewerError
from .options import DEFAULT_GRPC_URL, grpc_address

__all__ = ["CONNECT_TIMEOUT_S", "SPAWN_TIMEOUT_S", "FLUSH_TIMEOUT_S", "check_viewer", "spawn_viewer", "has_display"]

#: How long a viewer may take to accept a TCP connection [s].
CONNECT_TIMEOUT_S = 2.0
#: How long a spawned viewer may take to listen [s] (a native viewer starts in about a second).
SPAWN_TIMEOUT_S = 8.0
#: How long the end-of-run flush to a live viewer may take [s].
FLUSH_TIMEOUT_S = 10.0
_ADVICE = "write a file with --save FILE.rrd instead, and open it later with `rerun FILE.rrd`"


def _listening(host: str, port: int, timeout_s: float) -> OSError | None:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return None
    except OSError as err:
        return err


def check_viewer(url: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Raise ViewerError unless something accepts TCP connections at the gRPC ``url`` within
    ``timeout_s`` [s] (a malformed URL raises ParameterError)."""
    host, port = grpc_address(url)
    err = _listening(host, port, timeout_s)
    if err is not None:
        reason = "timed out" if isinstance(err, socket.timeout) else (err.strerror or str(err))
        raise ViewerError(f"--connect {url}: no Rerun viewer answers there ({reason}); start one with `rerun` "
                          f"(it listens on {DEFAULT_GRPC_URL}) and retry, or {_ADVICE}")


def has_display() -> bool:
    """Whether a native window can be opened (always on macOS and Windows; X11 or Wayland on Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_viewer(recording: Any, url: str = DEFAULT_GRPC_URL, timeout_s: float = SPAWN_TIMEOUT_S) -> None:
    """Start a native Rerun viewer listening at ``url`` (or use the one already there); raise
    ViewerError if there is no display or it does not listen within ``timeout_s`` [s]."""
    import rerun as rr

    host, port = grpc_address(url, "spawn")
    if _listening(host, port, 0.5) is None:
        return  # a viewer is already there: stream to it
    if not has_display():
        raise ViewerError(f"--spawn: no display to open a Rerun viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
                          f"{_ADVICE}, or start a viewer where there is a display and use --connect URL")
    try:
        rr.spawn(port=port, connect=False, recording=recording, hide_welcome_screen=True)
    except Exception as err:  # no viewer binary, port taken...
        raise ViewerError(f"--spawn: could not start a Rerun viewer ({err}); {_ADVICE}") from err
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if _listening(host, port, 0.5) is None:
            return
        time.sleep(0.2)
    raise ViewerError(f"--spawn: the Rerun viewer did not listen on port {port} within {timeout_s:g} s "
                      f"(it may have failed to open a window); {_ADVICE}")
