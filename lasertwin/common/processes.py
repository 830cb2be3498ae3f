"""Worker processes that never outlive the run that started them.

A pool worker must not survive its parent: an orphan keeps computing for nobody and, before
this module, kept the sweep's folder lock.  Three things see to it:

* :func:`die_with_parent` (Linux): ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` through ctypes, so the
  kernel kills the worker the moment its parent dies, whatever killed the parent (SIGKILL
  included, which no handler can catch); a worker whose parent died before the call exits at
  once.  Elsewhere it does nothing (returns False).
* :func:`worker_init`, the pool's initializer: the worker ignores SIGINT (Ctrl-C reaches the
  whole foreground process group; the parent alone decides what an interrupt means, so a
  worker prints no traceback) and takes SIGTERM's default action (the parent's handler,
  inherited through fork, would turn it into an exception).
* :func:`stop_pool`: on every exit path that is not a normal end (an interrupt, an error, the
  caller closing the generator early), the workers are terminated, not waited for: their
  trials in flight are lost anyway and run again on resume; a result cut off in the pipe by
  that cannot hold the shutdown.

:func:`worker_pool` is a ``ProcessPoolExecutor`` with all of this (fork start method on Linux,
where the workers are children of this process and so covered by the death signal).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor

__all__ = ["die_with_parent", "worker_init", "worker_pool", "pool_context", "tracked", "stop_pool"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(expected_parent: int | None = None, sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux only).

    If ``expected_parent`` is given and this process's parent is no longer it (the parent died
    between the fork and this call), exit at once.  Returns True if the death signal is set."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        ok = libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl (musl without it, ...)
        ok = False
    if expected_parent is not None and os.getppid() != expected_parent:
        os._exit(1)  # the parent is already gone: nobody wants this worker's results
    return ok


#: In a worker: the queue on which it says which job it starts (:func:`worker_pool`'s ``started``).
_STARTED = None


def worker_init(parent_pid: int, started: object = None) -> None:
    """Initializer of a pool worker: dies with ``parent_pid``, ignores SIGINT, default SIGTERM;
    ``started``: a queue on which :func:`tracked` jobs say they start."""
    global _STARTED
    _STARTED = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    die_with_parent(parent_pid)


def worker_pool(workers: int, started: object = None) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes set up by :func:`worker_init`; ``started``: a
    queue of the pool's context (:func:`pool_context`) on which :func:`tracked` jobs say they
    start, so that the caller knows which jobs were in flight when a worker died."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=pool_context(), initializer=worker_init,
                               initargs=(os.getpid(), started))


def pool_context() -> object:
    """The multiprocessing context of :func:`worker_pool` (fork on Linux, else the default)."""
    return multiprocessing.get_context("fork") if sys.platform.startswith("linux") else multiprocessing.get_context()


def tracked(index: int, func: object, job: tuple) -> object:
    """Run ``func(*job)`` in a worker after putting ``index`` on the pool's ``started`` queue."""
    if _STARTED is not None:
        _STARTED.put(index)  # type: ignore[attr-defined]
    return func(*job)  # type: ignore[operator]


def stop_pool(pool: ProcessPoolExecutor, finished: bool) -> None:
    """Shut ``pool`` down: wait for it after a normal end (``finished``), else terminate its
    workers first (an interrupt must not wait a trial's length for them)."""
    if not finished:
        # The executor keeps its processes in a private dict; there is no public terminate.
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for proc in procs:
            try:
                proc.terminate()
            except (OSError, AttributeError):  # already gone
                pass
        for proc in procs:  # SIGTERM is not caught by a worker; SIGKILL any that is stuck anyway
            try:
                proc.join(timeout=2.0)
                if proc.is_alive():
                    proc.kill()
                    proc.join(timeout=2.0)
            except (OSError, AttributeError, ValueError, AssertionError):
                pass
        # A worker killed while it was sending a result leaves half a message in the result
        # pipe, and the executor's manager thread waits in recv() for the rest, for ever: this
        # process holds the pipe's write end too, so no end of file comes.  With every worker
        # gone, closing that end gives the reader its end of file; the manager thread then
        # marks the pool broken and ends, and the shutdown below can join it.
        queue = getattr(pool, "_result_queue", None)
        writer = getattr(queue, "_writer", None)
        if writer is not None and not any(_alive(proc) for proc in procs):
            try:
                writer.close()
            except OSError:
                pass
    pool.shutdown(wait=True, cancel_futures=True)


def _alive(proc: object) -> bool:
    try:
        return bool(proc.is_alive())  # type: ignore[attr-defined]
    except (OSError, AttributeError, ValueError, AssertionError):
        return False
