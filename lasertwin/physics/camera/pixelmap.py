"""Where each detector pixel looks: the pinhole rays' hits on the tissue plane and the
interpolation weights that read the solver's surface map there (:func:`shared_pixel_map`).

The map depends on the camera's geometry only (pose, lens, window, blur margin, interpolation
rule, footprint sub-samples, the solver's grid), not on its noise, radiometry or timing, and it is
the costly part of building a camera: a study or an environment builds the same camera for every
trial, so the last maps built are kept (read-only) and shared.  The model is described in
:mod:`lasertwin.physics.camera.model`.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from lasertwin.physics.layout import TissuePlane
from .config import DETECTOR_SHAPE_PX, CameraConfig
from .sampling import grid_extent, interpolation_weights

__all__ = ["PRINCIPAL_POINT_PX", "PixelMap", "pixel_rays", "plane_hits", "build_pixel_map", "shared_pixel_map"]

#: (u, v) of the optical axis: the detector centre.
PRINCIPAL_POINT_PX = (0.5 * (DETECTOR_SHAPE_PX[1] - 1), 0.5 * (DETECTOR_SHAPE_PX[0] - 1))


@dataclass(frozen=True, eq=False)
class PixelMap:
    """The pixel-to-grid map of a camera.

    Attributes:
        plane_xy_m: (rows, cols, 2) specimen (x, y) of every detector pixel's ray [m].
        on_specimen: (rows, cols) mask of the rays that meet the plane within the grid's extent.
        row0: the first detector row the weights cover (the window less the blur margin).
        idx, w: (K, rows of the map, cols) int32 cell indices and float32 weights of the
            interpolation (K: stencil size times sub-samples).
        bg_w: (rows of the map, cols) share of each pixel that sees the table (background).
    """

    plane_xy_m: np.ndarray
    on_specimen: np.ndarray
    row0: int
    idx: np.ndarray
    w: np.ndarray
    bg_w: np.ndarray


def pixel_rays(config: CameraConfig, rotation: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World directions of the rays through pixels (u = column, v = row)."""
    cu, cv = PRINCIPAL_POINT_PX
    p = config.pixel_pitch_m
    d_cam = np.stack([(u - cu) * p, -(v - cv) * p, np.full(np.shape(u), -config.focal_length_m)], -1)
    return d_cam @ rotation.T


def plane_hits(config: CameraConfig, position_m: np.ndarray, rotation: np.ndarray, plane: TissuePlane,
               u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Specimen (x, y) of each pixel ray's plane hit [m] and the mask of rays that hit it."""
    d = pixel_rays(config, rotation, u, v)
    n = plane.normal
    denom = d @ n
    t = np.dot(plane.origin_m - position_m, n) / np.where(denom < 0, denom, -1.0)
    hit = (denom < -1e-12) & (t > 0)
    pts = position_m + np.where(hit, t, 0.0)[..., None] * d
    xy = plane.to_specimen(pts)[..., :2]
    return xy, hit


def build_pixel_map(config: CameraConfig, position_m: np.ndarray, rotation: np.ndarray, plane: TissuePlane,
                    x_centres_m: np.ndarray, y_centres_m: np.ndarray, window_rows: tuple[int, int], margin: int,
                    s: int) -> PixelMap:
    """The map of a camera (``margin``: the blur kernel's half width [px]; ``s``: footprint
    sub-samples per axis)."""
    rows, cols = DETECTOR_SHAPE_PX
    v, u = np.meshgrid(np.arange(rows, dtype=np.float64), np.arange(cols, dtype=np.float64), indexing="ij")
    xy, hit = plane_hits(config, position_m, rotation, plane, u, v)
    x_lo, x_hi = grid_extent(x_centres_m)
    y_lo, y_hi = grid_extent(y_centres_m)
    plane_xy_m = xy  # (rows, cols, 2), the whole detector
    on_specimen = hit & (xy[..., 0] >= x_lo) & (xy[..., 0] <= x_hi) & (xy[..., 1] >= y_lo) & (xy[..., 1] <= y_hi)
    # Interpolation weights only for the window's rows (and the blur margin): int32 indices
    # and float32 weights (1e-7 relative: < 1e-5 K) keep a cubic map at ~20 MB.
    m = margin
    ra, rb = max(window_rows[0] - m, 0), min(window_rows[1] + m, rows)
    u, v = u[ra:rb], v[ra:rb]
    idx_all, w_all, inside_all = [], [], []
    offsets = (np.arange(s) + 0.5) / s - 0.5
    for du in offsets:
        for dv in offsets:
            if s == 1:
                sxy, shit = xy[ra:rb], hit[ra:rb]
            else:
                sxy, shit = plane_hits(config, position_m, rotation, plane, u + du, v + dv)
            idx, w, inside = interpolation_weights(
                x_centres_m, y_centres_m, sxy[..., 0].ravel(), sxy[..., 1].ravel(), config.interpolation
            )
            ok = inside & shit.ravel()
            idx_all.append(np.where(ok, idx, 0).astype(np.int32))
            w_all.append((np.where(ok, w, 0.0) / (s * s)).astype(np.float32))
            inside_all.append(ok)
    idx_map = np.concatenate(idx_all).reshape(-1, rb - ra, cols)  # (K, rows of the map, cols)
    w_map = np.concatenate(w_all).reshape(-1, rb - ra, cols)
    frac_in = np.mean(np.stack(inside_all), axis=0).reshape(rb - ra, cols)
    bg_w = 1.0 - frac_in
    # Frames hand out views of these maps: keep them read-only.
    plane_xy_m.flags.writeable = False
    on_specimen.flags.writeable = False
    return PixelMap(plane_xy_m, on_specimen, ra, idx_map, w_map, bg_w)


#: Pixel-to-grid maps of the last cameras built.
_MAPPINGS: OrderedDict[tuple, PixelMap] = OrderedDict()


def shared_pixel_map(config: CameraConfig, position_m: np.ndarray, rotation: np.ndarray, plane: TissuePlane,
                     x_centres_m: np.ndarray, y_centres_m: np.ndarray, window_rows: tuple[int, int], margin: int,
                     s: int) -> PixelMap:
    """:func:`build_pixel_map`, shared (read-only) by cameras of the same geometry."""
    c = config  # the fields the map depends on (not noise, radiometry, timing: a sweep varies those)
    key = (c.window, c.focal_length_m, c.pixel_pitch_m, c.blur_sigma_px, c.interpolation, s, position_m.tobytes(), rotation.tobytes(), plane.origin_m.tobytes(),
           plane.rotation.tobytes(), x_centres_m.tobytes(), y_centres_m.tobytes())
    if key not in _MAPPINGS:
        pm = build_pixel_map(config, position_m, rotation, plane, x_centres_m, y_centres_m, window_rows, margin, s)
        for arr in (pm.idx, pm.w, pm.bg_w):
            arr.flags.writeable = False
        _MAPPINGS[key] = pm
        while len(_MAPPINGS) > 2:  # ~20 MB each
            _MAPPINGS.popitem(last=False)
    return _MAPPINGS[key]
