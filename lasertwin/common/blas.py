"""BLAS held to one thread (:func:`one_blas_thread`): a tick's matrix products are small (the
solver's modes, the camera's stencils), and a threaded product only contends for the cores."""

from __future__ import annotations

import functools
import threading
from typing import Any

from threadpoolctl import ThreadpoolController

__all__ = ["one_blas_thread"]


@functools.cache
def _blas_controller() -> ThreadpoolController:
    """The process's BLAS libraries, found once (finding them costs milliseconds; a limit then
    costs microseconds)."""
    return ThreadpoolController()


@functools.cache
def _blas_libraries() -> tuple:
    return tuple(lib for lib in _blas_controller().lib_controllers if lib.user_api == "blas")


class _OneBlasThread:
    """The context of :func:`one_blas_thread`: each BLAS library's thread count is read, set to
    one where it is not, and put back on exit (a few foreign calls, where threadpoolctl's
    general ``limit`` re-reads every library's whole description each time).  Nested in another
    (the runner holds one over a trial's loop, each tick's step opens its own), it does nothing:
    the outermost one sets and restores, so a tick pays no foreign call."""

    __slots__ = ()
    #: how many of these contexts are open in the process (BLAS's thread count is per process),
    #: and the counts the outermost one put back on exit
    _depth = 0
    _restore: list = []
    _lock = threading.Lock()

    def __enter__(self) -> "_OneBlasThread":
        cls = _OneBlasThread
        with cls._lock:
            if cls._depth == 0:
                restore = []
                for lib in _blas_libraries():
                    n = lib.num_threads
                    if n is not None and n != 1:
                        lib.set_num_threads(1)
                        restore.append((lib, n))
                cls._restore = restore
            cls._depth += 1
        return self

    def __exit__(self, *exc: Any) -> None:
        cls = _OneBlasThread
        with cls._lock:
            cls._depth -= 1
            if cls._depth == 0:
                for lib, n in reversed(cls._restore):
                    lib.set_num_threads(n)
                cls._restore = []


def one_blas_thread() -> Any:
    """A context in which BLAS runs on one thread: a tick's matrix products are small, and a
    threaded product only contends for the cores (several times slower on a loaded machine,
    and with workers of a pool side by side).  Contexts nest: only the outermost sets and
    restores the thread counts."""
    return _OneBlasThread()
