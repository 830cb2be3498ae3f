"""A raster: fast sweeps along x at a constant speed, one line per sweep, the lines stepped in y.

A period holds ``lines`` sweeps, alternately left-to-right and right-to-left, over
[-overscan R, overscan R]; line j sits at y_j = R (-1 + (2 j + 1) / lines), and the step to the
next line is taken at the turnaround, beyond the disc.  The beam is blanked (power fraction 0)
wherever the spot's centre lies outside the disc (radius R) and lit (1) inside it: at a constant
sweep speed every lit point of a line gets the same dose per length, and evenly spaced lines make
the time-averaged dose per area uniform over the disc (to the scale of the lines' spacing).  The
overscan puts the turnaround, where a real mirror cannot follow the reference's reversal, where
the beam is off.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .base import check_pattern_fields, cycle_phase

__all__ = ["RasterPattern"]


@dataclass(frozen=True)
class RasterPattern:
    """A blanked raster over the disc (module docstring).

    Attributes:
        radius_m: the disc's radius R [m].
        rate_hz: whole rasters per second [Hz].
        lines: lines per raster (2-128; even, so that the raster ends where it began).
        overscan: the sweep's half-width as a multiple of R (1-2).
    """

    radius_m: float = 5e-3
    rate_hz: float = 50.0
    lines: int = 16
    overscan: float = 1.15

    def __post_init__(self) -> None:
        check_pattern_fields(self.radius_m, self.rate_hz)
        n = check.integer("lines", self.lines, 2, "an even integer in [2, 128]")
        if n > 128 or n % 2:
            raise ParameterError("lines", n, "an even integer in [2, 128]")
        check.in_range("overscan", self.overscan, 1.0, 2.0)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    def offset_m(self, t_s: Any) -> np.ndarray:
        n = self.lines
        x = cycle_phase(t_s, self.rate_hz) * n
        j = np.minimum(np.floor(x).astype(int), n - 1)
        v = x - j
        a = self.overscan * self.radius_m
        px = np.where(j % 2 == 0, -a + 2.0 * a * v, a - 2.0 * a * v)
        py = self.radius_m * (-1.0 + (2.0 * j + 1.0) / n)
        return np.stack([px, py], axis=-1)

    def power_fraction(self, t_s: Any) -> np.ndarray:
        p = self.offset_m(t_s)
        return (np.hypot(p[..., 0], p[..., 1]) <= self.radius_m).astype(float)
