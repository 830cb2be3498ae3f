"""Rerun recordings of a trial: the bench in 3-D, the camera image, the depth section, the series.

One concept per module:

* :mod:`~lasertwin.apps.viz.options`: where a recording goes (``--save``, ``--spawn``, ``--connect``);
* :mod:`~lasertwin.apps.viz.viewer`: live viewers, checked with timeouts (nothing hangs without one);
* :mod:`~lasertwin.apps.viz.recorder`: :class:`TrialRecorder` (its streams, the 3-D scene per snapshot);
  :mod:`~lasertwin.apps.viz.record`: :func:`record_trial`;
* :mod:`~lasertwin.apps.viz.views`: the camera image and the depth section (their content, crops and
  keys), the layout and the notes of a trial's recording;
* :mod:`~lasertwin.apps.viz.blueprint`: the default layouts;
* :mod:`~lasertwin.apps.viz.series`, :mod:`~lasertwin.apps.viz.scene`, :mod:`~lasertwin.apps.viz.geometry`,
  :mod:`~lasertwin.apps.viz.colour`: what the recorder logs;
* :mod:`~lasertwin.apps.viz.rrdfile`: the final file, series first and compacted, written atomically;
* :mod:`~lasertwin.apps.viz.region`: region-task recordings; :mod:`~lasertwin.apps.viz.benchmark`: ``lasertwin bench viz``.

Chosen values: 10 Hz snapshots for ``lasertwin run`` (:data:`DEFAULT_SNAPSHOT_PERIOD_S`), the
series at every 10 ms tick; images colour-mapped ("inferno", one range per trial) and
JPEG-compressed (:data:`JPEG_QUALITY`).  Measured sizes and load times are in the README and in
``lasertwin bench viz``.
"""

from __future__ import annotations

from .benchmark import run_benchmark
from .blueprint import TIMELINE, region_blueprint, trial_blueprint
from .colour import JPEG_QUALITY, colormap_rgb, temperature_range_c
from .geometry import SECTION_MAX_WIDTH_PX, SECTION_PIXEL_M
from .options import DEFAULT_GRPC_URL, DEFAULT_SNAPSHOT_PERIOD_S, ViewerOptions, add_viewer_args, viewer_options
from .record import open_recorder, record_from_options, record_trial
from .recorder import STREAM_RANGE_MARGIN_K, STREAM_SECTION_HALF_WIDTH_M, TrialRecorder
from .region import record_region_trial

__all__ = [
    "DEFAULT_SNAPSHOT_PERIOD_S",
    "DEFAULT_GRPC_URL",
    "JPEG_QUALITY",
    "SECTION_PIXEL_M",
    "SECTION_MAX_WIDTH_PX",
    "TIMELINE",
    "ViewerOptions",
    "TrialRecorder",
    "STREAM_RANGE_MARGIN_K",
    "STREAM_SECTION_HALF_WIDTH_M",
    "add_viewer_args",
    "viewer_options",
    "record_trial",
    "record_region_trial",
    "record_from_options",
    "open_recorder",
    "trial_blueprint",
    "region_blueprint",
    "colormap_rgb",
    "temperature_range_c",
    "run_benchmark",
]
