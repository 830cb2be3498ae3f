"""The laser's source of one solver step in the lateral modes (:func:`modal_source`): from an
irradiance map, a footprint, or a :class:`lasertwin.physics.optics.SeparableIrradiance`, checked."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import SeparableIrradiance
from lasertwin.physics.optics.separable import SeparableStack
from .grid import Grid
from .lateral import LateralTransform

__all__ = ["modal_source", "modal_sources"]


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _separable_modes(fx, fy, dx, dy, px_t, py, out):  # pragma: no cover - compiled
    """out = Phi_x^T Q Phi_y of the cell powers Q = sum_k (fx_k dx) (x) (fy_k dy) [W], as rank-k
    products in one compiled pass (a few small products cost more in calls than in
    arithmetic); returns sum Q [W]."""
    r, nx = fx.shape
    ny = fy.shape[1]
    na, nb = px_t.shape[0], py.shape[1]
    fxd, fyd = np.empty((r, nx)), np.empty((r, ny))
    power = 0.0
    for k in range(r):
        sx = 0.0
        for i in range(nx):
            fxd[k, i] = fx[k, i] * dx[i]
            sx += fxd[k, i]
        sy = 0.0
        for j in range(ny):
            fyd[k, j] = fy[k, j] * dy[j]
            sy += fyd[k, j]
        power += sx * sy
    u = np.empty((na, r))  # Phi_x^T fx_k
    for a in range(na):
        for k in range(r):
            acc = 0.0
            for i in range(nx):
                acc += px_t[a, i] * fxd[k, i]
            u[a, k] = acc
    v = np.zeros((r, nb))  # fy_k Phi_y
    for k in range(r):
        for j in range(ny):
            f = fyd[k, j]
            for b in range(nb):
                v[k, b] += f * py[j, b]
    for a in range(na):
        for b in range(nb):
            out[a, b] = 0.0
        for k in range(r):
            ua = u[a, k]
            for b in range(nb):
                out[a, b] += ua * v[k, b]
    return power


def modal_source(irradiance: Any, grid: Grid, cell_area_m2: np.ndarray, lateral: LateralTransform,
                 widths_m: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, float]:
    """(Phi_x^T Q Phi_y, sum Q) [W] of the cell powers Q = irradiance x cell area (``lateral``:
    the transforms of Phi_x, Phi_y; ``widths_m``: the grid's (dx, dy) [m], if held), for an
    (nx, ny) map [W/m^2] (>= 0, finite), an object with ``cell_average_w_per_m2(x_edges_m,
    y_edges_m)``, or a separable map (its factors transformed in one compiled pass of rank-k
    products: the same numbers up to rounding).  ParameterError on a bad irradiance.
    ``lateral`` may be float32 (then so is the map's transform, returned as float64; a separable
    map's is taken in float64)."""
    a = irradiance
    shape = grid.shape[:2]
    if type(a) is SeparableIrradiance:  # its factors were checked when it was built
        if a.shape != shape:
            raise ParameterError("irradiance", f"separable map of shape {a.shape}", f"shape {shape}")
        dx, dy = (grid.dx_m, grid.dy_m) if widths_m is None else widths_m
        qm = np.empty(shape)
        power_w = _separable_modes(a.x_factors, a.y_factors, dx, dy, lateral.px_t, lateral.py, qm)
        return qm, power_w
    if not (  # the loop's case: an (nx, ny) float64 map it built; min and max stand in for the
        # validating copy (NaN fails both), with the same arithmetic
        type(a) is np.ndarray and a.dtype == np.float64 and a.shape == shape
        and float(a.min()) >= 0.0 and float(a.max()) < math.inf
    ):
        method = getattr(a, "cell_average_w_per_m2", None)
        if callable(method):
            a = method(grid.x_edges_m, grid.y_edges_m)
        a = check.array("irradiance", a, shape, min_value=0.0, unit="W/m^2")
    q = a * cell_area_m2
    # float32 bases (the solver's precision "float32") transform in float32; the sum stays exact
    qm = lateral.to_modes(q)
    return qm.astype(np.float64, copy=False), float(q.sum())


def modal_sources(sources: Any, grid: Grid, cell_area_m2: np.ndarray,
                  lateral: LateralTransform) -> tuple[np.ndarray, float]:
    """(the (n, nx, ny) stack of :func:`modal_source` of each of ``sources``, the sum of their
    powers [W]); a :class:`lasertwin.physics.optics.separable.SeparableStack`, or separable maps of
    one rank, are transformed together in batched products (the same numbers up to rounding).
    ParameterError on a bad source or none."""
    shape = grid.shape[:2]
    if type(sources) is SeparableStack:
        if sources.shape != shape:
            raise ParameterError("sources", f"separable maps of shape {sources.shape}", f"shape {shape}")
        fx, fy = sources.x_factors * grid.dx_m, sources.y_factors * grid.dy_m
    else:
        items = list(sources)
        if not items:
            raise ParameterError("sources", "none", "one source per sub-step, at least one")
        if not (all(type(a) is SeparableIrradiance and a.shape == shape for a in items)
                and len({a.x_factors.shape[0] for a in items}) == 1):
            out = [modal_source(a, grid, cell_area_m2, lateral) for a in items]
            return np.stack([q for q, _ in out]), float(sum(p for _, p in out))
        fx = np.stack([a.x_factors for a in items]) * grid.dx_m  # (n, r, nx) cell powers' factors
        fy = np.stack([a.y_factors for a in items]) * grid.dy_m
    qm = np.matmul(np.matmul(fx, lateral.px_t.T).transpose(0, 2, 1), np.matmul(fy, lateral.py))
    return qm, float(np.einsum("nr,nr->", fx.sum(axis=2), fy.sum(axis=2)))
