"""The microbolometer's thermal lag: what a pixel reads is the scene through a first-order lag.

A microbolometer pixel is a small mass that heats and cools towards the radiance it sees, with a
thermal time constant tau (8-12 ms for modern cameras; docs/parameters.md); its reading at the
end of a frame therefore integrates the scene over the last few tau, with an exponential
weight.  :class:`DetectorLag` applies that lag once a frame period to the surface temperature map
the camera exposes, before rendering:

* y' = tau^-1 (S(t) - y), with S linear between two exposures h apart, has the exact solution
  y_k = a y_{k-1} + b0 S_{k-1} + b1 S_k with a = exp(-h/tau), b1 = 1 - (tau/h)(1 - a) and
  b0 = (tau/h)(1 - a) - a (:func:`lag_coefficients`; a + b0 + b1 = 1: a constant scene passes
  unchanged; a ramp lags by exactly tau once the start has decayed);
* it filters the temperature map, not the detector radiance: the map's sampling onto the pixels
  is linear, so the lag commutes with it and both fidelity levels (a 3-D map, a ring profile) lag
  the same scene; radiance is convex in temperature, so filtering radiance would read a rising
  spot slightly higher, by a term of second order in the scene's change within a frame
  (docs/physics.md gives its size);
* the detector starts in equilibrium with the first scene it sees (the laser is off until t = 0),
  and it keeps following the scene through a dropped frame (the pixel heats whether its frame is
  read out or not).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from lasertwin.common import validate as check
from lasertwin.common.jit import law

__all__ = ["lag_coefficients", "lag_step", "DetectorLag"]


@law
def lag_coefficients(period_s: float, time_constant_s: float) -> tuple[float, float, float]:
    """(a, b0, b1) of the exact first-order lag of time constant ``time_constant_s`` [s] over one
    step of ``period_s`` [s] for a scene linear within the step (module docstring)."""
    a = math.exp(-period_s / time_constant_s)
    g = time_constant_s / period_s * (1.0 - a)
    return a, g - a, 1.0 - g


@law
def lag_step(y: np.ndarray, scene_prev: np.ndarray, scene: np.ndarray, a: float, b0: float, b1: float) -> np.ndarray:
    """The lagged reading one step on: a y + b0 S_prev + b1 S (a new array)."""
    return a * y + b0 * scene_prev + b1 * scene


class DetectorLag:
    """The lag of every pixel's scene, stepped once a frame period (module docstring).

    Args:
        time_constant_s: tau [s] (> 0).
        period_s: the time between two exposures [s] (the camera's frame period).
    """

    def __init__(self, time_constant_s: float, period_s: float) -> None:
        self.time_constant_s = check.positive("time_constant_s", time_constant_s, "s")
        self.period_s = check.positive("period_s", period_s, "s")
        self.coefficients = lag_coefficients(self.period_s, self.time_constant_s)
        self.reading: np.ndarray | None = None
        self.scene: np.ndarray | None = None

    def __call__(self, scene: np.ndarray) -> np.ndarray:
        """The lagged scene after one more frame period of ``scene`` (the first call: ``scene``); a new array."""
        return self.step(scene).copy()

    def step(self, scene: np.ndarray) -> np.ndarray:
        """:meth:`__call__` without the copy: the lagged scene is the lag's own state, which the
        next step overwrites (read it, never write it)."""
        s = np.asarray(scene, dtype=np.float64)
        if self.reading is None or self.reading.shape != s.shape:
            self.reading, self.scene = s.copy(), s.copy()
            return self.reading
        if s is self.reading or s is self.scene:
            s = s.copy()  # the pass overwrites them
        _lag_pass(self.reading.reshape(-1), self.scene.reshape(-1), np.ascontiguousarray(s).reshape(-1), *self.coefficients)
        return self.reading


@njit(cache=True, nogil=True)
def _lag_pass(y, scene_prev, scene, a, b0, b1):  # pragma: no cover - compiled
    """:func:`lag_step` pixel by pixel, in place, in one pass over flat arrays (the array form's
    five temporaries cost more than the arithmetic): ``y`` becomes the new reading and
    ``scene_prev`` the scene."""
    for i in range(y.size):
        y[i] = lag_step(y[i], scene_prev[i], scene[i], a, b0, b1)
        scene_prev[i] = scene[i]
