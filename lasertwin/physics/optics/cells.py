"""Cell averages of a Gaussian spot on a rectilinear grid: the exact erf form and quadrature panels.

What the solver consumes, every 10 ms (:meth:`lasertwin.physics.optics.Footprint.cell_average_on`): at
normal incidence, and for tilts whose first-order error bound is below
:data:`lasertwin.physics.optics.FAST_PATH_TOLERANCE` (about 1e-3 rad at the defaults; the robot's residual
tilt is ~1e-4 rad), the exact separable erf form of a circular spot (:func:`separable_average`).
Otherwise tensor Gauss-Legendre panels sized to the smallest beam radius over the spot
(:func:`panel_nodes`), restricted to the cells near it (:func:`clip_cells`; panel averages exact
to ~1e-9 of the peak; slower: ``lasertwin bench optics`` prints both).  A separable form in the
ellipse frame would not be exact: the beam radius varies along the major axis, and the grid's
axes need not be the ellipse's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from scipy.special import erf

from lasertwin.exceptions import ParameterError

__all__ = [
    "CellEdges",
    "gaussian_cell_average",
    "separable_average",
    "separable_factors",
    "clip_cells",
    "panel_nodes",
]

# Gauss-Legendre panels for the tilted path: with m nodes on a panel of length <= _PANEL[m] * w,
# the panel average of exp(-2 x^2 / w^2) is exact to 1e-9 of its peak (worst case over panel
# positions, found by comparing with the erf form).  m -> largest panel length / w.
_PANEL = {2: 0.015, 3: 0.10, 4: 0.28, 5: 0.52, 6: 0.80, 7: 1.10, 8: 1.40}
_MAX_NODES_PER_AXIS = 4096


def gaussian_cell_average(
    x_edges_m: np.ndarray,
    y_edges_m: np.ndarray,
    centre_m: tuple[float, float],
    radius_m: float,
    power_w: float,
) -> np.ndarray:
    """Cell-averaged irradiance [W/m^2], shape (nx, ny), of I(r) = 2P/(pi w^2) exp(-2 r^2/w^2).

    Exact: the Gaussian is separable, so each cell's power is a product of two erf differences.

    Args:
        x_edges_m, y_edges_m: cell edges, increasing, in [m].
        centre_m: spot centre (x, y) in [m].
        radius_m: 1/e^2 radius w in [m].
        power_w: total power P of the spot over the infinite plane in [W].
    """
    xe = np.asarray(x_edges_m, dtype=np.float64)
    ye = np.asarray(y_edges_m, dtype=np.float64)
    return separable_average(xe, ye, np.diff(xe), np.diff(ye), centre_m, radius_m, power_w)


def separable_factors(
    xe: np.ndarray, ye: np.ndarray, hx: np.ndarray, hy: np.ndarray,
    centre_m: Any, radius_m: float, power_w: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The two factors of :func:`separable_average`: (power per x strip / strip width [W/m],
    fraction per y strip / strip width [1/m]); their outer product is the cell-averaged map.
    Also for n spots at once: ``centre_m`` a pair of (n, 1) columns, ``radius_m`` and
    ``power_w`` (n, 1), giving (n, nx) and (n, ny) factors (the scan head's sub-steps).

    Per spot of radius w: erf(sqrt(2)/w (edge - centre)) at every edge, then each strip's
    difference times P/2 (x) or 1/2 (y), divided by the strip width: two compiled passes around
    one erf call over both axes' edges (the same operations, element by element, as the numpy
    form, at a fraction of its calls: the loop builds one spot a tick)."""
    s = math.sqrt(2.0) / radius_m
    half_power = 0.5 * power_w
    cx, cy = centre_m[0], centre_m[1]
    arrays = isinstance(cx, np.ndarray) or isinstance(cy, np.ndarray) or isinstance(s, np.ndarray)
    if not (arrays or isinstance(half_power, np.ndarray)):  # one spot (the loop's)
        f = np.empty(xe.size + ye.size)
        _arguments_row(xe, ye, float(cx), float(cy), float(s), f)
        erf(f, out=f)
        px, py = np.empty(hx.size), np.empty(hy.size)
        _strips_row(f, hx, hy, float(half_power), px, py)
        return px, py
    cols = [np.asarray(v, dtype=np.float64) for v in (cx, cy, s, half_power)]
    spots = np.array(np.broadcast_arrays(*(c.reshape(-1) for c in cols)))
    n = spots.shape[1]
    f = np.empty((n, xe.size + ye.size))
    _arguments(xe, ye, spots, f)
    erf(f, out=f)
    px, py = np.empty((n, hx.size)), np.empty((n, hy.size))
    _strips(f, hx, hy, spots, px, py)
    if max(c.ndim for c in cols) == 0:
        return px[0], py[0]
    return px, py


@njit(cache=True, nogil=True, error_model="numpy")
def _arguments_row(xe, ye, cx, cy, s, out):  # pragma: no cover - compiled
    """s (edge - centre) for the x edges, then the y edges, into ``out``."""
    nxe = xe.size
    for i in range(nxe):
        out[i] = s * (xe[i] - cx)
    for j in range(ye.size):
        out[nxe + j] = s * (ye[j] - cy)


@njit(cache=True, nogil=True, error_model="numpy")
def _strips_row(f, hx, hy, half_power, px, py):  # pragma: no cover - compiled
    """Each strip's erf difference times P/2 (x) or 1/2 (y), over its width."""
    nxe = hx.size + 1
    for i in range(hx.size):
        px[i] = (f[i + 1] - f[i]) * half_power / hx[i]
    for j in range(hy.size):
        py[j] = (f[nxe + j + 1] - f[nxe + j]) * 0.5 / hy[j]


@njit(cache=True, nogil=True, error_model="numpy")
def _arguments(xe, ye, spots, out):  # pragma: no cover - compiled
    """:func:`_arguments_row` for each spot (``spots``: rows centre x, centre y, s, P/2; a column per spot)."""
    for k in range(spots.shape[1]):
        _arguments_row(xe, ye, spots[0, k], spots[1, k], spots[2, k], out[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _strips(f, hx, hy, spots, px, py):  # pragma: no cover - compiled
    """:func:`_strips_row` for each spot."""
    for k in range(spots.shape[1]):
        _strips_row(f[k], hx, hy, spots[3, k], px[k], py[k])


def separable_average(
    xe: np.ndarray, ye: np.ndarray, hx: np.ndarray, hy: np.ndarray,
    centre_m: Any, radius_m: float, power_w: float,
) -> np.ndarray:
    # The strip fractions are divided by the strip widths before the one (nx, ny) product, so the
    # 2-D work is a single broadcast multiply.
    px, py = separable_factors(xe, ye, hx, hy, centre_m, radius_m, power_w)
    return px[:, None] * py[None, :]


def clip_cells(edges: np.ndarray, lo: float, hi: float):
    """Cells [i0, i1) of ``edges`` meeting [lo, hi], and each one's clipped interval, or None."""
    i0 = max(int(np.searchsorted(edges, lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(edges, hi, side="left")), edges.size - 1)
    if i1 <= i0 or hi <= edges[0] or lo >= edges[-1]:
        return None
    a = np.maximum(edges[i0:i1], lo)
    b = np.minimum(edges[i0 + 1:i1 + 1], hi)
    return i0, i1, a, b


_GL_CACHE: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def _composite_rule(m: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights on [0, 1]: s equal panels of m-point Gauss-Legendre."""
    key = (m, s)
    if key not in _GL_CACHE:
        t, wt = np.polynomial.legendre.leggauss(m)
        starts = np.arange(s) / s
        nodes = (starts[:, None] + (t[None, :] + 1.0) / (2.0 * s)).ravel()
        weights = np.tile(wt / (2.0 * s), s)
        _GL_CACHE[key] = (nodes, weights)
    return _GL_CACHE[key]


def panel_nodes(a: np.ndarray, b: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (n, q) and weights (n, q) integrating over each interval [a_i, b_i] with panels short
    enough for a Gaussian of 1/e^2 radius >= w; the cheapest (m, s) by nodes per interval."""
    ratio = float((b - a).max()) / w
    best = None
    for m, lmax in _PANEL.items():
        s = max(1, math.ceil(ratio / lmax))
        if best is None or m * s < best[0] * best[1]:
            best = (m, s)
    m, s = best
    if m * s * a.size > _MAX_NODES_PER_AXIS:
        s = max(1, _MAX_NODES_PER_AXIS // (m * a.size))
    nodes, weights = _composite_rule(m, s)
    length = (b - a)[:, None]
    return a[:, None] + length * nodes[None, :], length * weights[None, :]


class CellEdges:
    """The edges of a rectilinear grid's cells, specimen x and y [m], checked once (finite,
    strictly increasing, at least two each), with their widths.  Treat them as read-only."""

    __slots__ = ("x_edges_m", "y_edges_m", "x_widths_m", "y_widths_m")

    def __init__(self, x_edges_m: Any, y_edges_m: Any) -> None:
        xe, hx = _edges_arg("x_edges_m", x_edges_m)
        ye, hy = _edges_arg("y_edges_m", y_edges_m)
        self.x_edges_m, self.y_edges_m, self.x_widths_m, self.y_widths_m = xe, ye, hx, hy


def _edges_arg(name: str, value: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validated cell edges and their widths (the hot path: no copy, one diff)."""
    try:
        edges = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a 1-D array of increasing edges [m]") from None
    if edges.ndim != 1 or edges.size < 2:
        raise ParameterError(name, f"array of shape {edges.shape}", "a 1-D array of at least 2 edges [m]")
    widths = edges[1:] - edges[:-1]
    # diff > 0 is False for NaN; with increasing edges, finiteness of both ends covers the rest
    if not (widths > 0.0).all() or not (math.isfinite(edges[0]) and math.isfinite(edges[-1])):
        raise ParameterError(name, _short_edges(edges), "finite, strictly increasing edges [m]")
    return edges, widths


def _short_edges(edges: np.ndarray) -> str:
    return f"array of {edges.size} edges from {edges[0]:g} to {edges[-1]:g}"
