"""The planner's linear model: the response of the region's bands to a unit pulse on each ring,
from the twin's own modal solver on the nominal tissue (see :mod:`lasertwin.region.planner`)."""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import numpy as np

from .. import _validate as check
from ..bioheat import BioheatSolver, Boundary, Grid
from ..exceptions import ParameterError
from ..optics import gaussian_cell_average
from ..tissue import Tissue
from .geometry import Region
from .measurement import RegionZones

__all__ = ["planner_grid", "ring_irradiance", "scan_ripple_k_per_w", "ResponseBank"]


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
    """The moving spot's ripple on ``solver``'s model [K per W].

    1 W moves along the scan's path (a copy of ``scan``, a
    :class:`lasertwin.region.scan.RingScan`, from t = 0) with the moving-beam step, and 1 W is
    spread as the path's time average (each ring's map times its time share) on a second copy
    of the model.  The model is linear, so the difference of the two is the ripple alone: the
    response to the moving spot's deviation from its average, which settles into the path's
    period within a cycle or two.  Returned: its largest value over the last of ``cycles``
    periods (at least two) at a surface point within the region's largest radius + w.  The
    ripple at P W is P times it."""
    path = type(scan)(region, scan.config, scan.max_accel_m_per_s2, scan.max_speed_m_per_s)
    path.set_dwell(scan.dwell)
    solver.reset()
    g = solver.grid
    average = BioheatSolver(solver.tissue, g, solver.boundary)
    shares = path.time_shares()
    mean_map = sum(float(f) * ring_irradiance(g, region, float(s), spot_radius_m) for f, s in zip(shares, path.s_rings))
    X, Y = np.meshgrid(g.x_centres_m, g.y_centres_m, indexing="ij")
    near = np.hypot(X - region.centre_m[0], Y - region.centre_m[1]) <= region.max_radius_m + spot_radius_m
    period = path.period_s
    n_last = max(1, int(round(period / dt_s)))
    n = int(round(path.config.spin_up_s / dt_s)) + int(round(max(cycles, 2.0) * period / dt_s))
    prev = _Spot(path.point_m(0.0), spot_radius_m, 1.0)
    top = np.full(g.shape[:2], -np.inf)
    for k in range(n):
        cur = _Spot(path.point_m((k + 1) * dt_s), spot_radius_m, 1.0)
        solver.step_moving(dt_s, prev, cur)
        average.step(dt_s, mean_map)
        prev = cur
        if k >= n - n_last:
            np.maximum(top, solver.surface_temperature_c() - average.surface_temperature_c(), out=top)
    return float(np.max(top[near]))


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
