"""A Lissajous figure: x = A sin(2 pi a rate t + pi / 2), y = A sin(2 pi b rate t), a and b coprime.

The figure closes after one period 1 / rate.  A sinusoid spends its time mostly near its turning
points: over many turns its dwell density is the arcsine law 1 / (pi sqrt(A^2 - x^2)), and for
coprime a, b the two axes' dwells are independent in the limit, so the figure's density over the
square is the product.  The power fraction undoes it, (1 - x^2 / A^2)^(1/2) (1 - y^2 / A^2)^(1/2)
inside the disc (radius R <= A) and 0 beyond it, which makes the time-averaged dose per area
uniform over the disc as the figure fills (the tests check the residual for the default a, b).
A = overscan R keeps the power fraction at the rim above 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .base import check_pattern_fields

__all__ = ["LissajousPattern"]


@dataclass(frozen=True)
class LissajousPattern:
    """A power-modulated Lissajous figure over the disc (module docstring).

    Attributes:
        radius_m: the disc's radius R [m].
        rate_hz: whole figures per second [Hz].
        a, b: the x and y axes' turns per figure (coprime integers, 1-200).
        overscan: the amplitude A as a multiple of R (1.05-2).
    """

    radius_m: float = 5e-3
    rate_hz: float = 10.0
    a: int = 19
    b: int = 20
    overscan: float = 1.25

    def __post_init__(self) -> None:
        check_pattern_fields(self.radius_m, self.rate_hz)
        a = check.integer("a", self.a, 1)
        b = check.integer("b", self.b, 1)
        if a > 200 or b > 200 or math.gcd(a, b) != 1:
            raise ParameterError("(a, b)", (a, b), "coprime integers in [1, 200]")
        check.in_range("overscan", self.overscan, 1.05, 2.0)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    def offset_m(self, t_s: Any) -> np.ndarray:
        ph = 2.0 * math.pi * self.rate_hz * np.asarray(t_s, dtype=float)
        amp = self.overscan * self.radius_m
        return np.stack([amp * np.sin(self.a * ph + 0.5 * math.pi), amp * np.sin(self.b * ph)], axis=-1)

    def power_fraction(self, t_s: Any) -> np.ndarray:
        p = self.offset_m(t_s)
        amp = self.overscan * self.radius_m
        ux = np.clip(1.0 - (p[..., 0] / amp) ** 2, 0.0, 1.0)
        uy = np.clip(1.0 - (p[..., 1] / amp) ** 2, 0.0, 1.0)
        inside = np.hypot(p[..., 0], p[..., 1]) <= self.radius_m
        return np.where(inside, np.sqrt(ux * uy), 0.0)
