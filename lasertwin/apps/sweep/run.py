"""Running a sweep into its output folder: one at a time, resumable, interruptible."""

from __future__ import annotations

import itertools
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from lasertwin import __version__
from lasertwin.common.files import check_output_dir, write_csv, write_json
from lasertwin.exceptions import OutputError, ParameterError
from .backends import RUNNERS, check_address, choose_backend
from .lock import folder_lock
from .plan import FULL_CHECK_TRIALS, SweepTrial, check_plan, find_trial, iter_plan, plan_sweep, trial_id_of
from .report import plot_sweep, summarise_sweep, write_parquet
from .spec import SweepSpec
from .table import TABLE_NAME, Table, make_row, read_table, table_columns

__all__ = ["SweepOutcome", "run_sweep", "rerun_trial", "max_workers", "WORKERS_PER_CORE"]

#: Most local worker processes per core: more only thrashes (and a typo such as 10000 would
#: fork that many processes).
WORKERS_PER_CORE = 4


def max_workers() -> int:
    """The most local workers a run may ask for: :data:`WORKERS_PER_CORE` x this machine's cores."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: trials run now, skipped (already in the table), failed now,
    the backend used, the summary and the output paths; ``interrupted`` is the signal number
    that stopped it (SIGINT 2, SIGTERM 15), 0 if it ran to its end."""

    ran: int
    skipped: int
    failed: int
    backend: str
    wall_time_s: float
    summary: dict[str, Any]
    table_path: Path
    interrupted: int = 0
    failed_trials: tuple[tuple[str, str], ...] = ()  # (trial id, error) of each trial that failed now


def _read_manifest(manifest: Path) -> dict[str, Any]:
    if not manifest.is_file():
        raise OutputError(f"{manifest} is not a regular file (a directory?): remove it or use another output folder")
    try:
        old = json.loads(manifest.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise OutputError(f"{manifest} is corrupted ({err}; truncated?): remove the folder's sweep.json and trials.csv "
                          "to start again, or use another output folder") from None
    if not isinstance(old, dict) or not isinstance(old.get("fingerprint"), str):
        raise OutputError(f"{manifest} is not a sweep manifest (no fingerprint): use another output folder")
    return old


def _check_out(spec: SweepSpec, out: Path) -> bool:
    """Check, reading only, that ``out`` may take this sweep: its sweep.json (if any) is this
    sweep's, its trials.csv (if any) is whole and this sweep's.  True if sweep.json exists."""
    manifest = out / "sweep.json"
    table = _table(spec, out)
    if manifest.exists() or manifest.is_symlink():
        old = _read_manifest(manifest)
        if old["fingerprint"] != spec.fingerprint:
            raise OutputError(
                f"{out} holds results of another sweep (fingerprint {old['fingerprint']}, this one {spec.fingerprint}): "
                "use another output folder")
        table.read()
        return True
    if table.path.exists() or table.path.is_symlink():
        raise OutputError(f"{table.path} exists without sweep.json: use another output folder")
    return False


def _table(spec: SweepSpec, out: Path) -> Table:
    return Table(out / TABLE_NAME, table_columns(spec), lambda i: trial_id_of(spec, i), spec.n_trials)


def _prepare_out(spec: SweepSpec, out: Path) -> None:
    if _check_out(spec, out):
        return
    write_json(out / "sweep.json", {"lasertwin_version": __version__, "fingerprint": spec.fingerprint,
                          "trials": spec.n_trials, "points": spec.n_points, "spec": spec.to_dict()})


def _count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ParameterError(name, value, f"an integer >= {low}")
    return int(value)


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

    Every argument, the output folder (:func:`lasertwin.common.files.check_output_dir`), its lock and
    its resume files are checked before any trial starts.  An interrupt (KeyboardInterrupt, or
    :class:`lasertwin.exceptions.Interrupted` for SIGTERM) stops the workers at once, keeps
    every finished row, writes summary.json and returns with ``interrupted`` set.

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
    chosen = choose_backend(backend, address)
    workers = _count("workers", workers, 1) if workers is not None else (os.cpu_count() or 1)
    if not address and workers > max_workers():
        raise ParameterError("workers", workers, f"an integer in [1, {max_workers()}]",
                             f"at most {WORKERS_PER_CORE} local processes per core")
    if limit is not None:
        limit = _count("limit", limit, 0)
    out = check_output_dir(out_dir)
    # Small sweeps: every config built now (a bad one stops here, naming its key); large ones
    # are checked on a covering sample and built as they are reached (lasertwin.apps.sweep.plan).
    trials = plan_sweep(spec) if spec.n_trials <= FULL_CHECK_TRIALS else None
    if trials is None:
        check_plan(spec)
    if out.is_dir():
        _check_out(spec, out)  # a folder that cannot take this sweep is refused before a byte is written
    if chosen == "ray" and address:
        check_address(address)  # in seconds, not after Ray's minutes of retries
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        return _run_locked(spec, trials, out, chosen, workers, address, limit, retry_errors, progress, plot)


def _run_locked(spec: SweepSpec, trials: list[SweepTrial] | None, out: Path, chosen: str, workers: int,
                address: str | None, limit: int | None, retry_errors: bool, progress: bool, plot: bool) -> SweepOutcome:
    _prepare_out(spec, out)
    table = _table(spec, out)
    columns = table.columns
    done = table.open()
    finished = {i for i, status in done.items() if not (retry_errors and status == "error")}
    skipped = len(finished)
    remaining = spec.n_trials - skipped
    n_todo = remaining if limit is None else min(limit, remaining)
    todo: Iterable[SweepTrial]
    if trials is not None:
        todo = (t for t in trials if t.index not in finished)
    else:
        todo = iter_plan(spec, skip=finished)
    todo = itertools.islice(todo, n_todo)
    ran = failed = runaway = 0
    failures: list[tuple[str, str]] = []
    interrupted = 0
    bar = _progress_bar(spec, spec.n_trials, skipped, progress)
    wall0 = time.perf_counter()
    outcomes = RUNNERS[chosen](todo, max(1, min(workers, n_todo)), address) if n_todo else iter(())
    try:
        for trial, outcome in outcomes:
            table.append(make_row(trial, outcome, columns))
            ran += 1
            failed += outcome["status"] == "error"
            if outcome["status"] == "error":
                failures.append((trial.trial_id, str(outcome.get("error", ""))))
            runaway += outcome["status"] == "runaway"
            bar.set_postfix(failed=failed, runaway=runaway, refresh=False)
            bar.update(1)
    except KeyboardInterrupt as err:
        # The rows written so far are whole and on disk; the trials in flight are lost and
        # run again next time.
        interrupted = getattr(err, "signum", signal.SIGINT)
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
                           "interrupted": bool(interrupted)}
    write_json(out / "summary.json", summary)
    if plot and rows and not interrupted:  # an interrupted run ends now; the next run plots
        plot_sweep(spec, rows, out / "rmse.png")
    if summary["complete"]:
        write_parquet(rows, columns, out / "trials.parquet")
    return SweepOutcome(ran, skipped, failed, chosen, wall, summary, table.path, int(interrupted), tuple(failures))


def _progress_bar(spec: SweepSpec, total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=spec.name, unit="trial", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True)


def rerun_trial(spec: SweepSpec, trial_id: str, out_dir: str | os.PathLike | None = None):
    """Run one trial of the sweep alone, in this process; write its time series to
    ``out_dir/rerun/<trial with / as _>.csv`` when given; return the TrialResult."""
    from lasertwin.apps.trial import run_trial

    trial = find_trial(spec, trial_id)
    result = run_trial(trial.config)
    if out_dir is not None:
        write_csv(Path(out_dir) / "rerun" / (trial_id.replace("/", "_") + ".csv"), result.series)
    return result


