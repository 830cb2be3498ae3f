"""What the camera says about a region: pixel masks of the region, its annuli and the margin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .geometry import Region

__all__ = ["RegionMeasurement", "RegionCamera", "RegionZones"]


@dataclass(frozen=True)
class RegionMeasurement:
    """What one camera frame says about the region: [degC] and the frame's exposure time [s]."""

    time_s: float
    mean_c: float
    sd_c: float
    min_c: float
    max_c: float
    band_mean_c: np.ndarray
    outside_margin_max_c: float
    zone_mean_c: np.ndarray | None = None


class RegionCamera:
    """Pixel masks of the region, its ring annuli and the margin in a fixed camera window."""

    def __init__(self, region: Region, band_edges: np.ndarray, plane_xy_m: np.ndarray, on_specimen: np.ndarray,
                 margin_m: float, zones: "RegionZones | None" = None) -> None:
        x, y = plane_xy_m[..., 0], plane_xy_m[..., 1]
        s, _ = region.polar(x, y)
        self.inside = (s <= 1.0) & on_specimen
        if np.count_nonzero(self.inside) < 30:
            raise ParameterError("region", region.as_dict(), "a region the camera sees with >= 30 pixels")
        self.zones = [self.inside & (s >= lo) & (s < hi if i < len(band_edges) - 2 else s <= 1.0)
                      for i, (lo, hi) in enumerate(zip(band_edges[:-1], band_edges[1:]))]
        for i, b in enumerate(self.zones):
            if not b.any():
                raise ParameterError("region", region.as_dict(), f"a region whose ring annulus {i} holds pixels")
        self.beyond_margin = on_specimen & (region.distance_outside_m(x, y) > margin_m)
        #: (n_zones, n_pixels) averaging weights of the planner's zones, or None
        self.zone_weights = None
        if zones is not None:
            m = zones.masks(x, y) & on_specimen[None]
            if np.any(m.reshape(zones.n_zones, -1).sum(axis=1) < 3):
                raise ParameterError("zones", zones.n_zones, "zones that each hold >= 3 camera pixels")
            self.zone_weights = zones.weights(x[on_specimen], y[on_specimen])
            self._on = on_specimen

    def measure(self, image_c: np.ndarray, time_s: float) -> RegionMeasurement:
        v = image_c[self.inside]
        out = image_c[self.beyond_margin]
        return RegionMeasurement(
            time_s=float(time_s), mean_c=float(v.mean()), sd_c=float(v.std()), min_c=float(v.min()),
            max_c=float(v.max()), band_mean_c=np.array([float(image_c[b].mean()) for b in self.zones]),
            outside_margin_max_c=float(out.max()) if out.size else float("nan"),
            zone_mean_c=None if self.zone_weights is None else self.zone_weights @ image_c[self._on],
        )


class RegionZones:
    """Annuli of a region and of the surface around it, for band means of a surface map.

    Inside: ``n_inside`` annuli equal in s = distance / R(theta) (0 to 1).  Outside: bands of the
    distance to the region between ``outside_edges_m`` [m].  A band mean is what both the
    planner's model and the camera report, so the two can be compared band by band.

    Args:
        region: the region.
        n_inside: number of inside annuli (1-20).
        outside_edges_m: increasing distances from the boundary [m], first 0.
        margin_m: bands starting at or beyond this distance count as "beyond the margin".
    """

    def __init__(self, region: Region, n_inside: int = 5, outside_edges_m: tuple[float, ...] = (0.0, 1e-3, 2e-3, 3e-3, 4.5e-3),
                 margin_m: float = 2e-3) -> None:
        if isinstance(n_inside, bool) or not isinstance(n_inside, (int, np.integer)) or not 1 <= n_inside <= 20:
            raise ParameterError("n_inside", n_inside, "an integer in [1, 20]")
        e = check.array("outside_edges_m", outside_edges_m, (None,), min_value=0.0, unit="m")
        if e.size < 2 or e[0] != 0.0 or np.any(np.diff(e) <= 0):
            raise ParameterError("outside_edges_m", list(outside_edges_m), "increasing distances from 0 [m], at least two")
        self.region = region
        self.s_edges = np.linspace(0.0, 1.0, int(n_inside) + 1)
        self.outside_edges_m = e
        self.n_inside = int(n_inside)
        self.n_zones = self.n_inside + e.size - 1
        self.margin_m = float(check.non_negative("margin_m", margin_m, "m"))
        #: per band: True inside the region
        self.inside = np.arange(self.n_zones) < self.n_inside
        #: each inside band's share of the region's area: the region is star-shaped about its
        #: centroid, so the part with s <= S has S^2 of its area
        self.inside_area_fraction = np.diff(self.s_edges**2)
        #: per band: True if the band lies wholly beyond the margin
        self.beyond_margin = np.concatenate([np.zeros(self.n_inside, bool), e[:-1] >= self.margin_m - 1e-12])

    def masks(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """(n_zones, *x.shape) boolean masks of the points (x, y) [m] in each band."""
        s, _ = self.region.polar(x_m, y_m)
        d = self.region.distance_outside_m(x_m, y_m)
        out = []
        for i in range(self.n_inside):
            lo, hi = self.s_edges[i], self.s_edges[i + 1]
            out.append((s >= lo) & ((s < hi) if i < self.n_inside - 1 else (s <= 1.0)))
        e = self.outside_edges_m
        for i in range(e.size - 1):
            out.append((d > e[i]) & (d <= e[i + 1]) & (s > 1.0))
        return np.array(out)

    def weights(self, x_m: np.ndarray, y_m: np.ndarray, area_m2: np.ndarray | None = None) -> np.ndarray:
        """(n_zones, n_points) averaging weights (rows sum to 1) of the points (x, y), optionally
        weighted by each point's area [m^2]; a band without points raises ParameterError."""
        m = self.masks(x_m, y_m).reshape(self.n_zones, -1).astype(float)
        if area_m2 is not None:
            m = m * np.asarray(area_m2, dtype=float).reshape(1, -1)
        tot = m.sum(axis=1)
        if np.any(tot <= 0):
            raise ParameterError("bands", int(np.argmin(tot)), "bands that each hold at least one point")
        return m / tot[:, None]
