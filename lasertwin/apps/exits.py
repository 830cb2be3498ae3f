"""How a command ends: its exit code, its one line on stderr, and signals as interrupts.

Every ``lasertwin`` command ends in one of the codes of :data:`EXIT_CODES` (docs/cli.md): an
exception that reaches the command line is mapped to a code and one line by
:func:`exit_code_of`; SIGINT, SIGTERM and SIGHUP become :class:`lasertwin.exceptions.Interrupted`
for the command's duration (:func:`signals_as_interrupts`), so finished results are kept.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import threading
from typing import Any, Iterator

from lasertwin.exceptions import Interrupted, LaserTwinError

__all__ = ["EXIT_CODES", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INPUT", "EXIT_SYSTEM", "EXIT_INTERNAL",
           "EXIT_BROKEN_PIPE", "one_line", "report_error", "signals_as_interrupts", "exit_code_of", "quiet_stdout"]

EXIT_OK = 0
EXIT_FAILED = 1  # a trial or a check failed (--max-rmse, a recording that does not reproduce, a runaway)
EXIT_USAGE = 2  # argparse: an unknown flag, a missing or unparsable argument
EXIT_INPUT = 3  # a value, path, config file or output folder refused before work started
EXIT_SYSTEM = 4  # the OS or environment refused while working (disk full, permission, I/O, no viewer or display)
EXIT_INTERNAL = 5  # an unexpected exception: a bug
EXIT_BROKEN_PIPE = 128 + 13  # stdout closed under us (`lasertwin ... | head -0`)
#: 128 + N: stopped by signal N (130 SIGINT, 143 SIGTERM)
EXIT_CODES = {
    EXIT_OK: "ok", EXIT_FAILED: "a trial or a check failed", EXIT_USAGE: "usage error (argparse)",
    EXIT_INPUT: "input error: a flag value, path, config file or output folder refused before work started",
    EXIT_SYSTEM: "system error: the OS or environment refused while working (disk full, permission, I/O, no viewer)",
    EXIT_INTERNAL: "internal error (a bug): rerun with --debug for the traceback",
    128 + signal.SIGINT: "interrupted by SIGINT (Ctrl-C)", 128 + signal.SIGTERM: "stopped by SIGTERM",
    EXIT_BROKEN_PIPE: "stdout closed (broken pipe)",
}


def one_line(text: object) -> str:
    return " ".join(str(text).split())


def report_error(message: str) -> None:
    try:
        print(f"lasertwin: {one_line(message)}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr closed too: nothing more to say
        pass


@contextlib.contextmanager
def signals_as_interrupts() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in this (main) thread for the
    command's duration, so every command stops the same way on each: its ``finally`` blocks run
    (pools stopped, finished results kept) and main exits 128 + the signal.  A process forked
    meanwhile that did not set its own handlers takes the signal's default action instead."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    owner = os.getpid()

    def handler(signum: int, frame: Any) -> None:
        if os.getpid() != owner:  # a forked child (a pool worker): behave as if no handler were set
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise Interrupted(signum)

    names = [n for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)]
    previous = {}
    for name in names:
        sig = getattr(signal, name)
        current = signal.getsignal(sig)
        if current is signal.SIG_IGN:  # e.g. SIGINT under `nohup` or a background job: keep ignoring
            continue
        previous[sig] = current
        signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def exit_code_of(err: BaseException) -> tuple[int, str]:
    """(exit code, the one line to print) for an exception that reached the command line."""
    from lasertwin.exceptions import CameraError, UnreachableError, ViewerError

    if isinstance(err, KeyboardInterrupt):
        signum = getattr(err, "signum", signal.SIGINT)
        return 128 + signum, f"interrupted ({signal.Signals(signum).name}); finished results are kept"
    if isinstance(err, BrokenPipeError):
        return EXIT_BROKEN_PIPE, "error: stdout was closed (broken pipe); output lost"
    if isinstance(err, (CameraError, UnreachableError)):  # raised by a trial while it runs
        return EXIT_FAILED, f"error: a trial failed: {type(err).__name__}: {err}"
    if isinstance(err, ViewerError):  # the environment: no viewer at the URL, no display
        return EXIT_SYSTEM, f"error: {err}"
    if isinstance(err, LaserTwinError):  # ParameterError, OutputError, ControllerLoadError, ...
        return EXIT_INPUT, f"error: {err}"
    if isinstance(err, OSError):
        what = f"{err.filename}: " if getattr(err, "filename", None) else ""
        name = errno.errorcode.get(err.errno or 0, "")
        reason = err.strerror or str(err) or type(err).__name__
        return EXIT_SYSTEM, f"error: {what}{reason}" + (f" ({name})" if name else "")
    if isinstance(err, MemoryError):
        return EXIT_SYSTEM, "error: out of memory"
    if isinstance(err, RecursionError):
        return EXIT_INTERNAL, "internal error: RecursionError (rerun with --debug for the traceback)"
    return EXIT_INTERNAL, (f"internal error: {type(err).__name__}: {one_line(err)[:300]} "
                           "(rerun with --debug for the traceback)")


def quiet_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's last flush of a closed pipe is silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
