"""Running a sweep into its output folder: one at a time, resumable, interruptible."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .. import __version__
from .._io import write_csv, write_json
from ..exceptions import LaserTwinError, ParameterError
from .backends import RUNNERS, choose_backend
from .plan import SweepTrial, find_trial, plan_sweep
from .report import plot_sweep, summarise_sweep, write_parquet
from .spec import SweepSpec
from .table import TABLE_NAME, Table, make_row, read_table, table_columns

__all__ = ["SweepOutcome", "run_sweep", "rerun_trial"]

# ------------------------------------------------------------------------------------- run_sweep
@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: trials run now, skipped (already in the table), failed now,
    the backend used, the summary and the output paths."""

    ran: int
    skipped: int
    failed: int
    backend: str
    wall_time_s: float
    summary: dict[str, Any]
    table_path: Path
    interrupted: bool = False


def _prepare_out(spec: SweepSpec, out: Path) -> None:
    manifest = out / "sweep.json"
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != spec.fingerprint:
            raise LaserTwinError(
                f"{out} holds results of another sweep (fingerprint {old.get('fingerprint')}, this one {spec.fingerprint}): "
                "use another output folder")
    elif (out / TABLE_NAME).exists():
        raise LaserTwinError(f"{out / TABLE_NAME} exists without sweep.json: use another output folder")
    write_json(manifest, {"lasertwin_version": __version__, "fingerprint": spec.fingerprint,
                          "trials": spec.n_trials, "points": spec.n_points, "spec": spec.to_dict()})


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike,
    backend: str = "auto",
    workers: int | None = None,
    address: str | None = None,
    limit: int | None = None,
    retry_errors: bool = False,
    progress: bool = True,
    plot: bool = True,
) -> SweepOutcome:
    """Plan (and so validate) the sweep, run the trials not yet in ``out_dir``'s table, append a
    row per trial as it finishes, then write summary.json, rmse.png and trials.parquet.

    Args:
        backend: "auto", "ray", "process" or "serial" (module docstring).
        workers: parallel trials: the pool's processes or the local Ray's CPUs (default: this
            machine's cores); on an existing cluster Ray uses all of the cluster's CPUs.
        address: an existing Ray cluster: "host:6379" (a driver on a cluster node), "auto" (the
            cluster `ray start` runs on this machine), or "ray://host:10001" (Ray Client, from
            outside the cluster; needs ``pip install 'ray[client]'``).
        limit: run at most this many of the remaining trials, then stop (a partial sweep,
            resumed by the next call).
        retry_errors: run again the trials whose row says "error".
    """
    trials = plan_sweep(spec)  # every config built: a bad sweep stops here
    chosen = choose_backend(backend, address)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1):
        raise ParameterError("workers", workers, "an integer >= 1")
    workers = int(workers) if workers is not None else (os.cpu_count() or 1)
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 0):
        raise ParameterError("limit", limit, "an integer >= 0")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _exclusive(out):
        return _run_locked(spec, trials, out, chosen, workers, address, limit, retry_errors, progress, plot)


@contextlib.contextmanager
def _exclusive(out: Path) -> Iterator[None]:
    """One sweep at a time per output folder: two appending to one table would run trials twice."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    with open(out / ".lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise LaserTwinError(f"another sweep is running into {out}") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _run_locked(spec: SweepSpec, trials: list[SweepTrial], out: Path, chosen: str, workers: int, address: str | None,
                limit: int | None, retry_errors: bool, progress: bool, plot: bool) -> SweepOutcome:
    _prepare_out(spec, out)
    columns = table_columns(spec)
    table = Table(out / TABLE_NAME, columns)
    done = table.open()
    finished = {t for t, r in done.items() if retry_errors is False or r["status"] != "error"}
    todo = [t for t in trials if t.trial_id not in finished]
    skipped = len(trials) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    ran = failed = runaway = 0
    interrupted = False
    bar = _progress_bar(spec, len(trials), skipped, progress)
    wall0 = time.perf_counter()
    outcomes = RUNNERS[chosen](todo, workers, address) if todo else iter(())
    try:
        for trial, outcome in outcomes:
            table.append(make_row(trial, outcome, columns))
            ran += 1
            failed += outcome["status"] == "error"
            runaway += outcome["status"] == "runaway"
            bar.set_postfix(failed=failed, runaway=runaway, refresh=False)
            bar.update(1)
    except KeyboardInterrupt:
        # The rows written so far are whole and on disk; the trials in flight are lost and
        # run again next time.
        interrupted = True
    finally:
        close = getattr(outcomes, "close", None)
        if close is not None:
            close()  # stop the pool / cancel Ray tasks now, not when the generator is collected
        bar.close()
    wall = time.perf_counter() - wall0
    rows = read_table(table.path)
    summary = summarise_sweep(spec, rows)
    summary["last_run"] = {"backend": chosen, "workers": workers, "ran": ran, "skipped": skipped, "failed": failed,
                           "wall_time_s": wall, "trials_per_minute": 60.0 * ran / wall if wall > 0 and ran else None,
                           "interrupted": interrupted}
    write_json(out / "summary.json", summary)
    if plot and rows:
        plot_sweep(spec, rows, out / "rmse.png")
    if summary["complete"]:
        write_parquet(rows, columns, out / "trials.parquet")
    return SweepOutcome(ran, skipped, failed, chosen, wall, summary, table.path, interrupted)


def _progress_bar(spec: SweepSpec, total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=spec.name, unit="trial", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True)


def rerun_trial(spec: SweepSpec, trial_id: str, out_dir: str | os.PathLike | None = None):
    """Run one trial of the sweep alone, in this process; write its time series to
    ``out_dir/rerun/<trial with / as _>.csv`` when given; return the TrialResult."""
    from ..twin import run_trial

    trial = find_trial(spec, trial_id)
    result = run_trial(trial.config)
    if out_dir is not None:
        write_csv(Path(out_dir) / "rerun" / (trial_id.replace("/", "_") + ".csv"), result.series)
    return result


