"""Concentric rings: the spot turns once round each ring in turn, then jumps back to the first.

The disc out to ``outer_s`` R is cut into ``n_rings`` equal annuli; ring i stands for annulus i
(between i / n and (i + 1) / n of outer_s R) and sits at its root-mean-square radius,
s_i = outer_s sqrt((i^2 + (i + 1)^2) / 2) / n, so that a spot blurred over the ring gives the
annulus's own second moment (at the centre a ring at the annulus's middle would be 20 % too hot
under a spot as wide as two annuli).  One period holds n equal slots; in slot i the spot turns
once round ring i at a uniform angular rate, after a blanked transfer (power 0, a straight move
from the previous ring's point at angle 0) that takes ``jump_fraction`` of the slot.  Every ring
gets the same time, so its power fraction is its annulus's area over the outermost's,
(2 i + 1) / (2 n - 1): a uniform dose per area.

A uniform-speed ring's time average is the angle average of the Gaussian about the centre,
radially symmetric, with a closed form (:func:`ring_average_irradiance`), which the tests check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import i0e

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .base import check_pattern_fields, cycle_phase

__all__ = ["RingsPattern", "ring_average_irradiance", "rms_ring_s"]


def rms_ring_s(n: int, outer_s: float = 1.0) -> np.ndarray:
    """The rings' radii as fractions of R: the root-mean-square radii of n equal annuli out to
    ``outer_s`` (module docstring)."""
    i = np.arange(n, dtype=float)
    return outer_s * np.sqrt((i * i + (i + 1.0) ** 2) / 2.0) / n


def ring_average_irradiance(r_m: Any, ring_radius_m: float, spot_radius_m: float, power_w: float) -> np.ndarray:
    """The time average [W/m^2] at radius ``r_m`` [m] of a Gaussian spot (1/e^2 radius w, power P)
    turning uniformly on a circle of radius rho: (2 P / (pi w^2)) exp(-2 (r^2 + rho^2) / w^2)
    I0(4 r rho / w^2) (the angle average of exp(x cos phi) is I0(x))."""
    r = np.asarray(r_m, dtype=float)
    w = float(spot_radius_m)
    x = 4.0 * r * ring_radius_m / (w * w)
    # exp(-2 (r - rho)^2 / w^2) * i0e(x) = exp(-2 (r^2 + rho^2) / w^2) I0(x), without overflow
    return 2.0 * power_w / (math.pi * w * w) * np.exp(-2.0 * (r - ring_radius_m) ** 2 / (w * w)) * i0e(x)


@dataclass(frozen=True)
class RingsPattern:
    """Concentric rings (module docstring).

    Attributes:
        radius_m: the disc's radius R [m].
        rate_hz: figures per second (every ring once) [Hz].
        n_rings: rings, one per equal annulus (1-32).
        outer_s: the outermost annulus's edge as a fraction of R, in (0, 1].
        jump_fraction: share of each ring's slot spent on the blanked transfer to it, in [0, 0.5).
    """

    radius_m: float = 5e-3
    rate_hz: float = 100.0
    n_rings: int = 5
    outer_s: float = 1.0
    jump_fraction: float = 0.1

    def __post_init__(self) -> None:
        check_pattern_fields(self.radius_m, self.rate_hz)
        n = check.integer("n_rings", self.n_rings, 1, "an integer in [1, 32]")
        if n > 32:
            raise ParameterError("n_rings", n, "an integer in [1, 32]")
        check.in_range("outer_s", self.outer_s, 0.0, 1.0, lo_open=True)
        check.in_range("jump_fraction", self.jump_fraction, 0.0, 0.5, hi_open=True)

    @property
    def ring_s(self) -> np.ndarray:
        """The rings' radii as fractions of R."""
        return rms_ring_s(self.n_rings, self.outer_s)

    @property
    def annulus_edges_m(self) -> np.ndarray:
        """The n + 1 edges of the annuli the rings stand for [m]."""
        return self.outer_s * self.radius_m * np.arange(self.n_rings + 1) / self.n_rings

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def radii_m(self) -> np.ndarray:
        return self.radius_m * np.asarray(self.ring_s)

    def _slot(self, t_s: Any) -> tuple[np.ndarray, np.ndarray]:
        """(ring index, phase within its slot in [0, 1))."""
        n = self.n_rings
        x = cycle_phase(t_s, self.rate_hz) * n
        i = np.minimum(np.floor(x).astype(int), n - 1)
        return i, x - i

    def offset_m(self, t_s: Any) -> np.ndarray:
        i, v = self._slot(t_s)
        rho = self.radii_m
        j = self.jump_fraction
        lit = v >= j
        ang = np.where(lit, 2.0 * math.pi * (v - j) / (1.0 - j), 0.0)
        # the transfer: a straight move from the previous ring's point at angle 0 to this one's
        prev = rho[(i - 1) % rho.size]
        r = np.where(lit, rho[i], prev + (rho[i] - prev) * (v / j if j > 0 else 1.0))
        return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=-1)

    def power_fraction(self, t_s: Any) -> np.ndarray:
        i, v = self._slot(t_s)
        return np.where(v >= self.jump_fraction, (2.0 * i + 1.0) / (2.0 * self.n_rings - 1.0), 0.0)
