"""Tests of lasertwin.control.region.patterns: each pattern's periodicity, its staying within the
disc, the uniform dose its power modulation claims, the ring's closed-form time average, and
the zone split the planner uses."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.control.region.patterns import (PATTERNS, LissajousPattern, RasterPattern, RingsPattern, SpiralPattern,
                                               average_irradiance, period_samples, ring_average_irradiance, zone_duty,
                                               zone_maps)

R = 5e-3
ALL = [RingsPattern(), SpiralPattern(), RasterPattern(), LissajousPattern()]


@pytest.mark.parametrize("pattern", ALL, ids=lambda p: type(p).__name__)
def test_pattern_repeats_with_its_period(pattern) -> None:
    # off the instants where a ring's or a line's slot begins (the reference steps there)
    t = np.linspace(0.0, 3.0 * pattern.period_s, 997) + 0.1234567 * pattern.period_s / 997
    for k in (1, 7):
        assert np.allclose(pattern.offset_m(t + k * pattern.period_s), pattern.offset_m(t), atol=1e-9, rtol=0)  # 1 nm: sqrt(u) near u = 0
        assert np.allclose(pattern.power_fraction(t + k * pattern.period_s), pattern.power_fraction(t), atol=1e-12)
    # and not with a shorter one: half a period later the spot is elsewhere somewhere
    assert np.abs(pattern.offset_m(t + 0.5 * pattern.period_s) - pattern.offset_m(t)).max() > 1e-3


@pytest.mark.parametrize("pattern", ALL, ids=lambda p: type(p).__name__)
def test_lit_path_stays_inside_the_disc(pattern) -> None:
    _, p, f = period_samples(pattern, 20000)
    r = np.hypot(p[:, 0], p[:, 1])
    assert np.all((f >= 0.0) & (f <= 1.0))
    assert f.max() == pytest.approx(1.0, abs=0.02)
    assert r[f > 0].max() <= R * (1 + 1e-12)
    # the blanked overscan of the raster and the Lissajous stays within overscan x R per axis
    over = getattr(pattern, "overscan", 1.0)
    assert np.abs(p).max() <= over * R * (1 + 1e-12)


@pytest.mark.parametrize("pattern, tol", [(RingsPattern(), 1e-12), (SpiralPattern(), 1e-3), (RasterPattern(lines=32), 0.02),
                                          (LissajousPattern(), 0.02)], ids=lambda p: type(p).__name__)
def test_power_modulation_gives_a_uniform_dose_per_area(pattern, tol) -> None:
    """The power-weighted share of the period with the spot within radius r is (r / R)^2, the
    disc's own area share: a uniform dose per area.  Exact for the rings at their annuli's edges
    and for the spiral; to the lines' spacing for the raster; to the figure's filling for the
    Lissajous."""
    _, p, f = period_samples(pattern, 200000)
    r = np.hypot(p[:, 0], p[:, 1])
    edges = np.linspace(0.2, 1.0, 5) * R if not isinstance(pattern, RingsPattern) else np.arange(1, 6) / 5 * R
    share = np.array([f[r <= e + 1e-12].sum() for e in edges]) / f.sum()
    assert share == pytest.approx((edges / R) ** 2, abs=tol)


def test_without_the_modulation_the_dose_is_not_uniform() -> None:
    """The check above can fail: the rings at one power and the Lissajous unmodulated put too
    much dose at the centre and the rim respectively."""
    _, p, _ = period_samples(RingsPattern(), 100000)
    r = np.hypot(p[:, 0], p[:, 1])
    assert np.mean(r <= 0.2 * R + 1e-12) > 0.04 * 4  # the inner ring holds 20 % of the time, its annulus 4 % of the area
    lj = LissajousPattern()
    _, p, _ = period_samples(lj, 200000)
    r = np.hypot(p[:, 0], p[:, 1])
    inside = r <= R
    assert np.mean(r[inside] <= 0.5 * R) < 0.25 - 0.03


def test_uniform_ring_time_average_is_the_closed_form() -> None:
    """One ring turned uniformly: the time average of the sampled spot on fine cells is the angle
    average (2P / (pi w^2)) exp(-2 (r^2 + rho^2) / w^2) I0(4 r rho / w^2), radially symmetric."""
    pat = RingsPattern(n_rings=1, outer_s=0.6 * math.sqrt(2.0), jump_fraction=0.0)  # one ring at 0.6 R
    e = np.linspace(-8e-3, 8e-3, 161)  # 0.1 mm cells
    w = 1.2e-3
    avg = average_irradiance(pat, e, e, (0.0, 0.0), w, peak_power_w=2.0, n_samples=4096)
    c = 0.5 * (e[1:] + e[:-1])
    X, Y = np.meshgrid(c, c, indexing="ij")
    want = ring_average_irradiance(np.hypot(X, Y), 0.6 * R, w, 2.0)
    # cell averages against point values: second order in cell / w, (0.1/1.2)^2 / 24 of the curvature
    assert np.abs(avg - want).max() <= 0.01 * want.max()
    assert avg.sum() * 1e-8 == pytest.approx(2.0, rel=1e-3)  # all the power, on 0.01 mm^2 cells
    # radially symmetric: unchanged by a quarter turn and by the mirrors, on the symmetric cells
    for other in (avg.T, avg[::-1, :], avg[:, ::-1]):
        assert np.abs(other - avg).max() <= 1e-3 * avg.max()


@pytest.mark.parametrize("pattern", [RingsPattern(n_rings=10), SpiralPattern(), RasterPattern(), LissajousPattern()],
                         ids=lambda p: type(p).__name__)
def test_time_average_is_flat_in_the_disc_interior(pattern) -> None:
    """Under a spot wider than twice the paths' spacing (1.5 mm; rings 0.5 mm apart, spiral arms
    0.83 mm, lines 0.63 mm), each pattern's time average is flat within a few per cent away from
    the rim (the uniform dose per area, smoothed by the spot).  Rings under a spot only 1.5
    annuli wide are not (the innermost ring's blur is 10-15 % off the disc's at the centre)."""
    e = np.linspace(-7e-3, 7e-3, 71)
    avg = average_irradiance(pattern, e, e, (0.0, 0.0), 1.5e-3, n_samples=8192)
    c = 0.5 * (e[1:] + e[:-1])
    X, Y = np.meshgrid(c, c, indexing="ij")
    core = np.hypot(X, Y) <= 2.5e-3
    v = avg[core]
    assert v.max() / v.min() - 1.0 < 0.06


def test_zone_maps_split_the_average() -> None:
    pat = SpiralPattern()
    e = np.linspace(-8e-3, 8e-3, 41)
    edges = np.array([0.0, 2e-3, 3.5e-3, 5.1e-3])
    maps = zone_maps(pat, edges, e, e, (1e-3, -2e-3), 1e-3, n_samples=4096)
    whole = average_irradiance(pat, e, e, (1e-3, -2e-3), 1e-3, n_samples=4096)
    assert np.allclose(maps.sum(axis=0), whole, rtol=1e-12, atol=1e-9)
    duty = zone_duty(pat, edges, n_samples=4096)
    # the spiral at a constant power: each zone's duty is its share of the disc's area
    assert duty == pytest.approx(np.diff(np.minimum(edges, R) ** 2) / R**2, abs=2e-3)
    cell = (e[1] - e[0]) ** 2
    # each zone's map holds its duty's power, bar the Gaussian's tail beyond the 16 mm window
    assert maps.sum(axis=(1, 2)) * cell == pytest.approx(duty, rel=1e-3)


def test_bad_patterns_raise() -> None:
    with pytest.raises(ParameterError, match="rate_hz"):
        RingsPattern(rate_hz=0.0)
    with pytest.raises(ParameterError, match="n_rings"):
        RingsPattern(n_rings=0)
    with pytest.raises(ParameterError, match="lines"):
        RasterPattern(lines=15)
    with pytest.raises(ParameterError, match="coprime"):
        LissajousPattern(a=4, b=6)
    with pytest.raises(ParameterError, match="turns"):
        SpiralPattern(turns=0.5)
    assert set(PATTERNS) == {"rings", "spiral", "raster", "lissajous", "circle"}
    assert replace(RingsPattern(), rate_hz=50.0).period_s == pytest.approx(0.02)
    assert math.isclose(SpiralPattern(rate_hz=40.0).period_s, 0.025)
