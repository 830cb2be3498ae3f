"""Typed exceptions of lasertwin.

Every rejected input raises :class:`ParameterError` (a :class:`ValueError`), whose message names the
parameter, the value it got and the range it allows.  Code that catches ``ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["LaserTwinError", "ParameterError", "UnreachableError", "CameraError", "ControllerLoadError", "OutputError",
           "Interrupted", "ViewerError"]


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


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (a KeyboardInterrupt, so code that stops on Ctrl-C stops on
    either); ``signum`` says which.  The command line exits with 128 + signum."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signum)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
