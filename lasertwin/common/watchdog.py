"""A wall-clock limit on a block of code: the watchdog that ends a stuck trial.

:func:`watchdog` raises :class:`lasertwin.exceptions.TrialTimeout` in the block once it has run
``limit_s`` seconds of wall-clock time.  In a process's main thread it arms ``SIGALRM``
(``setitimer``), so a block stuck in one long call (a controller that sleeps) is ended too,
wherever the interpreter next runs Python code; elsewhere (another thread, no ``setitimer``) the
caller's own check, :meth:`Watchdog.check`, is all there is.  The loop calls that check once a
tick, so either way a trial ends within a tick of its limit when the ticks themselves return.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from typing import Any, Iterator

from lasertwin.exceptions import TrialTimeout

__all__ = ["Watchdog", "watchdog"]


class Watchdog:
    """The limit of one block: ``check()`` raises TrialTimeout once ``limit_s`` has passed
    (None: never)."""

    def __init__(self, limit_s: float | None) -> None:
        self.limit_s = limit_s
        self._start = time.monotonic()

    def check(self) -> None:
        if self.limit_s is not None and time.monotonic() - self._start > self.limit_s:
            raise TrialTimeout(self.limit_s)


@contextlib.contextmanager
def watchdog(limit_s: float | None) -> Iterator[Watchdog]:
    """Hold the block to ``limit_s`` seconds of wall-clock time (None: no limit; module docstring).
    A handler of SIGALRM already set by someone else is left alone (only the tick check runs)."""
    dog = Watchdog(limit_s)
    armed = False
    old: Any = None
    if (limit_s is not None and hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, signal.SIG_IGN, None)):

        def ring(signum: int, frame: Any) -> None:
            raise TrialTimeout(limit_s)

        old = signal.signal(signal.SIGALRM, ring)
        signal.setitimer(signal.ITIMER_REAL, float(limit_s))
        armed = True
    try:
        yield dog
    finally:
        if armed:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, old)
