"""Recording one trial: :class:`TrialRecorder` takes the snapshots as the run makes them and, at
:meth:`TrialRecorder.close`, the result; :func:`record_trial` drives it from a finished result.

What a recording holds (timeline ``sim_time``, simulation time; ``log_time`` and ``log_tick``
off, so it depends only on the trial):

* ``world`` (3-D, metres, z up): the Panda from its MuJoCo model (:mod:`lasertwin.apps.viz.scene`),
  a ``Transform3D`` per moving body per snapshot; the fibre tip and the beam (``world/beam``:
  lines from the tip to its 1/e^2 footprint ellipse on the tissue plane); the specimen with its
  surface temperature as vertex colours of a mesh on the solver's surface cell centres; the
  thermal camera as a Pinhole whose image is the snapshot's frame;
* ``world/camera/image``: the thermal frame (colour-mapped JPEG), the spot centre, the 1/e^2
  circle, the fit discs of T_peak and of the Laplacian and the controller's region of interest,
  with a key of the overlays in a band above the cropped view (``.../key``);
* ``section``: the depth section through the spot on square pixels (:func:`lasertwin.apps.viz.geometry.section_geometry`);
* ``series/...`` (:mod:`lasertwin.apps.viz.series`) and ``notes/legend``, ``notes/config``.

The camera image, the section, their crops and keys, the layout and the notes are
:mod:`lasertwin.apps.viz.views`'s; this module holds the streams and the 3-D scene.

A file is written through a staging file and reordered at the end (:mod:`lasertwin.apps.viz.rrdfile`):
series first, chunks compacted, so that a viewer draws it within seconds.  Its recording id is
derived from the trial's config and series (the same trial gives the same recording; two
different trials never merge in a viewer) unless one is given.  Live viewers (``spawn``,
``connect``) are checked before anything runs (:mod:`lasertwin.apps.viz.viewer`) and get the
snapshots as they come, and the series as they grow when the run calls
:meth:`TrialRecorder.stream_series` (``lasertwin run`` does), the rest of them at the end.

Images share one colour range per trial (:func:`record_trial`: initial temperature to the
hottest of the run; :class:`TrialRecorder` alone, which cannot know the run in advance: up to the
target + :data:`STREAM_RANGE_MARGIN_K`), written in the legend.
"""

from __future__ import annotations

import math
import os
import uuid
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError, ViewerError
from . import blueprint as bp
from . import colour, geometry, rrdfile, scene, series, viewer
from .options import DEFAULT_GRPC_URL
from .result import check_outputs, check_result, content_recording_id
from .views import CROP_MIN_HALF_WIDTH_M, KEY_BAND_SHARE, TrialViews

__all__ = ["TrialRecorder", "STREAM_RANGE_MARGIN_K", "STREAM_SECTION_HALF_WIDTH_M", "CROP_MIN_HALF_WIDTH_M", "KEY_BAND_SHARE"]

#: Head room of the streaming colour range above the target [K] (overshoot stays visible).
STREAM_RANGE_MARGIN_K = 5.0
#: Default lateral half-width of the depth section when streaming [m]: 3 spot radii of the widest
#: spot of the default bench (w ~ 10 mm at d_f ~ 0.5 m).
STREAM_SECTION_HALF_WIDTH_M = 0.03
class TrialRecorder:
    """Records one trial, snapshot by snapshot, to a .rrd file and/or a live viewer (module
    docstring); the snapshots need not be kept in memory.

    Usage::

        rec = TrialRecorder(config, "out/run.rrd")      # or spawn=True / connect=URL
        for snap in ...: rec.snapshot(snap)              # e.g. as the twin's snapshot callback
        rec.close(result)                                # series, metrics; writes the file

    With no output asked for every method does nothing and :meth:`close` returns None.  On an
    exception inside ``with TrialRecorder(...)`` the temporary files are removed.  A live viewer
    that cannot be reached raises :class:`lasertwin.exceptions.ViewerError` here, before the run.

    Args:
        config: the trial's config (its bench's specimen, camera, grid, robot, seed; its task's
            profile; its controller's spec are read).
        path, spawn, connect, robot_model, include_robot, tissue_plane, grid, snapshot_rate_hz,
            application_id, recording_id, jpeg_quality: as :func:`record_trial`.
        temperature_range: colour range (lo, hi) [degC]; None: the specimen's initial
            temperature to the profile's target + :data:`STREAM_RANGE_MARGIN_K`, whole degrees.
        section_half_width_m: lateral half-width of the depth section [m] (None:
            :data:`STREAM_SECTION_HALF_WIDTH_M`, within the block).
    """

    def __init__(
        self,
        config: Any,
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
        section_half_width_m: float | None = None,
        application_id: str = "lasertwin",
        recording_id: str | None = None,
        jpeg_quality: int = colour.JPEG_QUALITY,
    ) -> None:
        for attr in ("specimen", "camera"):
            if not hasattr(getattr(config, "bench", None), attr):
                raise ParameterError("config", type(config).__name__, f"a TrialConfig (it has no .bench.{attr})")
        target, spawn, connect = check_outputs(path, spawn, connect)
        period = None
        if snapshot_rate_hz is not None:
            period = 1.0 / check.in_range("snapshot_rate_hz", snapshot_rate_hz, 0.01, 1000.0, "Hz")
        quality = colour.check_quality(jpeg_quality)
        if tissue_plane is not None and not isinstance(tissue_plane, layout.TissuePlane):
            raise ParameterError("tissue_plane", tissue_plane, "a lasertwin.physics.layout.TissuePlane")
        if temperature_range is not None:
            t_range = colour.check_range(temperature_range)
        else:
            t0 = float(config.bench.specimen.initial_temperature_c)
            profile = getattr(getattr(config, "task", None), "profile", None)
            top = max(float(getattr(profile, "target_c", t0)), t0 + 1.0) + STREAM_RANGE_MARGIN_K
            t_range = (float(math.floor(t0)), float(math.ceil(top)))
        if section_half_width_m is not None:
            check.positive("section_half_width_m", section_half_width_m, "m")
        if not isinstance(application_id, str) or not application_id:
            raise ParameterError("application_id", application_id, "a non-empty string")
        if recording_id is not None and (not isinstance(recording_id, str) or not recording_id):
            raise ParameterError("recording_id", recording_id, "a non-empty string or None")

        self.config = config
        self.path = target
        self.temperature_range_c = t_range
        self.enabled = target is not None or spawn or connect is not None
        self.snapshots_logged = 0
        self._period = period
        self._quality = quality
        self._app = application_id
        self._recording_id = recording_id
        self._last_t = -math.inf
        self._stage: Any = None
        self._stage_path: str | None = None
        self._live: Any = None
        self._viewer_url: str | None = None
        self._closed = not self.enabled
        self._live_rows = 0
        self._live_styled: set[str] = set()
        if not self.enabled:
            return

        import rerun as rr

        # A live viewer first: nothing is built or written if it cannot be reached.
        live_url = (connect or DEFAULT_GRPC_URL) if spawn else connect
        if live_url is not None:
            live = rr.RecordingStream(application_id, recording_id=recording_id or str(uuid.uuid4()), send_properties=False)
            if spawn:
                viewer.spawn_viewer(live, live_url)
            else:
                viewer.check_viewer(live_url)
            self._live, self._viewer_url = live, live_url
        try:
            self._setup(config, target, robot_model, include_robot, tissue_plane, grid, section_half_width_m)
        except BaseException:
            self.abort()
            raise

    def _setup(self, config: Any, target: Path | None, robot_model: Any, include_robot: bool,
               tissue_plane: Any, grid: Any, section_half_width_m: float | None) -> None:
        import rerun as rr

        if grid is None:
            grid = config.bench.grid
        if grid is None:
            from lasertwin.physics.bioheat import Grid

            grid = Grid.default()
        self.grid = grid
        if include_robot and robot_model is None:
            robot_model = scene.default_robot_model(config)
        self._model = robot_model if include_robot else None
        plane, cam_pose = (None, None) if self._model is None else scene.model_poses(self._model)
        self.plane = tissue_plane or plane or layout.default_tissue_plane()
        cam_pose = cam_pose or layout.camera_pose()
        half = min(section_half_width_m or STREAM_SECTION_HALF_WIDTH_M, 0.5 * float(grid.x_edges_m[-1] - grid.x_edges_m[0]))
        self._section = geometry.section_geometry(half, grid)
        (rows, cols), self._peak_r, self._lap_r = geometry.camera_constants()
        cam_cfg = self.config.bench.camera
        focal_px = float(getattr(cam_cfg, "focal_length_m", 24.6e-3)) / float(getattr(cam_cfg, "pixel_pitch_m", 17e-6))
        self._camera = geometry.PinholeCamera(np.asarray(cam_pose[0], float), np.asarray(cam_pose[1], float), focal_px,
                                              (0.5 * (cols - 1), 0.5 * (rows - 1)))
        self._window = geometry.camera_window(cam_cfg)
        self._roi = int(getattr(cam_cfg, "roi_size_px", 32))
        self._moving: list[tuple[int, str]] = []
        self._views = TrialViews(config, self.plane, self._camera, self._window, self._section, self.temperature_range_c,
                                 grid.x_centres_m, self._roi, (self._peak_r, self._lap_r), self._quality)

        streams = []
        if target is not None:
            self._stage_path = rrdfile.temp_beside(target, "stage")
            self._stage = rr.RecordingStream(self._app, recording_id=str(uuid.uuid4()), send_properties=False,
                                             batcher_config=rrdfile.staging_batcher())
            self._stage.set_sinks(rr.FileSink(self._stage_path))
            streams.append(self._stage)
        if self._live is not None:
            self._live.set_sinks(rr.GrpcSink(self._viewer_url), default_blueprint=self._views.blueprint(None))
            streams.append(self._live)
        for rec in streams:
            rec.set_log_time_enabled(False)
            rec.set_log_tick_enabled(False)
        self._streams = streams
        self._log_static()
        if self._live is not None:
            self._views.log_notes(self._live, None)

    # -- context manager -----------------------------------------------------------------------
    def __enter__(self) -> "TrialRecorder":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            self.abort()
        elif not self._closed:
            self.close()

    # -- logging helpers -----------------------------------------------------------------------
    def _log(self, path: str, archetype: Any, static: bool = False) -> None:
        for rec in self._streams:
            rec.log(path, archetype, static=static)

    def _log_static(self) -> None:
        import rerun as rr

        grid, plane = self.grid, self.plane
        self._log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        xc, yc = np.asarray(grid.x_centres_m), np.asarray(grid.y_centres_m)
        nx, ny = xc.size, yc.size
        depth = float(grid.z_edges_m[-1])
        self._log("world/specimen", rr.Transform3D(translation=plane.origin_m, mat3x3=plane.rotation), static=True)
        # The block's body just under the coloured top face (no z-fighting with the surface mesh).
        x0, x1, y0, y1 = grid.x_edges_m[0], grid.x_edges_m[-1], grid.y_edges_m[0], grid.y_edges_m[-1]
        gap = 2e-4
        self._log("world/specimen/block", rr.Boxes3D(
            centers=[[(x0 + x1) / 2, (y0 + y1) / 2, -(depth + gap) / 2]],
            half_sizes=[[(x1 - x0) / 2, (y1 - y0) / 2, (depth - gap) / 2]],
            colors=[(200, 170, 150, 255)], fill_mode="solid"), static=True)
        xx, yy = np.meshgrid(xc, yc, indexing="ij")
        verts = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(nx * ny)]).astype(np.float32)
        i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
        a = (i * ny + j).ravel()
        tris = np.concatenate([np.column_stack([a, a + ny, a + ny + 1]),
                               np.column_stack([a, a + ny + 1, a + 1])]).astype(np.uint32)
        self._log("world/specimen/surface", rr.Mesh3D(
            vertex_positions=verts, triangle_indices=tris,
            vertex_normals=np.tile(np.array([[0.0, 0.0, 1.0]], dtype=np.float32), (nx * ny, 1))), static=True)
        self._log("world/camera", rr.Transform3D(translation=self._camera.position_m, mat3x3=self._camera.rotation),
                  static=True)
        self._log("world/fibre_tip", rr.TransformAxes3D(axis_length=0.03), static=True)
        if self._model is not None:
            self._moving = scene.robot_static(lambda p, arch: self._log(p, arch, static=True), self._model,
                                              skip_geoms=("specimen",))
            self._qadr = scene.arm_qpos_addresses(self._model)
            self._data = scene.scratch_data(self._model)

    # -- per snapshot ----------------------------------------------------------------------------
    def snapshot(self, snap: Any) -> bool:
        """Log one :class:`lasertwin.apps.trial.Snapshot` at its ``time_s``; False if it was skipped
        (recorder disabled, or closer than 1/snapshot_rate_hz to the previous one).  A snapshot
        with bad content raises ParameterError and leaves the recording as it was."""
        if self._closed:
            if not self.enabled:
                return False
            raise ParameterError("recorder", "closed", "an open TrialRecorder (snapshot() before close())")
        t = check.finite("snapshot.time_s", getattr(snap, "time_s", None), "s")
        if t <= self._last_t:
            raise ParameterError("snapshot.time_s", t, f"> the previous snapshot's {self._last_t:g} [s]")
        if self._period is not None and t - self._last_t < self._period - 1e-9:
            return False
        items = self._prepare(t, snap)  # every check and every computation before any logging
        for rec in self._streams:
            rec.set_time(bp.TIMELINE, duration=series.ns(t))
            for path, archetype in items:
                rec.log(path, archetype)
        self._last_t = t
        self.snapshots_logged += 1
        return True

    def _prepare(self, t: float, snap: Any) -> list[tuple[str, Any]]:
        import rerun as rr

        grid = self.grid
        nx, ny, nz = grid.x_centres_m.size, grid.y_centres_m.size, grid.z_centres_m.size
        surface = np.asarray(snap.surface_c, dtype=float)
        if surface.shape != (nx, ny):
            raise ParameterError("snapshot.surface_c", f"array of shape {surface.shape}", f"shape ({nx}, {ny}) of the grid")
        section = np.asarray(snap.section_c, dtype=float)
        if section.shape != (nx, nz):
            raise ParameterError("snapshot.section_c", f"array of shape {section.shape}", f"shape ({nx}, {nz}) of the grid")
        tip = check.array("snapshot.tip_position_m", snap.tip_position_m, (3,), unit="m")
        rot = check.array("snapshot.tip_rotation", snap.tip_rotation, (3, 3))
        spot = check.array("snapshot.spot_centre_m", np.asarray(snap.spot_centre_m, dtype=float).ravel()[:2], (2,), unit="m")
        w = check.positive("snapshot.spot_radius_m", snap.spot_radius_m, "m")
        frame = getattr(snap, "frame", None)
        image = None if frame is None else np.asarray(frame.image_c, dtype=float)
        if image is not None and image.ndim != 2:
            raise ParameterError("snapshot.frame.image_c", f"array of shape {image.shape}", "a 2-D image [degC]")
        poses = None
        q = np.asarray(snap.qpos, dtype=float).ravel()
        if self._moving and not (q.size == self._qadr.size and np.all(np.isnan(q))):  # all NaN: a bench without joints
            if q.size != self._qadr.size or not np.all(np.isfinite(q)):
                raise ParameterError("snapshot.qpos", f"array of shape {q.shape}",
                                     f"{self._qadr.size} finite joint angles [rad], or all NaN (no joints: the arm is not moved)")
            poses = scene.body_poses(self._model, self._data, self._qadr, q, self._moving)

        items: list[tuple[str, Any]] = []
        packed = colour.rgba_u32(colour.colormap_rgb(surface.reshape(-1), self.temperature_range_c))
        items.append(("world/specimen/surface", rr.Mesh3D.from_fields(vertex_colors=packed)))
        spot_world = self.plane.to_world(np.append(spot, 0.0))
        ellipse, lines = geometry.beam_geometry(tip, rot, spot_world, w, self.plane)
        items.append(("world/fibre_tip", rr.Transform3D(translation=tip, mat3x3=rot)))
        items.append(("world/beam/cone", rr.LineStrips3D(lines, colors=[(255, 60, 30, 140)] * len(lines),
                                                        radii=[2e-4] * len(lines))))
        items.append(("world/beam/footprint", rr.LineStrips3D([ellipse], colors=[(255, 255, 255)], radii=[1.5e-4])))
        for (_, path), (pos, quat) in zip(self._moving, poses or []):
            items.append((path, rr.Transform3D(translation=pos, quaternion=quat)))
        if image is not None:
            items += self._views.frame_items(frame, image, spot, w)
        items += self._views.section_items(section, spot, w)
        self._views.widths.append(w)
        self._views.spots.append(spot)
        return items

    def stream_series(self, s: dict[str, np.ndarray], k: int) -> None:
        """Send the series rows ``< k`` that a live viewer has not had yet (rows past ``k`` are not
        filled yet); a no-op without a live viewer.  The file gets the whole series at :meth:`close`."""
        if self._live is None or self._closed or k <= self._live_rows or "time_s" not in s:
            return
        items = series.trial_series(series.slice_rows(s, self._live_rows, k))
        series.send_series(self._live, items, styled=self._live_styled)
        self._live_rows = k

    # -- end -------------------------------------------------------------------------------------
    def close(self, result: Any = None) -> Path | None:
        """Log the result's time series and metrics (if given), finish the live stream and write
        the file; returns the path (None if no file was asked for).  A live viewer that stops
        answering raises ViewerError when there is no file, else a warning (the file is complete)."""
        if self._closed:
            if not self.enabled:
                return None
            raise ParameterError("recorder", "closed", "an open TrialRecorder (close() once)")
        s = None
        if result is not None:
            s, _ = check_result(result)
        items = series.trial_series(s) if s is not None else []
        viewer_error: Exception | None = None
        try:
            if self._live is not None:
                rest = items if s is None or not self._live_rows else \
                    series.trial_series(series.slice_rows(s, self._live_rows, s["time_s"].size))
                viewer_error = self._finish_live(result, rest)
            if self._stage is not None:
                self._stage.flush()
                self._stage.disconnect()
                self._stage = None
                duration = float(s["time_s"][-1]) if s is not None and s["time_s"].size else None
                rid = self._recording_id or (content_recording_id(self.config, s) if s is not None else str(uuid.uuid4()))

                def first(rec: Any) -> None:
                    self._views.log_notes(rec, result)
                    series.send_series(rec, items)

                rrdfile.write_ordered(self.path, application_id=self._app, recording_id=rid,  # type: ignore[arg-type]
                                      blueprint=self._views.blueprint(duration), first=first, staging=self._stage_path)
                os.unlink(self._stage_path)  # type: ignore[arg-type]
                self._stage_path = None
        except BaseException:
            self.abort()
            raise
        self._closed = True
        if viewer_error is not None:
            text = f"the Rerun viewer at {self._viewer_url} did not get the whole recording ({viewer_error})"
            if self.path is None:
                raise ViewerError(text + "; check that it still runs, or write a file with --save FILE.rrd") from viewer_error
            warnings.warn(f"lasertwin.apps.viz: {text}; the file {self.path} is complete", stacklevel=2)
        return self.path

    def _finish_live(self, result: Any, items: list) -> Exception | None:
        live = self._live
        err: Exception | None = None
        try:
            if result is not None:
                self._views.log_notes(live, result)
                series.send_series(live, items, styled=self._live_styled)
                live.send_blueprint(self._views.blueprint(None), make_active=False, make_default=True)
            live.flush(timeout_sec=viewer.FLUSH_TIMEOUT_S)
        except Exception as e:  # a viewer gone or too slow; Rerun raises a RuntimeError
            err = e
        self._disconnect_live()
        return err

    def _disconnect_live(self) -> None:
        live, self._live = self._live, None
        if live is None:
            return
        try:
            live.flush(timeout_sec=0.0)  # never wait for a viewer that is gone
        except Exception:
            pass
        live.disconnect()

    def abort(self) -> None:
        """Close every stream and delete the temporary files: nothing is left at ``path``."""
        self._closed = True
        try:
            self._disconnect_live()
            if self._stage is not None:
                stage, self._stage = self._stage, None
                stage.disconnect()
        finally:
            if self._stage_path is not None and os.path.exists(self._stage_path):
                os.unlink(self._stage_path)
            self._stage_path = None
