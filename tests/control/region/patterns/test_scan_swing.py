"""Tests of lasertwin.control.region.patterns.swing: a point's periodic swing under a pattern, in
closed form, against the solver, and its fall with the pattern's rate."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lasertwin.physics.bioheat import BioheatSolver, Boundary, Face, Grid
from lasertwin.physics.tissue import get_tissue
from lasertwin.control.region.patterns import RingsPattern, SpiralPattern, point_irradiance, swing_k


def _column_grid() -> Grid:
    """One lateral cell with insulated sides (a laterally uniform source is exactly 1-D), a 1 um
    top cell growing by 8 % to 10 um, 1 mm deep (more than 10 skin depths at 50 Hz)."""
    z = [0.0]
    dz = 1e-6
    while z[-1] < 1e-3:
        z.append(z[-1] + dz)
        dz = min(dz * 1.08, 1e-5)
    return Grid(np.array([-5e-4, 5e-4]), np.array([-5e-4, 5e-4]), np.array(z))


def test_swing_is_the_solvers_periodic_answer() -> None:
    """A point 1 mm inside a ring under a 1.5 mm spot, its irradiance fed to the 1-D solver as a
    staircase of 128 steps a period: the last period's largest rise and fall about the run without
    the swing match the closed form within 1 % (0.2 % when written)."""
    tissue = get_tissue("gelatin")
    h = 10.0
    pat = RingsPattern(rate_hz=50.0, n_rings=1, outer_s=0.8, jump_fraction=0.0)
    w = 1.5e-3
    pt = np.array([[2.0e-3, 0.0]])
    n = 128
    i_t = point_irradiance(pat, pt, w, 4.0, n)[0]
    bnd = Boundary.insulated(top=Face.convective(h), bottom=Face.fixed())
    grid = _column_grid()
    on, dc = BioheatSolver(tissue, grid, bnd), BioheatSolver(tissue, grid, bnd)
    dt = pat.period_s / n
    last = []
    periods = 30
    for p in range(periods):
        for k in range(n):
            on.step(dt, np.full((1, 1), i_t[k]))
            dc.step(dt, np.full((1, 1), i_t.mean()))
            if p == periods - 1:
                last.append(float(on.surface_temperature_c()[0, 0] - dc.surface_temperature_c()[0, 0]))
    d = np.array(last)
    d -= d.mean()
    up, down = swing_k(tissue, h, pat, pt, w, 4.0, 1.0, n_samples=n)
    assert up[0] > 0.2  # a swing worth measuring
    assert d.max() == pytest.approx(up[0], rel=0.01)
    assert -d.min() == pytest.approx(down[0], rel=0.01)


def test_swing_falls_with_the_rate_and_grows_with_the_power() -> None:
    tissue = get_tissue("liver")
    pts = np.array([[0.0, 0.0], [2e-3, 1e-3], [4.5e-3, 0.0]])
    base = SpiralPattern(rate_hz=25.0)
    prev = None
    for rate in (25.0, 50.0, 100.0, 200.0, 400.0):
        up, _ = swing_k(tissue, 10.0, replace(base, rate_hz=rate), pts, 1e-3, 3.0, 0.97)
        if prev is not None:
            # between f^-1/2 (a deep source) and f^-1 (a surface source) per doubling
            assert np.all(up < prev / 2**0.45) and np.all(up > prev / 2**1.05)
        prev = up
    up2, _ = swing_k(tissue, 10.0, replace(base, rate_hz=400.0), pts, 1e-3, 6.0, 0.97)
    assert up2 == pytest.approx(2.0 * prev, rel=1e-12)  # linear in the power
