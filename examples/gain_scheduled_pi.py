"""A controller of one's own: a gain-scheduled PI with reference feed-forward.

Copy this file, change the law, and run it through the study:

    lasertwin study --controller examples/gain_scheduled_pi.py:GainScheduledPI \
        --controller-params examples/gain_scheduled_pi.toml

Any class with ``update(measurement, limits) -> I_peak [W/m^2]``, ``reset()`` and ``state()``
works (lasertwin.control.builtin.Controller); the study calls it as ``GainScheduledPI(**params)`` once per
trial, and each trial's metadata records the spec, the parameters and this file's SHA-256.

The law.  Near the spot, heating is roughly first order, c dT/dt = -h (T - T0) + b I, with a
plant gain b that shrinks as the spot widens (the adaptive law of the paper lets its Eq. 3
coefficients find this).  This PI does it with a schedule instead: its gains are interpolated
linearly in the reference's rise above the start temperature, s = r - T0, between
(``rise_low_k``: ``kp_low``, ``ki_low``) and (``rise_high_k``: ``kp_high``, ``ki_high``) —
gentle near ambient, where small errors should not move the arm, firmer at the target — and a
feed-forward term ``kff_w_per_m2_per_k_s * dr/dt`` supplies the ramp's heating rate, so the
integrator does not have to lag behind the ramp.  Conditional integration keeps it out of
windup when the request is outside what the optics can give (``limits``).
"""

from __future__ import annotations

import math

from lasertwin.control.builtin import ControllerInput, IntensityLimits


class GainScheduledPI:
    """PI on I_peak [W/m^2] with gains scheduled on the reference rise and a ramp feed-forward.

    Args (all SI; gains in [W/m^2 per K] and [W/m^2 per K s]):
        kp_low, ki_low: gains at a rise of ``rise_low_k`` [K] or less.
        kp_high, ki_high: gains at a rise of ``rise_high_k`` [K] or more.
        kff_w_per_m2_per_k_s: feed-forward gain on dr/dt [W/m^2 per K/s].
        initial_w_per_m2: the integrator's start (a feed-forward guess) [W/m^2].
    """

    def __init__(self, kp_low: float = 500.0, ki_low: float = 4000.0, kp_high: float = 1500.0,
                 ki_high: float = 10000.0, rise_low_k: float = 2.0, rise_high_k: float = 25.0,
                 kff_w_per_m2_per_k_s: float = 2000.0, initial_w_per_m2: float = 10.0e3) -> None:
        values = dict(kp_low=kp_low, ki_low=ki_low, kp_high=kp_high, ki_high=ki_high,
                      kff_w_per_m2_per_k_s=kff_w_per_m2_per_k_s, initial_w_per_m2=initial_w_per_m2)
        for name, value in values.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}={value!r} is invalid: allowed a finite number >= 0")
        if not 0.0 <= rise_low_k < rise_high_k:
            raise ValueError(f"rise_low_k={rise_low_k!r}, rise_high_k={rise_high_k!r}: allowed 0 <= low < high [K]")
        self.kp = (kp_low, kp_high)
        self.ki = (ki_low, ki_high)
        self.rise = (rise_low_k, rise_high_k)
        self.kff = kff_w_per_m2_per_k_s
        self.initial_w_per_m2 = initial_w_per_m2
        self.reset()

    def reset(self) -> None:
        self.integral_w_per_m2 = self.initial_w_per_m2
        self.start_c: float | None = None
        self.last: tuple[float, float] | None = None  # (time [s], reference [degC]) of the last frame
        self.error_k = 0.0
        self.weight = 0.0

    def _gains(self, reference_c: float) -> tuple[float, float]:
        rise = reference_c - (self.start_c if self.start_c is not None else reference_c)
        w = min(max((rise - self.rise[0]) / (self.rise[1] - self.rise[0]), 0.0), 1.0)
        self.weight = w
        return self.kp[0] + w * (self.kp[1] - self.kp[0]), self.ki[0] + w * (self.ki[1] - self.ki[0])

    def update(self, measurement: ControllerInput, limits: IntensityLimits) -> float:
        m = measurement
        if self.start_c is None:
            self.start_c = m.t_peak_c
        dt, slope = 0.0, 0.0
        if self.last is not None and m.time_s > self.last[0]:
            dt = m.time_s - self.last[0]
            slope = (m.reference_c - self.last[1]) / dt
        self.last = (m.time_s, m.reference_c)
        kp, ki = self._gains(m.reference_c)
        e = m.reference_c - m.t_peak_c
        self.error_k = -e
        candidate = self.integral_w_per_m2 + ki * e * dt
        request = candidate + kp * e + self.kff * slope
        side = limits.clip(request)[1]
        if side == 0 or (side > 0 and e < 0) or (side < 0 and e > 0):
            self.integral_w_per_m2 = min(max(candidate, limits.low_w_per_m2), limits.high_w_per_m2)
        return self.integral_w_per_m2 + kp * e + self.kff * slope

    def state(self) -> dict[str, float]:
        return {"integral_w_per_m2": float(self.integral_w_per_m2), "error_k": float(self.error_k),
                "schedule_weight": float(self.weight)}
