"""The circular spots of many beam poses at once (:func:`circular_spots`) and their exact cell
averages' separable factors (:func:`circular_factors`): the arithmetic of
:meth:`lasertwin.physics.optics.GaussianBeam.footprint` (centre, 1/e^2 radius, Fresnel-transmitted
power) and of :func:`lasertwin.physics.optics.cells.separable_factors`, on arrays, for the scan
head's sub-step boundaries (a hundred poses a frame)."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.special import erf

from .beam import MAX_INCIDENCE_ANGLE_RAD, GaussianBeam
from .fresnel import WATER_REFRACTIVE_INDEX

__all__ = ["circular_spots", "circular_factors"]


def circular_spots(beam: GaussianBeam, positions_m: np.ndarray, rotations: np.ndarray,
                   plane: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (n, 2) [m], 1/e^2 radii (n,) [m], transmitted powers (n,) [W]) on ``plane`` of
    the beams of tip ``positions_m`` (n, 3) and ``rotations`` (n, 3, 3) (world frame), with the
    water surface's Fresnel reflectance: what ``beam.footprint(position, rotation, plane)`` gives
    each pose, to rounding.

    Raises:
        BeamMissError: a pose whose beam misses the tissue (the error of its footprint).
    """
    p = (positions_m - plane.origin_m) @ plane.rotation
    u = rotations[:, :, 2] @ plane.rotation
    u = u / np.sqrt(np.einsum("ni,ni->n", u, u))[:, None]
    cos_t = -u[:, 2]
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    bad = (p[:, 2] < 0.0) | ~(cos_t > 1e-12) | ~(np.arctan2(sin_t, cos_t) <= MAX_INCIDENCE_ANGLE_RAD)
    if bad.any():
        k = int(np.argmax(bad))
        beam.footprint(positions_m[k], rotations[k], plane)  # raises its BeamMissError
    t = p[:, 2] / cos_t
    centres = p[:, :2] + t[:, None] * u[:, :2]
    d = t - beam.focal_distance_m
    radii = beam.waist_m * np.sqrt(1.0 + (d / beam.rayleigh_range_m) ** 2)
    n2 = complex(WATER_REFRACTIVE_INDEX) ** 2
    q = np.sqrt(n2 - (sin_t * sin_t).astype(np.complex128))  # the principal root: Im >= 0
    rs = (cos_t - q) / (cos_t + q)
    rp = (n2 * cos_t - q) / (n2 * cos_t + q)
    reflectance = 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)
    return centres, radii, beam.power_w * (1.0 - reflectance)


def circular_factors(edges: Any, centres_m: np.ndarray, radii_m: np.ndarray,
                     powers_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact cell averages of n circular spots on :class:`lasertwin.physics.optics.CellEdges`
    as factors: ((n, nx) power per x strip / strip width [W/m], (n, ny) fraction per y strip /
    strip width [1/m]), spot k's map the outer product of row k of each."""
    s = np.sqrt(2.0) / radii_m[:, None]
    fx = erf(s * (edges.x_edges_m[None, :] - centres_m[:, :1]))
    fy = erf(s * (edges.y_edges_m[None, :] - centres_m[:, 1:2]))
    px = (fx[:, 1:] - fx[:, :-1]) * (0.5 * powers_w[:, None]) / edges.x_widths_m
    py = (fy[:, 1:] - fy[:, :-1]) * 0.5 / edges.y_widths_m
    return px, py
