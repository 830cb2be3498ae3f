"""Tests of lasertwin.control.region.patterns.circle: one offset spot turning about the aim is a
circle at its radius with a constant power, its time average is the ring's closed form, and,
having no jump, the mirrors follow it with the second-order servo's steady-state sine error."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.scanner import ScannerConfig
from lasertwin.control.region.patterns import (CirclePattern, RingsPattern, average_irradiance, period_samples,
                                               ring_average_irradiance, zone_duty)
from lasertwin.control.region.scancontrol import servo_delay_s, tracking_error_m

R = 5e-3


def test_circle_is_a_constant_power_circle_of_its_radius_with_its_period() -> None:
    pat = CirclePattern(rate_hz=200.0, ring_s=0.5)
    t, p, f = period_samples(pat, 4000)
    assert np.hypot(p[:, 0], p[:, 1]) == pytest.approx(0.5 * R, rel=1e-12)
    assert np.all(f == 1.0)
    t2 = t + 0.123e-3
    assert np.allclose(pat.offset_m(t2 + 3 * pat.period_s), pat.offset_m(t2), atol=1e-12)
    # a half period later the spot is opposite: the figure is one turn, not a shorter repeat
    assert np.allclose(pat.offset_m(t2 + 0.5 * pat.period_s), -pat.offset_m(t2), atol=1e-12)
    # one zone, the whole disc, lit all the time
    assert zone_duty(pat, pat.annulus_edges_m) == pytest.approx([1.0])
    # s = 0: a still spot at the aim
    assert np.all(CirclePattern(ring_s=0.0).offset_m(t) == 0.0)


def test_circle_time_average_is_the_ring_closed_form_and_unblanked() -> None:
    """The circle's average is (2P / (pi w^2)) exp(-2 (r^2 + rho^2) / w^2) I0(4 r rho / w^2) with
    all the power; today's one-ring pattern loses its blanked transfer's 10 % of the time to a
    jump of zero length."""
    pat = CirclePattern(ring_s=0.6)
    e = np.linspace(-9e-3, 9e-3, 181)  # 0.1 mm cells
    w = 3e-3
    avg = average_irradiance(pat, e, e, (0.0, 0.0), w, peak_power_w=2.0, n_samples=4096)
    c = 0.5 * (e[1:] + e[:-1])
    X, Y = np.meshgrid(c, c, indexing="ij")
    want = ring_average_irradiance(np.hypot(X, Y), 0.6 * R, w, 2.0)
    assert np.abs(avg - want).max() <= 1e-3 * want.max()
    assert avg.sum() * 1e-8 == pytest.approx(2.0, rel=2e-3)  # all the power but the tail beyond 9 mm
    one_ring = RingsPattern(n_rings=1)
    assert zone_duty(one_ring, one_ring.annulus_edges_m) == pytest.approx([0.9], abs=1e-3)


@pytest.mark.parametrize("rate_hz", [100.0, 300.0])
def test_mirrors_follow_the_circle_with_the_servos_sine_error(rate_hz) -> None:
    """A circle is a sine on each mirror: the led servo's steady error is rho |H(i w) e^(i w tau) - 1|
    with H the second-order law w_n^2 / (w_n^2 - w^2 + 2 i zeta w_n w) (the reference held one 10 us
    servo step adds half a step of lag); against a ring pattern's jumps it is small."""
    sc = ScannerConfig()
    ax = sc.x_axis
    wn, z = ax.omega_n_rad_per_s, ax.damping_ratio
    tau = servo_delay_s(sc)
    rho = 2.5e-3
    pat = CirclePattern(rate_hz=rate_hz, ring_s=rho / R)
    om = 2 * math.pi * rate_hz
    h = wn**2 / (wn**2 - om**2 + 2j * z * wn * om)
    want = rho * abs(h * cmath.exp(1j * om * tau) - 1.0)
    got = tracking_error_m(pat, sc, 0.15, tau, periods=6)
    assert got == pytest.approx(want, rel=0.02)
    # two rings at the same rate (four turns and two jumps per figure) are followed far worse
    assert tracking_error_m(RingsPattern(rate_hz=rate_hz, n_rings=2), sc, 0.15, tau) > 5 * got


def test_bad_circles_raise() -> None:
    with pytest.raises(ParameterError, match="ring_s"):
        CirclePattern(ring_s=1.2)
    with pytest.raises(ParameterError, match="rate_hz"):
        CirclePattern(rate_hz=0.5)
