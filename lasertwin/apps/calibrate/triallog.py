"""A lab's trial log: the CSV that ``lasertwin calibrate`` fits the twin to.

The format, one file per trial::

    # lines starting with '#' are comments (the lab's notes: date, specimen, camera settings)
    time_s,t_peak_c,d_f_m,r_c
    0.00,21.02,0.2412,21.00
    0.01,21.35,0.2408,21.07
    ...

* a header row naming the columns (any order): ``time_s`` (time since the laser opened, in [s],
  strictly increasing), ``t_peak_c`` (the camera's spot temperature, in [degC]), ``d_f_m`` (the
  measured fibre-to-tissue distance, in [m]) and, optionally, ``r_c`` (the reference r(t) the
  controller tracked, in [degC]); no other columns;
* one row per camera frame or robot sample; an empty ``t_peak_c`` or ``r_c`` cell (or ``nan``)
  is a missing value (a dropped frame); ``time_s`` and ``d_f_m`` must always be there;
* numbers in SI units with a '.' decimal point; values must be physical: T in [-50, 300] degC,
  0 < d_f < 5 m.

A bad file raises :class:`TrialLogError`, which names the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common.files import atomic_write
from lasertwin.exceptions import LaserTwinError

__all__ = ["COLUMNS", "OPTIONAL_COLUMNS", "MAX_LOG_BYTES", "TrialLog", "TrialLogError", "check_log_file",
           "read_trial_log", "write_trial_log", "log_from_series"]

#: Required columns.
COLUMNS = ("time_s", "t_peak_c", "d_f_m")
#: Optional columns.
OPTIONAL_COLUMNS = ("r_c",)
_MAY_BE_MISSING = ("t_peak_c", "r_c")
#: Size cap of one trial log [bytes]: a 90 s trial logged at the camera's 100 Hz is 9000 rows of
#: four numbers, about 0.4 MB; a rig logging at 1 kHz for ten minutes stays under 30 MB.
MAX_LOG_BYTES = 64 << 20
_LIMITS = {"t_peak_c": (-50.0, 300.0, "degC"), "r_c": (-50.0, 300.0, "degC"), "d_f_m": (0.0, 5.0, "m"),
           "time_s": (-math.inf, math.inf, "s")}


class TrialLogError(LaserTwinError, ValueError):
    """A trial log that cannot be read: ``path``, ``line`` (1-based, None for the whole file) and
    ``column`` (None when not one column) say where."""

    def __init__(self, path: str, line: int | None, column: str | None, message: str) -> None:
        self.path, self.line, self.column = path, line, column
        where = path + (f", line {line}" if line is not None else "") + (f", column {column}" if column else "")
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class TrialLog:
    """One trial as the lab logged it; arrays (n,), NaN where a value is missing.

    Attributes:
        time_s: [s] since the laser opened, strictly increasing.
        t_peak_c: camera spot temperature [degC].
        d_f_m: fibre-to-tissue distance [m].
        r_c: the reference [degC], or None if the log has no r_c column.
        source: where it came from (a path, or "twin").
    """

    time_s: np.ndarray
    t_peak_c: np.ndarray
    d_f_m: np.ndarray
    r_c: np.ndarray | None = None
    source: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])


def _number(text: str, path: str, line: int, column: str) -> float:
    t = text.strip()
    if t == "" or t.lower() == "nan":
        if column in _MAY_BE_MISSING:
            return math.nan
        raise TrialLogError(path, line, column, "empty cell (only t_peak_c and r_c may be missing)")
    try:
        v = float(t)
    except ValueError:
        raise TrialLogError(path, line, column, f"{t!r} is not a number") from None
    lo, hi, unit = _LIMITS[column]
    if not math.isfinite(v):
        raise TrialLogError(path, line, column, f"{t!r} is not finite")
    if not (lo <= v <= hi) or (column == "d_f_m" and v <= 0.0):
        raise TrialLogError(path, line, column, f"{v:g} {unit} is outside ({lo:g}, {hi:g}] {unit}")
    return v


def check_log_file(path: str | os.PathLike) -> None:
    """TrialLogError unless ``path`` is a regular file (not a directory, device, FIFO or socket)
    of at most :data:`MAX_LOG_BYTES`; reads nothing."""
    import stat

    p = str(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise TrialLogError(p, None, None, "no such file") from None
    except OSError as err:
        raise TrialLogError(p, None, None, err.strerror or str(err)) from None
    if not stat.S_ISREG(st.st_mode):
        raise TrialLogError(p, None, None, "not a regular file (a directory, device, pipe or socket)")
    if st.st_size > MAX_LOG_BYTES:
        raise TrialLogError(p, None, None, f"it has {st.st_size} bytes; a trial log has at most {MAX_LOG_BYTES}")


def read_trial_log(path: str | os.PathLike) -> TrialLog:
    """Read one trial log (module docstring for the format); TrialLogError on a bad file (one
    that :func:`check_log_file` refuses included, before a byte is read)."""
    p = str(path)
    check_log_file(p)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TrialLogError(p, None, None, "no such file") from None
    except UnicodeDecodeError as err:
        raise TrialLogError(p, None, None, f"not UTF-8 text ({err.reason} at byte {err.start})") from None
    header: list[str] | None = None
    cols: dict[str, list[float]] = {}
    last_t = -math.inf
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        cells = next(csv.reader(io.StringIO(raw)))
        if header is None:
            header = [c.strip() for c in cells]
            allowed = COLUMNS + OPTIONAL_COLUMNS
            for c in header:
                if c not in allowed:
                    raise TrialLogError(p, lineno, c, f"unknown column; the columns are {', '.join(allowed)} (r_c optional)")
            for c in COLUMNS:
                if c not in header:
                    raise TrialLogError(p, lineno, c, "required column missing from the header")
            if len(set(header)) != len(header):
                raise TrialLogError(p, lineno, None, "a column appears twice in the header")
            cols = {c: [] for c in header}
            continue
        if len(cells) != len(header):
            raise TrialLogError(p, lineno, None, f"{len(cells)} cells, the header has {len(header)}")
        for c, cell in zip(header, cells):
            cols[c].append(_number(cell, p, lineno, c))
        t = cols["time_s"][-1]
        if not t > last_t:
            raise TrialLogError(p, lineno, "time_s", f"{t:g} s is not after the previous row's {last_t:g} s")
        last_t = t
    if header is None:
        raise TrialLogError(p, None, None, "no header row (time_s,t_peak_c,d_f_m[,r_c])")
    if len(cols["time_s"]) < 2:
        raise TrialLogError(p, None, None, "fewer than two data rows")
    if not np.isfinite(cols["t_peak_c"]).any():
        raise TrialLogError(p, None, "t_peak_c", "no value in the whole file")
    arr = {c: np.asarray(v, dtype=float) for c, v in cols.items()}
    return TrialLog(arr["time_s"], arr["t_peak_c"], arr["d_f_m"], arr.get("r_c"), p)


def write_trial_log(path: str | os.PathLike, log: TrialLog, comments: tuple[str, ...] = ()) -> Path:
    """Write ``log`` in the lab format (atomically); missing values as empty cells."""
    names = list(COLUMNS) + (["r_c"] if log.r_c is not None else [])
    data = [log.time_s, log.t_peak_c, log.d_f_m] + ([log.r_c] if log.r_c is not None else [])

    def fmt(v: float) -> str:
        return "" if not math.isfinite(v) else f"{v:.9g}"

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            for c in comments:
                fh.write(f"# {c}\n")
            fh.write(",".join(names) + "\n")
            for row in zip(*data):
                fh.write(",".join(fmt(float(v)) for v in row) + "\n")

    return atomic_write(path, write)


def log_from_series(series: dict[str, Any], source: str = "twin") -> TrialLog:
    """The log a lab would have written of a twin trial (:class:`lasertwin.apps.trial.TrialResult`
    series): the camera's T_peak where a frame arrived, the measured d_f and r(t)."""
    return TrialLog(np.asarray(series["time_s"], dtype=float), np.asarray(series["t_measured_c"], dtype=float),
                    np.asarray(series["d_f_actual_m"], dtype=float), np.asarray(series["reference_c"], dtype=float), source)
