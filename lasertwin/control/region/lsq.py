"""The planner's least-squares pieces: the rows of its objective, the bounds, and the solve
(scipy's BVLS; see :mod:`lasertwin.control.region.planner` for why)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import lsq_linear

from .planconfig import PlannerConfig

__all__ = ["power_cap_w", "inside_rows", "line_rows", "solve_bounded", "smoothing_rows"]


def power_cap_w(config: PlannerConfig, target_c: float, reference_c: np.ndarray, ripple_k_per_w: float,
                max_power_w: float) -> np.ndarray:
    """The laser power that keeps the hottest point under ``target_c + peak_excess_k`` while the
    cycle-averaged field is r + ``hot_excess_k``: (target + peak - r - hot) / ripple, at most
    ``max_power_w`` [W].  With ``config.peak_rows`` the ceiling rows hold the hottest point
    instead, and the cap is the laser's ``max_power_w`` alone."""
    r = np.asarray(reference_c, dtype=float)
    if config.peak_rows or not math.isfinite(ripple_k_per_w) or ripple_k_per_w <= 0.0:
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


def line_rows(f_line: np.ndarray, room_k: np.ndarray, row_block: np.ndarray, n_rings: int,
              ripple_k_per_q: np.ndarray | None, point_scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ceiling rows ``A x <= y`` of the margin's line: at each time and point of the line, the
    model's rise plus the moving spot's ripple stays within ``room_k``.

    The ripple rides on the time average while ring j is lit at P_j = q_j / (f_j (1 - R)), so
    its term is ``ripple_k_per_q[j] q_j`` of the row's block, one set of rows per ring (the
    rings are lit one at a time).

    Args:
        f_line: (n_t, n_line, n_blocks n_rings) rise per unit of each variable [K per W].
        room_k: (n_t, n_line) the rise each point may still take [K].
        row_block: (n_t,) the decision block in force at each row's time.
        n_rings: rings per block.
        ripple_k_per_q: (n_rings,) the line's ripple per W of q_j [K/W], or None (no ripple).
        point_scale: (n_line,) each point's own share of that ripple (None: 1 for every point;
            the peak rows pass each point's ripple per W and 1 / (f_j (1 - R)) per ring).

    Returns:
        (A, y): (n_t n_line n_r, n_v) and (n_t n_line n_r,), n_r = n_rings with the ripple, else 1.
    """
    n_t, n_line, n_v = f_line.shape
    rip = None if ripple_k_per_q is None else np.nan_to_num(np.asarray(ripple_k_per_q, dtype=float), nan=0.0)
    if rip is None or not np.any(rip > 0.0):
        return f_line.reshape(-1, n_v), np.asarray(room_k, dtype=float).ravel()
    scale = np.ones(n_line) if point_scale is None else np.maximum(np.asarray(point_scale, dtype=float), 0.0)
    rows, rhs = [], []
    col = np.asarray(row_block, dtype=int) * n_rings
    for j in range(n_rings):
        a = f_line.copy()
        a[np.arange(n_t), :, col + j] += max(float(rip[j]), 0.0) * scale[None, :]
        rows.append(a.reshape(-1, n_v))
        rhs.append(np.asarray(room_k, dtype=float).ravel())
    return np.vstack(rows), np.concatenate(rhs)


def solve_bounded(a_in: np.ndarray, y_in: np.ndarray, a_out: np.ndarray, y_out: np.ndarray, w_out: float,
                  smooth: np.ndarray, y_smooth: np.ndarray, ub: np.ndarray, n_passes: int = 8,
                  tol_k: float = 1e-3) -> np.ndarray:
    """Bounded least squares (scipy's BVLS, 0 <= x <= ``ub``) on the inside rows, the smoothing
    rows and the ceiling ``a_out x <= y_out`` as the one-sided penalty
    ``w_out * sum(max(a_out x - y_out, 0)^2)``.

    The working set is the ceiling rows that any pass broke by more than ``tol_k`` (constraint
    generation: it only grows, at most ``n_passes`` passes); a row outside it costs nothing.  On
    the working set the hinge is exact (:func:`_hinge_least_squares`: a row under its limit costs
    nothing and is never pulled up to it).  With ``w_out`` large against the inside rows'
    weights, the ceiling is broken by about (inside residual) / w_out at most: it acts as a
    constraint, not as a trade against the inside rows."""
    on = np.zeros(a_out.shape[0], bool)
    sw = math.sqrt(w_out)
    a0 = np.vstack([a_in, smooth])
    y0 = np.concatenate([y_in, y_smooth])
    r0, z0 = _triangular(a0, y0)
    x = _bvls(r0, z0, ub)
    for _ in range(n_passes if a_out.shape[0] else 0):
        new = (a_out @ x > y_out + tol_k) & ~on
        if not new.any():
            break
        on |= new
        x = _hinge_least_squares(a0, y0, r0, z0, sw * a_out[on], sw * y_out[on], ub, x)
    return x


def _triangular(a: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, Q^T y) of the reduced QR of ``a``: ||a x - y||^2 = ||R x - Q^T y||^2 + a constant, so
    BVLS on the square R has the same minimiser as on the tall ``a`` at a fraction of the work
    (each of its least-squares steps costs n^3 instead of m n^2)."""
    if a.shape[0] <= a.shape[1]:
        return a, y
    q, r = np.linalg.qr(a, mode="reduced")
    return r, q.T @ y


def _bvls(r: np.ndarray, z: np.ndarray, ub: np.ndarray) -> np.ndarray:
    return lsq_linear(r, z, bounds=(np.zeros(ub.size), ub), method="bvls").x


def _hinge_least_squares(a0: np.ndarray, y0: np.ndarray, r0: np.ndarray, z0: np.ndarray, c: np.ndarray,
                         d: np.ndarray, ub: np.ndarray, x: np.ndarray, max_steps: int = 60) -> np.ndarray:
    """The minimiser over 0 <= x <= ``ub`` of f(x) = ||a0 x - y0||^2 + sum(max(c x - d, 0)^2)
    (``r0``, ``z0``: :func:`_triangular` of ``a0``, ``y0``), from ``x``.

    A finite Newton method for the squared hinge (Keerthi & DeCoste 2005, JMLR 6:341, here with
    the box): the rows broken at x are taken as plain least-squares rows, BVLS gives that
    quadratic's minimiser over the box, and an exact line search on f moves towards it.  The
    quadratic agrees with f in value and gradient at x, so the step descends; when the rows
    broken at the quadratic's minimiser are the ones it was built on, that point satisfies f's
    own optimality conditions and is the answer (f is convex).  It replaces a slack column per
    working-set row (a x + s = d, s >= 0, the same minimiser), whose BVLS grew with the working
    set: thousands of columns once a wide spot heats the margin."""
    broken = c @ x > d
    for _ in range(max_steps):
        r, z = _triangular(np.vstack([r0, c[broken]]), np.concatenate([z0, d[broken]]))
        x_new = _bvls(r, z, ub)
        now = c @ x_new > d
        if np.array_equal(now, broken):
            return x_new
        x = x + _line_step(a0 @ x - y0, a0 @ (x_new - x), c @ x - d, c @ (x_new - x)) * (x_new - x)
        broken = c @ x > d
    return x


def _line_step(res: np.ndarray, dres: np.ndarray, gap: np.ndarray, dgap: np.ndarray) -> float:
    """The t in [0, 1] that minimises ||res + t dres||^2 + sum(max(gap + t dgap, 0)^2): the root
    of its derivative, which is piecewise linear and non-decreasing in t (bisection; t = 1 when
    the derivative is still <= 0 there)."""
    uu = float(dres @ dres)
    ru = float(res @ dres)

    def slope(t: float) -> float:
        return ru + t * uu + float(dgap @ np.maximum(gap + t * dgap, 0.0))

    if slope(1.0) <= 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if slope(mid) <= 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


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
