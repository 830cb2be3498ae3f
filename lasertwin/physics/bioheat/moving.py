"""The sub-steps of a spot moving in a straight line within one solver step
(:func:`moving_sources`, behind :meth:`lasertwin.physics.bioheat.BioheatSolver.step_moving`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .grid import Grid

__all__ = ["moving_sources"]


def moving_sources(grid: Grid, dt_s: float, start: Any, end: Any, max_shift_fraction: float = 0.25,
                   max_substeps: int = 64, last_n: int | None = None) -> tuple[int, float, list[np.ndarray]]:
    """(n, the sub-step [s], the n sub-steps' irradiance maps [W/m^2]) of a circular Gaussian spot
    moving from ``start`` to ``end`` over ``dt_s`` [s] on ``grid``.

    The spot's centre, 1/e^2 radius and transmitted power are interpolated linearly in time
    between the two ends.  When the centre moves by more than ``max_shift_fraction`` of the
    smaller radius within the step, the step is split into n equal sub-steps (the fewest that
    keep each sub-step's shift within the fraction, at most ``max_substeps``), each with the
    trapezoidal mean of the spot at its two ends.  Every sub-step source carries the full
    transmitted power (cell averages are exact), so the energy delivered is int P dt whatever the
    speed, and the heat lands along the path instead of in two lumps at its ends (second order in
    the sub-step shift).  Hysteresis: a change of sub-step size rescales the whole modal state (a
    pass as costly as a step), so the last count ``last_n`` is kept while it suffices and is at
    most 4x the need.

    Args:
        grid: the solver's grid.
        dt_s: step [s].
        start, end: the spot at the start and the end of the step: objects with ``centre_m``
            ((2,) specimen x, y [m]), ``spot_radius_m`` [m] and ``transmitted_power_w`` [W],
            e.g. :class:`lasertwin.physics.optics.Footprint` (at normal incidence; a tilted footprint
            is treated as the circular spot of its centre radius).
        max_shift_fraction: largest shift per sub-step as a fraction of the radius, in (0, 4].
        max_substeps: cap on the number of sub-steps (1-4096).
        last_n: the count of the last such step (None: none).

    Raises:
        ParameterError: bad arguments.
    """
    from lasertwin.physics.optics import gaussian_cell_average

    dt = check.positive("dt_s", dt_s, "s")
    frac = check.in_range("max_shift_fraction", max_shift_fraction, 0.0, 4.0, lo_open=True)
    if isinstance(max_substeps, bool) or not isinstance(max_substeps, (int, np.integer)) \
            or not 1 <= max_substeps <= 4096:
        raise ParameterError("max_substeps", max_substeps, "an integer in [1, 4096]")
    ends = []
    for name, spot in (("start", start), ("end", end)):
        try:
            c = check.array(f"{name}.centre_m", spot.centre_m, (2,), unit="m")
            w = check.positive(f"{name}.spot_radius_m", spot.spot_radius_m, "m")
            p = check.non_negative(f"{name}.transmitted_power_w", spot.transmitted_power_w, "W")
        except AttributeError:
            raise ParameterError(name, spot, "a spot with centre_m, spot_radius_m, transmitted_power_w") from None
        ends.append((c, w, p))
    (c0, w0, p0), (c1, w1, p1) = ends
    shift = float(np.hypot(*(c1 - c0)))
    need = max(1, min(int(max_substeps), int(math.ceil(shift / (frac * min(w0, w1)) - 1e-12))))
    n = last_n if (last_n is not None and need <= last_n <= min(4 * need, int(max_substeps))) else need
    maps = []
    for s in np.linspace(0.0, 1.0, n + 1):
        c = (1.0 - s) * c0 + s * c1
        maps.append(gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (float(c[0]), float(c[1])),
                                          (1.0 - s) * w0 + s * w1, (1.0 - s) * p0 + s * p1))
    return n, dt / n, [0.5 * (maps[k] + maps[k + 1]) for k in range(n)]
