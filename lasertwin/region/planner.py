"""Planning the scan on the linear twin: ring powers by bounded least squares over a receding horizon.

Why it works
------------
With constant properties, Eq. 1 is linear and time-invariant, so the surface temperature under
any scan is a superposition.  The scan (:class:`lasertwin.region.scan.RingScan`) turns fast on
each ring (several turns per second), so over a plan interval of ``interval_s`` the beam's
time-averaged irradiance is a sum of *ring maps*: ring j (radius s_j R(theta)) spreads 1 W of
transmitted power evenly over the angle.  One run of the exact modal solver
(:class:`lasertwin.bioheat.BioheatSolver`, exact in time for a piecewise-constant source, so a
0.5 s step is exact) per ring gives the response bank G[j, i, b]: the rise of the mean surface
temperature of band b (:class:`lasertwin.region.measurement.RegionZones`: annuli of the region
and bands of the surface around it) at i + 1 intervals after a unit pulse on ring j.  Any plan
q[k, j] (the time-averaged transmitted power on ring j in interval k, [W]) then predicts

    T_b(e dt) = T0_b + sum_{k < e} sum_j q[k, j] G[j, e - k - 1, b].

Choosing q is then a linear least-squares problem with bounds: the inside bands' means on r(t)
(weighted by their areas), the bands beyond the margin held under ``outside_limit_c`` (a hinge,
added for the (band, time) pairs that the last solve put above it, the active set of the
constraint), and a small penalty on changes of q.  The bounds 0 <= q_j <= f_j (1 - R) P_max are
the laser's limits exactly: ring j gets the share f_j of the scan's time (its dwell), during which
the laser runs at P_j = q_j / (f_j (1 - R)).

Why bounded least squares (scipy's BVLS) and not a general QP solver: once the dwell shares
fix each ring's share of the time, every constraint of the problem is a bound on one variable
(the total power is sum f_j P_j <= P_max automatically), and the outside ceiling is a one-sided
penalty handled by its active set.  BVLS is an exact active-set method for exactly that
problem; the problems are small (rings x horizon blocks, a few dozen variables) and dense;
scipy is already a dependency; and the answer is deterministic to the bit (an ADMM solver such as
OSQP stops at a tolerance and adds a dependency).  NNLS would do for the lower bounds only.

Two stages:

* :func:`design_plan` (open loop, once per trial, on the nominal model): for each candidate spot
  radius, q over the whole profile; the spot with the lowest predicted cost wins, and the dwell
  shares are the rings' shares of the hold's planned energy (floored at ``min_share``).
* :class:`RegionPlanner` (closed loop): each interval, from the camera's band means, it updates a
  per-band gain (measured rise / model rise, low-passed; the specimen's absorption, heat
  capacity, conductivity and emissivity are unknown to it) and a per-band offset (the rest of
  the error, as in dynamic matrix control), predicts the horizon from the committed plan, and
  re-solves.  Only the first interval of each solve is applied.

The planner's model is the twin's own solver on the nominal tissue and a coarser grid; the plant
it controls is the full twin (drawn specimen, robot, moving beam, camera).  The model is never
run back on itself.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from scipy.optimize import lsq_linear

from .. import _validate as check
from ..bioheat import BioheatSolver, Boundary, Grid
from ..exceptions import ParameterError
from ..optics import gaussian_cell_average
from ..tissue import Tissue
from ..twin import Profile
from .geometry import Region
from .measurement import RegionZones

__all__ = ["PlannerConfig", "ResponseBank", "Design", "design_plan", "RegionPlanner", "ring_irradiance",
           "planner_grid"]


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planner (module docstring).

    Attributes:
        ring_s: the scan's ring radii as fractions of R(theta) (increasing, in (0, 1.5]).
        spot_radii_m: candidate 1/e^2 spot radii on the tissue [m]; the design picks one.
        interval_s: plan interval and re-plan period [s].
        horizon_s: receding horizon [s].
        block_intervals: intervals per decision block within the horizon (move blocking).
        design_block_s: decision block of the open-loop design [s].
        n_inside_bands: annuli of the region (equal in s).
        outside_edges_m: bands of the distance outside the region [m].
        outside_limit_c: ceiling of the bands beyond the margin [degC].
        outside_weight: weight of the ceiling's hinge rows against the inside rows.
        smooth_weight_k2_per_w2: penalty on a change of q between blocks [K^2/W^2].
        gain_time_s: time constant of the per-band gain estimate [s].
        gain_bounds: bounds of the per-band gain.
        gain_min_rise_k: the gain is updated only where the model's rise exceeds this [K].
        min_share: the least dwell share of any ring.
        cell_m: lateral cell of the planner's grid [m].
        max_power_w: the planner's own ceiling on the laser power [W] (None: the laser's).
        peak_excess_k: the hottest surface point may pass r(t)'s target by at most this [K].
        hot_excess_k: the cycle-averaged hottest point is taken this far above r(t) [K]; the rest
            of ``target + peak_excess_k`` is left to the moving spot's ripple, which bounds each
            ring's power by (target + peak_excess_k - r - hot_excess_k) / ripple_k_per_w.
        power_spread_weight_k2_per_w2: penalty on the rings' laser powers differing from their
            mean [K^2/W^2] (a power that changes from ring to ring heats the disc unevenly
            through the cycle).
        ripple_cycles: scan cycles simulated on the model for the ripple (0: no ripple cap).
    """

    ring_s: tuple[float, ...] = (0.25, 0.55, 0.85, 1.1)
    spot_radii_m: tuple[float, ...] = (4.0e-3, 5.0e-3, 6.0e-3)
    interval_s: float = 0.5
    horizon_s: float = 6.0
    block_intervals: int = 2
    design_block_s: float = 2.0
    n_inside_bands: int = 5
    outside_edges_m: tuple[float, ...] = (0.0, 1e-3, 2e-3, 3e-3, 4.5e-3)
    outside_limit_c: float = 44.0
    outside_weight: float = 4.0
    smooth_weight_k2_per_w2: float = 2.0
    gain_time_s: float = 4.0
    gain_bounds: tuple[float, float] = (0.5, 2.0)
    gain_min_rise_k: float = 2.0
    min_share: float = 0.05
    cell_m: float = 5e-4
    max_power_w: float | None = None
    peak_excess_k: float = 8.0
    hot_excess_k: float = 0.0
    power_spread_weight_k2_per_w2: float = 0.0
    ripple_cycles: float = 1.5

    def __post_init__(self) -> None:
        s = check.array("ring_s", self.ring_s, (None,), min_value=0.0)
        if s.size < 1 or s.size > 12 or s[0] <= 0.0 or s[-1] > 1.5 or np.any(np.diff(s) <= 0):
            raise ParameterError("ring_s", list(self.ring_s), "1-12 increasing fractions in (0, 1.5]")
        w = check.array("spot_radii_m", self.spot_radii_m, (None,), min_value=0.0, unit="m")
        if w.size < 1 or float(w.min()) < 2e-4 or float(w.max()) > 0.02:
            raise ParameterError("spot_radii_m", list(self.spot_radii_m), "one or more radii in [0.2e-3, 0.02] m")
        dt = check.in_range("interval_s", self.interval_s, 0.05, 5.0, "s")
        check.in_range("horizon_s", self.horizon_s, dt, 60.0, "s")
        if isinstance(self.block_intervals, bool) or not isinstance(self.block_intervals, (int, np.integer)) \
                or not 1 <= self.block_intervals <= 20:
            raise ParameterError("block_intervals", self.block_intervals, "an integer in [1, 20]")
        check.in_range("design_block_s", self.design_block_s, dt, 30.0, "s")
        check.in_range("outside_limit_c", self.outside_limit_c, 0.0, 100.0, "degC")
        check.non_negative("outside_weight", self.outside_weight)
        check.non_negative("smooth_weight_k2_per_w2", self.smooth_weight_k2_per_w2, "K^2/W^2")
        check.positive("gain_time_s", self.gain_time_s, "s")
        lo, hi = (check.positive(f"gain_bounds[{i}]", v) for i, v in enumerate(self.gain_bounds))
        if not lo <= 1.0 <= hi:
            raise ParameterError("gain_bounds", self.gain_bounds, "lo <= 1 <= hi, both > 0")
        check.non_negative("gain_min_rise_k", self.gain_min_rise_k, "K")
        check.in_range("min_share", self.min_share, 0.0, 1.0 / s.size)
        check.in_range("cell_m", self.cell_m, 1e-4, 2e-3, "m")
        if self.max_power_w is not None:
            check.positive("max_power_w", self.max_power_w, "W")
        check.in_range("peak_excess_k", self.peak_excess_k, 0.0, 50.0, "K")
        check.in_range("hot_excess_k", self.hot_excess_k, 0.0, 50.0, "K")
        check.non_negative("power_spread_weight_k2_per_w2", self.power_spread_weight_k2_per_w2, "K^2/W^2")
        check.in_range("ripple_cycles", self.ripple_cycles, 0.0, 20.0)

    @property
    def horizon_intervals(self) -> int:
        return max(1, int(round(self.horizon_s / self.interval_s)))


def planner_grid(region: Region, reach_beyond_m: float, cell_m: float) -> Grid:
    """The planner's grid: uniform ``cell_m`` cells over the region and ``reach_beyond_m`` more
    (plus 2.5 mm), growing by 25 % outward; the default depth grading."""
    c = region.centroid_m
    reach = float(np.max(np.abs(c))) + region.max_radius_m + reach_beyond_m + 2.5e-3
    return Grid.graded(core_half_width_m=reach, core_cell_m=cell_m, lateral_growth=1.25)


def ring_irradiance(grid: Grid, region: Region, s: float, spot_radius_m: float, n_angles: int = 48) -> np.ndarray:
    """Cell-averaged irradiance [W/m^2] (nx, ny) of 1 W spread evenly over the angle of the ring
    at s R(theta) by a Gaussian spot of 1/e^2 radius ``spot_radius_m`` [m]."""
    th = np.arange(n_angles) * (2 * math.pi / n_angles)
    r = s * region.boundary_radius_m(th)
    c = region.centroid_m
    out = np.zeros(grid.shape[:2])
    for ti, ri in zip(th, r):
        out += gaussian_cell_average(grid.x_edges_m, grid.y_edges_m,
                                     (float(c[0] + ri * math.cos(ti)), float(c[1] + ri * math.sin(ti))),
                                     float(spot_radius_m), 1.0 / n_angles)
    return out


class _Spot:
    __slots__ = ("centre_m", "spot_radius_m", "transmitted_power_w")

    def __init__(self, centre_m: np.ndarray, spot_radius_m: float, power_w: float) -> None:
        self.centre_m = centre_m
        self.spot_radius_m = spot_radius_m
        self.transmitted_power_w = power_w


def scan_ripple_k_per_w(solver: BioheatSolver, region: Region, scan: Any, spot_radius_m: float, cycles: float = 2.0,
                        dt_s: float = 0.02) -> float:
    """The moving spot's ripple on ``solver``'s model: 1 W along the scan's path (a copy of
    ``scan``, a :class:`lasertwin.region.scan.RingScan`) for ``cycles`` cycles with the moving-beam
    step; over the last cycle, the largest rise of a surface point within the region's largest
    radius + w above its own cycle average [K per W].  Linear: the ripple at P W is P times it."""
    path = type(scan)(region, scan.config, scan.max_accel_m_per_s2, scan.max_speed_m_per_s)
    path.set_dwell(scan.dwell)
    solver.reset()
    g = solver.grid
    X, Y = np.meshgrid(g.x_centres_m, g.y_centres_m, indexing="ij")
    near = np.hypot(X - region.centre_m[0], Y - region.centre_m[1]) <= region.max_radius_m + spot_radius_m
    cycle = scan.config.cycle_s
    n = int(round(cycles * cycle / dt_s))
    n_last = int(round(cycle / dt_s))
    prev = _Spot(path.point_m(0.0), spot_radius_m, 1.0)
    acc = np.zeros(g.shape[:2])
    top = np.full(g.shape[:2], -np.inf)
    for k in range(n):
        cur = _Spot(path.point_m((k + 1) * dt_s), spot_radius_m, 1.0)
        solver.step_moving(dt_s, prev, cur)
        prev = cur
        if k >= n - n_last:
            ts = solver.surface_temperature_c()
            acc += ts
            np.maximum(top, ts, out=top)
    return float(np.max((top - acc / n_last)[near]))


class ResponseBank:
    """Band-mean responses of the planner's model to a unit pulse on each ring (module docstring).

    Args:
        tissue: the model's tissue (the nominal one: the planner does not know the specimen).
        region, bands: the region and its bands.
        ring_s: ring radii as fractions of R(theta).
        spot_radius_m: 1/e^2 spot radius [m].
        interval_s: pulse length and sampling interval [s].
        n_intervals: responses kept, 1 to n_intervals intervals after the pulse.
        cell_m: lateral cell of the model's grid [m].
        boundary: face conditions (default the twin's).
        scan: the ring scan (a :class:`lasertwin.region.scan.RingScan`) whose moving spot's
            ripple is simulated on the model (:func:`scan_ripple_k_per_w`); None: no ripple.
        ripple_cycles: scan cycles of that simulation (the last one is measured; 0: none).

    Attributes:
        g: (n_rings, n_intervals, n_zones) band-mean rise [K per W transmitted].
        build_s: wall time of the build [s].
    """

    def __init__(self, tissue: Tissue, region: Region, bands: RegionZones, ring_s: Sequence[float], spot_radius_m: float,
                 interval_s: float, n_intervals: int, cell_m: float = 5e-4, boundary: Boundary | None = None,
                 scan: Any = None, ripple_cycles: float = 1.5) -> None:
        t0 = time.perf_counter()
        if isinstance(n_intervals, bool) or not isinstance(n_intervals, (int, np.integer)) or not 1 <= n_intervals <= 10000:
            raise ParameterError("n_intervals", n_intervals, "an integer in [1, 10000]")
        dt = check.positive("interval_s", interval_s, "s")
        self.spot_radius_m = check.positive("spot_radius_m", spot_radius_m, "m")
        self.ring_s = np.asarray(ring_s, dtype=float)
        self.interval_s = dt
        self.n_intervals = int(n_intervals)
        self.zones = bands
        self.tissue = tissue
        grid = planner_grid(region, float(bands.outside_edges_m[-1]), cell_m)
        self.grid = grid
        solver = BioheatSolver(tissue, grid, boundary)
        X, Y = np.meshgrid(grid.x_centres_m, grid.y_centres_m, indexing="ij")
        self.weights = bands.weights(X, Y, np.outer(grid.dx_m, grid.dy_m))  # (n_zones, nx*ny)
        t_ref = solver.reference_temperature_c
        zero = np.zeros(grid.shape[:2])
        g = np.zeros((self.ring_s.size, self.n_intervals, bands.n_zones))
        inside = region.contains(X, Y) * np.outer(grid.dx_m, grid.dy_m)
        #: each ring's share of its power that lands inside the region
        self.inside_fraction = np.zeros(self.ring_s.size)
        for j, s in enumerate(self.ring_s):
            solver.reset()
            ring_map = ring_irradiance(grid, region, float(s), self.spot_radius_m)
            self.inside_fraction[j] = float((ring_map * inside).sum())
            solver.step(dt, ring_map)
            g[j, 0] = self.weights @ (solver.surface_temperature_c() - t_ref).ravel()
            for i in range(1, self.n_intervals):
                solver.step(dt, zero)
                g[j, i] = self.weights @ (solver.surface_temperature_c() - t_ref).ravel()
        self.g = g
        #: the moving spot's ripple: hottest rise above the cycle average per W on the path [K/W]
        self.ripple_k_per_w = float("nan") if scan is None or ripple_cycles <= 0 else scan_ripple_k_per_w(
            solver, region, scan, self.spot_radius_m, cycles=max(ripple_cycles, 1.0))
        self.build_s = time.perf_counter() - t0

    @property
    def n_rings(self) -> int:
        return int(self.ring_s.size)

    def _lagged(self, ends: np.ndarray, n_q: int) -> np.ndarray:
        """(len(ends), n_q, n_zones, n_rings): the response at interval end e to a unit pulse in
        interval i (zero where i >= e or the lag is beyond the bank)."""
        lag = ends[:, None] - np.arange(n_q)[None, :] - 1
        bad = (lag < 0) | (lag >= self.n_intervals)
        padded = np.concatenate([self.g.transpose(1, 2, 0), np.zeros((1, self.zones.n_zones, self.n_rings))])
        return padded[np.where(bad, self.n_intervals, lag)]

    def rise_at(self, q_w: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Band-mean rise [K] (len(ends), n_zones) at the ends of the intervals ``ends`` (1 = the
        end of the first interval) under the plan ``q_w`` (n, n_rings) [W]."""
        q = np.asarray(q_w, dtype=float)
        e = np.asarray(ends, dtype=int)
        if q.shape[0] == 0:
            return np.zeros((e.size, self.zones.n_zones))
        return np.einsum("eibj,ij->eb", self._lagged(e, q.shape[0]), q, optimize=True)

    def rise(self, q_w: np.ndarray, n_ends: int) -> np.ndarray:
        """Band-mean rise [K] (n_ends, n_zones) at the ends of intervals 1..n_ends under the plan
        ``q_w`` (n, n_rings) [W] (intervals beyond its length carry no power)."""
        return self.rise_at(q_w, np.arange(1, n_ends + 1))

    def forced_matrix(self, n_ends: int, blocks: np.ndarray) -> np.ndarray:
        """(n_ends, n_zones, n_blocks, n_rings): the rise at the ends of intervals 1..n_ends per
        unit power on each ring over each block; ``blocks`` (non-decreasing, from 0) gives the
        block of each interval."""
        b = np.asarray(blocks, dtype=int)
        lagged = self._lagged(np.arange(1, n_ends + 1), b.size)  # (n_ends, n_int, nb, J)
        starts = np.flatnonzero(np.r_[True, np.diff(b) != 0])
        return np.add.reduceat(lagged, starts, axis=1).transpose(0, 2, 1, 3)


@dataclass(frozen=True)
class Design:
    """The open-loop design: the bank it chose, the dwell shares, the planned q [W] per interval
    and ring, its predicted band means [degC] and its cost (inside RMS error [K])."""

    bank: ResponseBank
    shares: np.ndarray
    plan_w: np.ndarray
    predicted_c: np.ndarray
    cost_k: float
    costs_k: dict[float, float]
    wall_s: float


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


def _solve(a_in: np.ndarray, y_in: np.ndarray, a_out: np.ndarray, y_out: np.ndarray, w_out: float,
           smooth: np.ndarray, y_smooth: np.ndarray, ub: np.ndarray, n_passes: int = 3) -> np.ndarray:
    """BVLS on the inside rows, the active ceiling rows and the smoothing rows (module docstring)."""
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


def _spread_rows(n_blocks: int, power_per_q: np.ndarray, weight: float) -> np.ndarray:
    """Rows sqrt(weight) (P_j - mean P) per block, P_j = power_per_q_j q_j: the laser's power
    held alike on every ring, so the disc is heated evenly through the cycle."""
    nj = power_per_q.size
    one = (np.eye(nj) - 1.0 / nj) * power_per_q[None, :] * math.sqrt(weight)
    out = np.zeros((n_blocks * nj, n_blocks * nj))
    for m in range(n_blocks):
        out[m * nj:(m + 1) * nj, m * nj:(m + 1) * nj] = one
    return out


def _smoothing_rows(n_blocks: int, n_rings: int, weight: float, first: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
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


def _design_one(bank: ResponseBank, profile: Profile, initial_c: float, config: PlannerConfig, max_power_w: float,
                transmission: float, time_shares: np.ndarray) -> tuple[float, np.ndarray]:
    """(inside RMS cost [K], q (n, n_rings) [W]) of the open-loop BVLS for one bank and shares."""
    bands = bank.zones
    n = bank.n_intervals
    per_block = max(1, int(round(config.design_block_s / bank.interval_s)))
    blocks = np.arange(n) // per_block
    f = bank.forced_matrix(n, blocks)  # (n, nb, nblk, J)
    t_end = bank.interval_s * np.arange(1, n + 1)
    ref = np.asarray(profile.reference_c(t_end, initial_c), dtype=float)
    w_in = np.full(bands.n_inside, math.sqrt(1.0 / bands.n_inside))
    nv = f.shape[2] * f.shape[3]
    a_in = (f[:, bands.inside, :, :] * w_in[None, :, None, None]).reshape(-1, nv)
    y_in = ((ref[:, None] - initial_c) * w_in[None, :]).ravel()
    a_out = f[:, bands.beyond_margin, :, :].reshape(-1, nv)
    y_out = np.full(a_out.shape[0], config.outside_limit_c - initial_c)
    sm, ysm = _smoothing_rows(f.shape[2], f.shape[3], config.smooth_weight_k2_per_w2 / per_block, None)
    n_blk = f.shape[2]
    t_blk_end = bank.interval_s * np.minimum((np.arange(n_blk) + 1) * per_block, n)
    cap = power_cap_w(config, profile.target_c, np.asarray(profile.reference_c(t_blk_end, initial_c), dtype=float),
                      bank.ripple_k_per_w, max_power_w)
    ub = (cap[:, None] * (np.asarray(time_shares, dtype=float) * transmission)[None, :]).ravel()
    x = _solve(a_in, y_in, a_out, y_out, config.outside_weight, sm, ysm, ub)
    cost = float(np.sqrt(np.mean((a_in @ x - y_in) ** 2) * bands.n_inside))
    return cost, x.reshape(f.shape[2], f.shape[3])[blocks]


def _energy_shares(q: np.ndarray, profile: Profile, interval_s: float, min_share: float) -> np.ndarray:
    t_mid = interval_s * (np.arange(q.shape[0]) + 0.5)
    hold = t_mid >= profile.ramp_s
    e = q[hold].sum(axis=0) if hold.any() else q.sum(axis=0)
    shares = e / e.sum() if e.sum() > 0 else np.full(q.shape[1], 1.0 / q.shape[1])
    for _ in range(4):
        shares = np.maximum(shares, min_share)
        shares = shares / shares.sum()
    return shares


def design_plan(banks: Sequence[ResponseBank], profile: Profile, initial_c: float, config: PlannerConfig,
                max_power_w: float, transmission: float, realize: Callable[[np.ndarray], np.ndarray],
                passes: int = 3) -> Design:
    """Open-loop design on the nominal model (module docstring).

    Per bank (spot radius): q over the whole profile by BVLS, each ring's laser power
    P_j = q_j / (f_j transmission) bounded by the laser and by the ripple's cap
    (:func:`power_cap_w`); the dwell shares are the rings' shares of the hold's planned energy,
    and ``realize(shares) -> time shares`` sets them on the scan (its transfers floor them); the
    two are iterated ``passes`` times.  The bank with the lowest inside cost wins (its shares are
    realized last).
    """
    t0 = time.perf_counter()
    best: tuple[float, ResponseBank, np.ndarray, np.ndarray] | None = None
    costs: dict[float, float] = {}
    for bank in banks:
        f_time = realize(np.full(bank.n_rings, 1.0 / bank.n_rings))
        for _ in range(passes):
            cost, q = _design_one(bank, profile, initial_c, config, max_power_w, transmission, f_time)
            shares = _energy_shares(q, profile, bank.interval_s, config.min_share)
            f_time = realize(shares)
        cost, q = _design_one(bank, profile, initial_c, config, max_power_w, transmission, f_time)
        costs[bank.spot_radius_m] = cost
        if best is None or cost < best[0] - 1e-9:
            best = (cost, bank, q, f_time)
    assert best is not None
    cost, bank, q, f_time = best
    realize(f_time)  # the winner's dwell, whatever the last candidate left on the scan
    pred = initial_c + bank.rise(q, q.shape[0])
    return Design(bank=bank, shares=f_time, plan_w=q, predicted_c=pred, cost_k=cost, costs_k=costs,
                  wall_s=time.perf_counter() - t0)


class RegionPlanner:
    """Receding-horizon re-planning of the ring powers on the camera's band means.

    Args:
        config: the settings.
        bank: the model's responses (from :func:`design_plan`'s choice).
        time_shares: (n_rings,) each ring's share f_j of the scan's time, when the laser's power
            is set per ring (P_j <= cap bounds q_j <= f_j (1 - R) cap); None when the dwell
            follows the plan at one power per cycle (then q_j <= (1 - R) cap, and the
            controller reports what it could apply with :meth:`applied`).
        transmission: 1 - R, the transmitted fraction of the laser power.
        max_power_w: the laser's limit [W]; each ring's power P_j = q_j / (f_j transmission) is
            also held under the ripple's cap (:func:`power_cap_w`).
        profile, initial_c: the reference r(t) and its start [degC].
        first_plan_w: the open-loop plan [W] (n, n_rings), used before the first solve and as the
            smoothing anchor of the first one.
    """

    def __init__(self, config: PlannerConfig, bank: ResponseBank, time_shares: np.ndarray, transmission: float,
                 max_power_w: float, profile: Profile, initial_c: float, first_plan_w: np.ndarray | None = None) -> None:
        self.config = config
        self.bank = bank
        self.zones = bank.zones
        self.time_shares = None if time_shares is None else np.asarray(time_shares, dtype=float)
        self.transmission = float(transmission)
        self.max_power_w = float(max_power_w)
        self.profile = profile
        self.initial_c = float(initial_c)
        dt = bank.interval_s
        self.interval_s = dt
        n_total = int(math.ceil(profile.duration_s / dt)) + 1
        self.q = np.zeros((n_total + config.horizon_intervals + 1, bank.n_rings))
        self.first_plan_w = first_plan_w
        self.k = 0  # next interval to commit
        nb = self.zones.n_zones
        self.t0_band_c: np.ndarray | None = None
        self.gain = np.ones(nb)
        self.offset_k = np.zeros(nb)
        self._off_sum = np.zeros(nb)
        self._off_n = 0
        self._last_obs_t: float | None = None
        self._rise_ends = np.zeros((self.q.shape[0] + 1, nb))  # rise at end e of the committed plan
        #: wall time of each re-plan [s]
        self.replan_wall_s: list[float] = []

    # ---------------------------------------------------------------- measurement
    def model_rise_at(self, time_s: float) -> np.ndarray:
        """The model's band-mean rise [K] at ``time_s`` under the committed plan (linear between
        interval ends)."""
        e = max(time_s, 0.0) / self.interval_s
        lo = min(int(math.floor(e)), self.k)
        frac = min(e - lo, 1.0)
        r_lo = self._rise_ends[lo]
        r_hi = self._rise_ends[min(lo + 1, self.k)]
        return (1.0 - frac) * r_lo + frac * r_hi

    def observe(self, time_s: float, band_mean_c: np.ndarray) -> None:
        """One camera frame's band means [degC], exposed at ``time_s`` [s]."""
        m = np.asarray(band_mean_c, dtype=float)
        if self.t0_band_c is None:
            self.t0_band_c = m.copy()
        cfg = self.config
        model = self.model_rise_at(time_s)
        meas = m - self.t0_band_c
        dt = 0.0 if self._last_obs_t is None else max(time_s - self._last_obs_t, 0.0)
        self._last_obs_t = time_s
        ok = model > cfg.gain_min_rise_k
        if dt > 0.0 and ok.any():
            a = min(dt / cfg.gain_time_s, 1.0)
            ratio = np.where(ok, meas / np.where(ok, model, 1.0), self.gain)
            self.gain = np.clip(self.gain + a * (ratio - self.gain), *cfg.gain_bounds)
        self._off_sum += meas - self.gain * model
        self._off_n += 1

    # ---------------------------------------------------------------- planning
    def plan(self) -> np.ndarray:
        """Solve over the horizon from interval ``k`` and commit interval k's ring powers [W]."""
        w0 = time.perf_counter()
        cfg = self.config
        bands = self.zones
        if self._off_n:
            self.offset_k = self._off_sum / self._off_n
            self._off_sum[:] = 0.0
            self._off_n = 0
        k = self.k
        h = cfg.horizon_intervals
        dt = self.interval_s
        t0b = self.t0_band_c if self.t0_band_c is not None else np.full(bands.n_zones, self.initial_c)
        if self.t0_band_c is None and self.first_plan_w is not None:
            x0 = self.first_plan_w[min(k, self.first_plan_w.shape[0] - 1)]
            self._commit(x0)
            self.replan_wall_s.append(time.perf_counter() - w0)
            return x0
        ends = np.arange(k + 1, k + h + 1)
        full = self.bank.rise(self.q[:k], k + h)  # free response of the committed plan
        free = full[ends - 1]
        blocks = np.arange(h) // cfg.block_intervals
        fm = self.bank.forced_matrix(h, blocks)  # (h, nb, nblk, J), relative to interval k
        nblk, nj = fm.shape[2], fm.shape[3]
        nv = nblk * nj
        ref = np.asarray(self.profile.reference_c(ends * dt, self.initial_c), dtype=float)
        g = self.gain
        w_in = np.sqrt(1.0 / bands.n_inside) * np.ones(bands.n_inside)
        ins = bands.inside
        a_in = (fm[:, ins] * (g[ins] * w_in)[None, :, None, None]).reshape(-1, nv)
        y_in = ((ref[:, None] - t0b[ins][None, :] - g[ins][None, :] * free[:, ins] - self.offset_k[ins][None, :])
                * w_in[None, :]).ravel()
        out = bands.beyond_margin
        a_out = (fm[:, out] * g[out][None, :, None, None]).reshape(-1, nv)
        y_out = (cfg.outside_limit_c - t0b[out][None, :] - g[out][None, :] * free[:, out]
                 - self.offset_k[out][None, :]).ravel()
        prev = self.q[k - 1] if k > 0 else (self.first_plan_w[0] if self.first_plan_w is not None else None)
        sm, ysm = _smoothing_rows(nblk, nj, cfg.smooth_weight_k2_per_w2, prev)
        blk_end = np.array([ends[np.flatnonzero(blocks == m)[-1]] for m in range(nblk)]) * dt
        cap = power_cap_w(cfg, self.profile.target_c, np.asarray(self.profile.reference_c(blk_end, self.initial_c), dtype=float),
                          self.bank.ripple_k_per_w, self.max_power_w)
        per_ring = self.time_shares if self.time_shares is not None else np.ones(nj)
        ub = (cap[:, None] * (per_ring * self.transmission)[None, :]).ravel()
        x = _solve(a_in, y_in, a_out, y_out, cfg.outside_weight, sm, ysm, ub)
        x0 = x[:nj].copy()
        self._commit(x0)
        self.replan_wall_s.append(time.perf_counter() - w0)
        return x0

    def applied(self, q_w: np.ndarray) -> None:
        """Replace the last committed interval's ring powers [W] by what was applied (the
        scan's dwell could not follow the plan exactly, or the power was clipped)."""
        k = self.k - 1
        if 0 <= k < self.q.shape[0]:
            self.q[k] = np.asarray(q_w, dtype=float)
            self._rise_ends[self.k] = self.bank.rise_at(self.q[: self.k], np.array([self.k]))[0]

    def _commit(self, q_w: np.ndarray) -> None:
        if self.k < self.q.shape[0]:
            self.q[self.k] = q_w
        self.k += 1
        if self.k < self._rise_ends.shape[0]:  # the end of the interval just committed
            self._rise_ends[self.k] = self.bank.rise_at(self.q[: self.k], np.array([self.k]))[0]

    def predicted_c(self) -> np.ndarray:
        """Band means [degC] the model predicts now (gain and offset applied)."""
        t0b = self.t0_band_c if self.t0_band_c is not None else np.full(self.zones.n_zones, self.initial_c)
        return t0b + self.gain * self.model_rise_at(self.k * self.interval_s) + self.offset_k
