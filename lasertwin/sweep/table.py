"""The append-only, crash-safe CSV of finished trials (``trials.csv``)."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write
from ..exceptions import LaserTwinError
from .plan import SweepTrial
from .spec import SPECIMEN_FIELDS, SweepSpec

__all__ = [
    "METRIC_COLUMNS", "STATUSES", "TABLE_NAME", "Table", "table_columns", "format_value", "parse_value", "make_row",
    "read_table",
]

#: Metrics of one trial written to the table (keys of TrialResult.metrics).
METRIC_COLUMNS = (
    "rmse_measured_k", "rmse_true_k", "hold_rmse_true_k", "overshoot_k", "max_true_c",
    "settling_time_s", "d_f_min_m", "d_f_max_m", "time_over_limit_s",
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
        "draw_index": trial.draw_index, "replicate": trial.replicate, "seed": trial.config.seed,
    }
    for f in SPECIMEN_FIELDS:
        row[f"specimen.{f}"] = getattr(trial.config.specimen, f)
    row.update(dict(trial.values))
    row.update(outcome)
    return {c: row.get(c) for c in columns}


class Table:
    """The append-only CSV of finished trials."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = path
        self.columns = columns

    def open(self) -> dict[str, dict[str, Any]]:
        """Create the file (header) or recover it: cut a trailing partial line, return the
        finished rows by trial name (the last row of a trial wins)."""
        header = _csv_line(self.columns)
        if not self.path.exists() or self.path.stat().st_size == 0:
            def write(tmp: str) -> None:
                with open(tmp, "w", encoding="utf-8", newline="") as fh:
                    fh.write(header)
            atomic_write(self.path, write)
            return {}
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1
        if end < len(data):
            # An append interrupted mid-row: that trial is not done; drop the fragment.
            with open(self.path, "r+b") as fh:
                fh.truncate(end)
                fh.flush()
                os.fsync(fh.fileno())
        rows = _read_rows(data[:end].decode("utf-8"), self.path)
        if rows[0] != self.columns:
            raise LaserTwinError(f"{self.path}: its columns differ from this sweep's; use another output folder")
        return {r["trial"]: r for r in (dict(zip(self.columns, map(parse_value, vals))) for vals in rows[1:])}

    def append(self, row: dict[str, Any]) -> None:
        line = _csv_line([format_value(row[c]) for c in self.columns]).encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            written = os.write(fd, line)
            while written < len(line):  # a short write (rare, e.g. a signal): finish the row
                written += os.write(fd, line[written:])
            os.fsync(fd)
        finally:
            os.close(fd)


def _csv_line(values: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _read_rows(text: str, path: Path) -> list[list[str]]:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise LaserTwinError(f"{path}: no header")
    width = len(rows[0])
    return [rows[0]] + [r for r in rows[1:] if len(r) == width]


def read_table(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a sweep table (values parsed back: numbers, tuples, strings), in plan order,
    one per trial (the last written wins); a trailing partial line is ignored."""
    p = Path(path)
    text = p.read_bytes().decode("utf-8")
    text = text[: text.rfind("\n") + 1]
    rows = _read_rows(text, p)
    by_trial = {}
    for vals in rows[1:]:
        row = dict(zip(rows[0], map(parse_value, vals)))
        by_trial[row["trial"]] = row
    return sorted(by_trial.values(), key=lambda r: r["index"])


