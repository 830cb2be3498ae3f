"""The laser source: its limits (:class:`LaserConfig`) and its output now (:class:`LaserSource`).

A task may command the source's output power (the region task does; the spot task keeps the
beam's nominal power and moves only d_f).  The source then moves towards the request at no more
than ``slew_w_per_s`` per second and never above ``max_power_w``; both benches step it the same
way, once per frame.

The output also fluctuates about what is asked (:class:`PowerNoise`): a fast Ornstein-Uhlenbeck
process of the relative power (``power_noise_fraction`` RMS, correlation time
``power_noise_time_s``) plus a slow one (``power_wander_fraction``, ``power_wander_time_s``), both
off by default.  Each is stepped with the exact OU recursion x' = a x + sigma sqrt(1 - a^2) z,
a = exp(-dt / tau), from a stationary start, so its variance is sigma^2 and its correlation
exp(-|lag| / tau) at any tick, and E[1 + x] = 1: the noise leaves the mean delivered energy as
it is (docs/parameters.md for the figures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError

__all__ = ["LaserConfig", "LaserSource", "PowerNoise", "ou_step", "noise_scale"]


@law
def ou_step(x: float, decay: float, sigma: float, z: float) -> float:
    """One exact step of an Ornstein-Uhlenbeck process of stationary SD ``sigma``: x' = decay x +
    sigma sqrt(1 - decay^2) z, with ``decay`` = exp(-dt / tau) and ``z`` a standard normal draw."""
    return decay * x + sigma * math.sqrt(1.0 - decay * decay) * z


@law
def noise_scale(fast: float, slow: float) -> float:
    """The output as a fraction of what is asked under relative fluctuations ``fast`` and ``slow``
    (never below 0)."""
    return max(0.0, 1.0 + fast + slow)


@dataclass(frozen=True)
class LaserConfig:
    """The laser source's limits, for tasks that command its output power.

    Attributes:
        max_power_w: highest output power [W]; the paper's Sharplan 30C is rated to 30 W.
        slew_w_per_s: fastest change of the output power [W/s] (inf: a step within one frame).
        power_noise_fraction: RMS of the fast relative fluctuation of the output (0: none).
        power_noise_time_s: its correlation time [s].
        power_wander_fraction: RMS of the slow relative wander of the output (0: none).
        power_wander_time_s: its correlation time [s].
    """

    max_power_w: float = 30.0
    slew_w_per_s: float = math.inf
    power_noise_fraction: float = 0.0
    power_noise_time_s: float = 1.0
    power_wander_fraction: float = 0.0
    power_wander_time_s: float = 30.0

    def __post_init__(self) -> None:
        check.in_range("max_power_w", self.max_power_w, 0.0, 200.0, "W", lo_open=True)
        s = self.slew_w_per_s
        if isinstance(s, bool) or not isinstance(s, (int, float)) or math.isnan(s) or s <= 0.0:
            raise ParameterError("slew_w_per_s", s, "a rate > 0 [W/s] (inf: no limit)")
        for name in ("power_noise_fraction", "power_wander_fraction"):
            object.__setattr__(self, name, check.in_range(name, getattr(self, name), 0.0, 0.2))
        for name in ("power_noise_time_s", "power_wander_time_s"):
            object.__setattr__(self, name, check.in_range(name, getattr(self, name), 1e-3, 3600.0, "s"))

    @property
    def noisy(self) -> bool:
        """Whether the output fluctuates (either process on)."""
        return self.power_noise_fraction > 0.0 or self.power_wander_fraction > 0.0


class LaserSource:
    """The source's output power [W], slewed towards what a task requests.

    Args:
        config: the limits.
        power_w: the output at the start [W] (the beam's nominal power).
    """

    def __init__(self, config: LaserConfig, power_w: float) -> None:
        self.config = config
        self.power_w = float(power_w)

    def slew(self, requested_w: float, dt_s: float) -> float:
        """The output [W] after ``dt_s`` [s] of slewing towards ``requested_w`` [W] (capped at
        ``max_power_w``), which also becomes :attr:`power_w`."""
        lim = self.config
        want = min(requested_w, lim.max_power_w)
        step = lim.slew_w_per_s * dt_s
        self.power_w = min(max(want, self.power_w - step), self.power_w + step)
        return self.power_w


class PowerNoise:
    """The source's relative output fluctuation, one value per tick (module docstring).

    Both processes start from a stationary draw and step once per tick of ``dt_s``, whether the
    shutter is open or not (the tube fluctuates either way); each draws one standard normal a
    step, the fast process first, and only while it is on, so a run without noise draws nothing.

    Args:
        config: the source's settings.
        dt_s: one tick [s].
        rng: the stream of the draws (the benches pass ``default_rng([seed, 3])``).
    """

    def __init__(self, config: LaserConfig, dt_s: float, rng: np.random.Generator) -> None:
        self.config = config
        dt = check.positive("dt_s", dt_s, "s")
        self.rng = rng
        self._sig = (config.power_noise_fraction, config.power_wander_fraction)
        self._decay = (math.exp(-dt / config.power_noise_time_s), math.exp(-dt / config.power_wander_time_s))
        self.fast = float(rng.standard_normal()) * self._sig[0] if self._sig[0] > 0.0 else 0.0
        self.slow = float(rng.standard_normal()) * self._sig[1] if self._sig[1] > 0.0 else 0.0

    def step(self) -> float:
        """Advance one tick; the output's scale (:func:`noise_scale`) at the tick's end."""
        rng = self.rng
        if self._sig[0] > 0.0:
            self.fast = ou_step(self.fast, self._decay[0], self._sig[0], float(rng.standard_normal()))
        if self._sig[1] > 0.0:
            self.slow = ou_step(self.slow, self._decay[1], self._sig[1], float(rng.standard_normal()))
        return noise_scale(self.fast, self.slow)

    def series(self, n: int) -> np.ndarray:
        """The scales of the next ``n`` ticks, as ``n`` calls of :meth:`step` give them (for a loop
        that runs its ticks elsewhere)."""
        return np.array([self.step() for _ in range(n)])
