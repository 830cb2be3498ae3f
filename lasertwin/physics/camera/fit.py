"""The local polynomial fit behind Eq. 3's measurements, as weights on a frame's pixels.

:func:`fit_stencil` gives, for the pixels whose plane point lies within a radius of the spot, the
least-squares weights of a 2-D polynomial fit in plane coordinates that read its value at the
spot (T_peak) and its Laplacian there; :meth:`lasertwin.physics.camera.ThermalCamera.fit_weights`
keeps them per frame geometry, and :mod:`lasertwin.physics.camera.measure` applies them (the
module docstring there gives the fit's bias and noise).
"""

from __future__ import annotations

import numpy as np

from lasertwin.exceptions import CameraError

__all__ = ["fit_stencil"]


def fit_stencil(plane_xy_m: np.ndarray, on_specimen: np.ndarray, spot: np.ndarray, radius: float,
                degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat indices of the frame's specimen pixels within ``radius`` [m] of ``spot`` (2,) [m],
    weights giving the fit's value there, weights giving its Laplacian [1/m^2]) for the
    polynomial of ``degree`` (2 or 4, checked by the caller) in plane coordinates;
    ``plane_xy_m`` (rows, cols, 2) and ``on_specimen`` (rows, cols) are the frame's.

    Raises:
        CameraError: fewer than twice as many pixels as the polynomial has terms.
    """
    d = plane_xy_m - spot
    sel = (np.hypot(d[..., 0], d[..., 1]) <= radius) & on_specimen
    flat = np.flatnonzero(sel)
    terms = [(i, j) for total in range(degree + 1) for i in range(total + 1) for j in [total - i]]
    if flat.size < 2 * len(terms):
        raise CameraError(
            f"only {flat.size} specimen pixels within {radius:g} m of the spot: need {2 * len(terms)} "
            f"for a degree-{degree} fit"
        )
    xi = d[..., 0].ravel()[flat] / radius
    eta = d[..., 1].ravel()[flat] / radius
    a = np.column_stack([xi**i * eta**j for i, j in terms])
    pinv = np.linalg.pinv(a)
    w_t = pinv[terms.index((0, 0))]
    w_lap = 2.0 * (pinv[terms.index((2, 0))] + pinv[terms.index((0, 2))]) / radius**2
    return flat, w_t, w_lap
