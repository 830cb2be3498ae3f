"""Recording of a region-of-interest trial (:class:`lasertwin.apps.region.trial.RegionResult`): the scan in 3-D,
the region's surface heat and final dose as images, the region's series; written like a trial's
recording (series first, few chunks, atomic; :mod:`lasertwin.apps.viz.rrdfile`)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.physics import layout
from lasertwin.exceptions import ParameterError
from . import blueprint as bp
from . import colour, geometry, rrdfile, series
from .options import rrd_path
from .result import content_recording_id

__all__ = ["record_region_trial", "ROI_IMAGES_PER_CHUNK"]

#: Surface images per chunk (a 141 x 141 JPEG is ~4 kB: ~0.4 MB per chunk).
ROI_IMAGES_PER_CHUNK = 100


#: the scanner's in-frame path is logged every this many ticks (0.1 s at 10 ms frames)
SCAN_PATH_EVERY = 10


def _top(values: Any) -> float | None:
    """A plot's y-axis top for a positive series: 1.25 times its largest finite value (None if none)."""
    if values is None:
        return None
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return 1.25 * float(v.max()) if v.size and v.max() > 0 else None


def record_region_trial(result: Any, path: str | os.PathLike, *, recording_id: str | None = None,
                     jpeg_quality: int = colour.JPEG_QUALITY) -> Path:
    """Write a Rerun recording of a :class:`lasertwin.apps.region.trial.RegionResult` to ``path`` (.rrd, atomic).

    Entities (timeline ``sim_time``):

    * ``world/region`` and ``world/margin``: the region's outline and the margin circle (discs)
      on the tissue plane, static, world coordinates [m];
    * ``world/path``: the commanded scan path of the whole trial (static line strip) and
      ``world/spot``: the measured spot centre per tick (one point, its 1/e^2 radius);
    * ``world/scan``: with the galvanometer scanner, the reference spot path within a tick (the
      pattern's samples over that frame, a line strip) every ``SCAN_PATH_EVERY`` ticks;
    * ``roi/surface``: the true surface temperature over the region and margin at each kept
      snapshot (JPEG, the colour range of the trial), and ``roi/cem43``: the final surface
      CEM43 map (log10 minutes, static);
    * ``series/roi/...``: region mean (true, measured), r(t), SD, min and max, peak beyond the
      margin, spot radius, d_f, and each ring's dwell share, at every tick;
    * ``notes/legend``; the default blueprint :func:`lasertwin.apps.viz.blueprint.region_blueprint`.

    recording_id None: derived from the config and series (the same trial, the same recording).
    """
    import rerun as rr

    for attr in ("series", "config", "snapshots", "cem43_surface_min", "surface_x_m"):
        if not hasattr(result, attr):
            raise ParameterError("result", type(result).__name__, f"a RegionResult (it has no .{attr})")
    target = rrd_path(path)
    quality = colour.check_quality(jpeg_quality)
    if recording_id is not None and (not isinstance(recording_id, str) or not recording_id):
        raise ParameterError("recording_id", recording_id, "a non-empty string or None")
    cfg = result.config
    s = {k: np.asarray(v, dtype=np.float64) for k, v in result.series.items()}
    t = s["time_s"]
    plane = layout.default_tissue_plane()

    def world(xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(xy)
        pts = np.column_stack([xy, np.zeros(len(xy))])
        return np.array([plane.to_world(p) for p in pts])

    region = cfg.task.region
    c = region.centroid_m
    half = region.max_radius_m + cfg.task.margin_m + 3e-3
    xs, ys = np.asarray(result.surface_x_m), np.asarray(result.surface_y_m)
    ix = np.nonzero(np.abs(xs - c[0]) <= half)[0]
    iy = np.nonzero(np.abs(ys - c[1]) <= half)[0]
    # resample the window on a uniform 0.1 mm raster (the solver's cells grow outside the core)
    u = np.arange(c[0] - half, c[0] + half + 1e-12, 1e-4)
    v = np.arange(c[1] - half, c[1] + half + 1e-12, 1e-4)
    kx, fx = geometry.interp_weights(xs, u)
    ky, fy = geometry.interp_weights(ys, v)

    def raster(field: np.ndarray) -> np.ndarray:
        a = geometry.interp(np.asarray(field, dtype=np.float64), kx, fx, 0)
        return geometry.interp(a, ky, fy, 1).T[::-1]  # rows = y, top row = largest y

    snaps = list(result.snapshots)
    t0 = float(cfg.bench.specimen.initial_temperature_c)
    hot = max([float(np.nanmax(m[np.ix_(ix, iy)])) for _, m in snaps] + [t0 + 1.0])
    t_range = (math.floor(t0), math.ceil(hot))
    images = [colour.jpeg(raster(surf), t_range, quality) for _, surf in snaps]
    dose = np.log10(np.clip(raster(result.cem43_surface_min), 1e-3, None))
    dose_jpeg = colour.jpeg(dose, (-3.0, max(float(dose.max()), 0.0) + 1e-6), quality)
    items = series.roi_series(s)

    # the ring scan runs at the beam's power; the planner sets it (the delivered power's largest value)
    power = (f"P = {cfg.bench.beam.power_w:g} W" if cfg.controller.method == "ring" else
             f"planned power, at most {float(np.nanmax(s['delivered_power_w'])):.1f} W")

    def first(rec: Any) -> None:
        rec.log("notes/legend", rr.TextDocument(
            f"# lasertwin region trial: {cfg.bench.specimen.name}, {cfg.controller.method}, {power}\n\n"
            f"**roi/surface**: true surface temperature, inferno over {t_range[0]:g}..{t_range[1]:g} degC; "
            f"**roi/cem43**: log10 CEM43 [min] from -3; raster 0.1 mm over +-{half * 1e3:.1f} mm about the region "
            "centroid.  **3-D**: region outline (cyan), margin (dark cyan), commanded path (white), measured spot.",
            media_type="text/markdown"), static=True)
        series.send_series(rec, items)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/region", rr.LineStrips3D([world(region.outline_m())], colors=[(0, 220, 255)], radii=[1e-4]),
                static=True)
        if region.kind == "disc":
            th = np.linspace(0.0, 2.0 * np.pi, 97)
            ring = c + (region.radius_m + cfg.task.margin_m) * np.column_stack([np.cos(th), np.sin(th)])
            rec.log("world/margin", rr.LineStrips3D([world(ring)], colors=[(0, 140, 170)], radii=[6e-5]), static=True)
        path_xy = np.column_stack([s["path_x_m"], s["path_y_m"]])
        ok = np.all(np.isfinite(path_xy), axis=1)
        rec.log("world/path", rr.LineStrips3D([world(path_xy[ok])], colors=[(255, 255, 255)], radii=[2e-5]), static=True)
        rec.log("roi/cem43", rr.EncodedImage(contents=dose_jpeg, media_type="image/jpeg"), static=True)
        spot = np.column_stack([s["spot_x_m"], s["spot_y_m"]])
        okp = np.all(np.isfinite(spot), axis=1) & np.isfinite(s["spot_radius_m"])
        if okp.any():
            rec.send_columns("world/spot", indexes=[rr.TimeColumn(bp.TIMELINE, duration=series.ns(t[okp]))],
                             columns=[*rr.Points3D.columns(positions=world(spot[okp]), radii=s["spot_radius_m"][okp])])
        paths = getattr(result, "scan_path_m", None)
        if paths is not None and len(paths):
            ks = np.arange(0, min(len(paths), t.size), SCAN_PATH_EVERY)
            for k in ks:
                rec.set_time(bp.TIMELINE, duration=float(t[k]))
                rec.log("world/scan", rr.LineStrips3D([world(np.asarray(paths[k], dtype=np.float64))], colors=[(255, 200, 0)],
                                                      radii=[3e-5]))
        for k in range(0, len(snaps), ROI_IMAGES_PER_CHUNK):
            part = snaps[k:k + ROI_IMAGES_PER_CHUNK]
            rec.send_columns("roi/surface", indexes=[rr.TimeColumn(bp.TIMELINE, duration=series.ns([ts for ts, _ in part]))],
                             columns=rr.EncodedImage.columns(blob=images[k:k + ROI_IMAGES_PER_CHUNK],
                                                             media_type=["image/jpeg"] * len(part)))

    duration = float(t[-1]) if t.size else None
    blueprint = bp.region_blueprint(duration_s=duration, specimen_centre_m=plane.to_world(np.array([c[0], c[1], 0.0])),
                                 specimen_normal=plane.normal, closeup_distance_m=max(0.015, 3.5 * half),
                                 dwell=any(k.startswith("dwell_") for k in s),
                                 spot_radius_max_m=_top(s.get("spot_radius_m")), focus_max_m=_top(s.get("d_f_actual_m")))
    rid = recording_id or content_recording_id(cfg, s)
    return rrdfile.write_ordered(target, application_id="lasertwin-roi", recording_id=rid, blueprint=blueprint, first=first)
