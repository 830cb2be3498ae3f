"""One circle: a spot offset from the aim, turning about it at a uniform angular rate, never blanked.

The spot's centre sits at ``ring_s`` R from the aim and turns once per period at a constant power
(power fraction 1).  Each mirror then draws a pure sine at the figure's rate, with no jump and no
corner: the only figure whose mirror content is its rate alone, so a second-order servo follows
it with an error that falls as (f / f_n)^2 and better (the rings circle n times per figure and
jump between rings; a raster or a spiral turns back at its ends).  Its time average is the ring's
closed form (:func:`lasertwin.control.region.patterns.rings.ring_average_irradiance`), radially
symmetric: under a spot of radius w >~ ring_s R it is flat over the middle of the disc, which is
what a wide spot buys.

It is one zone (the whole disc, ``annulus_edges_m``): the planner sets its one power, and the
radial shape is the spot radius's and ``ring_s``'s, chosen among the candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from .base import check_pattern_fields, cycle_phase

__all__ = ["CirclePattern"]


@dataclass(frozen=True)
class CirclePattern:
    """An offset spot turning about the aim (module docstring).

    Attributes:
        radius_m: the disc's radius R [m].
        rate_hz: turns per second [Hz].
        ring_s: the circle's radius as a fraction of R, in [0, 1].
    """

    radius_m: float = 5e-3
    rate_hz: float = 100.0
    ring_s: float = 0.5

    def __post_init__(self) -> None:
        check_pattern_fields(self.radius_m, self.rate_hz)
        check.in_range("ring_s", self.ring_s, 0.0, 1.0)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def annulus_edges_m(self) -> np.ndarray:
        """One zone: the whole disc [m]."""
        return np.array([0.0, self.radius_m])

    def offset_m(self, t_s: Any) -> np.ndarray:
        ang = 2.0 * math.pi * cycle_phase(t_s, self.rate_hz)
        rho = self.ring_s * self.radius_m
        return np.stack([rho * np.cos(ang), rho * np.sin(ang)], axis=-1)

    def power_fraction(self, t_s: Any) -> np.ndarray:
        return np.ones(np.shape(np.asarray(t_s, dtype=float)))
