"""Fluctuating air over the specimen: the top face's convective coefficient as a random process
(:class:`AirConfig`, the Ornstein-Uhlenbeck law :func:`ou_step` and the seeded series
:class:`AirProcess`).

Why and how large
-----------------
Room air and a fume extractor's draught are turbulent: indoor air moves at 0.05-0.4 m/s with a
turbulence intensity Tu = sigma_U / U of 10-60 % (Fanger, Melikov, Hanzawa & Ring 1988, Energy
and Buildings 12:21-39, whose subjects sat in flows of Tu < 12 %, 20-35 % and > 55 %), its
energy below ~1 Hz (Hanzawa, Melikov & Fanger 1987, ASHRAE Trans. 93(1):524).  Forced laminar
convection over a plate goes as h ~ U^(1/2) (Nu = 0.664 Re^(1/2) Pr^(1/3), Incropera et al., Eq.
7.30), so sigma_h / h = Tu / 2: a convective h of 10-25 W/(m^2 K) at Tu 10-60 % fluctuates by
0.5-7.5 W/(m^2 K) RMS.  The default of an enabled process, 2 W/(m^2 K) RMS with a 1 s time scale,
is a draught of Tu ~ 30 % on h ~ 15; docs/parameters.md gives the prior ranges.

The law
-------
dh is an Ornstein-Uhlenbeck process of RMS sigma and correlation time tau, stepped with its exact
discretisation over a tick dt: dh_{k+1} = a dh_k + sigma sqrt(1 - a^2) xi_k, a = exp(-dt/tau), xi
standard normal; dh_0 = sigma xi_0 (the stationary start).  Its autocorrelation is exp(-|lag|/tau)
for any dt.  The solvers' h is baked into their modes, so the fluctuation acts as an explicit
surface flux -dh(t) (T_s - T_air) on the top layer, and it also moves the evaporative sink's h.
The draws come from their own stream, ``numpy.random.default_rng([seed, 4])`` of the bench's
seed, so switching the process on changes no other draw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError

__all__ = ["AIR_STREAM", "AirConfig", "ou_step", "AirProcess"]

#: The second word of the air process's seed: ``default_rng([seed, AIR_STREAM])``.
AIR_STREAM = 4
_CHUNK = 1024


@dataclass(frozen=True)
class AirConfig:
    """The fluctuation of the top face's convective coefficient.

    Attributes:
        h_rms_w_per_m2_k: RMS sigma of dh [W/(m^2 K)], in [0, 50] (0: off, today's numbers).
        time_scale_s: correlation time tau [s], in [0.01, 100].
        air_temperature_c: the air the fluctuating flux exchanges with [degC] (None: the
            solver's ambient temperature).
    """

    h_rms_w_per_m2_k: float = 0.0
    time_scale_s: float = 1.0
    air_temperature_c: float | None = None

    def __post_init__(self) -> None:
        check.in_range("air.h_rms_w_per_m2_k", self.h_rms_w_per_m2_k, 0.0, 50.0, "W/(m^2 K)")
        check.in_range("air.time_scale_s", self.time_scale_s, 0.01, 100.0, "s")
        if self.air_temperature_c is not None:
            check.in_range("air.air_temperature_c", self.air_temperature_c, -20.0, 60.0, "degC")

    @property
    def active(self) -> bool:
        return self.h_rms_w_per_m2_k > 0.0


@law
def ou_step(x, decay, spread, xi):
    """One exact Ornstein-Uhlenbeck step: decay x + spread xi (decay = exp(-dt/tau), spread =
    sigma sqrt(1 - decay^2), xi standard normal)."""
    return decay * x + spread * xi


class AirProcess:
    """The seeded series dh_k [W/(m^2 K)] of one trial, tick k held over [k dt, (k+1) dt).

    Draws are made in chunks as the series is read, from ``rng`` alone, so the k-th value is the
    same however the series is read (by the Python bench tick by tick, or by a compiled loop
    that takes the first n at once).

    Args:
        config: the process (an active one).
        dt_s: the tick [s].
        rng: the generator every draw comes from (``default_rng([seed, AIR_STREAM])``).
    """

    def __init__(self, config: AirConfig, dt_s: float, rng: np.random.Generator) -> None:
        if not isinstance(config, AirConfig):
            raise ParameterError("config", config, "a lasertwin.physics.air.AirConfig")
        if not isinstance(rng, np.random.Generator):
            raise ParameterError("rng", rng, "a numpy.random.Generator")
        dt = check.positive("dt_s", dt_s, "s")
        self.config = config
        sigma = config.h_rms_w_per_m2_k
        self.decay = math.exp(-dt / config.time_scale_s)
        self.spread = sigma * math.sqrt(-math.expm1(-2.0 * dt / config.time_scale_s))
        self._rng = rng
        self._values = np.empty(0)
        self._sigma = sigma

    def _extend(self, n: int) -> None:
        while self._values.size < n:
            xi = self._rng.standard_normal(_CHUNK)
            out = np.empty(_CHUNK)
            x = self._sigma * xi[0] if self._values.size == 0 else ou_step(self._values[-1], self.decay, self.spread, xi[0])
            out[0] = x
            for i in range(1, _CHUNK):
                x = ou_step(x, self.decay, self.spread, xi[i])
                out[i] = x
            self._values = np.concatenate([self._values, out])

    def value(self, k: int) -> float:
        """dh at tick ``k`` (>= 0) [W/(m^2 K)]."""
        if k >= self._values.size:
            self._extend(k + 1)
        return float(self._values[k])

    def series(self, n: int) -> np.ndarray:
        """The first ``n`` values (a copy) [W/(m^2 K)]."""
        n = check.integer("n", n, 0)
        self._extend(n)
        return self._values[:n].copy()
