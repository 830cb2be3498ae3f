"""One run at a time per output folder: a lock that dies with its owner.

The lock is a POSIX record lock (``fcntl.lockf``) on ``<folder>/.lock``.  Unlike ``flock``, a
record lock belongs to the process that took it, not to the open file: pool workers forked
while it is held do not hold it, and the kernel releases it the moment its owner dies, SIGKILL
included.  The file records the owner (pid, host, start time).  A lock file left by an owner
that is gone (its pid no longer runs) is stale: the next run takes it over and says so in one
log line; a live owner gets an :class:`OutputError` naming it.

Record locks do not exclude threads of one process, so a process-wide set of held folders
guards against two runs in one process.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
from pathlib import Path
from typing import Iterator

from lasertwin.exceptions import OutputError

__all__ = ["folder_lock", "LOCK_NAME"]

LOCK_NAME = ".lock"
_HELD: set[str] = set()
_HELD_GUARD = threading.Lock()
_log = logging.getLogger("lasertwin.apps.sweep")


def _owner(text: str) -> tuple[int | None, str]:
    """(pid, host) written in a lock file, or (None, "") if it holds none."""
    parts = text.split()
    try:
        return int(parts[0]), parts[1] if len(parts) > 1 else ""
    except (IndexError, ValueError):
        return None, ""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


@contextlib.contextmanager
def folder_lock(folder: Path, what: str = "sweep") -> Iterator[None]:
    """Hold ``folder``'s lock for the block; OutputError if another live run holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    key = os.path.realpath(folder)
    path = Path(folder) / LOCK_NAME
    with _HELD_GUARD:
        if key in _HELD:
            raise OutputError(f"another {what} is running into {folder} (in this process)")
        _HELD.add(key)
    try:
        if path.is_symlink() or (path.exists() and not path.is_file()):
            raise OutputError(f"{path} is not a regular file: remove it")
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            previous = os.pread(fd, 200, 0).decode("utf-8", "replace")
            try:
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                pid, host = _owner(previous)
                who = f" (pid {pid} on {host or 'this host'})" if pid else ""
                raise OutputError(f"another {what} is running into {folder}{who}: wait for it or stop it") from None
            pid, host = _owner(previous)
            if pid is not None and pid != os.getpid() and host == socket.gethostname() and not _alive(pid):
                _log.warning("lasertwin: took over the stale lock of %s pid %d in %s (that process is gone)",
                             what, pid, folder)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()} {socket.gethostname()} {time.time():.0f}\n".encode(), 0)
            try:
                yield
            finally:
                os.ftruncate(fd, 0)  # no owner recorded: a clean end leaves no stale lock
                fcntl.lockf(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)
    finally:
        with _HELD_GUARD:
            _HELD.discard(key)
