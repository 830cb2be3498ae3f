"""The study's Rerun recordings: one trial recorded live (:func:`run_recorded`), or a finished
trial's recording made afterwards from its light snapshots (:func:`record_from_snapshots`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..trial import Trial, TrialConfig, TrialResult
from .plan import TrialSpec

__all__ = ["STUDY_SNAPSHOT_PERIOD_S", "robot_for", "record_worker", "record_from_snapshots", "run_recorded"]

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


def record_worker(spec: TrialSpec, result: TrialResult, rrd_path: str) -> tuple[TrialSpec, str | None]:
    """Write one trial's recording (in a worker of the pool); returns the spec and the path."""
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
