"""A design's instantaneous figures on the planner's own model: the moving spot along the scan.

The planner's response bank (:class:`lasertwin.control.region.bank.ResponseBank`) sees each ring as its
time average, which is what the band means and the cycle-averaged spread depend on.  The
instantaneous figures of the goal (the hottest point, the share of the disc within +-2 K at each
moment, the hottest point beyond the margin) depend on the moving spot's ripple as well, which
only a simulation along the path gives.  :func:`check_design` runs the open-loop plan on the
model's solver (the nominal tissue, the bank's grid, no robot, no camera): the spot follows the
scan's path exactly, and ring j's laser power is the plan's q_j / (f_j (1 - R)).  It is a design
tool (:func:`score` compares candidate layouts, ``experiments/region_design.py`` searches them), not
the plant.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.physics.bioheat import BioheatSolver, Boundary
from lasertwin.physics.tissue import Tissue
from lasertwin.tasks.spot import Profile
from .bank import SpotSample
from lasertwin.tasks.region.geometry import Region

__all__ = ["check_design", "score"]


def check_design(design: Any, scan: Any, tissue: Tissue, profile: Profile, initial_c: float, region: Region,
                 margin_m: float, transmission: float, dt_s: float = 0.01, boundary: Boundary | None = None,
                 band_k: float = 2.0) -> dict[str, float]:
    """The goal's figures of ``design`` (a :class:`lasertwin.control.region.design.Design`) on the model.

    Args:
        design: the open-loop design (bank, plan, time shares).
        scan: the :class:`lasertwin.control.region.scan.RingScan` with the design's time shares set (a
            copy of it is run from t = 0; ``scan`` itself is not advanced).
        tissue: the model's tissue (the nominal one).
        profile, initial_c: r(t) and its start [degC].
        region, margin_m: the region and the margin beyond it [m].
        transmission: 1 - R.
        dt_s: step of the simulation [s].
        boundary: face conditions (default the twin's).
        band_k: half-width of the band around r for the area share [K].

    Returns:
        ``peak_c`` (hottest surface point, ever), ``margin_peak_c`` (hottest point beyond the
        margin, ever), ``area90_fraction`` (share of the hold with >= 90 % of the region's area
        within ``band_k`` of r), ``sd_cycle_max_k`` and ``mean_cycle_error_max_k`` (over the
        scan's cycles in the hold), ``ripple_max_k`` (largest rise of a region point above its
        own average over the last cycle).
    """
    dt = check.positive("dt_s", dt_s, "s")
    bank = design.bank
    g = bank.grid
    solver = BioheatSolver(tissue, g, boundary)
    X, Y = np.meshgrid(g.x_centres_m, g.y_centres_m, indexing="ij")
    inside = region.contains(X, Y)
    beyond = region.distance_outside_m(X, Y) > margin_m
    area = np.outer(g.dx_m, g.dy_m)[inside]
    a_tot = float(area.sum())
    # the path is planned forward and forgets its past: run a fresh copy from t = 0
    path = type(scan)(scan.region, scan.config, scan.max_accel_m_per_s2, scan.max_speed_m_per_s)
    path.set_dwell(scan.dwell)
    scan = path
    shares = np.asarray(design.shares, dtype=float)
    plan = np.maximum(np.asarray(design.plan_w, dtype=float), 0.0)
    n_plan = plan.shape[0]
    w = bank.spot_radius_m

    def power(t: float) -> float:
        k = min(int(t / bank.interval_s), n_plan - 1)
        j = scan.nearest_ring(t)
        return float(plan[k, j]) / float(shares[j])  # transmitted [W]: q_j / f_j

    n = int(round(profile.duration_s / dt))
    k_hold = int(math.ceil(profile.ramp_s / dt - 1e-9))
    n_cycle = max(1, int(round(scan.period_s / dt)))
    prev = SpotSample(scan.point_m(0.0), w, power(0.0))
    peak = margin_peak = -math.inf
    within: list[float] = []
    acc = np.zeros(int(inside.sum()))
    top = np.full(acc.shape, -math.inf)
    sds: list[float] = []
    errs: list[float] = []
    ripple = 0.0
    for k in range(n):
        t = (k + 1) * dt
        cur = SpotSample(scan.point_m(t), w, power(t))
        solver.step_moving(dt, prev, cur)
        prev = cur
        ts = solver.surface_temperature_c()
        peak = max(peak, float(ts.max()))
        margin_peak = max(margin_peak, float(ts[beyond].max()))
        if k + 1 > k_hold:
            r = float(profile.reference_c(t, initial_c))
            v = ts[inside]
            within.append(float(area[np.abs(v - r) <= band_k].sum()) / a_tot)
            acc += v
            np.maximum(top, v, out=top)
            if (k + 1 - k_hold) % n_cycle == 0:
                avg = acc / n_cycle
                m = float((avg * area).sum()) / a_tot
                sds.append(math.sqrt(float(((avg - m) ** 2 * area).sum()) / a_tot))
                errs.append(abs(m - r))
                ripple = float(np.max(top - avg))
                acc[:] = 0.0
                top[:] = -math.inf
    wf = np.array(within)
    return {
        "peak_c": peak,
        "margin_peak_c": margin_peak,
        "area90_fraction": float(np.mean(wf >= 0.9)) if wf.size else float("nan"),
        "sd_cycle_max_k": max(sds) if sds else float("nan"),
        "mean_cycle_error_max_k": max(errs) if errs else float("nan"),
        "ripple_max_k": ripple,
    }


def score(figures: dict[str, float], target_c: float, *, sd_k: float = 1.0, area_time_fraction: float = 0.9,
          peak_excess_k: float = 5.0, margin_c: float = 45.0, mean_band_k: float = 0.5) -> float:
    """How far ``figures`` (:func:`check_design`) miss the region goal: the sum of each term's
    excess over its limit in units of a natural scale (1 K for the spread, 10 % of the hold for
    the area share, 5 K for the hottest points, 0.5 K for the mean); 0 when every term is met."""
    f = figures
    return float(
        max(f["sd_cycle_max_k"] - sd_k, 0.0) / 1.0
        + max(area_time_fraction - f["area90_fraction"], 0.0) / 0.1
        + max(f["peak_c"] - target_c - peak_excess_k, 0.0) / 5.0
        + max(f["margin_peak_c"] - margin_c, 0.0) / 5.0
        + max(f["mean_cycle_error_max_k"] - mean_band_k, 0.0) / 0.5
    )
