"""What a recording is made from: a finished trial's result checked, the outputs asked for
checked, and the recording id derived from the trial (the same trial, the same id)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.exceptions import ParameterError
from .options import DEFAULT_GRPC_URL, grpc_address, rrd_path

__all__ = ["check_result", "config_text", "content_recording_id", "check_outputs", "fmt"]


def check_result(result: Any) -> tuple[dict[str, np.ndarray], list[Any]]:
    """(series as float arrays, snapshots) of a TrialResult; ParameterError if it is not one."""
    for attr in ("series", "config", "snapshots"):
        if not hasattr(result, attr):
            raise ParameterError("result", type(result).__name__, f"a TrialResult (it has no .{attr})")
    s = {k: np.asarray(v, dtype=np.float64) for k, v in result.series.items()}
    if "time_s" not in s or s["time_s"].ndim != 1:
        raise ParameterError("result.series", sorted(s), "a dict with a 1-D 'time_s' column")
    n = s["time_s"].size
    bad = [k for k, v in s.items() if v.shape != (n,)]
    if bad:
        raise ParameterError("result.series", f"columns {bad} not of length {n}", "1-D columns of one length")
    if n and not (np.all(np.isfinite(s["time_s"])) and np.all(np.diff(s["time_s"]) > 0)):
        raise ParameterError("result.series['time_s']", "non-increasing or non-finite times", "strictly increasing [s]")
    snaps = list(result.snapshots or [])
    times = [float(sn.time_s) for sn in snaps]
    if any(not math.isfinite(t) for t in times) or any(b <= a for a, b in zip(times, times[1:])):
        raise ParameterError("result.snapshots", "non-increasing snapshot times", "strictly increasing time_s [s]")
    return s, snaps


def config_text(cfg: Any) -> str | None:
    if not (dataclasses.is_dataclass(cfg) and not isinstance(cfg, type)):
        return None
    from lasertwin import __version__
    from lasertwin.common.serial import to_dict

    return json.dumps({"lasertwin_version": __version__, "config": to_dict(cfg)}, indent=1)


def content_recording_id(config: Any, s: dict[str, np.ndarray]) -> str:
    """A UUID from the trial's config and series: equal for the same trial, different otherwise."""
    h = hashlib.sha256()
    h.update((config_text(config) or repr(config)).encode())
    for key in sorted(s):
        h.update(key.encode())
        h.update(np.ascontiguousarray(s[key], dtype=np.float64).tobytes())
    return str(uuid.UUID(bytes=h.digest()[:16], version=5))


def check_outputs(path: Any, spawn: Any, connect: Any) -> tuple[Path | None, bool, str | None]:
    target = rrd_path(path) if path is not None else None
    if not isinstance(spawn, bool):
        raise ParameterError("spawn", spawn, "True or False")
    if connect is True:
        connect = DEFAULT_GRPC_URL
    if connect is False:
        connect = None
    if connect is not None:
        grpc_address(connect)
    return target, spawn, connect


def fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, (float, int, np.floating, np.integer)) else str(value)
