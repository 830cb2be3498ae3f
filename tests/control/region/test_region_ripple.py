"""Tests of lasertwin.control.region.ripple: the periodic surface answer against the solver, the ring's
modulation against quadrature, the turn rate against the arm's limits."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.physics.bioheat import BioheatSolver, Boundary, Face, Grid
from lasertwin.exceptions import ParameterError
from lasertwin.control.region.ripple import max_turn_rate_rad_per_s, periodic_surface_gain_k_per_w_m2, ring_modulation
from lasertwin.physics.tissue import get_tissue


def _column_grid() -> Grid:
    """One lateral cell (insulated sides: a laterally uniform source is then exactly 1-D), a
    1 um top cell growing by 8 % to 20 um, 3 mm deep (25 skin depths at 3 Hz)."""
    z = [0.0]
    dz = 1e-6
    while z[-1] < 3e-3:
        z.append(z[-1] + dz)
        dz = min(dz * 1.08, 2e-5)
    return Grid(np.array([-5e-4, 5e-4]), np.array([-5e-4, 5e-4]), np.array(z))


@pytest.mark.parametrize("freq_hz, h", [(3.0, 200.0), (0.5, 200.0), (3.0, 0.0)])
def test_periodic_gain_is_the_solvers_answer_to_a_modulated_source(freq_hz: float, h: float) -> None:
    tissue = get_tissue("gelatin")
    bnd = Boundary.insulated(top=Face.convective(h), bottom=Face.fixed())
    grid = _column_grid()
    on = BioheatSolver(tissue, grid, bnd)
    dc = BioheatSolver(tissue, grid, bnd)
    w = 2 * math.pi * freq_hz
    n_per = 100
    dt = 1.0 / (freq_hz * n_per)
    i0 = 1e4  # [W/m^2]; the difference of the two runs is the answer to i0 cos(w t) alone
    n_periods, n_fit = 24, 6
    diff = []
    for k in range(n_periods * n_per):
        t0, t1 = k * dt, (k + 1) * dt
        mean_cos = (math.sin(w * t1) - math.sin(w * t0)) / (w * dt)  # the step's average of cos
        on.step(dt, np.full((1, 1), i0 * (1.0 + mean_cos)))
        dc.step(dt, np.full((1, 1), i0))
        diff.append(float(on.surface_temperature_c()[0, 0] - dc.surface_temperature_c()[0, 0]))
    d = np.array(diff[-n_fit * n_per:])
    t = dt * np.arange(n_periods * n_per - n_fit * n_per + 1, n_periods * n_per + 1)
    c = 2.0 / d.size * np.sum(d * np.exp(-1j * w * t))  # the fundamental's complex amplitude
    # the held step averages carry the fundamental times sinc(w dt / 2)^2 (average, then hold)
    s = math.sin(w * dt / 2) / (w * dt / 2)
    want = periodic_surface_gain_k_per_w_m2(tissue, w, h) * i0 * s * s
    assert abs(c) == pytest.approx(want, rel=0.01)


def test_periodic_gain_has_its_limits() -> None:
    t = replace(get_tissue("gelatin"), absorption_per_m=1e9)  # a surface source
    e = math.sqrt(t.conductivity_w_per_m_k * t.heat_capacity_j_per_m3_k)  # effusivity
    w = 2 * math.pi * 3.0
    # no loss: the half-space's 1 / (e sqrt(w)); a loss far above e sqrt(w): 1 / h
    assert periodic_surface_gain_k_per_w_m2(t, w, 0.0) == pytest.approx(1.0 / (e * math.sqrt(w)), rel=1e-5)
    assert periodic_surface_gain_k_per_w_m2(t, w, 1e9) == pytest.approx(1e-9, rel=1e-4)
    with pytest.raises(ParameterError, match="omega_rad_per_s"):
        periodic_surface_gain_k_per_w_m2(t, 0.0, 200.0)


@pytest.mark.parametrize("r, rho, w", [(4.5e-3, 5.25e-3, 7e-3), (2e-3, 5e-3, 3e-3), (5e-3, 1e-3, 12e-3)])
def test_ring_modulation_is_the_fourier_coefficient_along_the_circle(r: float, rho: float, w: float) -> None:
    phi = np.linspace(0.0, 2 * math.pi, 20001)[:-1]
    g = np.exp(-2.0 * (r * r + rho * rho - 2 * r * rho * np.cos(phi)) / (w * w))  # the spot at angle phi
    want = 2.0 * np.mean(g * np.cos(phi)) / np.mean(g)
    assert float(ring_modulation(r, rho, w)) == pytest.approx(want, rel=1e-9)
    assert float(ring_modulation(0.0, rho, w)) == 0.0  # the centre sees the spot at one distance


def test_turn_rate_is_bound_by_the_arm() -> None:
    assert max_turn_rate_rad_per_s(5e-3, 2.4, 0.3) == pytest.approx(math.sqrt(2.4 / 5e-3))
    assert max_turn_rate_rad_per_s(0.5, 2.4, 0.3) == pytest.approx(0.3 / 0.5)  # the speed limit binds
    with pytest.raises(ParameterError, match="ring_radius_m"):
        max_turn_rate_rad_per_s(0.0, 2.4, 0.3)


@pytest.mark.parametrize("call, name, unit", [
    (lambda: periodic_surface_gain_k_per_w_m2(get_tissue("gelatin"), -1.0, 200.0), "omega_rad_per_s", "rad/s"),
    (lambda: periodic_surface_gain_k_per_w_m2(get_tissue("gelatin"), 1.0, -1.0), "h_w_per_m2_k", "W/(m^2 K)"),
    (lambda: ring_modulation(1e-3, -1.0, 1e-3), "ring_radius_m", "m"),
    (lambda: ring_modulation(1e-3, 1e-3, 0.0), "spot_radius_m", "m"),
    (lambda: max_turn_rate_rad_per_s(-1.0, 2.4, 0.3), "ring_radius_m", "m"),
    (lambda: max_turn_rate_rad_per_s(1e-3, 0.0, 0.3), "max_accel_m_per_s2", "m/s^2"),
    (lambda: max_turn_rate_rad_per_s(1e-3, 2.4, -0.3), "max_speed_m_per_s", "m/s"),
])
def test_bad_input_names_the_parameter_and_its_unit(call, name: str, unit: str) -> None:  # noqa: ANN001
    with pytest.raises(ParameterError) as err:
        call()
    assert str(err.value).startswith(f"{name}=") and f"[{unit}]" in str(err.value)
