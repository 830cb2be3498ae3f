"""The solvers' explicit corrections (lasertwin.bench.fast.extras for the axisymmetric solver,
lasertwin.physics.bioheat.corrections for the 3-D one) against closed forms, on 1-D columns
(one ring / one lateral cell, insulated sides) where both solvers are the same slab:

* kappa(T) = kappa0 (1 + beta theta): with the Kirchhoff variable U = theta + beta theta^2 / 2 a
  slab heated at its insulated top by a flux absorbed there and held at T0 at its bottom has the
  steady U(0) = (I / kappa0) (L - (1 - exp(-mu L)) / mu), so theta(0) = (sqrt(1 + 2 beta U) - 1) / beta;
* the evaporative sink on a slab held at T_b below: the steady surface solves
  (T_b - T_s) / R = h (T_s - T_air) + q_evap(T_s) (R the resistance from the face to the top cell);
* the fluctuation's flux with dh held: a semi-infinite block cooled by convection of h from t = 0,
  theta_s = (T_air - T0) (1 - erfcx(h sqrt(alpha t) / kappa)) (Carslaw & Jaeger, 2.7);

and the energy ledger, the sign of the sink, the tick-halving convergence at 10 ms and the
off state (bit for bit today's solver).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import erfcx

from lasertwin.bench.fast.axisym import AxisymGrid, AxisymSolver, gaussian_ring_average
from lasertwin.physics.air import AirConfig
from lasertwin.physics.bioheat import BioheatSolver, Boundary, Face, Grid
from lasertwin.physics.evaporation import EvaporationConfig, evaporation_flux_w_per_m2
from lasertwin.physics.exchange import exchange_parameters
from lasertwin.physics.tissue import get_tissue

GELATIN = get_tissue("gelatin")
T0 = GELATIN.initial_temperature_c
KAPPA = GELATIN.conductivity_w_per_m_k


def _z_edges(depth_m: float, top_m: float = 1e-6, growth: float = 1.3, cap_m: float = 1e-4) -> np.ndarray:
    edges = [0.0]
    dz = top_m
    while edges[-1] < depth_m - 1e-12:
        edges.append(min(edges[-1] + dz, depth_m))
        dz = min(dz * growth, cap_m)
    return np.array(edges)


class Column:
    """One 1-D column on either solver, stepped with a uniform irradiance and a held dh."""

    def __init__(self, kind: str, tissue, z_edges: np.ndarray, boundary: Boundary) -> None:
        self.kind = kind
        if kind == "axisym":
            self.solver = AxisymSolver(tissue, AxisymGrid(np.array([0.0, 1e-3]), z_edges), boundary)
            self._area = self.solver.grid.ring_areas_m2
        else:
            self.solver = BioheatSolver(tissue, Grid(np.array([-1e-3, 1e-3]), np.array([-1e-3, 1e-3]), z_edges), boundary)

    def set_exchange(self, exchange: np.ndarray) -> None:
        self.solver.set_exchange(exchange)

    def step(self, dt: float, irradiance: float = 0.0, dh: float = 0.0) -> None:
        if self.kind == "axisym":
            self.solver.step_power(dt, np.array([irradiance]) * self._area, dh)
        else:
            self.solver.dh_w_per_m2_k = dh
            self.solver.step(dt, np.full((1, 1), irradiance))

    def surface_c(self) -> float:
        return float(np.ravel(self.solver.surface_temperature_c())[0])


KINDS = ("axisym", "full")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("beta", [0.0, 0.003, -0.003])
def test_kirchhoff_steady_state_of_a_heated_slab(kind, beta):
    """Linear kappa(T) at 55 K above T0 (beta = +0.3 %/K) lowers the top by 4.6 K against
    constant kappa (-0.3 %/K raises it by 6.1 K); the solver's steady top is the closed form's within 0.02 K (the grid's
    error: two-point fluxes are exact for a linear U; the bottom half cell keeps kappa0 where
    theta = 0, which is exact there)."""
    depth = 2e-3
    z = _z_edges(depth)
    mu = 1.0 / float(z[1])
    col = Column(kind, GELATIN.with_(conductivity_per_k=beta, absorption_per_m=mu), z,
                 Boundary.insulated(bottom=Face.fixed()))
    irradiance = 60.0 * KAPPA / depth
    for _ in range(300):  # 300 s: 25 times the slowest mode's time constant (12 s)
        col.step(1.0, irradiance)
    u = irradiance / KAPPA * (depth - (1.0 - math.exp(-mu * depth)) / mu)
    expected = u if beta == 0.0 else (math.sqrt(1.0 + 2.0 * beta * u) - 1.0) / beta
    assert col.surface_c() - T0 == pytest.approx(expected, abs=0.02)
    if beta != 0.0:
        assert abs(u - expected) > 4.0  # the effect is resolved: 200 times the tolerance


@pytest.mark.parametrize("kind", KINDS)
def test_evaporation_steady_state_of_a_slab_held_warm_below(kind):
    depth, h, t_bottom, t_air = 2e-3, 10.0, 45.0, 22.0
    z = _z_edges(depth)
    col = Column(kind, GELATIN, z, Boundary.insulated(top=Face.convective(h, t_air), bottom=Face.fixed(t_bottom)))
    evap = EvaporationConfig(enabled=True, convective_h_w_per_m2_k=h, relative_humidity=0.5, air_temperature_c=t_air)
    col.set_exchange(exchange_parameters(evap, AirConfig(), 1.0, t_air))
    for _ in range(300):
        col.step(1.0)
    dz0 = float(z[1])
    resistance = (depth - 0.5 * dz0) / KAPPA
    h_eff = 1.0 / (1.0 / h + 0.5 * dz0 / KAPPA)

    def balance(ts):
        return (t_bottom - ts) / resistance - h_eff * (ts - t_air) - evaporation_flux_w_per_m2(ts, h, 1.0, 0.5, t_air)

    expected = brentq(balance, t_air - 10.0, t_bottom)
    without = brentq(lambda ts: (t_bottom - ts) / resistance - h_eff * (ts - t_air), t_air, t_bottom)
    assert col.surface_c() == pytest.approx(expected, abs=1e-4)
    assert without - expected > 0.3  # the sink cools the surface, 3000 times the tolerance
    assert col.solver.energy.lost_j["evaporation"] > 0.0


@pytest.mark.parametrize("kind", KINDS)
def test_fluctuation_flux_with_dh_held_is_the_convective_closed_form(kind):
    """Top insulated in the modes; the explicit flux -dh (T_s - T_air) alone cools it, within
    0.2 % of the closed form's cooling (the depth grid's error, 0.1 % at 2 s; the tick's lag,
    the flux at the tick's start, moves it by 0.005 % between 10 and 5 ms ticks)."""
    dh, t_air = 50.0, T0 - 20.0
    col = Column(kind, GELATIN, _z_edges(15e-3), Boundary.insulated())
    col.set_exchange(exchange_parameters(EvaporationConfig(), AirConfig(h_rms_w_per_m2_k=1.0, air_temperature_c=t_air),
                                         1.0, T0))
    alpha = GELATIN.diffusivity_m2_per_s
    k = 0
    for t_check in (2.0, 10.0, 30.0):
        while k * 0.01 < t_check - 1e-9:
            col.step(0.01, 0.0, dh)
            k += 1
        closed = (t_air - T0) * (1.0 - erfcx(dh * math.sqrt(alpha * t_check) / KAPPA))
        assert col.surface_c() - T0 == pytest.approx(closed, rel=2e-3), t_check


def _spot_run(tissue, dt: float, seconds: float, exchange: np.ndarray | None, dh: float = 0.0):
    grid = AxisymGrid.default()
    s = AxisymSolver(tissue, grid)
    if exchange is not None:
        s.set_exchange(exchange)
    q = gaussian_ring_average(grid.r_edges_m, 1e-3, 0.3) * grid.ring_areas_m2
    for _ in range(int(round(seconds / dt))):
        s.step_power(dt, q, dh)
    return s


ON = exchange_parameters(EvaporationConfig(enabled=True), AirConfig(h_rms_w_per_m2_k=2.0), 1.0, T0)


@pytest.mark.parametrize("beta, exchange", [(0.003, None), (0.0, ON), (0.003, ON)])
def test_halving_the_tick_changes_a_heated_spot_little(beta, exchange):
    """A 0.3 W, 1 mm spot on liver for 4 s (the centre 100-120 K above T0, so |beta theta| ~ 0.36
    with beta = 0.3 %/K): the centre at 10 ms and at 5 ms ticks differs by 0.002-0.0034 K, tested
    < 0.01 K (< 0.01 % of the rise), and the explicit corrections are first order (5 ms vs 2.5 ms
    half that, tested < 0.7 of it)."""
    tissue = get_tissue("liver").with_(conductivity_per_k=beta)
    centre = [_spot_run(tissue, dt, 4.0, exchange, 1.0).surface_temperature_c()[0] for dt in (0.01, 0.005, 0.0025)]
    assert abs(centre[0] - centre[1]) < 0.01
    assert abs(centre[1] - centre[2]) < 0.7 * abs(centre[0] - centre[1]) + 1e-9


@pytest.mark.parametrize("kind", KINDS)
def test_ledger_closes_with_every_correction_on(kind):
    tissue = get_tissue("liver").with_(conductivity_per_k=0.003, absorption_per_m=1e5)
    z = _z_edges(3e-3, top_m=5e-6, cap_m=2e-4)
    col = Column(kind, tissue, z, Boundary.insulated(top=Face.convective(15.0), bottom=Face.fixed()))
    col.set_exchange(ON)
    rng = np.random.default_rng(0)
    for _ in range(200):
        col.step(0.01, 2e5, float(rng.normal(0.0, 5.0)))
    e = col.solver.energy
    assert e.lost_j["evaporation"] > 0.01 * e.absorbed_j
    assert abs(e.lost_j["air"]) > 0.0
    assert abs(e.residual_j) < 1e-9 * e.absorbed_j


@pytest.mark.parametrize("kind", KINDS)
def test_off_is_todays_solver_bit_for_bit(kind):
    z = _z_edges(3e-3, top_m=5e-6, cap_m=2e-4)
    tissue = get_tissue("liver").with_(absorption_per_m=1e5)
    plain = Column(kind, tissue, z, Boundary())
    off = Column(kind, tissue.with_(conductivity_per_k=0.0), z, Boundary())
    off.set_exchange(exchange_parameters(EvaporationConfig(), AirConfig(), 1.0, T0))
    for col in (plain, off):
        for _ in range(50):
            col.step(0.01, 2e5)
    assert col.solver.energy == plain.solver.energy
    np.testing.assert_array_equal(off.solver.temperature_c(), plain.solver.temperature_c())
    assert "evaporation" not in off.solver.energy.lost_j


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_kirchhoff_power_is_the_discrete_laplacian_of_theta_squared(axis):
    """On a uniform grid theta^2 = u^2 along one axis has lap theta^2 = 2 exactly for two-point
    fluxes: every interior cell gets (kappa beta / 2) 2 V; the end cells lose what the interior
    gains (the correction makes no energy: its sum is zero)."""
    from lasertwin.physics.bioheat.corrections import kirchhoff_power_w

    n, d = 6, 1e-4
    widths = [np.full(4, 2e-4), np.full(5, 3e-4), np.full(3, 5e-4)]
    widths[axis] = np.full(n, d)
    centres = (np.arange(n) + 0.5) * d
    shape = [1, 1, 1]
    shape[axis] = n
    theta = np.broadcast_to(centres.reshape(shape), tuple(w.size for w in widths)).copy()
    p = kirchhoff_power_w(theta, tuple(widths), 0.5, 0.0013)
    volume = np.prod([w[0] for w in widths])
    inner = [slice(None)] * 3
    inner[axis] = slice(1, -1)
    np.testing.assert_allclose(p[tuple(inner)], 0.5 * 0.0013 * 2.0 * volume, rtol=1e-9)
    assert abs(p.sum()) < 1e-12 * np.abs(p).sum()
