"""Running the study: its trials over a pool of processes, their files written as they finish,
the recordings of the chosen trials, and the summary."""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.pool import run_pool
from lasertwin.common.files import check_output_dir, write_json
from lasertwin.exceptions import ParameterError
from ..trial import TRIAL_TIMEOUT_S, Trial, TrialResult, warm_up
from .folder import load_finished, prepare_folder, write_trial
from .plan import StudyConfig, TrialSpec, plan_trials
from .record import STUDY_SNAPSHOT_PERIOD_S, record_worker, robot_for
from .report import FAILED_STATUSES, median_trial, plot_fig3, summarise

__all__ = ["RECORD_MODES", "TRIAL_TIMEOUT_S", "FAILED_STATUSES", "StudyOutcome", "run_trials", "run_study",
           "failed_trials"]

#: Which trials get a Rerun recording.
RECORD_MODES = ("none", "median", "all")
#: Statuses of a trial that did not run to its end for a reason of its own (the study goes on
#: without it, then exits 1 naming it): its controller failed, its watchdog fired, its worker died.


def _trial_worker(spec: TrialSpec, light: bool, out_dir: str | None = None,
                  timeout_s: float | None = None) -> tuple[TrialSpec, TrialResult]:
    """Run one trial; ``light``: keep light snapshots (no camera frames) for a later recording;
    ``out_dir``: write its CSV and JSON there (in the worker: formatting a CSV costs about as
    much as a fast trial, so the workers share it); ``timeout_s``: its watchdog [s]."""
    trial = Trial(spec.config, robot_for(spec.config))
    period = STUDY_SNAPSHOT_PERIOD_S if light else None
    result = trial.run(snapshot_period_s=period, snapshot_frames=False, wall_limit_s=timeout_s)
    if out_dir is not None:
        write_trial(Path(out_dir), spec, result)
    return spec, result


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
) -> list[tuple[TrialSpec, TrialResult]]:
    """Run trials over ``workers`` processes (default: the machine's cores), in plan order;
    ``on_done((spec, result))`` as each finishes; ``out_dir``: each trial's files are written
    there (:func:`write_trial`) by the worker that ran it, before ``on_done``; ``timeout_s``:
    each trial's wall-clock watchdog [s] (None: none).  A trial whose controller fails, whose
    watchdog fires or whose worker dies is a result of its own (:data:`FAILED_STATUSES`); the
    others run on."""
    workers = _workers(workers)
    bar = _progress(len(specs), progress)

    def done(item: tuple[TrialSpec, TrialResult]) -> None:
        spec, result = item
        bar.set_postfix_str(f"{spec.label} RMSE {result.metrics['rmse_measured_k']:.2f} K"
                            if result.status not in FAILED_STATUSES else f"{spec.label} {result.status}")
        bar.update(1)
        if on_done is not None:
            on_done(item)

    if workers > 1 and len(specs) > 1:
        for level in sorted({spec.config.bench.fidelity for spec in specs}):
            warm_up(level)  # before the workers fork, so that they share it
    try:
        out = None if out_dir is None else os.fspath(out_dir)

        def died(i: int) -> tuple[TrialSpec, TrialResult]:
            item = _died(specs[i])
            if out is not None:
                write_trial(Path(out), *item)
            return item

        return run_pool(_trial_worker, [(spec, light_snapshots, out, timeout_s) for spec in specs], workers, done,
                        on_died=died)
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
    for spec, res in run_trials(todo, workers=workers, progress=progress, light_snapshots=light, out_dir=out,
                                timeout_s=trial_timeout_s):
        done[spec.label] = res
    results = [(spec, done[spec.label]) for spec in specs]
    recordings: dict[str, Any] = {}
    if out is not None and record != "none":
        recordable = [(s, r) for s, r in results if r.status not in FAILED_STATUSES]
        if record == "median":
            chosen = [median_trial([(s, r) for s, r in recordable if s.tissue == t]) for t in study.tissues
                      if any(s.tissue == t for s, _ in recordable)]
            paths = [out / f"{spec.tissue}_median.rrd" for spec, _ in chosen]
        else:
            chosen, paths = recordable, [out / "trials" / f"{spec.label}.rrd" for spec, _ in recordable]
        # a resumed trial has no snapshots: run it again for them (deterministic)
        again = [spec for spec, res in chosen if not res.snapshots]
        if again:
            rerun = dict((s.label, r) for s, r in run_trials(again, workers=workers, progress=False, light_snapshots=True))
            chosen = [(spec, rerun.get(spec.label, res)) for spec, res in chosen]
        run_pool(record_worker, [(spec, res, str(p)) for (spec, res), p in zip(chosen, paths)], workers)
        for (spec, _), p in zip(chosen, paths):
            key = spec.tissue if record == "median" else spec.label
            recordings[key] = {"file": str(p.relative_to(out)), "trial": spec.label}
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
