"""The circular spots of many beam poses at once (:func:`circular_spots`) and their exact cell
averages' separable factors (:func:`circular_factors`): the geometry of
:meth:`lasertwin.physics.optics.GaussianBeam.footprint` (centre, incidence) on arrays, with the
beam's own radius law (:meth:`GaussianBeam.radius_m`), Fresnel's law
(:func:`lasertwin.physics.optics.fresnel.fresnel`) and the cell averages
(:func:`lasertwin.physics.optics.cells.separable_factors`) applied to all poses at once, for the
scan head's sub-step boundaries (a hundred poses a frame)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .beam import MAX_INCIDENCE_ANGLE_RAD, GaussianBeam
from .cells import separable_factors
from .fresnel import WATER_REFRACTIVE_INDEX, fresnel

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
    radii = beam.radius_m(t - beam.focal_distance_m)
    return centres, radii, beam.power_w * (1.0 - fresnel(cos_t, sin_t, WATER_REFRACTIVE_INDEX))


def circular_factors(edges: Any, centres_m: np.ndarray, radii_m: np.ndarray,
                     powers_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact cell averages of n circular spots on :class:`lasertwin.physics.optics.CellEdges`
    as factors: ((n, nx) power per x strip / strip width [W/m], (n, ny) fraction per y strip /
    strip width [1/m]), spot k's map the outer product of row k of each."""
    return separable_factors(edges.x_edges_m, edges.y_edges_m, edges.x_widths_m, edges.y_widths_m,
                             (centres_m[:, :1], centres_m[:, 1:2]), radii_m[:, None], powers_w[:, None])
