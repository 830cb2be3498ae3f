"""An Archimedean spiral, out from the centre to the rim and back along the same curve.

The phase u = triangle(t rate) runs 0 -> 1 -> 0 over a period; the spot sits at radius
r = R sqrt(u) and angle theta = 2 pi N sqrt(u), so r = R theta / (2 pi N): an Archimedean spiral
of N turns, its arms R / N apart.  The area inside the spot's radius, pi r^2 = pi R^2 u, grows
uniformly in time, so at a constant power (power fraction 1) the time-averaged dose per area is
uniform over the disc (to the scale of the arms' spacing), which the tests check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from .base import check_pattern_fields, cycle_phase, triangle

__all__ = ["SpiralPattern"]


@dataclass(frozen=True)
class SpiralPattern:
    """An out-and-back Archimedean spiral (module docstring).

    Attributes:
        radius_m: the outermost radius R [m].
        rate_hz: figures (out and back) per second [Hz].
        turns: the spiral's turns N from the centre to the rim (1-64).
    """

    radius_m: float = 5e-3
    rate_hz: float = 100.0
    turns: float = 6.0

    def __post_init__(self) -> None:
        check_pattern_fields(self.radius_m, self.rate_hz)
        check.in_range("turns", self.turns, 1.0, 64.0)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    def offset_m(self, t_s: Any) -> np.ndarray:
        q = np.sqrt(triangle(cycle_phase(t_s, self.rate_hz)))
        r = self.radius_m * q
        th = 2.0 * math.pi * self.turns * q
        return np.stack([r * np.cos(th), r * np.sin(th)], axis=-1)

    def power_fraction(self, t_s: Any) -> np.ndarray:
        return np.ones(np.shape(np.asarray(t_s, dtype=float)))
