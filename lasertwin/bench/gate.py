"""The safety gate between a task's focus command and the arm, one tick at a time, for every bench.

:func:`gate_law` is the rule (a law, :mod:`lasertwin.common.jit`): which d_f goes to the arm,
when the shutter closes and where the fibre goes then.  :func:`gate_command` applies it to a
bench's interlock, faults and arm; the compiled loop (:mod:`lasertwin.loop.compiled`) applies the
same law to its own state.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from lasertwin.common.jit import law
from lasertwin.physics.faults import FaultInjector
from lasertwin.physics.robot import clip_focus
from lasertwin.physics.safety import REASONS, Interlock

__all__ = ["WORKSPACE_REASON", "gate_law", "gate_command", "start_distance_m"]

#: The interlock's reason when the arm had to clip a command the gate let through.
WORKSPACE_REASON = REASONS[3]


@law
def gate_law(laser_on: bool, passes: bool, tripped: bool, trips_enabled: bool, d_f_m: float, override_m: float,
             low_m: float, high_m: float) -> tuple[float, bool, bool, float]:
    """One tick of the gate.

    While the laser is on and the interlock's check ``passes``, the command ``d_f_m`` [m] (or a
    fault's ``override_m``, NaN: none) is sent to the arm, and one the arm must clip into its
    reach [``low_m``, ``high_m``] is outside the workspace: it trips an interlock whose trips are
    enabled.  A tripped interlock (``tripped``: now or before) closes the shutter for good and
    retracts the fibre to the far end of the reach; with the shutter closed the arm holds the
    d_f in force.

    Returns (the d_f to send first [m], NaN if none; whether it is outside the workspace; the
    shutter's state after the tick; the d_f in force [m], which the arm is sent again when the
    shutter is closed).
    """
    send_m = math.nan
    outside = False
    if passes:
        send_m = d_f_m if math.isnan(override_m) else override_m
        outside = clip_focus(send_m, low_m, high_m)[1]
        tripped = tripped or (outside and trips_enabled)
    if laser_on and tripped:
        laser_on = False  # shutter closed, fibre retracted; latched
        d_f_m = high_m
    return send_m, outside, laser_on, d_f_m


def gate_command(time_s: float, d_f_m: float, laser_on: bool, fresh: bool, t_measured_c: float | None,
                 offset_m: float, interlock: Interlock, faults: FaultInjector, robot: Any,
                 on_accept: Callable[[], None] | None = None, path: Any = None) -> tuple[bool, float]:
    """:func:`gate_law` on a bench's parts: the interlock checks the tick first (while the laser
    is on); ``on_accept`` sends the rest of an accepted command (the lateral aim).

    Args:
        time_s: the tick's time [s].
        d_f_m: the commanded fibre-tip distance [m] (the last one while the laser is off).
        laser_on: the shutter's state before the tick.
        fresh, t_measured_c, offset_m: what the interlock checks (a fresh frame, its T_peak
            [degC] or None, the spot's offset from its target [m]).
        interlock, faults, robot: the bench's (``robot`` takes ``command_focus_distance``).
        path: the bench's :class:`lasertwin.physics.robot.CommandPath` when its commands are
            delayed (None: they reach the arm at once): an accepted command is sent into it;
            the retract is not (the safety path), and it drops what is in flight.

    Returns:
        (laser_on, the d_f command in force [m]).
    """
    passes = laser_on and interlock.check(time_s, fresh, t_measured_c, offset_m) is None
    override = faults.command_override_m(time_s) if passes else None
    lo, hi = robot.focus_range_m
    send_m, outside, laser_on, d_f_m = gate_law(laser_on, passes, interlock.tripped, interlock.config.enabled, d_f_m,
                                                math.nan if override is None else override, lo, hi)
    if passes:
        if path is None:
            robot.command_focus_distance(send_m)
        else:
            path.send(time_s, send_m)
        if outside:
            interlock.trip(time_s, WORKSPACE_REASON, send_m)
        if on_accept is not None:
            on_accept()
    if not laser_on:
        if path is not None:
            path.clear()
        robot.command_focus_distance(d_f_m)
    return laser_on, d_f_m


def start_distance_m(start_m: float | None, reach_m: tuple[float, float], first_d_f_m: float) -> float:
    """Where the fibre waits for the laser to open [m]: the robot's ``start_focus_distance_m``
    (``start_m``) clipped into the arm's ``reach_m``, or, when that is None, the task's first
    command (as an operator positions the fibre where the law will first ask)."""
    if start_m is None:
        return first_d_f_m
    lo, hi = reach_m
    return min(max(start_m, lo), hi)
