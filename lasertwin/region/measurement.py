"""What the camera says about a region: pixel masks of the region, its annuli and the margin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError
from .geometry import Region

__all__ = ["RegionMeasurement", "RegionCamera"]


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


class RegionCamera:
    """Pixel masks of the region, its ring annuli and the margin in a fixed camera window."""

    def __init__(self, region: Region, band_edges: np.ndarray, plane_xy_m: np.ndarray, on_specimen: np.ndarray,
                 margin_m: float) -> None:
        x, y = plane_xy_m[..., 0], plane_xy_m[..., 1]
        s, _ = region.polar(x, y)
        self.inside = (s <= 1.0) & on_specimen
        if np.count_nonzero(self.inside) < 30:
            raise ParameterError("region", region.as_dict(), "a region the camera sees with >= 30 pixels")
        self.bands = [self.inside & (s >= lo) & (s < hi if i < len(band_edges) - 2 else s <= 1.0)
                      for i, (lo, hi) in enumerate(zip(band_edges[:-1], band_edges[1:]))]
        for i, b in enumerate(self.bands):
            if not b.any():
                raise ParameterError("region", region.as_dict(), f"a region whose ring annulus {i} holds pixels")
        self.beyond_margin = on_specimen & (region.distance_outside_m(x, y) > margin_m)

    def measure(self, image_c: np.ndarray, time_s: float) -> RegionMeasurement:
        v = image_c[self.inside]
        out = image_c[self.beyond_margin]
        return RegionMeasurement(
            time_s=float(time_s), mean_c=float(v.mean()), sd_c=float(v.std()), min_c=float(v.min()),
            max_c=float(v.max()), band_mean_c=np.array([float(image_c[b].mean()) for b in self.bands]),
            outside_margin_max_c=float(out.max()) if out.size else float("nan"),
        )
