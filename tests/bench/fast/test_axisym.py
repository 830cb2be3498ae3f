"""Tests of lasertwin.bench.fast.axisym against closed forms, conservation and the 3-D solver.

Closed forms (as tests/physics/test_bioheat.py; Carslaw & Jaeger):
* surface-absorbed Gaussian beam on an insulated semi-infinite medium, centre:
  dT(0, t) = I0 a/(kappa sqrt(pi)) arctan(2 sqrt(alpha t)/a), a = w/sqrt(2), I0 = 2P/(pi w^2);
* uniform flux q absorbed by Beer-Lambert's law (mu) on a semi-infinite slab:
  dT_s = q/(kappa mu) (2 mu sqrt(alpha t/pi) - 1 + erfcx(mu sqrt(alpha t))).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erfcx

from lasertwin.bench.fast.axisym import AXISYM_FACES, AxisymGrid, AxisymSolver, RadialSampler, gaussian_ring_average
from lasertwin.physics.bioheat import Boundary, BioheatSolver, Face, Grid
from lasertwin.physics.camera import sample_surface
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import gaussian_cell_average
from lasertwin.physics.tissue import get_tissue

GELATIN = get_tissue("gelatin")
KAPPA = GELATIN.conductivity_w_per_m_k
CV = GELATIN.heat_capacity_j_per_m3_k
ALPHA = KAPPA / CV
T0 = GELATIN.initial_temperature_c
TIMES_S = (1.0, 5.0, 20.0, 90.0)


def arctan_centre_rise(radius_m: float, t_s: float, power_w: float) -> float:
    a = radius_m / math.sqrt(2.0)
    i0 = 2.0 * power_w / (math.pi * radius_m**2)
    return i0 * a / (KAPPA * math.sqrt(math.pi)) * math.atan(2.0 * math.sqrt(ALPHA * t_s) / a)


@pytest.fixture(scope="module")
def grid() -> AxisymGrid:
    return AxisymGrid.default()


@pytest.mark.parametrize("radius_m", [1e-3, 3e-3, 10e-3])
def test_gaussian_centre_matches_arctan_form(grid: AxisymGrid, radius_m: float) -> None:
    """mu_a = 1/dz_0 (surface absorption on this grid): its 1 um depth lowers the centre by
    ~sqrt(pi)/(2 mu_a sqrt(alpha t)) = 0.24 % at 1 s, inside the 1 % tolerance."""
    solver = AxisymSolver(GELATIN.with_(absorption_per_m=1.0 / float(grid.dz_m[0])), grid, Boundary.insulated())
    centre = RadialSampler(grid, [0.0])
    irr = gaussian_ring_average(grid.r_edges_m, radius_m, 1.0)
    t_prev = 0.0
    for t in TIMES_S:
        solver.step(t - t_prev, irr)  # exact in time: one step per sample time
        t_prev = t
        rise = centre(solver.surface_temperature_c())[0] - T0
        assert rise == pytest.approx(arctan_centre_rise(radius_m, t, 1.0), rel=0.01), t


def test_uniform_flux_beer_lambert(grid: AxisymGrid) -> None:
    solver = AxisymSolver(GELATIN, grid, Boundary.insulated())
    q = 1.0e4
    mu = GELATIN.absorption_per_m
    t_prev = 0.0
    for t in TIMES_S:
        solver.step(t - t_prev, np.full(grid.shape[0], q))
        t_prev = t
        rise = solver.surface_temperature_c() - T0
        x = mu * math.sqrt(ALPHA * t)
        exact = q / (KAPPA * mu) * (2.0 * x / math.sqrt(math.pi) - 1.0 + erfcx(x))
        assert np.allclose(rise, exact, rtol=0.01, atol=0.0), t
        assert np.ptp(rise) <= 1e-9 * exact  # a uniform flux stays uniform across the rings


def test_ring_average_is_exact() -> None:
    edges = np.array([0.0, 1e-4, 1e-3, 2e-3, 0.04])
    irr = gaussian_ring_average(edges, 1e-3, 2.0)
    ring_power = irr * math.pi * np.diff(edges**2)
    assert ring_power[0] == pytest.approx(2.0 * (1.0 - math.exp(-2.0 * 1e-8 / 1e-6)), rel=1e-12)
    assert ring_power.sum() == pytest.approx(2.0 * (1.0 - math.exp(-2.0 * 0.04**2 / 1e-6)), rel=1e-12)


@pytest.mark.parametrize(
    "boundary",
    [Boundary.insulated(), Boundary(),
     Boundary(ambient_c=26.0, top_radiation=True, bottom=Face.fixed(19.0),
              x_min=Face.fixed(30.0), x_max=Face.fixed(30.0), y_min=Face.fixed(30.0), y_max=Face.fixed(30.0))],
    ids=["insulated", "default", "forced"],
)
def test_energy_ledger_closes(boundary: Boundary) -> None:
    grid = AxisymGrid.graded(radius_m=0.01, z_edges_m=Grid.graded(size_m=(0.02, 0.02, 0.005), top_cell_m=5e-6,
                                                                depth_growth=1.5).z_edges_m,
                             core_cell_m=2e-4, radial_growth=1.3)
    solver = AxisymSolver(GELATIN, grid, boundary)
    absorbed = 0.0
    for k, w in enumerate(1e-3 + 3e-3 * np.sin(np.linspace(0.0, 3.0, 300)) ** 2):
        irr = gaussian_ring_average(grid.r_edges_m, float(w), 0.5)
        dt = 0.01 if k % 7 else 0.023
        solver.step(dt, irr)
        absorbed += dt * float(irr @ grid.ring_areas_m2) * solver.absorbed_fraction
        if k == 150:
            solver.set_tissue(GELATIN.with_(conductivity_w_per_m_k=2.0 * KAPPA))
    led = solver.energy
    assert set(led.lost_j) == set(AXISYM_FACES)
    assert led.absorbed_j == pytest.approx(absorbed, rel=1e-12)
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j
    if boundary.top.kind == "insulated":
        assert all(v == 0.0 for v in led.lost_j.values())
    else:
        assert abs(led.lost_j["top"]) > 1e-2 * led.absorbed_j


def test_top_loss_matches_direct_time_integral() -> None:
    grid = AxisymGrid.graded(radius_m=0.01, core_cell_m=2e-4, radial_growth=1.3)
    solver = AxisymSolver(GELATIN, grid, Boundary.insulated(top=Face.convective(200.0)))
    irr = gaussian_ring_average(grid.r_edges_m, 2e-3, 0.5)
    g_top = 1.0 / (1.0 / 200.0 + 0.5 * grid.dz_m[0] / KAPPA)
    rate = lambda: g_top * float(grid.ring_areas_m2 @ (solver.surface_temperature_c() - T0))  # noqa: E731
    dt, total, r0 = 0.005, 0.0, rate()
    for _ in range(400):
        solver.step(dt, irr)
        r1 = rate()
        total += 0.5 * dt * (r0 + r1)
        r0 = r1
    assert solver.energy.lost_j["top"] == pytest.approx(total, rel=1e-4)


def test_matches_3d_solver_on_a_normal_beam() -> None:
    """A 3 mm spot of 0.88 W on gelatin, default faces, 24 x 24 x 10 mm block: the axisymmetric
    rise within 0.2 % (of the centre rise) of the 3-D solver's at the centre and at r = w/2, w,
    after 2 and 10 s.  The 3-D grid is finer than the default (0.1 mm core, growth 1.1) so that
    its own lateral error stays below the tolerance."""
    g3 = Grid.graded(size_m=(0.024, 0.024, 0.01), core_half_width_m=1.5e-3, core_cell_m=1e-4,
                     lateral_growth=1.1, max_lateral_cell_m=1e-3, top_cell_m=1e-6, depth_growth=1.3)
    ga = AxisymGrid.from_grid(g3)
    w, p = 3e-3, 0.88
    s3 = BioheatSolver(GELATIN, g3)
    sa = AxisymSolver(GELATIN, ga)
    probes = np.array([0.0, 0.5 * w, w])
    sampler = RadialSampler(ga, probes)
    irr3 = gaussian_cell_average(g3.x_edges_m, g3.y_edges_m, (0.0, 0.0), w, p)
    irra = gaussian_ring_average(ga.r_edges_m, w, p)
    t_prev = 0.0
    for t in (2.0, 10.0):
        s3.step(t - t_prev, irr3)
        sa.step(t - t_prev, irra)
        t_prev = t
        rise3 = sample_surface(g3.x_centres_m, g3.y_centres_m, s3.surface_temperature_c(),
                               np.column_stack([probes, np.zeros(3)])) - T0
        risea = sampler(sa.surface_temperature_c()) - T0
        assert np.max(np.abs(risea - rise3)) <= 0.002 * rise3[0], (t, risea, rise3)


def test_rejects_what_it_cannot_represent() -> None:
    with pytest.raises(ParameterError, match="boundary"):
        AxisymSolver(GELATIN, AxisymGrid.default(), Boundary(x_min=Face.insulated()))
    with pytest.raises(ParameterError, match="z_edges_m"):
        AxisymSolver(GELATIN, AxisymGrid(np.array([0.0, 1e-3]), np.array([0.0, 1e-3])))
    with pytest.raises(ParameterError, match="r_edges_m"):
        AxisymGrid(np.array([1e-4, 1e-3]), np.array([0.0, 1e-3]))
    solver = AxisymSolver(GELATIN)
    with pytest.raises(ParameterError, match="irradiance"):
        solver.step(0.01, np.full(3, 1.0))
    with pytest.raises(ParameterError, match="dt_s"):
        solver.step(-0.01, np.zeros(solver.grid.shape[0]))
    assert solver.time_s == 0.0


def _thin_slab_top_c(bottom, duration_s=300.0, depth_m=2e-3, flux_w_per_m2=2e3):
    """Top temperature [degC] of a thin slab under a uniform absorbed flux, top and sides
    insulated (a 1-D problem), after ``duration_s``; and the solver's ledger."""
    from lasertwin.physics.bioheat import Face
    from lasertwin.physics.tissue import get_tissue

    tissue = get_tissue("gelatin")
    z = np.unique(np.concatenate([np.linspace(0.0, 1e-4, 11), np.linspace(1e-4, depth_m, 39)]))  # top layers < 1/mu_a
    grid = AxisymGrid.graded(radius_m=0.01, z_edges_m=z)
    boundary = Boundary(top=Face.insulated(), bottom=bottom, x_min=Face.insulated(), x_max=Face.insulated(),
                        y_min=Face.insulated(), y_max=Face.insulated())
    solver = AxisymSolver(tissue, grid, boundary)
    absorbed = flux_w_per_m2 * grid.ring_areas_m2 / solver.absorbed_fraction  # so that the flux is what is absorbed
    for _ in range(int(duration_s / 0.5)):
        solver.step_power(0.5, absorbed)
    return float(solver.surface_temperature_c()[0]), solver.energy, tissue


def test_a_long_heating_of_a_thin_block_feels_its_bottom_face():
    from lasertwin.physics.bioheat import Face

    depth, flux = 2e-3, 2e3
    top_fixed, energy, tissue = _thin_slab_top_c(Face.fixed(), depth_m=depth, flux_w_per_m2=flux)
    # steady 1-D conduction to a bottom held at the initial temperature: T_top - T_0 = q'' L / kappa
    # (less the top layer's half-thickness and the absorption depth: within a few per cent)
    rise = top_fixed - tissue.initial_temperature_c
    assert rise == pytest.approx(flux * depth / tissue.conductivity_w_per_m_k, rel=0.05)
    assert energy.lost_j["bottom"] == pytest.approx(energy.absorbed_j - energy.stored_j, rel=1e-6)
    assert energy.lost_j["bottom"] > 0.5 * energy.absorbed_j  # most of it leaves through the table
    # an insulated bottom keeps it all: the block heats on, far past the conducting case
    top_insulated, energy_i, _ = _thin_slab_top_c(Face.insulated(), depth_m=depth, flux_w_per_m2=flux)
    assert abs(energy_i.lost_j["bottom"]) < 1e-9 * energy_i.absorbed_j
    assert top_insulated - tissue.initial_temperature_c > 3.0 * rise
