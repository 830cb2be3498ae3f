"""The robot's command path: a d_f command reaches the arm some time after it was sent.

A command sent at ``t`` arrives at ``t + command_latency_s + u * command_jitter_s`` with ``u``
uniform on [0, 1) (:func:`command_arrival_s`).  Uniform because the delay that varies is the
phase of the receiving loop against the sender's: a command waits for the next cycle of the
robot side (Franka's 1 kHz FCI, a ROS controller's update, a state message it waits for), and
the phase of an independent periodic loop is uniform; the bound is the slowest such cycle.
Jitter can reorder commands; the arm keeps the newest *sent* among those that have arrived
(:func:`newest_arrived`) and ignores an older one that arrives after it, as a real command path
with sequence numbers or timestamps does.  The delay is resolved to the bench's tick: a command
is handed to the arm at the first tick at or after its arrival.

The interlock's retract is not delayed: it is the safety path (a hard stop on the robot's own
side, not a streamed set-point), so the benches send it to the arm at once and drop what is still
in flight (:meth:`CommandPath.clear`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from lasertwin.common.jit import law

__all__ = ["command_arrival_s", "newest_arrived", "CommandPath"]

# the same tolerance as the frame queue's arrival: times are sums of tick multiples
_TOLERANCE_S = 1e-9


@law
def command_arrival_s(sent_s: float, latency_s: float, jitter_s: float, u: float) -> float:
    """When a command sent at ``sent_s`` [s] reaches the arm [s]: latency plus ``u`` (a uniform
    draw on [0, 1)) of the jitter."""
    return sent_s + (latency_s + jitter_s * u)


@law
def newest_arrived(arrivals_s: np.ndarray, head: int, count: int, t_s: float) -> int:
    """The sequence number of the newest-sent command that has arrived by ``t_s`` [s] among those
    in flight, ``head`` .. ``count - 1`` (their arrival times at ``seq % arrivals_s.size``), or -1."""
    cap = arrivals_s.size
    best = -1
    for j in range(head, count):
        if arrivals_s[j % cap] <= t_s + _TOLERANCE_S:
            best = j
    return best


#: :func:`newest_arrived` compiled for :meth:`CommandPath.deliver` (its loop over the commands in
#: flight indexes numpy arrays; the compiled loop compiles the same function).
_newest_arrived = njit(cache=True, nogil=True)(newest_arrived)


class CommandPath:
    """The commands in flight between a bench and its arm (module docstring).

    Args:
        latency_s, jitter_s: the path's delay [s] (:class:`lasertwin.physics.robot.RobotConfig`).
        period_s: the bench's tick [s] (sets how many commands can be in flight).
        rng: the stream of the jitter's draws (the benches pass ``default_rng([seed, 5])``); one
            uniform draw per command sent, only when ``jitter_s`` > 0.
    """

    def __init__(self, latency_s: float, jitter_s: float, period_s: float, rng: np.random.Generator) -> None:
        self.latency_s, self.jitter_s = float(latency_s), float(jitter_s)
        self.rng = rng
        cap = int(math.ceil((self.latency_s + self.jitter_s) / period_s)) + 2
        self.d_f_m = np.zeros(cap)
        self.arrival_s = np.zeros(cap)
        self.head = 0  # the oldest command still in flight
        self.count = 0  # commands sent

    def send(self, time_s: float, d_f_m: float) -> None:
        """Send ``d_f_m`` [m] at ``time_s`` [s]."""
        u = self.rng.random() if self.jitter_s > 0.0 else 0.0
        cap = self.d_f_m.size
        n = self.count
        self.d_f_m[n % cap] = d_f_m
        self.arrival_s[n % cap] = command_arrival_s(time_s, self.latency_s, self.jitter_s, u)
        self.count = n + 1

    def deliver(self, time_s: float) -> float:
        """The newest-sent command that has arrived by ``time_s`` [s] (NaN: none new); it and every
        command sent before it leave the path."""
        best = _newest_arrived(self.arrival_s, int(self.head), int(self.count), float(time_s))
        if best < 0:
            return math.nan
        self.head = best + 1
        return float(self.d_f_m[best % self.d_f_m.size])

    def clear(self) -> None:
        """Drop every command in flight (the interlock's retract overrides them)."""
        self.head = self.count
