"""Today's ring-scan controller: the paper's MRAC (or a PI) on the region mean through the
defocus at constant laser power, and per-ring dwell adaptation (see :mod:`lasertwin.tasks.region`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.physics.bioheat import Grid
from lasertwin.control.builtin import AdaptiveConfig, AdaptiveController, ControllerInput, IntensityLimits, PIConfig, PIController
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import GaussianBeam, gaussian_cell_average, normal_reflectance
from lasertwin.tasks.region.measurement import RegionMeasurement
from .scan import RingScan

__all__ = ["RegionMeanConfig", "RegionMeanLaw"]


@dataclass(frozen=True)
class RegionMeanConfig:
    """Settings of :class:`RegionMeanLaw`.

    Attributes:
        law: "adaptive" (the paper's Eq. 3 MRAC, lasertwin.control.builtin) or "pi" for the region mean.
        adaptive, pi: the laws' settings (defaults: the single-spot twin's).
        dwell_gain_per_k_s: k of d ln f_j/dt = -k (T_j - T_mean) [1/(K s)].
        dwell_bounds: bounds of each ring's dwell share.
        spot_radius_range_m: allowed 1/e^2 spot radius on the tissue [m].
    """

    law: str = "adaptive"
    adaptive: AdaptiveConfig = AdaptiveConfig()
    pi: PIConfig = PIConfig()
    dwell_gain_per_k_s: float = 0.08
    dwell_bounds: tuple[float, float] = (0.01, 0.9)
    spot_radius_range_m: tuple[float, float] = (2.5e-3, 5.0e-3)

    def __post_init__(self) -> None:
        check.choice("law", self.law, ("adaptive", "pi"))
        check.in_range("dwell_gain_per_k_s", self.dwell_gain_per_k_s, 0.0, 10.0, "1/(K s)")
        lo, hi = (check.in_range(f"dwell_bounds[{i}]", v, 0.0, 1.0) for i, v in enumerate(self.dwell_bounds))
        if not lo < hi:
            raise ParameterError("dwell_bounds", self.dwell_bounds, "lo < hi in [0, 1]")
        wl, wh = (check.in_range(f"spot_radius_range_m[{i}]", v, 0.2e-3, 0.02, "m")
                  for i, v in enumerate(self.spot_radius_range_m))
        if not wl < wh:
            raise ParameterError("spot_radius_range_m", self.spot_radius_range_m, "lo < hi [m]")


class RegionMeanLaw:
    """Global MRAC (or PI) on the region mean through the defocus, per-ring dwell adaptation.

    Args:
        config: the settings.
        scan: the ring scan (its dwell is adapted in place).
        beam: the beam (power, waist).
        grid: the solver grid, for the tabulated in-region fractions eta_j(w).
        focus_range_m: the robot's d_f range [m].
    """

    def __init__(self, config: RegionMeanConfig, scan: RingScan, beam: GaussianBeam, grid: Grid,
                 focus_range_m: tuple[float, float]) -> None:
        self.config = config
        self.scan = scan
        self.beam = beam
        region = scan.region
        self.area_m2 = region.area_m2
        lo_d, hi_d = focus_range_m
        w_lo = max(config.spot_radius_range_m[0], float(beam.radius_m(lo_d)))
        w_hi = min(config.spot_radius_range_m[1], float(beam.radius_m(hi_d)))
        if not w_lo < w_hi:
            raise ParameterError("spot_radius_range_m", config.spot_radius_range_m,
                                 f"a range overlapping the reachable spot radii [{float(beam.radius_m(lo_d)):.3g}, "
                                 f"{float(beam.radius_m(hi_d)):.3g}] m")
        self.w_table = np.geomspace(w_lo, w_hi, 24)
        self.eta = self._eta_table(grid)  # (n_rings, n_w)
        self.p_t = beam.power_w * (1.0 - float(normal_reflectance()))
        self.law = AdaptiveController(config.adaptive) if config.law == "adaptive" else PIController(config.pi)
        self.spot_radius_m = float(self.w_table[0])
        self.request_w_per_m2 = float("nan")
        self.saturation = 0
        self._last_t: float | None = None

    def _eta_table(self, grid: Grid) -> np.ndarray:
        region = self.scan.region
        xe, ye = grid.x_edges_m, grid.y_edges_m
        xc, yc = grid.x_centres_m, grid.y_centres_m
        inside = region.contains(xc[:, None], yc[None, :])
        area = np.outer(np.diff(xe), np.diff(ye))
        wts = inside * area
        th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        out = np.zeros((self.scan.n_rings, self.w_table.size))
        for j, s in enumerate(self.scan.s_rings):
            pts = region.centroid_m + (s * region.boundary_radius_m(th))[:, None] * np.column_stack([np.cos(th), np.sin(th)])
            for k, w in enumerate(self.w_table):
                acc = 0.0
                for p in pts:
                    acc += float((gaussian_cell_average(xe, ye, (p[0], p[1]), float(w), 1.0) * wts).sum())
                out[j, k] = acc / len(pts)
        return out

    def eta_of_w(self) -> np.ndarray:
        """In-region fraction of the scanned beam for each tabulated w, with the current dwell."""
        return self.scan.dwell @ self.eta

    def _usable(self) -> tuple[np.ndarray, np.ndarray]:
        """(w, eta) from the largest in-region fraction on: there eta falls as w grows (a guard
        ring beyond the boundary puts *more* inside as a small spot widens, up to a point)."""
        eta = self.eta_of_w()
        k0 = int(np.argmax(eta))
        w, e = self.w_table[k0:], np.minimum.accumulate(eta[k0:])
        return w, e

    def radius_for_fraction(self, fraction: float) -> float:
        """Spot radius [m] whose scanned beam puts ``fraction`` of the power inside the region
        (clipped to the usable range)."""
        w, e = self._usable()
        return float(np.interp(fraction, e[::-1], w[::-1]))

    def limits(self) -> IntensityLimits:
        _, eta = self._usable()
        lo, hi = float(eta.min()), float(eta.max())
        if hi <= lo:
            hi = lo * (1.0 + 1e-9) + 1e-12
        return IntensityLimits(lo * self.p_t / self.area_m2, hi * self.p_t / self.area_m2)

    def update(self, m: RegionMeasurement, reference_c: float) -> float:
        """Adapt the dwell and the mean law on one frame; returns the spot radius [m] to set."""
        dt = 0.0 if self._last_t is None else m.time_s - self._last_t
        self._last_t = m.time_s
        cfg = self.config
        if dt > 0.0 and cfg.dwell_gain_per_k_s > 0.0:
            e = m.band_mean_c - m.mean_c
            f = self.scan.dwell * np.exp(-cfg.dwell_gain_per_k_s * e * dt)
            f = f / f.sum()
            lo, hi = cfg.dwell_bounds
            for _ in range(3):  # clip and renormalise (converges in a few passes)
                f = np.clip(f, lo, hi)
                f = f / f.sum()
            self.scan.set_dwell(f)
        limits = self.limits()
        req = self.law.update(ControllerInput(m.time_s, m.mean_c, 0.0, reference_c), limits)
        value, side = limits.clip(req)
        self.request_w_per_m2 = float(req)
        self.saturation = side
        self.spot_radius_m = self.radius_for_fraction(value * self.area_m2 / self.p_t)
        return self.spot_radius_m

    def distance_for_radius_m(self, w_m: float) -> float:
        w0, zr = self.beam.waist_m, self.beam.rayleigh_range_m
        d = zr * math.sqrt(max((w_m / w0) ** 2 - 1.0, 0.0))
        return float(self.beam.tip_distance_for(d))

    def state(self) -> dict[str, float]:
        out = {k: float(v) for k, v in self.law.state().items()}
        out.update({f"dwell_{j}": float(f) for j, f in enumerate(self.scan.dwell)})
        return out
