"""Laser power as an actuator: the laser's output limits and slew rate.

The paper's laser is a Sharplan 30C (Lumenis), a surgical CO2 laser whose model name gives its
rated output, 30 W; the twin's beam otherwise carries the lab's later setup's 0.88 W.  A surgical
CO2 laser sets its output power electronically (the 30C's power is set in steps on its panel;
its discharge follows a current change within milliseconds), but nothing documents how fast the
30C's output follows a *remote* command, so the slew rate here is an assumption, chosen
conservatively slow: 300 W/s, the full 0-30 W in 100 ms, still fast enough to change the power
within one 60 ms transfer between two scan rings by 18 W.  Sources: docs/parameters.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import _validate as check
from ..exceptions import ParameterError

__all__ = ["SHARPLAN_30C_RATED_W", "LaserConfig", "PowerActuator"]

#: Rated output of the paper's laser, a Sharplan 30C [W].
SHARPLAN_30C_RATED_W = 30.0


@dataclass(frozen=True)
class LaserConfig:
    """Output limits and slew rate of the laser.

    Attributes:
        max_power_w: highest output power [W] (default the Sharplan 30C's rated 30 W).
        min_power_w: lowest output power while the shutter is open [W] (0: the laser may idle).
        slew_w_per_s: fastest change of the output power [W/s] (an assumption: module docstring).
    """

    max_power_w: float = SHARPLAN_30C_RATED_W
    min_power_w: float = 0.0
    slew_w_per_s: float = 300.0

    def __post_init__(self) -> None:
        hi = check.in_range("max_power_w", self.max_power_w, 0.0, 200.0, "W", lo_open=True)
        lo = check.in_range("min_power_w", self.min_power_w, 0.0, 200.0, "W")
        if not lo < hi:
            raise ParameterError("min_power_w", lo, f"[0, max_power_w = {hi:g}) W")
        check.in_range("slew_w_per_s", self.slew_w_per_s, 0.0, 1e6, "W/s", lo_open=True)


class PowerActuator:
    """The laser's output: a requested power clipped to the limits and rate-limited.

    Args:
        config: the limits.
        initial_power_w: output at the start [W] (clipped to the limits).
    """

    def __init__(self, config: LaserConfig, initial_power_w: float = 0.0) -> None:
        self.config = config
        self.power_w = min(max(float(initial_power_w), config.min_power_w), config.max_power_w)

    def step(self, requested_power_w: float, dt_s: float) -> float:
        """Move the output toward ``requested_power_w`` [W] for ``dt_s`` [s]; returns the new output [W]."""
        c = self.config
        want = min(max(float(requested_power_w), c.min_power_w), c.max_power_w)
        dp = c.slew_w_per_s * float(dt_s)
        self.power_w = min(max(want, self.power_w - dp), self.power_w + dp)
        return self.power_w
