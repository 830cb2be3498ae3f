"""I_peak -> d_f: Eq. 2 inverted with the twin's beam, saturated to the robot's reach.

A controller in the paper's form asks for a peak intensity; the robot can only set the distance
d_f between the fibre tip and the tissue.  :class:`FocusMap` is that conversion, and its
:attr:`FocusMap.limits` are the intensities the reachable d_f range can give (the controller's
anti-windup needs them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .beam import GaussianBeam

__all__ = ["FocusMap", "IntensityLimits"]


@dataclass(frozen=True)
class IntensityLimits:
    """Intensities the optics and robot can deliver, in [W/m^2] (lowest at the largest d_f)."""

    low_w_per_m2: float
    high_w_per_m2: float

    def __post_init__(self) -> None:
        lo = check.non_negative("low_w_per_m2", self.low_w_per_m2, "W/m^2")
        hi = check.positive("high_w_per_m2", self.high_w_per_m2, "W/m^2")
        if hi <= lo:
            raise ParameterError("high_w_per_m2", hi, f"> low_w_per_m2 = {lo:g} W/m^2")

    def clip(self, value_w_per_m2: float) -> tuple[float, int]:
        """(clipped value, saturation side: -1 low, 0 none, +1 high)."""
        if value_w_per_m2 > self.high_w_per_m2:
            return self.high_w_per_m2, 1
        if not value_w_per_m2 >= self.low_w_per_m2:  # also catches NaN
            return self.low_w_per_m2, -1
        return float(value_w_per_m2), 0


class FocusMap:
    """I_peak -> d_f through Eq. 2 with the twin's beam, saturated to the robot's reach.

    The beam is fibre-delivered by default (waist at the tip), so d_f is the tip-to-tissue distance.

    Args:
        beam: the beam (power, waist, wavelength).
        focus_range_m: the robot's reachable d_f range (lo, hi) [m].
    """

    def __init__(self, beam: GaussianBeam, focus_range_m: tuple[float, float]) -> None:
        lo, hi = focus_range_m
        self.beam = beam
        self.range_m = (float(lo), float(hi))
        self._i_max = beam.focus_peak_intensity_w_per_m2
        self._z_r = beam.rayleigh_range_m
        self.limits = IntensityLimits(
            beam.peak_intensity_w_per_m2(self.range_m[1]), beam.peak_intensity_w_per_m2(self.range_m[0])
        )

    def distance_m(self, intensity_w_per_m2: float) -> tuple[float, int]:
        """(d_f in [m] within range, saturation side: +1 wanted more light than the closest d_f
        gives, -1 wanted less than the farthest gives, 0 none)."""
        value, side = self.limits.clip(intensity_w_per_m2)
        if side > 0:
            return self.range_m[0], side
        if side < 0:
            return self.range_m[1], side
        # Eq. 2 inline (as GaussianBeam.distance_for_peak_intensity, without building its
        # FocusSetting); anything unusual goes through the beam's method and its checks.
        i_max = self._i_max
        if type(value) is float and 0.0 < value < i_max:
            d = self._z_r * math.sqrt(i_max / value - 1.0)
            if not math.isfinite(d):
                d = self.beam.distance_for_peak_intensity(value).distance_m  # raises
        else:
            d = self.beam.distance_for_peak_intensity(value).distance_m
        lo, hi = self.range_m
        return min(max(d, lo), hi), 0  # np.clip on a scalar, without the array machinery
