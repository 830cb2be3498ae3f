"""Geometry of the pictures: the thermal camera's pinhole, the beam's cone and footprint, the
resampled depth section and the linear interpolation they use (all lengths in metres)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.physics import layout

__all__ = ["SECTION_PIXEL_M", "SECTION_MAX_WIDTH_PX", "PinholeCamera", "circle_on_plane", "beam_geometry",
           "interp_weights", "interp", "section_geometry", "camera_constants", "camera_window"]

#: Pixel size of the resampled depth section [m] (50 um: the 100 um lateral core resolved twice).
SECTION_PIXEL_M = 50e-6
#: Widest section image [px]: wide spots (w ~ 10 mm at d_f ~ 0.5 m) get coarser pixels instead.
SECTION_MAX_WIDTH_PX = 480
# Fallbacks of camera.py's constants (detector shape [px], fit radii of T_peak and the Laplacian [m]).
_DETECTOR_SHAPE_PX = (480, 640)
_PEAK_RADIUS_M = 0.9e-3
_LAPLACIAN_RADIUS_M = 1.2e-3


def circle_on_plane(centre_xy: np.ndarray, radius_m: float, n: int = 48) -> np.ndarray:
    """(n + 1, 2) closed circle of ``radius_m`` about ``centre_xy`` in plane coordinates [m]."""
    phi = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.column_stack([centre_xy[0] + radius_m * np.cos(phi), centre_xy[1] + radius_m * np.sin(phi)])


@dataclass(frozen=True)
class PinholeCamera:
    """Pinhole of the thermal camera (MuJoCo convention: x right, y up, looks along -z).

    Attributes:
        position_m: optical centre in the world [m]; rotation: camera-to-world (3, 3);
        focal_px: focal length [px]; principal_px: (u, v) of the optical axis on the full detector.
    """

    position_m: np.ndarray
    rotation: np.ndarray
    focal_px: float
    principal_px: tuple[float, float]

    def project(self, world_m: np.ndarray) -> np.ndarray:
        """Detector pixel (u = column, v = row) of world points (n, 3); NaN behind the camera."""
        cam = (np.asarray(world_m, dtype=float).reshape(-1, 3) - self.position_m) @ self.rotation
        depth = -cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(depth > 0, self.principal_px[0] + self.focal_px * cam[:, 0] / depth, np.nan)
            v = np.where(depth > 0, self.principal_px[1] - self.focal_px * cam[:, 1] / depth, np.nan)
        return np.column_stack([u, v])


def camera_constants() -> tuple[tuple[int, int], float, float]:
    """(detector shape (rows, cols) [px], T_peak fit radius [m], Laplacian fit radius [m])."""
    try:
        from lasertwin.physics.camera import DETECTOR_SHAPE_PX, LAPLACIAN_RADIUS_M, PEAK_RADIUS_M

        return tuple(DETECTOR_SHAPE_PX), float(PEAK_RADIUS_M), float(LAPLACIAN_RADIUS_M)  # type: ignore[return-value]
    except ImportError:  # camera helper not landed
        return _DETECTOR_SHAPE_PX, _PEAK_RADIUS_M, _LAPLACIAN_RADIUS_M


def camera_window(camera_config: Any) -> tuple[int, int, int]:
    """(first row, rows, columns) of the camera's readout window."""
    rows, cols = camera_constants()[0]
    name = str(getattr(camera_config, "window", f"{cols}x{rows}"))
    try:
        w, h = (int(v) for v in name.split("x"))
    except ValueError:
        w, h = cols, rows
    return (rows - h) // 2, h, w


def interp_weights(x_from: np.ndarray, x_to: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation from increasing ``x_from`` to ``x_to``: (left index k, weight of k + 1),
    held constant beyond the ends."""
    x_from = np.asarray(x_from, dtype=float)
    xt = np.clip(np.asarray(x_to, dtype=float), x_from[0], x_from[-1])
    k = np.clip(np.searchsorted(x_from, xt) - 1, 0, x_from.size - 2)
    return k, (xt - x_from[k]) / (x_from[k + 1] - x_from[k])


def interp(values: np.ndarray, k: np.ndarray, frac: np.ndarray, axis: int) -> np.ndarray:
    """``values`` interpolated along ``axis`` with weights from :func:`interp_weights`."""
    shape = [1] * values.ndim
    shape[axis] = frac.size
    f = frac.reshape(shape)
    return np.take(values, k, axis=axis) * (1.0 - f) + np.take(values, k + 1, axis=axis) * f


def section_geometry(half_m: float, grid: Any) -> tuple:
    """(half-width, depth, pixel, n_x, n_z, kz, fz) of the section image: as deep as wide (at most
    the block), square pixels of SECTION_PIXEL_M or coarser to stay within SECTION_MAX_WIDTH_PX;
    rows sample the depth at pixel centres (the top row reads the top cells)."""
    depth = min(half_m, float(grid.z_edges_m[-1]))
    pixel = max(SECTION_PIXEL_M, 2.0 * half_m / SECTION_MAX_WIDTH_PX)
    n_x = int(round(2 * half_m / pixel))
    n_z = max(1, int(round(depth / pixel)))
    kz, fz = interp_weights(grid.z_centres_m, (np.arange(n_z) + 0.5) * pixel)
    return half_m, depth, pixel, n_x, n_z, kz, fz


def beam_geometry(tip: np.ndarray, rot: np.ndarray, spot_world: np.ndarray, w: float,
                  plane: layout.TissuePlane, n: int = 32) -> tuple[np.ndarray, list[np.ndarray]]:
    """Footprint ellipse (n + 1 points, closed) of a beam of 1/e^2 radius ``w`` whose axis is
    ``rot[:, 2]``, on the plane around ``spot_world``, and the cone's lines from the tip."""
    axis = rot[:, 2] / np.linalg.norm(rot[:, 2])
    e1, e2 = rot[:, 0], rot[:, 1]
    normal = plane.normal
    cos = float(normal @ axis)
    phi = np.linspace(0.0, 2.0 * np.pi, n + 1)
    ring = w * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    if abs(cos) > 1e-9:  # project along the beam axis onto the plane
        ring = ring - (ring @ normal)[:, None] / cos * axis
    ellipse = spot_world + ring
    lines = [np.stack([tip, ellipse[k]]) for k in range(0, n, max(1, n // 8))]
    lines.append(np.stack([tip, spot_world]))
    return ellipse, lines
