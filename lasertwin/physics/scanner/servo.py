"""One mirror's servo, one sub-step at a time: a second-order closed loop with a slew limit and
a mechanical stop.

The galvanometer's position loop, once tuned, answers a reference like a damped second-order
system, theta'' = w_n^2 (theta_ref - theta) - 2 zeta w_n theta' (the small-step response of
datasheets), with two non-linearities that large or fast moves meet: the servo's slew limiter
caps the angular velocity, and the mirror cannot pass its mechanical stop.

:func:`servo_step` advances one sub-step of ``h`` with the reference held: the linear part is
the exact solution of the underdamped system (no discretisation error, any ``h``); the velocity
is then clamped to the slew limit, and the angle's change to what that velocity covers in the
step; an angle beyond the stop is put on it, at rest.  :func:`servo_track` runs a sequence of
held references, ``m`` sub-steps each.  Both are laws (:mod:`lasertwin.common.jit`).
:func:`held_references` turns a frame's reference samples into one reference per servo step,
held (a staircase) or interpolated between the samples (a first-order hold).
"""

from __future__ import annotations

import math

import numpy as np

from lasertwin.common.jit import law

__all__ = ["held_references", "servo_step", "servo_track", "step_overshoot", "settling_time_s"]


@law
def servo_step(theta_rad: float, rate_rad_per_s: float, reference_rad: float, h_s: float, omega_n_rad_per_s: float,
               damping_ratio: float, max_angle_rad: float, max_rate_rad_per_s: float) -> tuple[float, float]:
    """(angle [rad], angular velocity [rad/s]) one sub-step of ``h_s`` [s] on, with the
    reference held at ``reference_rad`` (module docstring; ``damping_ratio`` < 1)."""
    wn, z = omega_n_rad_per_s, damping_ratio
    wd = wn * math.sqrt(1.0 - z * z)
    e0 = theta_rad - reference_rad
    v0 = rate_rad_per_s
    env = math.exp(-z * wn * h_s)
    c = math.cos(wd * h_s)
    s = math.sin(wd * h_s)
    e = env * (e0 * c + (v0 + z * wn * e0) / wd * s)
    v = env * (v0 * c - (wn * wn * e0 + z * wn * v0) / wd * s)
    theta = reference_rad + e
    step = theta - theta_rad
    limit = max_rate_rad_per_s * h_s
    if step > limit:
        theta = theta_rad + limit
    elif step < -limit:
        theta = theta_rad - limit
    if v > max_rate_rad_per_s:
        v = max_rate_rad_per_s
    elif v < -max_rate_rad_per_s:
        v = -max_rate_rad_per_s
    if theta > max_angle_rad:
        theta, v = max_angle_rad, 0.0
    elif theta < -max_angle_rad:
        theta, v = -max_angle_rad, 0.0
    return theta, v


@law
def servo_track(theta_rad: float, rate_rad_per_s: float, references_rad: np.ndarray, m: int, h_s: float,
                omega_n_rad_per_s: float, damping_ratio: float, max_angle_rad: float, max_rate_rad_per_s: float,
                stuck_from: int, zero_from: int, out_rad: np.ndarray) -> tuple[float, float]:
    """Run the servo through ``references_rad`` (n,), each held for ``m`` sub-steps of ``h_s`` [s];
    ``out_rad`` (n m + 1,) gets the angle at the start and after every sub-step.  Faults, by
    sub-step index (n m or more: never): from ``stuck_from`` on the mirror stays where it is, at
    rest (a stuck mirror); from ``zero_from`` on the servo's reference is 0 (a failed command: the
    mirror returns to its rest angle along the servo's response).  Returns the final (angle [rad],
    angular velocity [rad/s])."""
    out_rad[0] = theta_rad
    k = 0
    for i in range(references_rad.shape[0]):
        ref = references_rad[i]
        for _ in range(m):
            if k >= stuck_from:
                rate_rad_per_s = 0.0
            else:
                target = 0.0 if k >= zero_from else ref
                theta_rad, rate_rad_per_s = servo_step(theta_rad, rate_rad_per_s, target, h_s, omega_n_rad_per_s,
                                                       damping_ratio, max_angle_rad, max_rate_rad_per_s)
            k += 1
            out_rad[k] = theta_rad
    return theta_rad, rate_rad_per_s


def held_references(samples_rad: np.ndarray, previous_rad: float, steps_per_sample: int, hold: str) -> np.ndarray:
    """One reference per servo step (n s,) from a frame's ``samples_rad`` (n,), ``s`` =
    ``steps_per_sample`` servo steps each.  ``hold="zero"``: sample k over all of its part's
    steps.  ``hold="linear"``: over sample k's part the reference ramps from the previous sample
    (``previous_rad`` for the first: the last sample of the frame before) to sample k, step j of
    the part at the fraction (j + 1) / s of the way, so it reaches sample k at the part's end; a
    reference continuous in time between the samples, the chord through them, one sample late."""
    x = np.ascontiguousarray(samples_rad, dtype=np.float64)
    s = int(steps_per_sample)
    if hold == "zero":
        return np.repeat(x, s)
    if hold != "linear":
        raise ValueError(f"hold must be 'zero' or 'linear', not {hold!r}")
    start = np.concatenate(([float(previous_rad)], x[:-1]))
    frac = (np.arange(s) + 1.0) / s
    return (start[:, None] + (x - start)[:, None] * frac[None, :]).ravel()


def step_overshoot(damping_ratio: float) -> float:
    """The linear servo's step overshoot as a fraction of the step: exp(-pi zeta / sqrt(1 - zeta^2))."""
    return math.exp(-math.pi * damping_ratio / math.sqrt(1.0 - damping_ratio**2))


def settling_time_s(omega_n_rad_per_s: float, damping_ratio: float, band: float) -> float:
    """The envelope's settling time [s] into +-``band`` of the step: ln(1 / (band sqrt(1 - zeta^2)))
    / (zeta w_n) (the time after which the response's envelope stays within the band)."""
    return math.log(1.0 / (band * math.sqrt(1.0 - damping_ratio**2))) / (damping_ratio * omega_n_rad_per_s)
