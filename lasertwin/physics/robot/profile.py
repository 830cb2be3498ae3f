"""The time-optimal trapezoidal motion profile (speed and acceleration limited) that the twin's
d_f reference and the kinematic arm surrogate follow, and the clip of a d_f command into the
reachable range (laws: :mod:`lasertwin.common.jit`)."""

from __future__ import annotations

import math

from lasertwin.common.jit import law

__all__ = ["clip_focus", "trapezoid_advance"]


@law
def trapezoid_advance(e: float, u: float, a: float, vmax: float, tau: float) -> tuple[float, float]:
    """State after ``tau`` of the time-optimal rest-to-rest-style move over distance ``e`` >= 0
    starting at speed ``u`` (positive toward the goal), with |v| <= vmax and |acc| <= a.

    Returns (distance travelled toward the goal, speed).  When the goal cannot be met without
    overshoot (u^2 / 2a > e) or the motion points away from it (u < 0), the move brakes
    (accelerates toward the goal) at ``a`` for this period and is replanned at the next one.
    """
    if u < 0.0 or u * u > 2.0 * a * e + 1e-15:
        if u > 0.0:  # overshoot unavoidable: brake to rest
            t_stop = u / a
            if tau >= t_stop:
                return u * u / (2.0 * a), 0.0
            return u * tau - 0.5 * a * tau * tau, u - a * tau
        u_new = min(u + a * tau, vmax)
        return 0.5 * (u + u_new) * tau, u_new
    # Accelerate to the peak speed, cruise, decelerate to rest at the goal.
    v_peak = min(vmax, math.sqrt(a * e + 0.5 * u * u))
    t1 = max(v_peak - u, 0.0) / a
    d1 = 0.5 * (u + v_peak) * t1
    d3 = v_peak * v_peak / (2.0 * a)
    t2 = max(e - d1 - d3, 0.0) / v_peak if v_peak > 0.0 else 0.0
    t3 = v_peak / a
    if tau <= t1:
        return u * tau + 0.5 * a * tau * tau, u + a * tau
    if tau <= t1 + t2:
        return d1 + v_peak * (tau - t1), v_peak
    if tau < t1 + t2 + t3:
        s = tau - t1 - t2
        return d1 + v_peak * t2 + v_peak * s - 0.5 * a * s * s, v_peak - a * s
    return e, 0.0


@law
def clip_focus(d_f_m: float, low_m: float, high_m: float) -> tuple[float, bool]:
    """(the d_f the arm follows [m]: ``d_f_m`` clipped into [low_m, high_m], whether it was clipped)."""
    accepted = min(max(d_f_m, low_m), high_m)
    return accepted, accepted != d_f_m
