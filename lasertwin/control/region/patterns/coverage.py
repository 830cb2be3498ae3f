"""What a pattern delivers on average: its samples over one period, its time-averaged irradiance
map, and that map split by the radial zone the spot is in.

With constant properties Eq. 1 is linear, so over times long against a pattern's period the
surface answers the pattern's time-averaged irradiance (the swing about it is
:mod:`lasertwin.control.region.patterns.swing`).  If the laser's power along the path is the
pattern's own power fraction times a per-zone power P_k (the zone k being the annulus of the
spot's distance from the aim that the spot is in), the time average is sum_k P_k M_k, where M_k
[W/m^2 per W] is the average over one period of the spot's irradiance at 1 W times the power
fraction, over the samples in zone k (:func:`zone_maps`).  M_k integrates to c_k, the zone's
share of the period weighted by the power fraction (:func:`zone_duty`): at peak power P_k the
zone delivers c_k P_k on average.  These are the planner's sources.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import gaussian_cell_average
from .base import ScanPattern

__all__ = ["period_samples", "zone_of", "zone_duty", "zone_maps", "average_irradiance"]


def period_samples(pattern: ScanPattern, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t [s] (n,), offset [m] (n, 2), power fraction (n,)) at the middles of n equal parts of one
    period (the midpoint rule: exact in the limit, and for a periodic integrand spectrally
    accurate)."""
    n = check.integer("n_samples", n, 8)
    t = (np.arange(n) + 0.5) * (pattern.period_s / n)
    return t, pattern.offset_m(t), pattern.power_fraction(t)


def zone_of(offset_m: np.ndarray, zone_edges_m: np.ndarray) -> np.ndarray:
    """The zone index of each offset (..., 2) [m]: the annulus of ``zone_edges_m`` (increasing, from
    0) holding its distance from the aim; beyond the last edge, the last zone."""
    e = np.asarray(zone_edges_m, dtype=float)
    r = np.hypot(offset_m[..., 0], offset_m[..., 1])
    return np.clip(np.searchsorted(e, r, side="right") - 1, 0, e.size - 2)


def _check_edges(zone_edges_m: Any) -> np.ndarray:
    e = check.array("zone_edges_m", zone_edges_m, (None,), min_value=0.0, unit="m")
    if e.size < 2 or e[0] != 0.0 or np.any(np.diff(e) <= 0):
        raise ParameterError("zone_edges_m", list(np.ravel(zone_edges_m)), "increasing radii from 0 [m], at least two")
    return e


def zone_duty(pattern: ScanPattern, zone_edges_m: Any, n_samples: int = 4096) -> np.ndarray:
    """c_k: each zone's share of the period weighted by the power fraction (module docstring)."""
    e = _check_edges(zone_edges_m)
    _, p, f = period_samples(pattern, n_samples)
    z = zone_of(p, e)
    return np.bincount(z, weights=f, minlength=e.size - 1) / f.size


def zone_maps(pattern: ScanPattern, zone_edges_m: Any, x_edges_m: np.ndarray, y_edges_m: np.ndarray,
              aim_xy_m: Any, spot_radius_m: float, n_samples: int = 2048) -> np.ndarray:
    """M_k (n_zones, nx, ny): each zone's time-averaged cell irradiance [W/m^2 per W of peak
    power] on the cells between ``x_edges_m`` and ``y_edges_m`` [m], the pattern centred on
    ``aim_xy_m`` [m] under a Gaussian spot of 1/e^2 radius ``spot_radius_m`` [m] (module
    docstring).  A zone the spot never lights gets a zero map."""
    e = _check_edges(zone_edges_m)
    w = check.positive("spot_radius_m", spot_radius_m, "m")
    aim = check.array("aim_xy_m", aim_xy_m, (2,), unit="m")
    _, p, f = period_samples(pattern, n_samples)
    z = zone_of(p, e)
    out = np.zeros((e.size - 1, len(x_edges_m) - 1, len(y_edges_m) - 1))
    for k in range(p.shape[0]):
        if f[k] > 0.0:
            out[z[k]] += gaussian_cell_average(x_edges_m, y_edges_m, (float(aim[0] + p[k, 0]), float(aim[1] + p[k, 1])), w,
                                               float(f[k]))
    return out / p.shape[0]


def average_irradiance(pattern: ScanPattern, x_edges_m: np.ndarray, y_edges_m: np.ndarray, aim_xy_m: Any,
                       spot_radius_m: float, peak_power_w: float = 1.0, n_samples: int = 2048) -> np.ndarray:
    """The pattern's time-averaged cell irradiance [W/m^2] (nx, ny) at ``peak_power_w`` [W] times
    its power fraction (one zone)."""
    r_far = float(np.max(np.hypot(np.ptp(x_edges_m), np.ptp(y_edges_m)))) + 1.0
    return peak_power_w * zone_maps(pattern, (0.0, r_far), x_edges_m, y_edges_m, aim_xy_m, spot_radius_m, n_samples)[0]
