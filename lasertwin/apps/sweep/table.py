"""The append-only, crash-safe CSV of finished trials (``trials.csv``)."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lasertwin.common.files import atomic_write
from lasertwin.exceptions import OutputError
from lasertwin.tasks.errors import ERROR_KEYS
from .plan import SweepTrial
from .spec import SPECIMEN_FIELDS, SweepSpec

__all__ = [
    "METRIC_COLUMNS", "STATUSES", "TABLE_NAME", "Table", "table_columns", "format_value", "parse_value", "make_row",
    "read_table",
]

#: Metrics of one trial written to the table (keys of TrialResult.metrics).
METRIC_COLUMNS = (
    "rmse_measured_k", "rmse_true_k", "hold_rmse_true_k", "overshoot_k", "max_true_c",
    "settling_time_s", "d_f_min_m", "d_f_max_m", "time_over_limit_s", *ERROR_KEYS,
)
#: Statuses of a row: TrialResult.status, or "error" (the trial raised).
STATUSES = ("ok", "interlock", "runaway", "error")
TABLE_NAME = "trials.csv"


# ---------------------------------------------------------------------------------------- table
def table_columns(spec: SweepSpec) -> list[str]:
    swept = list(spec.swept_keys)
    specimen = [f"specimen.{f}" for f in SPECIMEN_FIELDS if f"specimen.{f}" not in swept]
    return (["trial", "index", "tissue", "grid_index", "draw_index", "replicate", "seed"] + specimen + swept
            + list(METRIC_COLUMNS) + ["wall_time_s", "loop_time_s", "host", "status", "interlock", "error"])


def format_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (tuple, list)):
        return json.dumps([float(v) if isinstance(v, float) else v for v in value])
    return " ".join(str(value).split())  # one line: a row is one line of the table


def parse_value(text: str) -> Any:
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    if text[0] == "[":
        try:
            return tuple(json.loads(text))
        except ValueError:
            return text
    try:
        return int(text) if text.lstrip("-").isdigit() else float(text)
    except ValueError:
        return text


def make_row(trial: SweepTrial, outcome: dict[str, Any], columns: list[str]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "trial": trial.trial_id, "index": trial.index, "tissue": trial.tissue, "grid_index": trial.grid_index,
        "draw_index": trial.draw_index, "replicate": trial.replicate, "seed": trial.config.bench.seed,
    }
    for f in SPECIMEN_FIELDS:
        row[f"specimen.{f}"] = getattr(trial.config.bench.specimen, f)
    row.update(dict(trial.values))
    row.update(outcome)
    return {c: row.get(c) for c in columns}


class Table:
    """The append-only CSV of finished trials.

    ``trial_id_of(index)`` (the plan's name of trial ``index``) and ``n_trials`` let
    :meth:`open` check every row it finds against the sweep."""

    def __init__(self, path: Path, columns: list[str], trial_id_of: Callable[[int], str] | None = None,
                 n_trials: int | None = None) -> None:
        self.path = path
        self.columns = columns
        self.trial_id_of = trial_id_of
        self.n_trials = n_trials

    def read(self) -> dict[int, str]:
        """Check the table without changing it: the status of each finished trial by index (the
        last row of a trial wins; a trailing partial line is not a row).  OutputError, naming
        the file and line, if it is not this sweep's table or a row is corrupted (a trial index
        or name that is not the plan's, an unknown status)."""
        return self._read()[0]

    def open(self) -> dict[int, str]:
        """:meth:`read`, after creating the file (its header) if it is missing, and cutting a
        trailing partial line (an interrupted append: that trial is not done)."""
        done, end, size = self._read()
        if size is None:
            header = _csv_line(self.columns)

            def write(tmp: str) -> None:
                with open(tmp, "w", encoding="utf-8", newline="") as fh:
                    fh.write(header)
            atomic_write(self.path, write)
        elif end < size:
            with open(self.path, "r+b") as fh:
                fh.truncate(end)
                fh.flush()
                os.fsync(fh.fileno())
        return done

    def _read(self) -> tuple[dict[int, str], int, int | None]:
        """(done, length of the whole rows in bytes, file size or None if there is no table)."""
        if self.path.is_symlink() or (self.path.exists() and not self.path.is_file()):
            raise OutputError(f"{self.path} is not a regular file (a directory?): remove it or use another output folder")
        if not self.path.exists() or self.path.stat().st_size == 0:
            return {}, 0, None
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        try:
            text = data[:end].decode("utf-8")
        except UnicodeDecodeError as err:
            raise OutputError(f"{self.path} is not UTF-8 text (byte {err.start}): the table is corrupted; "
                              "use another output folder") from None
        if not text:
            raise OutputError(f"{self.path} has no whole header line: remove it or use another output folder")
        rows = _read_rows(text, self.path)
        if rows[0] != self.columns:
            raise OutputError(f"{self.path}: its columns differ from this sweep's; use another output folder")
        done: dict[int, str] = {}
        position = {c: i for i, c in enumerate(self.columns)}
        for line, vals in rows[1:]:
            index, status = parse_value(vals[position["index"]]), vals[position["status"]]
            self._check_row(line, index, vals[position["trial"]], status)
            done[index] = status
        return done, end, len(data)

    def _check_row(self, line: int, index: Any, trial: str, status: str) -> None:
        where = f"{self.path} line {line}"
        if isinstance(index, bool) or not isinstance(index, int) or (
                self.n_trials is not None and not 0 <= index < self.n_trials):
            top = f"0..{self.n_trials - 1}" if self.n_trials else "an integer"
            raise OutputError(f"{where}: index {_clip(index)} is not a trial index of this sweep ({top}); the table "
                              "is corrupted: remove that line (its trial runs again) or use another output folder")
        if self.trial_id_of is not None and trial != self.trial_id_of(index):
            raise OutputError(f"{where}: trial {_clip(trial)} is not trial {index} of this sweep "
                              f"({self.trial_id_of(index)}); the table is corrupted: remove that line or use another output folder")
        if status not in STATUSES:
            raise OutputError(f"{where}: status {_clip(status)} is not one of {', '.join(STATUSES)}; the table is "
                              "corrupted: remove that line or use another output folder")

    def append(self, row: dict[str, Any]) -> None:
        """Append one row: one ``write`` of the whole line, then fsync.  An OSError (a full disk)
        propagates; a partial line it leaves is cut by the next :meth:`open`."""
        line = _csv_line([format_value(row[c]) for c in self.columns]).encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            written = os.write(fd, line)
            while written < len(line):  # a short write (rare, e.g. a signal): finish the row
                written += os.write(fd, line[written:])
            os.fsync(fd)
        except OSError as err:
            if err.filename:
                raise
            raise OSError(err.errno, err.strerror, str(self.path)) from None  # name the file (a full disk)
        finally:
            os.close(fd)


def _clip(value: Any, n: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= n else text[: n - 3] + "..."


def _csv_line(values: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _read_rows(text: str, path: Path) -> list[Any]:
    """[header, (line number, values), ...]: rows of the header's width (a row of another width
    is dropped: its trial runs again)."""
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as err:
        raise OutputError(f"{path}: not a CSV table ({err}); use another output folder") from None
    if not rows:
        raise OutputError(f"{path}: no header; remove it or use another output folder")
    width = len(rows[0])
    return [rows[0]] + [(i + 2, r) for i, r in enumerate(rows[1:]) if len(r) == width]


def read_table(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a sweep table (values parsed back: numbers, tuples, strings), in plan order,
    one per trial (the last written wins); a trailing partial line is ignored.  OutputError if
    the file is not a table or a row's index is not an integer."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise OutputError(f"{p}: cannot read the table ({err})") from None
    text = text[: text.rfind("\n") + 1]
    rows = _read_rows(text, p)
    by_trial = {}
    for line, vals in rows[1:]:
        row = dict(zip(rows[0], map(parse_value, vals)))
        if isinstance(row.get("index"), bool) or not isinstance(row.get("index"), int):
            raise OutputError(f"{p} line {line}: index {_clip(row.get('index'))} is not an integer; the table is corrupted")
        by_trial[row["trial"]] = row
    return sorted(by_trial.values(), key=lambda r: r["index"])
