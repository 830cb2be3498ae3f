"""The study's Rerun recordings: one trial recorded live (:func:`run_recorded`), or a finished
trial's recording made afterwards from its light snapshots (:func:`record_from_snapshots`).

A study's worker keeps a trial's light snapshots in a file of a spool folder
(:func:`spool_snapshots`) instead of sending them back with the result: only the median trials'
are ever recorded, and twenty trials' snapshots through the pool's pipe held each worker up
between trials and the caller's memory at over a gigabyte.  :func:`record_worker` reads the
chosen ones back (:func:`load_snapshots`)."""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

from lasertwin.common.blas import one_blas_thread
from ..trial import Trial, TrialConfig, TrialResult
from .plan import TrialSpec

__all__ = ["STUDY_SNAPSHOT_PERIOD_S", "robot_for", "record_worker", "record_from_snapshots", "run_recorded",
           "spool_snapshots", "load_snapshots"]

_ROBOT = None
#: Snapshot period of the study's recordings [s]: 5 Hz.  The heat changes over seconds, so 5 Hz
#: plays smoothly, and it halves what a recording costs against the 10 Hz of `lasertwin run`.
STUDY_SNAPSHOT_PERIOD_S = 0.2


def robot_for(config: TrialConfig) -> Any:
    """One Panda per process: building the MuJoCo and Pinocchio models costs more than a reset,
    and each trial resets it to `home` (the fast level has no Panda)."""
    global _ROBOT
    bench = config.bench
    if bench.fidelity != "full":
        return None
    from lasertwin.physics.robot import PandaTwin

    if _ROBOT is None or _ROBOT.config != bench.robot:
        _ROBOT = PandaTwin(bench.robot)
    return _ROBOT


def spool_snapshots(path: Path, result: TrialResult) -> None:
    """Move ``result``'s snapshots into the file ``path`` (written whole, then renamed into place,
    so a file there is complete); ``result.snapshots`` is left empty."""
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "wb") as fh:
        pickle.dump(result.snapshots, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    result.snapshots = []


def load_snapshots(path: Path) -> list:
    """The snapshots :func:`spool_snapshots` wrote to ``path`` (a file of this run's own spool)."""
    with open(path, "rb") as fh:
        return pickle.load(fh)


def record_worker(spec: TrialSpec, result: TrialResult, rrd_path: str,
                  snapshots_path: str | None = None) -> tuple[TrialSpec, str | None]:
    """Write one trial's recording (in a worker of the pool); ``snapshots_path``: its snapshots'
    spool file (:func:`spool_snapshots`), else ``result``'s own.  Returns the spec and the path.
    BLAS runs on one thread here as in a trial's loop: the pictures' products are as small, and
    the pool's other worker has the other core."""
    if snapshots_path is not None:
        result.snapshots = load_snapshots(Path(snapshots_path))
    with one_blas_thread():
        path = record_from_snapshots(spec.config, result, Path(rrd_path), robot=robot_for(spec.config))
    return spec, None if path is None else str(path)


def record_from_snapshots(config: TrialConfig, result: TrialResult, path: Path, robot: Any = None) -> Path | None:
    """Write the Rerun recording of a finished trial from its light snapshots: the pictures'
    camera frames are rendered now, in order, from the stored surfaces, by a bench of the same
    config (so they are the frames a live recorder would have had).  Atomic: a failure leaves no
    file.  Returns the path written."""
    from dataclasses import replace as _replace

    from .. import viz
    from lasertwin.bench.signals import Command

    options = viz.ViewerOptions(save=Path(path), snapshot_period_s=STUDY_SNAPSHOT_PERIOD_S)
    trial = Trial(config, robot)
    bench = trial.bench
    bench.reset(Command(float(result.series["d_f_command_m"][0])))
    recorder = viz.open_recorder(config, options)
    try:
        for snap in result.snapshots:
            recorder.snapshot(_replace(snap, frame=bench.picture_frame(snap.time_s, snap.surface_c)))
    except BaseException:
        recorder.abort()
        raise
    return recorder.close(result)


def run_recorded(config: TrialConfig, options: Any, robot: Any = None,
                 progress: Any = None) -> tuple[TrialResult, Path | None]:
    """Run one trial into a Rerun recording (``options``: a :class:`lasertwin.apps.viz.ViewerOptions`;
    a disabled one records nothing).  Snapshots stream into the recorder one at a time, so a 90 s
    trial's frames never sit in memory at once, and a live viewer gets the series as they grow;
    a failed trial leaves no half-written file.

    Returns:
        the result and the path of the written .rrd (None if nothing was saved).
    """
    from .. import viz

    recorder = viz.open_recorder(config, options)
    try:
        result = Trial(config, robot).run(
            progress=progress, snapshot_period_s=options.snapshot_period_s if options.enabled else None,
            on_snapshot=recorder.snapshot, keep_snapshots=False, on_series=recorder.stream_series,
        )
    except BaseException:
        recorder.abort()
        raise
    return result, recorder.close(result)
