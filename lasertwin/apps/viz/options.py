"""Where a recording goes: a .rrd file, a spawned viewer, a running viewer's gRPC URL; the
command-line options that ask for them (``--save``, ``--spawn``, ``--connect``,
``--snapshot-rate``), checked before any trial runs."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["DEFAULT_SNAPSHOT_PERIOD_S", "DEFAULT_GRPC_URL", "ViewerOptions", "add_viewer_args", "viewer_options",
           "rrd_path", "grpc_address"]

#: Snapshot period the CLI asks the twin for [s] (10 Hz): the heat changes over seconds, the fibre
#: moves at most 30 mm per 0.1 s at the robot's 0.3 m/s, and 10 Hz plays smoothly.
DEFAULT_SNAPSHOT_PERIOD_S = 0.1
#: Where ``--connect`` without a URL sends the stream: the local viewer's default gRPC proxy.
DEFAULT_GRPC_URL = "rerun+http://127.0.0.1:9876/proxy"
_SCHEMES = {"rerun": 443, "rerun+http": 80, "rerun+https": 443}


def rrd_path(path: Any, name: str = "path") -> Path:
    """``path`` as a Path ending in .rrd that is not a folder (ParameterError otherwise)."""
    try:
        p = Path(path)
    except TypeError:
        raise ParameterError(name, path, "a file path ending in .rrd") from None
    if p.suffix != ".rrd" or p.name == ".rrd":
        raise ParameterError(name, str(path), "a file path ending in .rrd")
    if p.exists() and p.is_dir():
        raise ParameterError(name, str(path), "a file path ending in .rrd (this is a folder)")
    return p


def grpc_address(url: Any, name: str = "connect") -> tuple[str, int]:
    """(host, port) of a Rerun gRPC URL ``rerun+http://HOST:PORT/proxy`` (schemes rerun,
    rerun+http, rerun+https); ParameterError naming ``name`` if it is not one."""
    allowed = f"a Rerun gRPC URL such as {DEFAULT_GRPC_URL}"
    if not isinstance(url, str) or not url or any(c.isspace() for c in url):
        raise ParameterError(name, url, allowed)
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as err:
        raise ParameterError(name, url, allowed, str(err)) from None
    if parts.scheme not in _SCHEMES:
        raise ParameterError(name, url, allowed, f"scheme {parts.scheme or 'missing'!r}, not one of {sorted(_SCHEMES)}")
    if not parts.hostname:
        raise ParameterError(name, url, allowed, "no host")
    if parts.path.rstrip("/") != "/proxy" or parts.query or parts.fragment:
        raise ParameterError(name, url, allowed, "the path must be /proxy")
    return parts.hostname, port if port is not None else _SCHEMES[parts.scheme]


@dataclass(frozen=True)
class ViewerOptions:
    """Where a recording goes.  ``enabled`` is False when nothing was asked for (then nothing is
    written and no viewer is started).

    Attributes:
        save: .rrd path to write, or None.
        spawn: start a local Rerun viewer and stream to it.
        connect: gRPC URL of a running viewer to stream to, or None (checked by :func:`grpc_address`).
        snapshot_period_s: snapshot period to ask the twin for [s].
    """

    save: Path | None = None
    spawn: bool = False
    connect: str | None = None
    snapshot_period_s: float = DEFAULT_SNAPSHOT_PERIOD_S

    def __post_init__(self) -> None:
        if self.save is not None:
            object.__setattr__(self, "save", rrd_path(self.save, "save"))
        if not isinstance(self.spawn, bool):
            raise ParameterError("spawn", self.spawn, "True or False")
        if self.connect is not None:
            grpc_address(self.connect)
        check.in_range("snapshot_period_s", self.snapshot_period_s, 0.01, 10.0, "s")

    @property
    def enabled(self) -> bool:
        return self.save is not None or self.spawn or self.connect is not None


def add_viewer_args(parser: argparse.ArgumentParser) -> None:
    """Add ``--save PATH.rrd``, ``--spawn``, ``--connect [URL]`` and ``--snapshot-rate HZ`` (the
    options of Rerun's ``script_add_args`` that make sense here; none given: no recording)."""
    group = parser.add_argument_group("Rerun viewer output (none given: no recording)")
    group.add_argument("--save", metavar="PATH.rrd", default=None, help="write a Rerun recording of the run to this .rrd file")
    group.add_argument("--spawn", action="store_true", help="start a Rerun viewer (needs a display) and stream the run to it")
    group.add_argument(
        "--connect", metavar="URL", nargs="?", const=DEFAULT_GRPC_URL, default=None,
        help=f"stream to a running Rerun viewer (default URL {DEFAULT_GRPC_URL})",
    )
    group.add_argument(
        "--snapshot-rate", metavar="HZ", type=float, default=1.0 / DEFAULT_SNAPSHOT_PERIOD_S,
        help=f"3-D and image snapshots per simulated second (default {1.0 / DEFAULT_SNAPSHOT_PERIOD_S:g})",
    )


def viewer_options(args: argparse.Namespace) -> ViewerOptions:
    """The :class:`ViewerOptions` of arguments parsed with :func:`add_viewer_args` (a malformed
    ``--connect`` URL or ``--save`` path raises ParameterError here, before any trial runs)."""
    rate = check.in_range("snapshot_rate", getattr(args, "snapshot_rate", 10.0), 0.1, 100.0, "Hz")
    save = getattr(args, "save", None)
    return ViewerOptions(
        save=Path(save) if save is not None else None,
        spawn=bool(getattr(args, "spawn", False)),
        connect=getattr(args, "connect", None),
        snapshot_period_s=1.0 / rate,
    )
