"""The safety layer a surgeon would demand: an interlock that gates the laser off.

It watches what the system itself can know (the camera and the robot's measured pose), never
the twin's true temperature, and trips on the first of:

* ``over temperature``: the measured T_peak, extrapolated ``prediction_horizon_s`` ahead at its
  rate of rise over the last three frames, passes ``max_temperature_c`` (default 60 degC: 10 K
  above the study's target, below the ~60-70 degC at which proteins coagulate within seconds).
  The horizon (default 50 ms) covers what the camera's latency (15 ms), the frame period and the
  shutter add between a reading and the light going off; a reading 1 K under the limit trips
  only if it rises faster than 20 K/s, far above the study's 1.5 K/s ramp and its noise
  (the rate's SD is ~0.75 K/s at 30 mK NETD);
* ``no fresh frame``: no new frame has arrived for ``frame_timeout_s`` (default 0.1 s, ten frame
  periods at 100 fps, so single drops never trip it); a frame whose image is bit-for-bit the
  previous one is not fresh (a live microbolometer's noise never repeats; this check is only made
  when the camera has noise, ``stale_check``);
* ``spot off target``: the beam axis meets the tissue more than ``max_spot_offset_m`` (default
  1 mm) from the target, by the robot's measured pose;
* ``command outside workspace``: the robot had to clip a d_f command (the controller's commands
  are saturated to the reachable range before they are sent, so a clipped one means the command
  path is broken: stop before the arm goes where nobody asked).

A trip latches: the shutter closes (no light reaches the tissue from the next step on), the fibre
is retracted to the far end of the robot's range, and the event (time, reason, value) is logged
and reported with the trial.  Restarting needs a new trial (an operator's reset).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check

__all__ = ["SafetyConfig", "Interlock", "InterlockEvent"]


@dataclass(frozen=True)
class SafetyConfig:
    """Limits of the interlock (module docstring for the defaults' reasons)."""

    enabled: bool = True
    max_temperature_c: float = 60.0
    frame_timeout_s: float = 0.1
    max_spot_offset_m: float = 1.0e-3
    stale_check: bool = True
    prediction_horizon_s: float = 0.05

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            from lasertwin.exceptions import ParameterError

            raise ParameterError("enabled", self.enabled, "True or False")
        check.in_range("max_temperature_c", self.max_temperature_c, 20.0, 200.0, "degC")
        check.in_range("frame_timeout_s", self.frame_timeout_s, 0.0, 10.0, "s", lo_open=True)
        check.in_range("max_spot_offset_m", self.max_spot_offset_m, 0.0, 0.05, "m", lo_open=True)
        check.in_range("prediction_horizon_s", self.prediction_horizon_s, 0.0, 1.0, "s")


@dataclass(frozen=True)
class InterlockEvent:
    time_s: float
    reason: str
    value: float

    def as_dict(self) -> dict[str, Any]:
        return {"time_s": self.time_s, "reason": self.reason, "value": self.value}


class Interlock:
    """Latching interlock; :meth:`check` once per tick."""

    def __init__(self, config: SafetyConfig, check_stale: bool = True) -> None:
        self.config = config
        self.check_stale = check_stale and config.stale_check
        self.event: InterlockEvent | None = None
        self._last_fresh_s = 0.0
        self._last_image: np.ndarray | None = None
        self._history: deque[tuple[float, float]] = deque(maxlen=4)

    def kernel_state(self) -> tuple[float, np.ndarray, np.ndarray | None]:
        """(time of the last fresh frame [s], the T_peak history (n, 2) of (time [s], T [degC]),
        the last fresh image or None), for a compiled loop that continues this interlock."""
        return self._last_fresh_s, np.array(self._history, dtype=float).reshape(-1, 2), self._last_image

    @property
    def tripped(self) -> bool:
        return self.event is not None

    def is_fresh(self, frame: Any) -> bool:
        """False for a frame that repeats the previous image exactly (a frozen camera)."""
        if frame is None:
            return False
        if self.check_stale and self._last_image is not None and frame.image_c.shape == self._last_image.shape:
            if np.array_equal(frame.image_c, self._last_image):
                return False
        self._last_image = frame.image_c
        return True

    def trip(self, t_s: float, reason: str, value: float) -> InterlockEvent | None:
        """Trip now for an external ``reason`` (no-op if already tripped or disabled)."""
        if self.tripped or not self.config.enabled:
            return None
        self.event = InterlockEvent(t_s, reason, float(value))
        return self.event

    def check(self, t_s: float, fresh: bool, t_peak_c: float | None, spot_offset_m: float) -> InterlockEvent | None:
        """Update with this tick's observations; returns the event when it trips now."""
        if self.tripped or not self.config.enabled:
            return None
        c = self.config
        if fresh:
            self._last_fresh_s = t_s
        predicted = t_peak_c
        if t_peak_c is not None:
            self._history.append((t_s, t_peak_c))
            if len(self._history) == self._history.maxlen:
                (t_a, y_a), (t_b, y_b) = self._history[0], self._history[-1]
                predicted = t_peak_c + max(0.0, (y_b - y_a) / (t_b - t_a)) * c.prediction_horizon_s
        if predicted is not None and not predicted <= c.max_temperature_c:  # NaN trips too
            self.event = InterlockEvent(t_s, "over temperature", float(t_peak_c))
        elif t_s - self._last_fresh_s > c.frame_timeout_s:
            self.event = InterlockEvent(t_s, "no fresh frame", float(t_s - self._last_fresh_s))
        elif not spot_offset_m <= c.max_spot_offset_m:
            self.event = InterlockEvent(t_s, "spot off target", float(spot_offset_m))
        return self.event
