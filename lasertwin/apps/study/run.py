"""Running the study: its trials over a pool of processes, their files written as they finish,
the recordings of the chosen trials, and the summary."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.pool import WorkerDied, run_pool
from lasertwin.common.files import check_output_dir, write_json
from lasertwin.exceptions import ParameterError
from ..trial import TRIAL_TIMEOUT_S, Trial, TrialResult, warm_up
from .folder import load_finished, prepare_folder, write_trial
from .plan import StudyConfig, TrialSpec, plan_trials
from .record import STUDY_SNAPSHOT_PERIOD_S, record_worker, robot_for, spool_snapshots
from .report import FAILED_STATUSES, median_trial, plot_fig3, summarise

__all__ = ["RECORD_MODES", "TRIAL_TIMEOUT_S", "FAILED_STATUSES", "StudyOutcome", "run_trials", "run_study",
           "failed_trials"]

#: Which trials get a Rerun recording.
RECORD_MODES = ("none", "median", "all")
#: Statuses of a trial that did not run to its end for a reason of its own (the study goes on
#: without it, then exits 1 naming it): its controller failed, its watchdog fired, its worker died.


def _trial_worker(spec: TrialSpec, light: bool, out_dir: str | None = None,
                  timeout_s: float | None = None, spool_dir: str | None = None) -> tuple[TrialSpec, TrialResult]:
    """Run one trial; ``light``: keep light snapshots (no camera frames) for a later recording;
    ``out_dir``: write its CSV and JSON there (in the worker: formatting a CSV costs about as
    much as a fast trial, so the workers share it); ``timeout_s``: its watchdog [s];
    ``spool_dir``: move the snapshots into ``<spool_dir>/<label>.pkl`` (:func:`_spooled`)."""
    trial = Trial(spec.config, robot_for(spec.config))
    period = STUDY_SNAPSHOT_PERIOD_S if light else None
    result = trial.run(snapshot_period_s=period, snapshot_frames=False, wall_limit_s=timeout_s)
    if out_dir is not None:
        write_trial(Path(out_dir), spec, result)
    if spool_dir is not None and result.snapshots:
        spool_snapshots(_spooled(spool_dir, spec), result)
    return spec, result


def _job(kind: str, *args: Any) -> tuple[str, Any]:
    """One job of the study's pool, tagged with its kind: "trial" (:func:`_trial_worker`) or
    "record" (:func:`record_worker`)."""
    return kind, (_trial_worker if kind == "trial" else record_worker)(*args)


def _spooled(spool_dir: str | os.PathLike, spec: TrialSpec) -> Path:
    """The file of ``spec``'s light snapshots in a run's spool folder."""
    return Path(spool_dir) / f"{spec.label}.pkl"


def _warm_up_full(config: Any) -> None:
    """Build in this process, before the workers fork and share it, what a process's first
    full-level trial builds (the Panda of :func:`robot_for`, the compiled passes loaded from
    numba's cache, the camera's tables): a trial of ``config`` two ticks long."""
    from dataclasses import replace

    profile = replace(config.task.profile, ramp_s=0.0, hold_s=0.02)
    cfg = replace(config, task=replace(config.task, profile=profile))
    Trial(cfg, robot_for(cfg)).run(snapshot_period_s=0.01, snapshot_frames=False)


def _died(spec: TrialSpec) -> tuple[TrialSpec, TrialResult]:
    """The result of a trial whose worker process died: no rows, NaN metrics, status "died"."""
    from lasertwin.loop.runner import finish_metrics
    from lasertwin.tasks.spot import SPOT_COLUMNS

    metrics = finish_metrics(spec.config.make_task(), {c: np.zeros(0) for c in SPOT_COLUMNS}, 0.01) | {"runaway": 0.0}
    failure = {"reason": "died", "tick": 0, "time_s": 0.0,
               "detail": "the worker process running it died (killed, crashed or exited)"}
    return spec, TrialResult(spec.config, {c: np.zeros(0) for c in SPOT_COLUMNS}, metrics, 0.0, "died", {}, [], None,
                             None, failure)


def failed_trials(results: list[tuple[TrialSpec, TrialResult]]) -> list[tuple[str, str, str]]:
    """(label, status, why) of each trial that failed (:data:`FAILED_STATUSES`), in plan order."""
    return [(spec.label, res.status, (res.failure or {}).get("detail", res.status))
            for spec, res in results if res.status in FAILED_STATUSES]


def run_trials(
    specs: list[TrialSpec], workers: int | None = None, progress: bool = True, light_snapshots: bool = False,
    on_done: Any = None, out_dir: str | os.PathLike | None = None, timeout_s: float | None = TRIAL_TIMEOUT_S,
    spool_dir: str | os.PathLike | None = None, recordings: Any = None,
) -> list[tuple[TrialSpec, TrialResult]]:
    """Run trials over ``workers`` processes (default: the machine's cores), in plan order;
    ``on_done((spec, result))`` as each finishes; ``out_dir``: each trial's files are written
    there (:func:`write_trial`) by the worker that ran it, before ``on_done``; ``timeout_s``:
    each trial's wall-clock watchdog [s] (None: none).  A trial whose controller fails, whose
    watchdog fires or whose worker dies is a result of its own (:data:`FAILED_STATUSES`); the
    others run on.  ``spool_dir``: the light snapshots are moved into files there
    (:func:`lasertwin.apps.study.record.spool_snapshots`, ``<label>.pkl``), not returned;
    ``recordings((spec, result))``: the recordings a finished trial makes possible, each as the
    arguments of :func:`record_worker`, run in the same pool beside the trials still going."""
    workers = _workers(workers)
    bar = _progress(len(specs), progress)

    def done(value: tuple[str, Any]) -> None:
        kind, item = value
        if kind != "trial":
            return
        spec, result = item
        bar.set_postfix_str(f"{spec.label} RMSE {result.metrics['rmse_measured_k']:.2f} K"
                            if result.status not in FAILED_STATUSES else f"{spec.label} {result.status}")
        bar.update(1)
        if on_done is not None:
            on_done(item)

    if workers > 1 and len(specs) > 1:
        for level in sorted({spec.config.bench.fidelity for spec in specs}):
            warm_up(level)  # before the workers fork, so that they share it
        full = [spec for spec in specs if spec.config.bench.fidelity == "full"]
        if full:
            _warm_up_full(full[0].config)
    try:
        out = None if out_dir is None else os.fspath(out_dir)

        def died(i: int) -> tuple[str, Any]:
            if i >= len(specs):  # a recording's worker died
                raise WorkerDied(i)
            item = _died(specs[i])
            if out is not None:
                write_trial(Path(out), *item)
            return "trial", item

        def more(value: tuple[str, Any]) -> list[tuple]:
            kind, item = value
            return [("record", *args) for args in recordings(item)] if kind == "trial" else []

        spool = None if spool_dir is None else os.fspath(spool_dir)
        values = run_pool(_job, [("trial", spec, light_snapshots, out, timeout_s, spool) for spec in specs], workers,
                          done, on_died=died, more=None if recordings is None else more)
        return [item for kind, item in values if kind == "trial"]
    finally:
        bar.close()


def _workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not 1 <= workers <= 1024:
        raise ParameterError("workers", workers, "an integer in [1, 1024] (None: all cores)")
    return int(workers)


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc="trials", unit="trial", disable=not enabled, file=sys.stderr)


@dataclass(frozen=True)
class StudyOutcome:
    """What a study gives back: the summary written to summary.json and every trial's result."""

    summary: dict[str, Any]
    results: list[tuple[TrialSpec, TrialResult]]


def run_study(study: StudyConfig, out_dir: str | os.PathLike | None = None, workers: int | None = None,
              progress: bool = True, record: str = "median", fresh: bool = False,
              trial_timeout_s: float | None = TRIAL_TIMEOUT_S) -> StudyOutcome:
    """Run the study; write its outputs to ``out_dir`` when given (module docstring: trials are
    written as they finish, and the same study into the same folder resumes); return the summary.

    Args:
        record: "median" (a Rerun recording of each tissue's median trial), "all" or "none";
            recordings are written only with an ``out_dir``.
        fresh: clean ``out_dir`` of an earlier study's files first (else another study's folder
            is refused with :class:`lasertwin.exceptions.OutputError`).
        trial_timeout_s: each trial's wall-clock watchdog [s] (None: none).
    """
    check.choice("record", record, RECORD_MODES)
    if trial_timeout_s is not None:
        check.positive("trial_timeout_s", trial_timeout_s, "s")
    workers = _workers(workers)
    specs = plan_trials(study)
    if out_dir is None:
        return _run_study(study, specs, None, workers, progress, record, fresh, trial_timeout_s)
    from lasertwin.apps.sweep.lock import folder_lock

    out = check_output_dir(out_dir, "out")
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out, "study"):  # one writer per folder, before anything in it is touched
        return _run_study(study, specs, out, workers, progress, record, fresh, trial_timeout_s)


#: The name's start of a study's snapshot spool folder, inside its output folder.
_SPOOL_PREFIX = ".snapshots-"


def _run_study(study: StudyConfig, specs: list[TrialSpec], out: Path | None, workers: int, progress: bool,
               record: str, fresh: bool, trial_timeout_s: float | None) -> StudyOutcome:
    wall0 = time.perf_counter()
    done: dict[str, TrialResult] = {}
    if out is not None:
        prepare_folder(out, study, fresh)
        for spec in specs:
            res = load_finished(out, spec)
            if res is not None:
                done[spec.label] = res

    todo = [spec for spec in specs if spec.label not in done]
    # Snapshots for the recordings: taken as the trials run at the full level (re-running its
    # median trials would cost more than the snapshots); at the fast level the median trials run
    # again with them (20 trials' snapshots, ~36 MB each, cost more to send back than 4 reruns).
    light = out is not None and (record == "all" or (record == "median" and study.template.bench.fidelity == "full"))
    spool = None
    if light:
        # in the study's own folder (its disk, under its lock): a spool left by a killed run is
        # removed by the next run in the folder, never left in the system's temporary folder
        for stale in out.glob(f"{_SPOOL_PREFIX}*"):
            shutil.rmtree(stale, ignore_errors=True)
        spool = tempfile.mkdtemp(prefix=_SPOOL_PREFIX, dir=out)
    queued: dict[str, TrialSpec] = {}  # tissue -> its median trial, recorded beside the trials still going
    early = _median_recordings(specs, done, out, spool, queued) if spool is not None and record == "median" else None
    try:
        for spec, res in run_trials(todo, workers=workers, progress=progress, light_snapshots=light, out_dir=out,
                                    timeout_s=trial_timeout_s, spool_dir=spool, recordings=early):
            done[spec.label] = res
        results = [(spec, done[spec.label]) for spec in specs]
        recordings = _record(study, results, out, workers, record, spool, queued)
    finally:
        if spool is not None:
            shutil.rmtree(spool, ignore_errors=True)
    wall = time.perf_counter() - wall0
    summary = summarise(study, results, wall)
    summary["recordings"] = recordings
    # the loop's parts (the fast level's compiled loop is one part, "compiled"; a resumed trial has none)
    parts = sorted({k for _, r in results for k in r.timings_s} or {"camera", "control", "robot", "optics", "solver"})
    cpu = {k: sum(r.timings_s.get(k, 0.0) for _, r in results) for k in parts}
    summary["cpu_time_by_part_s"] = cpu
    summary["resumed_trials"] = len(specs) - len(todo)
    if out is not None:
        plot_fig3(results, study.tissues, out / "fig3.png")
        write_json(out / "summary.json", summary)
    for _, res in results:
        res.snapshots = []  # the light snapshots served the recordings; do not hold them
    return StudyOutcome(summary, results)


def _median_recordings(specs: list[TrialSpec], done: dict[str, TrialResult], out: Path, spool: str,
                       queued: dict[str, TrialSpec]) -> Any:
    """The ``recordings`` of :func:`run_trials` for a study's median recordings: once a
    tissue's trials have all finished (``done``: those resumed), the recording of its median
    trial (:func:`median_trial`, over its trials in plan order, as :func:`_record` chooses) if
    that trial's snapshots are in the spool (the tissue's other spool files are removed then,
    each a trial's worth of surfaces and sections); ``queued`` records which were queued."""
    order = {spec.label: i for i, spec in enumerate(specs)}
    finished: dict[str, list] = {}
    for spec in specs:
        finished.setdefault(spec.tissue, [])
        if spec.label in done:
            finished[spec.tissue].append((spec, done[spec.label]))
    want = {t: sum(spec.tissue == t for spec in specs) for t in finished}

    def recordings(item: tuple[TrialSpec, TrialResult]) -> list[tuple]:
        tissue = item[0].tissue
        finished[tissue].append(item)
        recordable = [(s, r) for s, r in finished[tissue] if r.status not in FAILED_STATUSES]
        if len(finished[tissue]) < want[tissue] or not recordable:
            return []
        spec, res = median_trial(sorted(recordable, key=lambda sr: order[sr[0].label]))
        for other, _ in finished[tissue]:  # the others' snapshots serve no recording: free their space now
            if other.label != spec.label:
                _spooled(spool, other).unlink(missing_ok=True)
        if not _spooled(spool, spec).is_file():
            return []  # a resumed trial: _record runs it again for its snapshots
        queued[tissue] = spec
        return [(spec, res, str(out / f"{tissue}_median.rrd"), str(_spooled(spool, spec)))]

    return recordings


def _record(study: StudyConfig, results: list[tuple[TrialSpec, TrialResult]], out: Path | None, workers: int,
            record: str, spool: str | None, queued: dict[str, TrialSpec]) -> dict[str, Any]:
    """Write the recordings ``record`` asks for (each tissue's median trial, or every trial that
    did not fail) from the trials' snapshots, spooled (``spool``) or in the results, but those
    already made beside the trials (``queued``: tissue -> its median trial); returns what
    summary.json says of them."""
    recordings: dict[str, Any] = {}
    if out is None or record == "none":
        return recordings
    recordable = [(s, r) for s, r in results if r.status not in FAILED_STATUSES]
    if record == "median":
        chosen = [median_trial([(s, r) for s, r in recordable if s.tissue == t]) for t in study.tissues
                  if any(s.tissue == t for s, _ in recordable)]
        for spec, _ in chosen:
            if spec.tissue in queued:
                recordings[spec.tissue] = {"file": f"{spec.tissue}_median.rrd", "trial": queued[spec.tissue].label}
        chosen = [(spec, res) for spec, res in chosen if spec.tissue not in queued]
        paths = [out / f"{spec.tissue}_median.rrd" for spec, _ in chosen]
    else:
        chosen, paths = recordable, [out / "trials" / f"{spec.label}.rrd" for spec, _ in recordable]
    spooled = {spec.label: str(_spooled(spool, spec)) for spec, _ in chosen
               if spool is not None and _spooled(spool, spec).is_file()}
    # a resumed trial has no snapshots: run it again for them (deterministic)
    again = [spec for spec, res in chosen if not res.snapshots and spec.label not in spooled]
    if again:
        rerun = dict((s.label, r) for s, r in run_trials(again, workers=workers, progress=False, light_snapshots=True))
        chosen = [(spec, rerun.get(spec.label, res)) for spec, res in chosen]
    run_pool(record_worker, [(spec, res, str(p), spooled.get(spec.label)) for (spec, res), p in zip(chosen, paths)],
             workers)
    for (spec, _), p in zip(chosen, paths):
        key = spec.tissue if record == "median" else spec.label
        recordings[key] = {"file": str(p.relative_to(out)), "trial": spec.label}
    if record == "median":  # in the study's tissue order, whenever each was made
        recordings = {t: recordings[t] for t in study.tissues if t in recordings}
    return recordings
