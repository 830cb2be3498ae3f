"""The planner's least-squares pieces: the rows of its objective, the bounds, and the solve
(scipy's BVLS; see :mod:`lasertwin.region.planner` for why)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import lsq_linear

from .planconfig import PlannerConfig

__all__ = ["power_cap_w", "inside_rows", "solve_bounded", "smoothing_rows"]


def power_cap_w(config: PlannerConfig, target_c: float, reference_c: np.ndarray, ripple_k_per_w: float,
                max_power_w: float) -> np.ndarray:
    """The laser power that keeps the hottest point under ``target_c + peak_excess_k`` while the
    cycle-averaged field is r + ``hot_excess_k``: (target + peak - r - hot) / ripple, at most
    ``max_power_w`` [W]."""
    r = np.asarray(reference_c, dtype=float)
    if not math.isfinite(ripple_k_per_w) or ripple_k_per_w <= 0.0:
        return np.full(r.shape, max_power_w)
    room = np.maximum(target_c + config.peak_excess_k - r - config.hot_excess_k, 0.0)
    return np.minimum(room / ripple_k_per_w, max_power_w)


def inside_rows(f_in: np.ndarray, target_k: np.ndarray, area_fraction: np.ndarray,
                mean_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rows of the inside bands: each band's row weighted by the square root of its
    share of the region's area (so the squared residual is the area-weighted mean square error of
    the band means), and one row per time for the region's mean (the area-weighted sum of the
    bands), weighted by ``mean_weight``.

    Args:
        f_in: (n_t, n_in, n_v) rise of each inside band per unit of each variable [K per W].
        target_k: (n_t, n_in) the rise each band should add [K].
        area_fraction: (n_in,) each band's share of the region's area (sums to 1).
        mean_weight: weight of the mean's rows against the bands' (>= 0).

    Returns:
        (A, y): (n_t (n_in + 1), n_v) and (n_t (n_in + 1),).
    """
    a = np.asarray(area_fraction, dtype=float)
    sq = np.sqrt(a)
    n_t, n_in, n_v = f_in.shape
    rows = np.empty((n_t, n_in + 1, n_v))
    rhs = np.empty((n_t, n_in + 1))
    rows[:, :n_in] = f_in * sq[None, :, None]
    rhs[:, :n_in] = target_k * sq[None, :]
    m = math.sqrt(mean_weight)
    rows[:, n_in] = m * np.einsum("b,tbv->tv", a, f_in)
    rhs[:, n_in] = m * (target_k @ a)
    return rows.reshape(-1, n_v), rhs.ravel()


def solve_bounded(a_in: np.ndarray, y_in: np.ndarray, a_out: np.ndarray, y_out: np.ndarray, w_out: float,
           smooth: np.ndarray, y_smooth: np.ndarray, ub: np.ndarray, n_passes: int = 3) -> np.ndarray:
    """Bounded least squares (scipy's BVLS, 0 <= x <= ``ub``) on the inside rows, the ceiling rows
    ``a_out x <= y_out`` that the last pass broke (their active set, weighted by ``w_out``; at
    most ``n_passes`` passes) and the smoothing rows."""
    active = np.zeros(a_out.shape[0], bool)
    x = np.zeros(ub.size)
    for _ in range(n_passes):
        a = np.vstack([a_in, math.sqrt(w_out) * a_out[active], smooth])
        y = np.concatenate([y_in, math.sqrt(w_out) * y_out[active], y_smooth])
        x = lsq_linear(a, y, bounds=(np.zeros(ub.size), ub), method="bvls").x
        if a_out.shape[0] == 0:
            break
        over = a_out @ x > y_out + 1e-9
        if not np.any(over & ~active):
            break
        active |= over
    return x


def smoothing_rows(n_blocks: int, n_rings: int, weight: float, first: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Rows sqrt(weight) (q_m - q_(m-1)) per ring between neighbouring blocks, and, with
    ``first``, sqrt(weight) (q_0 - first): the plan's changes penalised [weight in K^2/W^2]."""
    rows, rhs = [], []
    s = math.sqrt(weight)
    nv = n_blocks * n_rings
    if first is not None:
        for j in range(n_rings):
            r = np.zeros(nv)
            r[j] = s
            rows.append(r)
            rhs.append(s * float(first[j]))
    for m in range(1, n_blocks):
        for j in range(n_rings):
            r = np.zeros(nv)
            r[m * n_rings + j] = s
            r[(m - 1) * n_rings + j] = -s
            rows.append(r)
            rhs.append(0.0)
    return (np.array(rows) if rows else np.zeros((0, nv))), np.array(rhs)
