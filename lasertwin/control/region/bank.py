"""The planner's linear model: the response of the region's bands to a unit pulse on each ring,
from the twin's own modal solver on the nominal tissue (see :mod:`lasertwin.control.region.planner`)."""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from lasertwin.common import validate as check
from lasertwin.physics.bioheat import BioheatSolver, Boundary, Grid
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import gaussian_cell_average
from lasertwin.physics.tissue import Tissue
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones

__all__ = ["planner_grid", "ring_irradiance", "scan_ripple_map_k_per_w", "scan_ripple_k_per_w", "margin_line_mask",
           "ResponseBank", "SpotSample"]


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


class SpotSample:
    """One position of the moving spot, in the attributes a solver step reads from a footprint:
    its centre [m], 1/e^2 radius [m] and transmitted power [W]."""

    __slots__ = ("centre_m", "spot_radius_m", "transmitted_power_w")

    def __init__(self, centre_m: np.ndarray, spot_radius_m: float, power_w: float) -> None:
        self.centre_m = centre_m
        self.spot_radius_m = spot_radius_m
        self.transmitted_power_w = power_w


def scan_ripple_map_k_per_w(solver: BioheatSolver, region: Region, scan: Any, spot_radius_m: float, cycles: float = 2.0,
                            dt_s: float = 0.02) -> np.ndarray:
    """The moving spot's ripple on ``solver``'s model, point by point [K per W] (nx, ny).

    1 W moves along the scan's path (a copy of ``scan``, a
    :class:`lasertwin.control.region.scan.RingScan`, from t = 0) with the moving-beam step, and 1 W is
    spread as the path's time average (each ring's map times its time share) on a second copy
    of the model.  The model is linear, so the difference of the two is the ripple alone: the
    response to the moving spot's deviation from its average, which settles into the path's
    period within a cycle or two.  Returned: each surface point's largest value over the last of
    ``cycles`` periods (at least two).  The ripple at P W is P times it."""
    path = type(scan)(region, scan.config, scan.max_accel_m_per_s2, scan.max_speed_m_per_s)
    path.set_dwell(scan.dwell)
    solver.reset()
    g = solver.grid
    average = BioheatSolver(solver.tissue, g, solver.boundary)
    shares = path.time_shares()
    mean_map = sum(float(f) * ring_irradiance(g, region, float(s), spot_radius_m) for f, s in zip(shares, path.s_rings))
    period = path.period_s
    n_last = max(1, int(round(period / dt_s)))
    n = int(round(path.config.spin_up_s / dt_s)) + int(round(max(cycles, 2.0) * period / dt_s))
    prev = SpotSample(path.point_m(0.0), spot_radius_m, 1.0)
    top = np.full(g.shape[:2], -np.inf)
    for k in range(n):
        cur = SpotSample(path.point_m((k + 1) * dt_s), spot_radius_m, 1.0)
        solver.step_moving(dt_s, prev, cur)
        average.step(dt_s, mean_map)
        prev = cur
        if k >= n - n_last:
            np.maximum(top, solver.surface_temperature_c() - average.surface_temperature_c(), out=top)
    return top


def scan_ripple_k_per_w(solver: BioheatSolver, region: Region, scan: Any, spot_radius_m: float, cycles: float = 2.0,
                        dt_s: float = 0.02) -> float:
    """The largest value of :func:`scan_ripple_map_k_per_w` at a surface point within the
    region's largest radius + w [K per W]."""
    top = scan_ripple_map_k_per_w(solver, region, scan, spot_radius_m, cycles, dt_s)
    g = solver.grid
    X, Y = np.meshgrid(g.x_centres_m, g.y_centres_m, indexing="ij")
    near = np.hypot(X - region.centre_m[0], Y - region.centre_m[1]) <= region.max_radius_m + spot_radius_m
    return float(np.max(top[near]))


def margin_line_mask(region: Region, x_m: np.ndarray, y_m: np.ndarray, margin_m: float, width_m: float) -> np.ndarray:
    """The points (x, y) [m] on the line just beyond the margin: distance to the region in
    (margin, margin + width] [m].  Outside a region that the scan heats from within, the surface
    falls with the distance, so the hottest point that the margin's goal reads (distance >
    margin) lies on this line."""
    d = region.distance_outside_m(x_m, y_m)
    return (d > margin_m) & (d <= margin_m + width_m)


def _undominated(g: np.ndarray) -> np.ndarray:
    """Indices of the columns of ``g`` (responses x points) that no other column bounds from
    above everywhere (of equal columns, the first): under any non-negative plan, the hottest
    point of the set is one of them."""
    n = g.shape[1]
    keep = []
    for p in range(n):
        ge = np.all(g >= g[:, [p]], axis=0)
        gt = np.any(g > g[:, [p]], axis=0)
        ge[p] = False
        if not np.any(ge & (gt | (np.arange(n) < p))):
            keep.append(p)
    return np.array(keep, dtype=int)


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
        scan: the ring scan (a :class:`lasertwin.control.region.scan.RingScan`) whose moving spot's
            ripple is simulated on the model (:func:`scan_ripple_k_per_w`); None: no ripple.
        ripple_cycles: scan cycles of that simulation (the last one is measured; 0: none).
        sources: None (the default): the sources are the rings of ``ring_s``
            (:func:`ring_irradiance`); else a function of the model's grid giving one
            time-averaged irradiance map per source, (len(ring_s), nx, ny) [W/m^2 per W], e.g. a
            scan pattern's zones (:func:`lasertwin.control.region.patterns.zone_maps`), each
            normalised to 1 W; ``ring_s`` then only labels them.

    Attributes:
        g: (n_rings, n_intervals, n_zones) band-mean rise [K per W transmitted].
        g_line: (n_rings, n_intervals, n_line) the rise of the points of the margin's line
            (:func:`margin_line_mask`, one cell wide) that no other point of it bounds from above
            [K per W transmitted].
        line_zone: the zone whose camera mean corrects the line (the first band beyond the margin).
        g_peak: (n_rings, n_intervals, n_peak) the rise of the points near the path (within the
            region's largest radius + w) that no other point bounds from above, in rise and in
            ripple [K per W transmitted]; empty without ``scan``.
        peak_ripple_k_per_w: (n_peak,) those points' own ripple per W on the path [K/W].
        peak_zone: (n_peak,) the zone whose camera gain and offset correct each of them.
        ripple_k_per_w, line_ripple_k_per_w: the moving spot's largest rise above its time
            average per W on the path, in the region (and a spot radius around it) and on the
            margin's line [K/W] (nan without ``scan``).
        build_s: wall time of the build [s].
    """

    def __init__(self, tissue: Tissue, region: Region, bands: RegionZones, ring_s: Sequence[float], spot_radius_m: float,
                 interval_s: float, n_intervals: int, cell_m: float = 5e-4, boundary: Boundary | None = None,
                 scan: Any = None, ripple_cycles: float = 1.5,
                 sources: Callable[[Grid], np.ndarray] | None = None) -> None:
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
        line = margin_line_mask(region, X, Y, bands.margin_m, cell_m).ravel()
        if not line.any() or not bands.beyond_margin.any():
            raise ParameterError("outside_edges_m", list(bands.outside_edges_m),
                                 "bands beyond the margin, within the planner's grid")
        self.line_zone = int(np.flatnonzero(bands.beyond_margin)[0])
        #: (nx, ny) the margin line's points on the model's grid
        self.line_mask = line.reshape(grid.shape[:2])
        g_line = np.zeros((self.ring_s.size, self.n_intervals, int(line.sum())))
        inside = region.contains(X, Y) * np.outer(grid.dx_m, grid.dy_m)
        #: each ring's share of its power that lands inside the region
        self.inside_fraction = np.zeros(self.ring_s.size)
        c = region.centre_m
        # the points near the path whose hottest moment the peak rows read: within the region's
        # largest radius + the spot's radius of its centre
        near_map = np.hypot(X - c[0], Y - c[1]) <= region.max_radius_m + self.spot_radius_m
        near = near_map.ravel()
        g_near = np.zeros((self.ring_s.size, self.n_intervals, int(near.sum())))
        maps = None if sources is None else np.asarray(sources(grid), dtype=float)
        if maps is not None and maps.shape != (self.ring_s.size,) + grid.shape[:2]:
            raise ParameterError("sources", maps.shape, f"one map per source on the model's grid, {(self.ring_s.size,) + grid.shape[:2]}")
        for j, s in enumerate(self.ring_s):
            solver.reset()
            ring_map = ring_irradiance(grid, region, float(s), self.spot_radius_m) if maps is None else maps[j]
            self.inside_fraction[j] = float((ring_map * inside).sum())
            for i in range(self.n_intervals):
                solver.step(dt, ring_map if i == 0 else zero)
                rise = (solver.surface_temperature_c() - t_ref).ravel()
                g[j, i] = self.weights @ rise
                g_line[j, i] = rise[line]
                g_near[j, i] = rise[near]
        self.g = g
        keep = _undominated(g_line.reshape(-1, g_line.shape[2]))
        self.g_line = g_line[:, :, keep]
        #: (nx, ny) the margin line's points whose rise no other point's bounds (the ceiling's rows)
        self.line_kept_mask = np.zeros(line.size, bool)
        self.line_kept_mask[np.flatnonzero(line)[keep]] = True
        self.line_kept_mask = self.line_kept_mask.reshape(grid.shape[:2])
        #: the moving spot's ripple: hottest rise above the cycle average per W on the path
        #: [K/W], in the region (and the spot around it) and on the margin's line
        self.ripple_k_per_w = self.line_ripple_k_per_w = float("nan")
        self.g_peak = np.zeros((self.ring_s.size, self.n_intervals, 0))
        self.peak_ripple_k_per_w = np.zeros(0)
        self.peak_zone = np.zeros(0, dtype=int)
        if scan is not None and ripple_cycles > 0:
            top = scan_ripple_map_k_per_w(solver, region, scan, self.spot_radius_m, cycles=max(ripple_cycles, 1.0))
            self.ripple_k_per_w = float(np.max(top[near_map]))
            self.line_ripple_k_per_w = float(np.max(top.ravel()[line]))
            # the peak rows: a point whose rise and ripple another point bounds from above at
            # every lag is never the hottest under a non-negative plan
            rip = np.maximum(top.ravel()[near], 0.0)
            keep = _undominated(np.vstack([g_near.reshape(-1, g_near.shape[2]), rip[None, :]]))
            self.g_peak = g_near[:, :, keep]
            self.peak_ripple_k_per_w = rip[keep]
            idx = np.flatnonzero(near)[keep]
            w_pts = self.weights[:, idx]
            self.peak_zone = np.where(w_pts.max(axis=0) > 0, np.argmax(w_pts, axis=0), self.line_zone)
        self.build_s = time.perf_counter() - t0

    @property
    def n_rings(self) -> int:
        return int(self.ring_s.size)

    @property
    def n_line(self) -> int:
        """Points of the margin's line on the model's grid."""
        return int(self.g_line.shape[2])

    @property
    def n_peak(self) -> int:
        """Points of the peak rows (0 without the ripple)."""
        return int(self.g_peak.shape[2])

    def _responses(self, line: bool, peak: bool) -> np.ndarray:
        """(n_rings, n_intervals, n_points): the zones' responses, or the margin line's
        (``line``), or the peak rows' points' (``peak``)."""
        return self.g_peak if peak else self.g_line if line else self.g

    def _lagged(self, ends: np.ndarray, n_q: int, line: bool = False, peak: bool = False) -> np.ndarray:
        """(len(ends), n_q, n_zones, n_rings): the response at interval end e to a unit pulse in
        interval i (zero where i >= e or the lag is beyond the bank); ``line``: of the margin's
        line's points instead of the zones; ``peak``: of the peak rows' points."""
        g = self._responses(line, peak)
        lag = ends[:, None] - np.arange(n_q)[None, :] - 1
        bad = (lag < 0) | (lag >= self.n_intervals)
        padded = np.concatenate([g.transpose(1, 2, 0), np.zeros((1, g.shape[2], self.n_rings))])
        return padded[np.where(bad, self.n_intervals, lag)]

    def rise_at(self, q_w: np.ndarray, ends: np.ndarray, line: bool = False, peak: bool = False) -> np.ndarray:
        """Band-mean rise [K] (len(ends), n_zones) at the ends of the intervals ``ends`` (1 = the
        end of the first interval) under the plan ``q_w`` (n, n_rings) [W]; ``line``: the rise of
        the margin line's points (len(ends), n_line); ``peak``: of the peak rows' points."""
        q = np.asarray(q_w, dtype=float)
        e = np.asarray(ends, dtype=int)
        if q.shape[0] == 0:
            return np.zeros((e.size, self._responses(line, peak).shape[2]))
        return np.einsum("eibj,ij->eb", self._lagged(e, q.shape[0], line, peak), q, optimize=True)

    def rise(self, q_w: np.ndarray, n_ends: int) -> np.ndarray:
        """Band-mean rise [K] (n_ends, n_zones) at the ends of intervals 1..n_ends under the plan
        ``q_w`` (n, n_rings) [W] (intervals beyond its length carry no power)."""
        return self.rise_at(q_w, np.arange(1, n_ends + 1))

    def forced_matrix(self, n_ends: int, blocks: np.ndarray, line: bool = False, peak: bool = False) -> np.ndarray:
        """(n_ends, n_zones, n_blocks, n_rings): the rise at the ends of intervals 1..n_ends per
        unit power on each ring over each block; ``blocks`` (non-decreasing, from 0) gives the
        block of each interval; ``line``: of the margin line's points instead of the zones;
        ``peak``: of the peak rows' points."""
        b = np.asarray(blocks, dtype=int)
        lagged = self._lagged(np.arange(1, n_ends + 1), b.size, line, peak)  # (n_ends, n_int, nb, J)
        starts = np.flatnonzero(np.r_[True, np.diff(b) != 0])
        return np.add.reduceat(lagged, starts, axis=1).transpose(0, 2, 1, 3)
