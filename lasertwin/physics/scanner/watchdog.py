"""The mirrors' position watchdog: it compares each mirror's measured angle (the galvanometer's
position detector, sampled at the servo's rate) with what the servo should have done, the
nominal servo's response to the same reference, and trips when the two part by more than a
tolerance for longer than a hold time.

Comparing with the nominal response rather than with the reference itself keeps the servo's
ordinary following error (a 100 Hz pattern lags its reference by ~2 zeta f / f_n of its
amplitude) out of the check, so the tolerance can be tight: a mirror that sticks, or one whose
servo fails, parts from the nominal response as soon as the reference moves.  A trip blanks the
laser from the next servo sample and latches the bench's interlock (the shutter closes, the fibre
retracts at the next tick), so light stops at most ``hold + one servo step`` after the angles
first part by the tolerance (docs/physics.md).
"""

from __future__ import annotations

import numpy as np

from lasertwin.common.jit import law

__all__ = ["REASON", "watchdog_scan"]

#: The interlock's reason when the mirrors' watchdog trips.
REASON = "scanner following error"


@law
def watchdog_scan(measured_rad: np.ndarray, nominal_rad: np.ndarray, tolerance_rad: float, hold_s: float, h_s: float,
                  over_s: float) -> tuple[int, float, float]:
    """Run the watchdog over one axis's samples ``measured_rad`` and ``nominal_rad`` (same shape,
    one every ``h_s`` [s]; sample 0 is the last of the previous call), ``over_s`` [s] being how long
    the error had been over ``tolerance_rad`` [rad] before sample 1.  Returns (the first sample at
    which the error has been over the tolerance for more than ``hold_s``, -1 if none; that error
    [rad]; the time over the tolerance at the last sample [s])."""
    for k in range(1, measured_rad.shape[0]):
        err = abs(measured_rad[k] - nominal_rad[k])
        if err > tolerance_rad:
            over_s += h_s
            if over_s > hold_s:
                return k, err, over_s
        else:
            over_s = 0.0
    return -1, 0.0, over_s
