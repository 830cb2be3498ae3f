"""The grid accuracy contract: how far a task's grid is from the converged solution, where the
task reads temperatures, estimated by Richardson extrapolation.

Method
------
A task's representative heating (:class:`HeatingCase`: Gaussian spots held over the trial's
times, the tissue and faces of the study) is solved on the grid G0, on G1 = G0.refined() (every
cell halved along each axis) and, for ``levels=3``, on G2 = G1.refined().  The solver is exact in
time (one step per sample time), so what differs between the levels is the grid alone.  Each
level is read at the same physical probes, as the task reads them (the surface through the
camera's cubic interpolation of cell centres; the depth section the same way in (z, x)); with
the scheme's order p (2: :func:`lasertwin.physics.bioheat` is second order, tests/physics/test_bioheat.py
measures >= 1.8; with three levels the observed order is used, clipped to [1, 3]) the converged
rise is estimated as R = T1 + (T1 - T0)/(2^p - 1), and the error of G0 at a probe is
|T0 - R| / max(|R|, 0.1 |R_centre|): relative to the local rise, but not below a tenth of the
centre's (:data:`RISE_FLOOR`), since in the far tails and at depth early on the rise is ~0.

Where each task reads (the contract):

* spot task: the spot's 2w disc, for spots of 1.6 mm (the ramp's start, d_f = 8 cm), 3 mm and
  6 mm (the hold, d_f ~ 0.3 m), after 2, 20 and 90 s;
* region task: the region (the default 10 mm disc) plus its 2 mm margin, heated by spots around
  the scan's rings (the ring scan's time-averaged source), after 10 and 60 s;
* depth section: below the centre, 0.25 to 3 mm, for either task's heating.

``lasertwin bench grid`` adds the depth contract against an independent solver
(:mod:`lasertwin.apps.gridref`), which needs no assumption on how the error falls with h.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lasertwin.physics.bioheat import BioheatSolver, Boundary, Grid
from lasertwin.physics.camera import sample_surface
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import gaussian_cell_average, normal_reflectance
from lasertwin.physics.tissue import Tissue, get_tissue

__all__ = ["HeatingCase", "GridError", "spot_case", "region_case", "grid_error", "CONTRACT_ORDER", "REFERENCE_GRID_KW",
           "RISE_FLOOR",
           "report"]

#: Errors are relative to the local rise, or to this fraction of the centre's rise where the
#: local one is smaller (the first probe of every case is the centre).
RISE_FLOOR = 0.1
#: Depths of the section's probes below the spot's centre [m].
DEPTHS_M = (0.25e-3, 0.5e-3, 1e-3, 2e-3, 3e-3)
#: The order p of the two-level estimate: below the scheme's 2, as the three-level estimate
#: observes on the graded grids (``grid_error(..., levels=3)``); the lower p gives the larger, so
#: the safer, error estimate.
CONTRACT_ORDER = 1.8
#: The reference grid (lateral growth 1.06, cells <= 1 mm, depth growth 1.15: 7x the
#: default's cells), which :func:`report` (``lasertwin bench grid``) checks beside the default.
REFERENCE_GRID_KW = dict(core_half_width_m=1.25e-3, lateral_growth=1.06, max_lateral_cell_m=1e-3, depth_growth=1.15)


@dataclass(frozen=True)
class HeatingCase:
    """A representative heating: Gaussian spots held from t = 0, read at ``times_s``.

    Attributes:
        name: label.
        spots: ((x [m], y [m]), 1/e^2 radius [m], transmitted power [W]) of each spot.
        times_s: sample times [s].
        probes_xy_m: (n, 2) surface points the task reads [m].
        depths_m: depths below ``depth_xy_m`` the depth section reads [m] (empty: none).
        depth_xy_m: where the depth section is read [m].
        tissue, boundary: the specimen and its faces.
    """

    name: str
    spots: tuple[tuple[tuple[float, float], float, float], ...]
    times_s: tuple[float, ...]
    probes_xy_m: np.ndarray
    depths_m: tuple[float, ...] = DEPTHS_M
    depth_xy_m: tuple[float, float] = (0.0, 0.0)
    tissue: Tissue = field(default_factory=lambda: get_tissue("gelatin"))
    boundary: Boundary = field(default_factory=Boundary)


@dataclass(frozen=True)
class GridError:
    """Estimated relative error of a grid's temperature rise [-], max over probes and times.

    Attributes:
        surface: where the task reads the surface.
        depth: along the depth section (NaN without depth probes).
        worst_probe: (time [s], x [m], y [m]) of the surface's worst probe.
        order: the order p used (2, or the observed one with three levels).
        shape: the grid's cells.
    """

    surface: float
    depth: float
    worst_probe: tuple[float, float, float]
    order: float
    shape: tuple[int, int, int]


def _transmitted_power_w(power_w: float = 0.88) -> float:
    return power_w * (1.0 - normal_reflectance())


def spot_case(radius_m: float, times_s: tuple[float, ...] = (2.0, 20.0, 90.0), n_radii: int = 9) -> HeatingCase:
    """The spot task: one spot of ``radius_m`` at the centre, read on its 2w disc (radii 0 to 2w
    along x and along the diagonal)."""
    r = np.linspace(0.0, 2.0 * radius_m, n_radii)
    probes = np.concatenate([np.column_stack([r, 0.0 * r]), np.column_stack([r, r]) / math.sqrt(2.0)])
    return HeatingCase(f"spot w={radius_m * 1e3:g} mm", (((0.0, 0.0), radius_m, _transmitted_power_w()),),
                       tuple(times_s), probes)


def region_case(region_radius_m: float = 5e-3, margin_m: float = 2e-3, spot_radius_m: float = 2e-3,
                power_w: float = 2.0, times_s: tuple[float, ...] = (10.0, 60.0)) -> HeatingCase:
    """The region task: the ring scan's time-averaged source (spots around rings ~1.7 mm apart,
    the outer 0.5 mm beyond the rim, as lasertwin.control.region.scan), read on the region plus margin."""
    n_rings = max(2, int(round(region_radius_m / 1.7e-3)))
    rings = np.linspace(0.0, region_radius_m + 0.5e-3, n_rings + 1)[1:]
    spots = []
    lengths = 2.0 * math.pi * rings
    p_per_m = _transmitted_power_w(power_w) / lengths.sum()
    for rk, length in zip(rings, lengths):
        n = max(6, int(math.ceil(length / spot_radius_m)))
        for th in np.arange(n) * 2.0 * math.pi / n:
            spots.append(((float(rk * math.cos(th)), float(rk * math.sin(th))), spot_radius_m, float(p_per_m * length / n)))
    r = np.linspace(0.0, region_radius_m + margin_m, 15)
    probes = np.concatenate([np.column_stack([r, 0.0 * r]), np.column_stack([r, r]) / math.sqrt(2.0)])
    return HeatingCase("region 10 mm disc", tuple(spots), tuple(times_s), probes)


def _solve(case: HeatingCase, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """(surface rises (times, probes), depth rises (times, depths)) on ``grid`` [K]."""
    solver = BioheatSolver(case.tissue, grid, case.boundary)
    irr = np.zeros(grid.shape[:2])
    for (cx, cy), w, p in case.spots:
        irr += gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (cx, cy), w, p)
    t0 = case.tissue.initial_temperature_c
    # the section at y = depth_xy_m[1]: cubic Lagrange through the four rows around it (exactly
    # a row's own values when it lies on that row)
    yc = grid.y_centres_m
    y = case.depth_xy_m[1]
    i = int(np.clip(np.searchsorted(yc, y) - 2, 0, yc.size - 4))
    rows = list(range(i, i + 4))
    wy = [math.prod((y - yc[m]) / (yc[k] - yc[m]) for m in rows if m != k) for k in rows]
    depth_pts = np.column_stack([np.array(case.depths_m), np.full(len(case.depths_m), case.depth_xy_m[0])])
    surf, depth = [], []
    # one step size for all (one set of step coefficients: the refined grids hold millions of
    # modes), exact in time whatever its size
    dt = case.times_s[0]
    done = 0
    for t in case.times_s:
        n = int(round(t / dt))
        if abs(n * dt - t) > 1e-9 * t:
            raise ParameterError("times_s", case.times_s, "multiples of the first time")
        for _ in range(n - done):
            solver.step(dt, irr)
        done = n
        s = solver.surface_temperature_c()
        surf.append(sample_surface(grid.x_centres_m, grid.y_centres_m, s, case.probes_xy_m) - t0)
        if case.depths_m:
            sec = sum(w * solver.temperature_section_c(k) for k, w in zip(rows, wy) if w != 0.0)  # (nx, nz)
            depth.append(sample_surface(grid.z_centres_m, grid.x_centres_m, sec.T, depth_pts) - t0)
    return np.array(surf), np.array(depth) if depth else np.zeros((len(case.times_s), 0))


def grid_error(grid: Grid, case: HeatingCase, levels: int = 2, order: float = 2.0) -> GridError:
    """Richardson estimate of ``grid``'s error on ``case`` (module docstring).

    Args:
        grid: the grid to check (G0).
        case: where and what the task reads.
        levels: 2 (G0, G1 with ``order``) or 3 (adds G2; the observed order is used).
        order: the scheme's order for two levels.
    """
    if levels not in (2, 3):
        raise ParameterError("levels", levels, "2 or 3")
    g = grid
    sols = []
    for _ in range(levels):
        sols.append(_solve(case, g))
        g = g.refined()
    p = float(order)
    if levels == 3:
        (s0, d0), (s1, d1), (s2, d2) = sols
        num, den = np.abs(s0 - s1), np.abs(s1 - s2)
        ok = den > 1e-9 * np.abs(s1).max()
        p = float(np.clip(np.median(np.log2(num[ok] / den[ok])), 1.0, 3.0)) if ok.any() else float(order)
        sols = sols[1:]
        (sa, da), (sb, db) = sols
        fine, fine_d = sb + (sb - sa) / (2.0**p - 1.0), db + (db - da) / (2.0**p - 1.0)
    else:
        (s0, d0), (sb, db) = sols
        fine, fine_d = sb + (sb - s0) / (2.0**p - 1.0), db + (db - d0) / (2.0**p - 1.0)
    # relative to the local rise, but not below a tenth of the centre's (in the far tails and at
    # depth early on the rise is ~0: a relative error there says nothing about what is read)
    floor = RISE_FLOOR * np.abs(fine[:, :1])
    rel = np.abs(s0 - fine) / np.maximum(np.abs(fine), floor)
    k = np.unravel_index(int(np.argmax(rel)), rel.shape)
    depth = float(np.max(np.abs(d0 - fine_d) / np.maximum(np.abs(fine_d), floor))) if d0.size else math.nan
    worst = (float(case.times_s[k[0]]), float(case.probes_xy_m[k[1], 0]), float(case.probes_xy_m[k[1], 1]))
    return GridError(float(rel.max()), depth, worst, p, grid.shape)


def _region_default_grid() -> Grid:
    from lasertwin.tasks.region.geometry import Region
    from .region.trial import region_grid

    return region_grid(Region.disc())


def report(quick: bool = False) -> dict[str, Any]:
    """Each task's default grid: its estimated error where the task reads, two levels with
    p = :data:`CONTRACT_ORDER` (a third level of the default grid would hold 28 M cells); and the
    reference grid (not in ``quick``).  ``quick``: the spot radii 1.6 and 6 mm only."""
    levels = 2
    spot_radii = (1.6e-3, 6e-3) if quick else (1.6e-3, 3e-3, 6e-3)
    t0 = time.process_time()
    rows: dict[str, Any] = {}
    grids = {"spot (default grid)": Grid.default()}
    if not quick:
        grids["spot (reference grid)"] = Grid.graded(**REFERENCE_GRID_KW)
    print(f"grid accuracy: Richardson estimate ({levels} levels) of the rise's relative error where each task reads")
    for label, g in grids.items():
        errs = [grid_error(g, spot_case(w), levels, CONTRACT_ORDER) for w in spot_radii]
        worst = max(errs, key=lambda e: e.surface)
        rows[label] = {"surface": worst.surface, "depth": max(e.depth for e in errs), "worst_probe": worst.worst_probe,
                       "order": worst.order, "shape": list(g.shape),
                       "per_radius": {f"{w * 1e3:g} mm": e.surface for w, e in zip(spot_radii, errs)}}
    g = _region_default_grid()
    e = grid_error(g, region_case(), levels, CONTRACT_ORDER)
    rows["region (default grid)"] = {"surface": e.surface, "depth": e.depth, "worst_probe": e.worst_probe,
                                     "order": e.order, "shape": list(g.shape)}
    for label, r in rows.items():
        t, x, y = r["worst_probe"]
        print(f"  {label:<24} {'x'.join(map(str, r['shape'])):>12} cells: surface {100 * r['surface']:5.2f} %, "
              f"depth to 3 mm {100 * r['depth']:5.2f} % (worst surface probe: t = {t:g} s, "
              f"r = {math.hypot(x, y) * 1e3:.1f} mm; p = {r['order']:.2f})")
    print(f"  contract: <= 1 %; reference grid = Grid.graded(**{REFERENCE_GRID_KW}); "
          f"{time.process_time() - t0:.1f} s CPU")
    return rows
