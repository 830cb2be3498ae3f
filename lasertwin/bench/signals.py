"""What passes between a bench, a task and a controller, one camera frame at a time.

A bench (:class:`lasertwin.bench.full.Bench`, or the fast reduced bench of the "fast" fidelity level)
owns the physics and is stepped once per camera frame period:

    obs = bench.reset()                 # laser off, fibre pre-positioned, t = 0
    while not done:
        command = ...                   # a task + controller decide on `obs`
        obs = bench.step(command)       # the robot, beam, solver and camera advance one frame

A :class:`Command` is what a controller decides for one frame; an :class:`Observation` is what
it may see: the camera frame that has *arrived* (latency, drops and faults applied), with its
exposure time, and the robot's measured tip pose.  The twin's true state after a step
(:class:`TickTruth`) sits beside it for logging and metrics, never for control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError

__all__ = ["ScanReference", "Command", "Observation", "TickTruth", "FrameQueue", "ARRIVAL_TOLERANCE_S", "has_arrived", "runaway"]

#: [s] A frame counts as arrived at a tick up to this much before its arrival time (float sums
#: of frame periods and latencies are not exact).
ARRIVAL_TOLERANCE_S = 1e-9


@law
def has_arrived(arrival_time_s: float, t_s: float) -> bool:
    """Whether a frame due at ``arrival_time_s`` [s] has reached the controller by ``t_s`` [s]."""
    return arrival_time_s <= t_s + ARRIVAL_TOLERANCE_S


@law
def runaway(t_true_c: float, surface_max_c: float, limit_c: float) -> bool:
    """Whether a tick's truth has left the model's validity: the footprint's true temperature or
    the hottest true surface [degC] not below ``limit_c`` (the bench's ``validity_limit_c``; NaN
    counts as past it).  The model has no boiling, ablation or charring, so a trial ends there."""
    return not (t_true_c < limit_c and surface_max_c < limit_c)


@dataclass(frozen=True, eq=False)
class ScanReference:
    """One frame's reference for the galvanometer scanner (``BenchConfig.scanner``).

    The frame (one tick, ``dt`` = the camera's frame period, from the tick's time ``t``) is cut
    into ``n_sub`` equal samples; sample k holds over [t + k dt / n_sub, t + (k + 1) dt / n_sub)
    (a zero-order hold, as a scan controller streams positions).

    Attributes:
        offsets_m: (n_sub, 2) where the spot should be during each sample, specimen frame x, y
            [m], relative to the undeflected aim (where the beam axis meets the tissue with both
            mirrors at 0).  The bench turns them into mirror angle references through the scan
            head's inverse map for the measured tip pose; the mirrors follow through their servos.
        power_fractions: (n_sub,) the laser's output during each sample as a fraction of the
            power in force, each in [0, 1] (None: all 1; 0 blanks the beam, as a scanner's laser
            gate does during a jump).

    Stored as read-only float64 copies.  A Command without a ScanReference holds the mirrors at
    their last reference.
    """

    offsets_m: np.ndarray
    power_fractions: np.ndarray | None = None

    def __post_init__(self) -> None:
        off = check.array("offsets_m", self.offsets_m, (None, 2), unit="m")
        if off.shape[0] < 1 or off.shape[0] > 100_000:
            raise ParameterError("offsets_m", f"array of shape {off.shape}", "(n_sub, 2) with 1 <= n_sub <= 100000")
        if float(np.abs(off).max()) > 0.1:
            raise ParameterError("offsets_m", f"array with |offset| up to {float(np.abs(off).max()):g}", "offsets within +-0.1 m")
        off.flags.writeable = False
        object.__setattr__(self, "offsets_m", off)
        frac = np.ones(off.shape[0]) if self.power_fractions is None else check.array(
            "power_fractions", self.power_fractions, (off.shape[0],))
        if frac.size and (float(frac.min()) < 0.0 or float(frac.max()) > 1.0):
            raise ParameterError("power_fractions", f"array from {float(frac.min()):g} to {float(frac.max()):g}", "values in [0, 1]")
        frac.flags.writeable = False
        object.__setattr__(self, "power_fractions", frac)

    @property
    def n_sub(self) -> int:
        """The number of samples in the frame."""
        return int(self.offsets_m.shape[0])


@dataclass(frozen=True)
class Command:
    """One frame's command.

    Attributes:
        d_f_m: the fibre tip-to-tissue distance to move to [m] (the spot task's only actuator;
            a controller that asks for an intensity maps it through Eq. 2 with
            :class:`lasertwin.physics.optics.focus.FocusMap` first).
        tip_xy_m: lateral target of the beam on the tissue, specimen frame [m] (None: hold the
            bench's aim point).  Region task only.
        tip_velocity_m_per_s: feed-forward velocity of that target, specimen frame [m/s].
        power_w: laser output power [W] (None: the beam's configured power).  Region task only.
        scan: the galvanometer scanner's reference for this frame (:class:`ScanReference`; None:
            the mirrors hold their last reference).  Only a bench with a scanner takes one.
    """

    d_f_m: float
    tip_xy_m: tuple[float, float] | None = None
    tip_velocity_m_per_s: tuple[float, float] = (0.0, 0.0)
    power_w: float | None = None
    scan: ScanReference | None = None

    def __post_init__(self) -> None:
        d = self.d_f_m
        if type(d) is not float:  # the loop's case is a float: no checks beyond finiteness
            if isinstance(d, bool) or not isinstance(d, (int, float, np.floating, np.integer)):
                raise ParameterError("d_f_m", d, "a finite distance [m]")
            object.__setattr__(self, "d_f_m", float(d))
        if not math.isfinite(self.d_f_m):
            raise ParameterError("d_f_m", self.d_f_m, "a finite distance [m]")
        if self.tip_xy_m is not None:
            xy = check.array("tip_xy_m", self.tip_xy_m, (2,), unit="m")
            object.__setattr__(self, "tip_xy_m", (float(xy[0]), float(xy[1])))
            v = check.array("tip_velocity_m_per_s", self.tip_velocity_m_per_s, (2,), unit="m/s")
            object.__setattr__(self, "tip_velocity_m_per_s", (float(v[0]), float(v[1])))
        if self.power_w is not None:
            object.__setattr__(self, "power_w", check.non_negative("power_w", self.power_w, "W"))
        if self.scan is not None and type(self.scan) is not ScanReference:
            raise ParameterError("scan", self.scan, "a lasertwin.bench.signals.ScanReference or None")


@dataclass(frozen=True)
class Observation:
    """What a controller may see at one tick.

    Attributes:
        time_s: the tick's time [s] (t = 0: the shutter opens).
        frame: the newest camera frame that has arrived by now (:class:`lasertwin.physics.camera.Frame`),
            or None if none arrived this tick.
        fresh: a frame arrived and it is not a bit-for-bit repeat of the previous one (a frozen
            camera's frames are not fresh; only fresh frames are used for control).
        peak_c: the camera's T_peak (its ``peak_estimator``: the fit at the bench's aim point, or the
            hottest pixel) on a fresh frame [degC] (NaN
            otherwise): the reading the interlock watches, given here so that a task need not
            fit the same frame twice.
        tip_position_m: measured fibre-tip position, world frame [m].
        d_f_m: measured tip-to-tissue distance along the beam axis [m].
        laser_on: False once the interlock has latched the shutter closed.
    """

    time_s: float
    frame: Any
    fresh: bool
    peak_c: float
    tip_position_m: np.ndarray
    d_f_m: float
    laser_on: bool


@dataclass(frozen=True)
class TickTruth:
    """The twin's true state over the tick that a :meth:`Bench.step` just ran (never for control).

    Attributes:
        time_s: the tick's start [s].
        t_true_c: true surface temperature at the footprint centre at the tick's start [degC].
        surface_max_c: hottest true surface temperature at the tick's start [degC].
        delivered_peak_w_per_m2: peak irradiance into the tissue at the tick's end [W/m^2].
        delivered_power_w: power transmitted into the tissue at the tick's end [W].
        d_f_command_m: the d_f command the robot was given [m].
        d_f_actual_m: measured d_f at the tick's end [m].
        spot_radius_m: 1/e^2 spot radius on the tissue at the tick's end [m].
        spot_centre_m: footprint centre, specimen frame, at the tick's end [m].
        spot_offset_m: footprint centre's distance from the lateral target at the tick's start [m].
        laser_on: the shutter was open over the tick.
        qpos: the arm's seven joint positions at the tick's end [rad].
    """

    time_s: float
    t_true_c: float
    surface_max_c: float
    delivered_peak_w_per_m2: float
    delivered_power_w: float
    d_f_command_m: float
    d_f_actual_m: float
    spot_radius_m: float
    spot_centre_m: np.ndarray
    spot_offset_m: float
    laser_on: bool
    qpos: np.ndarray


class FrameQueue:
    """Frames on their way to the controller: each arrives at its ``arrival_time_s``; at a tick
    the controller gets the newest that has arrived (older arrived ones are stale and dropped)."""

    __slots__ = ("_pending",)

    def __init__(self) -> None:
        self._pending: list[Any] = []

    @property
    def pending(self) -> tuple[Any, ...]:
        """The frames queued and not yet arrived, oldest first."""
        return tuple(self._pending)

    def push(self, frame: Any) -> None:
        """Queue a frame (None, a dropped frame, is ignored)."""
        if frame is not None:
            self._pending.append(frame)

    def arrived(self, t_s: float) -> Any:
        """The newest frame that has arrived by ``t_s`` [s] (to 1 ns), or None."""
        pending = self._pending
        fresh = None
        while pending and has_arrived(pending[0].arrival_time_s, t_s):
            fresh = pending.pop(0)
        return fresh
