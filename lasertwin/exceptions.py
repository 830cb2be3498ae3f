"""Typed exceptions of lasertwin.

Every rejected input raises :class:`ParameterError` (a :class:`ValueError`), whose message names the
parameter, the value it got and the range it allows.  Code that catches ``ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["LaserTwinError", "ParameterError", "UnreachableError", "CameraError", "ControllerLoadError", "OutputError",
           "Interrupted", "ViewerError", "ControllerFailure", "TrialTimeout"]


class LaserTwinError(Exception):
    """Base class of every error lasertwin raises on purpose."""


class ParameterError(LaserTwinError, ValueError):
    """A parameter is outside its allowed range (wrong value, shape, type or unit)."""

    def __init__(self, name: str, value: object, allowed: str, detail: str = "") -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        self.detail = detail
        text = f"{name}={_short(value)} is invalid: allowed {allowed}"
        if detail:
            text += f" ({detail})"
        super().__init__(text)

    def __reduce__(self) -> tuple:
        # rebuilt from its own arguments (pickled from a worker process; the default would call
        # __init__ with the message alone and fail, breaking the whole process pool)
        return (type(self), (self.name, self.value, self.allowed, self.detail))


class UnreachableError(LaserTwinError, ValueError):
    """A commanded pose or focus distance lies outside what the robot can reach."""


class CameraError(LaserTwinError, RuntimeError):
    """The thermal camera cannot provide the requested measurement (e.g. the spot is out of view)."""


class ControllerLoadError(LaserTwinError, ValueError):
    """A plug-in controller cannot be loaded or reproduced (file or class missing, no ``update``,
    rejected parameters, source file changed since its hash was recorded); ``reason`` says which."""

    def __init__(self, message: str, reason: str) -> None:
        self.reason = reason
        super().__init__(message)

    def __reduce__(self) -> tuple:
        return (type(self), (self.args[0], self.reason))  # picklable from a worker process


class OutputError(LaserTwinError):
    """An output folder or a results file in it cannot be used: it holds another run's results, a
    resume file is corrupted (truncated JSON, a row that does not parse, a directory where a file
    should be), or another run holds its lock.  The message names the file and what to do."""


class ViewerError(LaserTwinError, RuntimeError):
    """A Rerun viewer cannot be reached (nothing listens at the ``--connect`` URL, it stopped
    answering) or started (``--spawn`` without a display, or the viewer did not come up); the
    message names the URL or option and what to do instead."""


class ControllerFailure(LaserTwinError, RuntimeError):
    """A controller failed during a trial: it raised, or returned something that is not a finite
    real number.  ``tick``, ``time_s`` and ``returned`` (a short text of what came back, or of the
    exception) say where; the loop ends the trial with status "failed" and keeps the rows before."""

    def __init__(self, tick: int, time_s: float, returned: str) -> None:
        self.tick, self.time_s, self.returned = int(tick), float(time_s), str(returned)
        super().__init__(f"the controller failed at tick {self.tick} (t = {self.time_s:.2f} s): {self.returned}")

    def __reduce__(self) -> tuple:
        return (type(self), (self.tick, self.time_s, self.returned))


class TrialTimeout(LaserTwinError, RuntimeError):
    """A trial ran longer in wall-clock time than its watchdog allows (``limit_s``); the loop ends
    it with status "timeout"."""

    def __init__(self, limit_s: float) -> None:
        self.limit_s = float(limit_s)
        super().__init__(f"the trial ran past its wall-clock limit of {self.limit_s:g} s")

    def __reduce__(self) -> tuple:
        return (type(self), (self.limit_s,))


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (a KeyboardInterrupt, so code that stops on Ctrl-C stops on
    either); ``signum`` says which.  The command line exits with 128 + signum."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signum)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
