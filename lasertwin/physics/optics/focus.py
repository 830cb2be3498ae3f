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
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError
from .beam import GaussianBeam

__all__ = ["FocusMap", "IntensityLimits", "saturation_side", "distance_for_intensity"]


@law
def saturation_side(value_w_per_m2: float, low_w_per_m2: float, high_w_per_m2: float) -> int:
    """Which side of [low, high] an intensity request lies on [W/m^2]: +1 above, -1 below (NaN
    too: it cannot be given), 0 inside."""
    if value_w_per_m2 > high_w_per_m2:
        return 1
    if not value_w_per_m2 >= low_w_per_m2:
        return -1
    return 0


@law
def distance_for_intensity(intensity_w_per_m2: float, focus_peak_w_per_m2: float, rayleigh_range_m: float,
                           low_m: float, high_m: float, low_w_per_m2: float, high_w_per_m2: float) -> tuple[float, int]:
    """Eq. 2 inverted: the d_f [m] at which a fibre-delivered beam (waist at the tip) of focus
    peak intensity ``focus_peak_w_per_m2`` and Rayleigh range ``rayleigh_range_m`` gives the peak
    intensity asked, I(d) = I_0 / (1 + (d / z_R)^2), within the reachable [low_m, high_m].

    A request the reach cannot give saturates: above ``high_w_per_m2`` (what ``low_m`` gives) the
    closest d_f, below ``low_w_per_m2`` the farthest.  Returns (d_f [m], saturation side as
    :func:`saturation_side`)."""
    side = saturation_side(intensity_w_per_m2, low_w_per_m2, high_w_per_m2)
    if side > 0:
        return low_m, side
    if side < 0:
        return high_m, side
    d = rayleigh_range_m * math.sqrt(focus_peak_w_per_m2 / intensity_w_per_m2 - 1.0)
    return min(max(d, low_m), high_m), 0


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
        side = saturation_side(value_w_per_m2, self.low_w_per_m2, self.high_w_per_m2)
        if side > 0:
            return self.high_w_per_m2, 1
        if side < 0:
            return self.low_w_per_m2, -1
        return float(value_w_per_m2), 0


class FocusMap:
    """I_peak -> d_f through Eq. 2 with the twin's beam, saturated to the robot's reach.

    The beam is fibre-delivered by default (waist at the tip), so d_f is the tip-to-tissue distance.
    For a free beam from a focusing handpiece (``beam.focal_distance_m`` f > 0) Eq. 2 gives d_f
    from the focal point, on the branch beyond it (the tissue at or past the focus), and the
    command the robot receives is the tip distance d_f + f: the reachable d_f are
    :attr:`waist_range_m` = (max(lo - f, 0), hi - f).

    Args:
        beam: the beam (power, waist, wavelength, focal distance).
        focus_range_m: the robot's reachable tip-to-tissue range (lo, hi) [m].
    """

    def __init__(self, beam: GaussianBeam, focus_range_m: tuple[float, float]) -> None:
        lo, hi = focus_range_m
        self.beam = beam
        self.range_m = (float(lo), float(hi))
        f = beam.focal_distance_m
        if not hi - f > 0.0:
            raise ParameterError("beam.focal_distance_m", f, f"< the robot's reach {hi:g} m",
                                 "the arm cannot put the tissue beyond the focal point")
        self.focal_distance_m = f
        #: [m] the reachable distances from the waist (the fibre's: the tip range itself)
        self.waist_range_m = (max(self.range_m[0] - f, 0.0), self.range_m[1] - f)
        self._i_max = beam.focus_peak_intensity_w_per_m2
        self._z_r = beam.rayleigh_range_m
        self.limits = IntensityLimits(
            beam.peak_intensity_w_per_m2(self.waist_range_m[1]), beam.peak_intensity_w_per_m2(self.waist_range_m[0])
        )

    def distance_m(self, intensity_w_per_m2: float) -> tuple[float, int]:
        """(the robot's command: d_f within :attr:`waist_range_m` plus the focal distance, i.e. the
        tip-to-tissue distance [m]; saturation side: +1 wanted more light than the closest d_f
        gives, -1 wanted less than the farthest gives, 0 none)."""
        lim = self.limits
        lo, hi = self.waist_range_m
        f = self.focal_distance_m
        value = float(intensity_w_per_m2)
        if saturation_side(value, lim.low_w_per_m2, lim.high_w_per_m2) == 0 and not 0.0 < value < self._i_max:
            # outside what the law inverts: the beam's method and its checks (it raises)
            d = self.beam.distance_for_peak_intensity(value).distance_m
            return min(max(d, lo), hi) + f, 0
        d, side = distance_for_intensity(value, self._i_max, self._z_r, lo, hi, lim.low_w_per_m2, lim.high_w_per_m2)
        return d + f, side
