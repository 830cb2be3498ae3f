"""The safety layer a surgeon would demand: an interlock that gates the laser off.

It watches what the system itself can know (the camera and the robot's measured pose), never
the twin's true temperature, and trips on the first of:

* ``over temperature``: the watched reading, extrapolated ``prediction_horizon_s`` ahead at its
  rate of rise over the last three frames, passes ``max_temperature_c`` (default 60 degC: 10 K
  above the study's target, below the ~60-70 degC at which proteins coagulate within seconds).
  The reading is chosen by ``watch``: ``"spot"`` (the default) is the task's T_peak, the fit at
  the aim point, which is the hottest point only while the beam stands there (the spot task);
  ``"hottest"`` is the hottest specimen pixel of the whole frame (:func:`hottest_pixel_c`), which
  follows a beam that moves (the region task) or a hot spot away from the aim.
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

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from lasertwin.common import validate as check
from lasertwin.common.jit import law

__all__ = ["REASONS", "HISTORY_FRAMES", "WATCHES", "SafetyConfig", "Interlock", "InterlockEvent", "interlock_check",
           "repeats_image", "hottest_pixel_c"]

#: Why the interlock trips; a law reports reason ``REASONS[code - 1]`` as ``code`` (0: no trip).
REASONS = ("over temperature", "no fresh frame", "spot off target", "command outside workspace")
#: T_peak readings the over-temperature prediction spans (its rate over the last three frames).
HISTORY_FRAMES = 4
#: What the over-temperature rule reads (module docstring): the task's T_peak at the aim, or the
#: hottest specimen pixel of the frame.
WATCHES = ("spot", "hottest")


@law
def interlock_check(enabled: bool, max_temperature_c: float, frame_timeout_s: float, prediction_horizon_s: float,
                    max_spot_offset_m: float, history: np.ndarray, history_n: int, last_fresh_s: float, t_s: float,
                    fresh: bool, t_peak_c: float, has_reading: bool, spot_offset_m: float) -> tuple[int, float, int, float]:
    """The interlock's rules for one tick (module docstring), first match wins: over temperature
    (the reading ``t_peak_c`` [degC], when ``has_reading``, extrapolated ``prediction_horizon_s``
    ahead at its rate of rise since the oldest of the last :data:`HISTORY_FRAMES` readings, not
    <= ``max_temperature_c``: NaN trips), no fresh frame for more than ``frame_timeout_s``, spot
    more than ``max_spot_offset_m`` off target.

    ``history`` ((HISTORY_FRAMES, 2): time [s], T [degC], oldest first; ``history_n`` rows used) is
    updated in place.  Returns (reason code, 0 for none (see :data:`REASONS`); the value that
    tripped it; the new ``history_n``; the new time of the last fresh frame [s]).  A disabled
    interlock changes nothing and never trips."""
    if not enabled:
        return 0, 0.0, history_n, last_fresh_s
    if fresh:
        last_fresh_s = t_s
    predicted = t_peak_c
    if has_reading:
        n = history_n
        if n == HISTORY_FRAMES:  # drop the oldest
            for i in range(HISTORY_FRAMES - 1):
                history[i, 0], history[i, 1] = history[i + 1, 0], history[i + 1, 1]
            n -= 1
        history[n, 0], history[n, 1] = t_s, t_peak_c
        history_n = n + 1
        if history_n == HISTORY_FRAMES:
            last = HISTORY_FRAMES - 1
            rate = (history[last, 1] - history[0, 1]) / (history[last, 0] - history[0, 0])
            predicted = t_peak_c + max(0.0, rate) * prediction_horizon_s
    if has_reading and not predicted <= max_temperature_c:
        return 1, t_peak_c, history_n, last_fresh_s
    if t_s - last_fresh_s > frame_timeout_s:
        return 2, t_s - last_fresh_s, history_n, last_fresh_s
    if not spot_offset_m <= max_spot_offset_m:
        return 3, spot_offset_m, history_n, last_fresh_s
    return 0, 0.0, history_n, last_fresh_s


@law
def repeats_image(check_stale: bool, have_last: bool, image_c: np.ndarray, last_image_c: np.ndarray) -> bool:
    """A frame whose image is bit for bit the last fresh one (same shape, same values) is a frozen
    camera's, not a fresh frame: only judged when ``check_stale`` and there is a last image."""
    return check_stale and have_last and np.array_equal(image_c, last_image_c)


#: :func:`repeats_image` compiled for :meth:`Interlock.is_fresh` (numpy's array_equal on a frame
#: costs more in its calls than the comparison).
_repeats_image = njit(cache=True, nogil=True)(repeats_image)
#: :func:`interlock_check` compiled for :meth:`Interlock.check` (the Python law's indexing of the
#: readings' numpy history costs more than its rules; error_model "numpy": a rate over readings
#: of one time gives inf or NaN, as numpy's scalars do).
_interlock_check = njit(cache=True, nogil=True, error_model="numpy")(interlock_check)


def hottest_pixel_c(frame: Any) -> float:
    """The hottest reading [degC] among the frame's pixels that see the specimen, NaN if any of
    them is NaN (a NaN reading trips the interlock): :func:`lasertwin.physics.camera.hottest_pixel`,
    the same reading the rig's hottest-pixel T_peak estimator takes.  One pass over the window the
    camera already rendered, so watching it costs a small fraction of the fit the controller reads
    (docs/physics.md)."""
    from lasertwin.physics.camera import hottest_pixel

    return hottest_pixel(frame)


@dataclass(frozen=True)
class SafetyConfig:
    """Limits of the interlock (module docstring for the defaults' reasons)."""

    enabled: bool = True
    max_temperature_c: float = 60.0
    frame_timeout_s: float = 0.1
    max_spot_offset_m: float = 1.0e-3
    stale_check: bool = True
    prediction_horizon_s: float = 0.05
    watch: str = "spot"

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            from lasertwin.exceptions import ParameterError

            raise ParameterError("enabled", self.enabled, "True or False")
        check.in_range("max_temperature_c", self.max_temperature_c, 20.0, 200.0, "degC")
        check.in_range("frame_timeout_s", self.frame_timeout_s, 0.0, 10.0, "s", lo_open=True)
        check.in_range("max_spot_offset_m", self.max_spot_offset_m, 0.0, 0.05, "m", lo_open=True)
        check.in_range("prediction_horizon_s", self.prediction_horizon_s, 0.0, 1.0, "s")
        check.choice("watch", self.watch, WATCHES)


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
        #: the interlock's memory: the time of the last fresh frame [s], the last fresh image (or
        #: None), and the T_peak readings (time [s], T [degC]) of :func:`interlock_check`
        self.last_fresh_s = 0.0
        self.last_image: np.ndarray | None = None
        self.history = np.zeros((HISTORY_FRAMES, 2))
        self.history_n = 0

    @property
    def tripped(self) -> bool:
        return self.event is not None

    def is_fresh(self, frame: Any) -> bool:
        """False for a frame that repeats the previous image exactly (a frozen camera)."""
        if frame is None:
            return False
        last = self.last_image
        if last is not None and self.check_stale and _repeats_image(True, True, frame.image_c, last):
            return False
        self.last_image = frame.image_c
        return True

    def trip(self, t_s: float, reason: str, value: float) -> InterlockEvent | None:
        """Trip now for an external ``reason`` (no-op if already tripped or disabled)."""
        if self.tripped or not self.config.enabled:
            return None
        self.event = InterlockEvent(t_s, reason, float(value))
        return self.event

    def check(self, t_s: float, fresh: bool, t_peak_c: float | None, spot_offset_m: float) -> InterlockEvent | None:
        """Update with this tick's observations (:func:`interlock_check`; ``t_peak_c`` None: no
        reading); returns the event when it trips now."""
        if self.tripped:
            return None
        c = self.config
        has = t_peak_c is not None
        code, value, self.history_n, self.last_fresh_s = _interlock_check(  # floats: one compiled signature
            c.enabled, float(c.max_temperature_c), float(c.frame_timeout_s), float(c.prediction_horizon_s),
            float(c.max_spot_offset_m), self.history, int(self.history_n), float(self.last_fresh_s), float(t_s),
            bool(fresh), float(t_peak_c) if has else math.nan, has, float(spot_offset_m))
        if code:
            self.event = InterlockEvent(t_s, REASONS[code - 1], float(value))
        return self.event
