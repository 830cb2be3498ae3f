"""Surface sampling as the synthetic camera does it: interpolation of the solver's cell-centre map.

A ray's plane point reads the solver's surface temperature interpolated on the solver's graded
cell-centre grid by a tensor-product 4-point (cubic) Lagrange rule (``"linear"``: bilinear;
bilinear on the solver's 0.2 mm core cells reads a 4 mm spot 0.06 K low, the cubic 0.001 K).
Held flat between the outer centres and the grid's extent (half a spacing beyond the outer
centres).  :func:`interpolation_weights` gives the weights for many points at once (the
camera's pixel map), :func:`sample_surface` values at points, :class:`SurfaceProbe` one moving
point cheaply (a frame's gather of its pixels' weights is :func:`lasertwin.physics.camera.render.gather_pass`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from numba import njit

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = [
    "INTERPOLATIONS",
    "grid_extent",
    "interpolation_weights",
    "check_grid",
    "sample_surface",
    "SurfaceProbe",
]


def grid_extent(centres: np.ndarray) -> tuple[float, float]:
    # Cell edges are not passed; half the first/last centre spacing beyond the outer centres.
    return (
        float(centres[0] - 0.5 * (centres[1] - centres[0])),
        float(centres[-1] + 0.5 * (centres[-1] - centres[-2])),
    )


INTERPOLATIONS = ("cubic", "linear")


def _axis_weights(centres: np.ndarray, p: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Node indices (order, n) and Lagrange weights (order, n) of 1-D interpolation through the
    ``order`` centres around each point (2: linear; 4: cubic, the two nearest centres on each
    side, shifted inward at the ends); held flat beyond the outer centres."""
    n = centres.size
    order = min(order, n)
    q = np.clip(p, centres[0], centres[-1])
    i = np.searchsorted(centres, q, side="right") - 1
    start = np.clip(i - (order // 2 - 1), 0, n - order)
    idx = start[None, :] + np.arange(order)[:, None]
    nodes = centres[idx]
    w = np.ones_like(nodes)
    for j in range(order):
        for k in range(order):
            if k != j:
                w[j] *= (q - nodes[k]) / (nodes[j] - nodes[k])
    return idx, w


def interpolation_weights(
    x_c: np.ndarray, y_c: np.ndarray, px: np.ndarray, py: np.ndarray, method: str = "cubic"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat indices (K, n), weights (K, n) into an (nx, ny) C-order grid, and the inside mask."""
    order = 4 if method == "cubic" else 2
    ix, wx = _axis_weights(x_c, px, order)
    iy, wy = _axis_weights(y_c, py, order)
    ny = y_c.size
    idx = (ix[:, None, :] * ny + iy[None, :, :]).reshape(-1, px.size)
    w = (wx[:, None, :] * wy[None, :, :]).reshape(-1, px.size)
    x_lo, x_hi = grid_extent(x_c)
    y_lo, y_hi = grid_extent(y_c)
    inside = (px >= x_lo) & (px <= x_hi) & (py >= y_lo) & (py <= y_hi)
    return idx, w, inside


def check_grid(x_centres_m: Any, y_centres_m: Any) -> tuple[np.ndarray, np.ndarray]:
    out = []
    for name, c in (("x_centres_m", x_centres_m), ("y_centres_m", y_centres_m)):
        arr = check.array(name, c, (None,), unit="m")
        if arr.size < 2 or np.any(np.diff(arr) <= 0.0):
            raise ParameterError(name, f"array of {arr.size} values", "at least 2 strictly increasing values [m]")
        out.append(arr)
    return out[0], out[1]


def sample_surface(
    x_centres_m: Any, y_centres_m: Any, surface_c: Any, points_xy_m: Any, method: str = "cubic"
) -> np.ndarray:
    """Value of a cell-centre surface map at specimen points, interpolated as the camera does.

    Args:
        x_centres_m, y_centres_m: cell centres (nx,), (ny,), strictly increasing [m].
        surface_c: (nx, ny) values (e.g. degC).
        points_xy_m: (2,) or (n, 2) specimen-plane points [m]; between the outer centres and the
            grid's edge the value is held flat.
        method: "cubic" (tensor-product 4-point Lagrange on the graded grid: exact for cubics
            per axis, error O(h^4)) or "linear" (bilinear, error h^2/8 |T''|).

    Returns:
        a float for a single point, else an (n,) array.

    Raises:
        ParameterError: a point lies outside the grid's extent.
    """
    x_c, y_c = check_grid(x_centres_m, y_centres_m)
    surf = check.array("surface_c", surface_c, (x_c.size, y_c.size))
    pts = check.array("points_xy_m", points_xy_m, unit="m")
    single = pts.shape == (2,)
    pts = pts.reshape(-1, 2) if single or (pts.ndim == 2 and pts.shape[1] == 2) else None
    if pts is None:
        raise ParameterError("points_xy_m", f"array of shape {np.shape(points_xy_m)}", "shape (2,) or (n, 2)")
    check.choice("method", method, INTERPOLATIONS)
    idx, w, inside = interpolation_weights(x_c, y_c, pts[:, 0], pts[:, 1], method)
    if not np.all(inside):
        bad = pts[~inside][0]
        x_lo, x_hi = grid_extent(x_c)
        y_lo, y_hi = grid_extent(y_c)
        raise ParameterError(
            "points_xy_m", bad.tolist(), f"points inside x [{x_lo:g}, {x_hi:g}], y [{y_lo:g}, {y_hi:g}] [m]"
        )
    vals = np.einsum("kn,kn->n", surf.ravel()[idx], w)
    return float(vals[0]) if single else vals


class SurfaceProbe:
    """:func:`sample_surface` at one moving point, cheap enough for every step of a trial (the
    twin reads the true spot temperature 100 times a second): the same Lagrange weights, computed
    for a single point without array overhead.

    Args:
        x_centres_m, y_centres_m: cell centres (nx,), (ny,), strictly increasing [m].
        method: "cubic" or "linear", as :func:`sample_surface`.
    """

    def __init__(self, x_centres_m: Any, y_centres_m: Any, method: str = "cubic") -> None:
        self._x, self._y = check_grid(x_centres_m, y_centres_m)
        self._method = check.choice("method", method, INTERPOLATIONS)
        self._order = 4 if method == "cubic" else 2
        self._extent = (grid_extent(self._x), grid_extent(self._y))

    def __call__(self, surface_c: np.ndarray, point_xy_m: Any) -> float:
        """Value of ``surface_c`` (nx, ny) at ``point_xy_m`` (2,) [m]."""
        if type(point_xy_m) is np.ndarray and point_xy_m.dtype == np.float64 and point_xy_m.shape == (2,):
            px, py = point_xy_m.tolist()  # the loop's case: a footprint's centre_m
        else:
            px, py = (float(v) for v in np.asarray(point_xy_m, dtype=np.float64).reshape(2))
        (x_lo, x_hi), (y_lo, y_hi) = self._extent
        if not (x_lo <= px <= x_hi and y_lo <= py <= y_hi):
            raise ParameterError(
                "points_xy_m", [px, py], f"points inside x [{x_lo:g}, {x_hi:g}], y [{y_lo:g}, {y_hi:g}] [m]"
            )
        if type(surface_c) is not np.ndarray or surface_c.shape != (self._x.size, self._y.size):
            raise ParameterError("surface_c", f"array of shape {np.shape(surface_c)}", f"shape ({self._x.size}, {self._y.size})")
        if surface_c.dtype != np.float64:
            surface_c = surface_c.astype(np.float64)
        return _probe(self._x, self._y, self._order, surface_c, px, py)


@njit(cache=True, nogil=True)
def _probe_axis(c, order, p, w):  # pragma: no cover - compiled
    """The first node of the ``order``-point Lagrange stencil of the centres ``c`` around ``p``
    (held flat beyond the outer centres), its weights into ``w``."""
    n = c.size
    order = min(order, n)
    q = min(max(p, c[0]), c[n - 1])
    i = np.searchsorted(c, q, side="right") - 1  # bisect_right
    start = min(max(i - (order // 2 - 1), 0), n - order)
    for j in range(order):
        v = 1.0
        for k in range(order):
            if k != j:
                v *= (q - c[start + k]) / (c[start + j] - c[start + k])
        w[j] = v
    return start, order


@njit(cache=True, nogil=True)
def _probe(x, y, order, surface, px, py):  # pragma: no cover - compiled
    """The Lagrange value of ``surface`` at (px, py): a fixed-order sum (rows of the y weights,
    then the x weights), never a BLAS product of the tiny block (which may pick its kernel by
    memory alignment and differ in the last bits between processes, so reruns of a trial would
    differ in the true temperature)."""
    wx = np.empty(order)
    wy = np.empty(order)
    i0, nx = _probe_axis(x, order, px, wx)
    j0, ny = _probe_axis(y, order, py, wy)
    total = 0.0
    for a in range(nx):
        acc = 0.0
        for b in range(ny):
            acc += wy[b] * surface[i0 + a, j0 + b]
        total += wx[a] * acc
    return total
