"""Recording entry points: :func:`open_recorder` (from :class:`ViewerOptions`), :func:`record_trial`
(a finished result) and :func:`record_from_options`."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError
from . import colour, scene
from .options import ViewerOptions
from .recorder import TrialRecorder
from .result import check_outputs, check_result

__all__ = ["open_recorder", "record_trial", "record_from_options"]


def open_recorder(config: Any, options: ViewerOptions, **kwargs: Any) -> TrialRecorder:
    """A :class:`TrialRecorder` for ``config`` to where ``options`` say (a disabled one, whose
    methods do nothing, if ``options.enabled`` is False).  A viewer that cannot be reached raises
    ViewerError here, before the trial runs."""
    if not isinstance(options, ViewerOptions):
        raise ParameterError("options", options, "a ViewerOptions (see viewer_options)")
    if not options.enabled:
        return TrialRecorder(config, **kwargs)
    return TrialRecorder(config, options.save, spawn=options.spawn, connect=options.connect, **kwargs)


def record_trial(
    result: Any,
    path: str | os.PathLike | None = None,
    *,
    spawn: bool = False,
    connect: str | bool | None = None,
    robot_model: Any = None,
    include_robot: bool = True,
    tissue_plane: layout.TissuePlane | None = None,
    grid: Any = None,
    snapshot_rate_hz: float | None = None,
    temperature_range: tuple[float, float] | None = None,
    application_id: str = "lasertwin",
    recording_id: str | None = None,
    jpeg_quality: int = colour.JPEG_QUALITY,
) -> Path | None:
    """Record one finished trial for the Rerun viewer.

    Args:
        result: a :class:`lasertwin.apps.trial.TrialResult` (series, config, snapshots).
        path: .rrd file to write (atomically: temp file beside it, then rename), or None.
        spawn: start a local viewer and stream to it.
        connect: stream to a running viewer at this gRPC URL (True: the default URL).
        robot_model: the MuJoCo ``MjModel`` to draw (None: :func:`lasertwin.physics.robot.load_model` of
            the result's robot config; if that fails, a warning and no robot).
        include_robot: False: no robot at all (and no model is loaded).
        tissue_plane: pose of the specimen's top face (None: the model's ``tissue_plane`` site,
            else :func:`lasertwin.physics.layout.default_tissue_plane`).
        grid: the solver grid (None: ``result.config.bench.grid``, else ``bioheat.Grid.default()``).
        snapshot_rate_hz: keep at most this many snapshots per simulated second (None: all).
        temperature_range: colour range (lo, hi) [degC] (None: :func:`temperature_range_c`).
        application_id, recording_id: Rerun ids (recording_id None: derived from the trial's
            config and series, see :func:`content_recording_id`).
        jpeg_quality: JPEG quality of the images, 1-100.

    Returns:
        The written path, or None when no file was asked for.
    """
    _, snaps = check_result(result)
    check_outputs(path, spawn, connect)
    t_range = colour.check_range(temperature_range) if temperature_range is not None else colour.temperature_range_c(result)
    half = None
    if snaps:
        half = min(max(3.0 * max(float(sn.spot_radius_m) for sn in snaps), 2e-3), 0.04)
    if include_robot and robot_model is None and (path is not None or spawn or connect):
        robot_model = scene.default_robot_model(result.config)
    with TrialRecorder(
        result.config, path, spawn=spawn, connect=connect, robot_model=robot_model, include_robot=include_robot,
        tissue_plane=tissue_plane, grid=grid, snapshot_rate_hz=snapshot_rate_hz, temperature_range=t_range,
        section_half_width_m=half, application_id=application_id, recording_id=recording_id,
        jpeg_quality=jpeg_quality,
    ) as recorder:
        for snap in snaps:
            recorder.snapshot(snap)
        return recorder.close(result)


def record_from_options(result: Any, options: ViewerOptions, **kwargs: Any) -> Path | None:
    """:func:`record_trial` to where ``options`` say (nothing if ``options.enabled`` is False)."""
    if not isinstance(options, ViewerOptions):
        raise ParameterError("options", options, "a ViewerOptions (see viewer_options)")
    if not options.enabled:
        return None
    return record_trial(result, options.save, spawn=options.spawn, connect=options.connect, **kwargs)
