"""The laser source: its limits (:class:`LaserConfig`) and its output now (:class:`LaserSource`).

A task may command the source's output power (the region task does; the spot task keeps the
beam's nominal power and moves only d_f).  The source then moves towards the request at no more
than ``slew_w_per_s`` per second and never above ``max_power_w``; both benches step it the same
way, once per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["LaserConfig", "LaserSource"]


@dataclass(frozen=True)
class LaserConfig:
    """The laser source's limits, for tasks that command its output power.

    Attributes:
        max_power_w: highest output power [W]; the paper's Sharplan 30C is rated to 30 W.
        slew_w_per_s: fastest change of the output power [W/s] (inf: a step within one frame).
    """

    max_power_w: float = 30.0
    slew_w_per_s: float = math.inf

    def __post_init__(self) -> None:
        check.in_range("max_power_w", self.max_power_w, 0.0, 200.0, "W", lo_open=True)
        s = self.slew_w_per_s
        if isinstance(s, bool) or not isinstance(s, (int, float)) or math.isnan(s) or s <= 0.0:
            raise ParameterError("slew_w_per_s", s, "a rate > 0 [W/s] (inf: no limit)")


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
