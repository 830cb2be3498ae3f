"""Tests of lasertwin.physics.bioheat against closed forms and conservation laws.

Closed forms (shared/reference/parameters.md and Carslaw & Jaeger):
* surface-absorbed Gaussian beam, insulated semi-infinite medium, centre:
  dT(0, t) = I0 a/(kappa sqrt(pi)) arctan(2 sqrt(alpha t)/a), a = w/sqrt(2), I0 = 2P/(pi w^2);
* the same beam absorbed by Beer-Lambert's law (mu_a): superposing point sources with their
  images in the insulated surface gives
  dT(0, t) = I0/c_v int_0^t a^2/(a^2 + 4 alpha tau) mu_a erfcx(mu_a sqrt(alpha tau)) dtau,
  which tends to the arctan form as mu_a -> infinity;
* uniform flux q on a semi-infinite slab: dT_s = 2q sqrt(t/(pi kappa c_v)); with Beer-Lambert
  absorption dT_s = q/(kappa mu) (2 mu sqrt(alpha t/pi) - 1 + erfcx(mu sqrt(alpha t)));
* 1-D slab, convection h to T_a on top, T_b fixed at depth L: linear profile.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import erfcx

from lasertwin.physics.bioheat import EFFECTIVE_SURFACE_H_W_PER_M2_K, FACE_NAMES, Boundary, BioheatSolver, Face, Grid
from lasertwin.apps.perf.solver import run_benchmark
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import gaussian_cell_average
from lasertwin.physics.tissue import get_tissue

GELATIN = get_tissue("gelatin")
KAPPA = GELATIN.conductivity_w_per_m_k
CV = GELATIN.heat_capacity_j_per_m3_k
ALPHA = KAPPA / CV
T0 = GELATIN.initial_temperature_c
TIMES_S = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 90.0)


def arctan_centre_rise(radius_m: float, t_s: float, power_w: float) -> float:
    a = radius_m / math.sqrt(2.0)
    i0 = 2.0 * power_w / (math.pi * radius_m**2)
    return i0 * a / (KAPPA * math.sqrt(math.pi)) * math.atan(2.0 * math.sqrt(ALPHA * t_s) / a)


def volumetric_centre_rise(radius_m: float, t_s: float, power_w: float, mu_per_m: float) -> float:
    a2 = radius_m**2 / 2.0
    i0 = 2.0 * power_w / (math.pi * radius_m**2)
    ra = math.sqrt(ALPHA)

    def f(s: float) -> float:  # tau = s^2 removes the tau^-1/2 behaviour at large mu_a
        return 2.0 * s * a2 / (a2 + 4.0 * ALPHA * s * s) * mu_per_m * erfcx(mu_per_m * ra * s)

    knee = min(math.sqrt(t_s), 10.0 / (mu_per_m * ra))
    val, _ = quad(f, 0.0, math.sqrt(t_s), points=[knee], limit=200, epsabs=0.0, epsrel=1e-11)
    return i0 / CV * val


@pytest.fixture(scope="module")
def default_grid() -> Grid:
    return Grid.default()


def centre(grid: Grid) -> tuple[int, int]:
    nx, ny, _ = grid.shape
    assert nx % 2 == 1 and ny % 2 == 1, "graded grids hold one cell centred on x = y = 0"
    assert abs(grid.x_centres_m[nx // 2]) < 1e-12 and abs(grid.y_centres_m[ny // 2]) < 1e-12
    return nx // 2, ny // 2


# ------------------------------------------------------------------------ 1. Gaussian beam
def test_volumetric_reference_tends_to_arctan_form() -> None:
    # The reference of the Beer-Lambert test is itself checked against the surface form.
    for w in (1e-3, 1e-2):
        for t in (1.0, 90.0):
            assert volumetric_centre_rise(w, t, 1.0, 1e9) == pytest.approx(arctan_centre_rise(w, t, 1.0), rel=2e-5)


@pytest.mark.parametrize("radius_m", [1e-3, 3e-3, 10e-3])
def test_gaussian_centre_matches_arctan_form_on_default_grid(default_grid: Grid, radius_m: float) -> None:
    """Surface-absorbed beam: mu_a = 1/dz_0 = 1e6 1/m, the most absorbing tissue the default grid
    accepts.  Its absorption depth (1 um) shifts the centre temperature below the surface-absorbed
    form by ~sqrt(pi)/(2 mu_a sqrt(alpha t)) = 0.24 % at 1 s, inside the 1 % tolerance."""
    grid = default_grid
    tissue = GELATIN.with_(absorption_per_m=1.0 / float(grid.dz_m[0]))
    solver = BioheatSolver(tissue, grid, Boundary.insulated())
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), radius_m, 1.0)
    i, j = centre(grid)
    t_prev = 0.0
    worst = 0.0
    for t in TIMES_S:
        solver.step(t - t_prev, irr)  # exact in time: one step per sample time
        t_prev = t
        rise = solver.surface_temperature_c()[i, j] - T0
        worst = max(worst, abs(rise / arctan_centre_rise(radius_m, t, 1.0) - 1.0))
    assert worst < 0.01


@pytest.mark.parametrize("radius_m", [1e-3, 10e-3])
def test_gaussian_centre_matches_beer_lambert_form_for_gelatin(default_grid: Grid, radius_m: float) -> None:
    """Real gelatin (1/mu_a = 12 um) against the exact volumetric closed form, 1 % for 1-90 s.
    (For a 1 mm spot this differs from the surface-absorbed form by up to 4 %: the volumetric
    correction matters, and the solver resolves it.)"""
    grid = default_grid
    solver = BioheatSolver(GELATIN, grid, Boundary.insulated())
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), radius_m, 1.0)
    i, j = centre(grid)
    t_prev = 0.0
    for t in TIMES_S:
        solver.step(t - t_prev, irr)
        t_prev = t
        rise = solver.surface_temperature_c()[i, j] - T0
        ref = volumetric_centre_rise(radius_m, t, 1.0, GELATIN.absorption_per_m)
        assert rise == pytest.approx(ref, rel=0.01), t


# --------------------------------------------------------------------------- 2. uniform flux
def column_grid(z_edges_m: np.ndarray, width_m: float = 0.01) -> Grid:
    return Grid(np.array([-width_m / 2, width_m / 2]), np.array([-width_m / 2, width_m / 2]), z_edges_m)


def test_uniform_flux_semi_infinite_slab(default_grid: Grid) -> None:
    grid = column_grid(default_grid.z_edges_m)
    mu = 1.0 / float(grid.dz_m[0])
    tissue = GELATIN.with_(absorption_per_m=mu)
    solver = BioheatSolver(tissue, grid, Boundary.insulated())
    q = 1.0e4
    t_prev = 0.0
    for t in TIMES_S:
        solver.step(t - t_prev, np.full((1, 1), q))
        t_prev = t
        rise = solver.surface_temperature_c()[0, 0] - T0
        assert rise == pytest.approx(2.0 * q * math.sqrt(t / (math.pi * KAPPA * CV)), rel=0.01), t
        x = mu * math.sqrt(ALPHA * t)
        exact = q / (KAPPA * mu) * (2.0 * x / math.sqrt(math.pi) - 1.0 + erfcx(x))
        assert rise == pytest.approx(exact, rel=0.005), t


# ------------------------------------------------------------------------------ 3. energy
def small_grid() -> Grid:
    return Grid.graded(size_m=(0.03, 0.03, 0.01), core_cell_m=3e-4, lateral_growth=1.3,
                       top_cell_m=5e-6, depth_growth=1.5, max_depth_cell_m=2e-3)


@pytest.mark.parametrize(
    "boundary",
    [
        Boundary.insulated(),
        Boundary(),
        Boundary(ambient_c=26.0, top_radiation=True, bottom=Face.fixed(19.0),
                 x_min=Face.fixed(), y_max=Face.convective(25.0, 30.0)),
    ],
    ids=["insulated", "default", "mixed-forced"],
)
def test_energy_balance_over_1000_steps(boundary: Boundary) -> None:
    grid = small_grid()
    solver = BioheatSolver(GELATIN, grid, boundary)
    radii = 1e-3 + 4e-3 * np.sin(np.linspace(0.0, 3.0, 1000)) ** 2
    absorbed = 0.0
    for k, w in enumerate(radii):
        irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (1e-3, -0.5e-3), float(w), 0.5)
        dt = 0.01 if k % 7 else 0.023  # mixed step sizes exercise the dt cache
        solver.step(dt, irr)
        absorbed += dt * float((irr * np.outer(grid.dx_m, grid.dy_m)).sum()) * solver.absorbed_fraction
    led = solver.energy
    assert set(led.lost_j) == set(FACE_NAMES)
    assert led.absorbed_j == pytest.approx(absorbed, rel=1e-12)
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j
    assert led.stored_j == pytest.approx(solver.stored_energy_j, rel=1e-12)
    if boundary.top.kind == "insulated":
        assert all(v == 0.0 for v in led.lost_j.values())
    elif boundary.ambient_c is None:
        # ambient = initial temperature: the block only warms (maximum principle), so the top face
        # loses heat, and less than was absorbed (stored >= 0); it crosses, so the balance is not
        # trivially "stored = absorbed"
        assert 1e-2 * led.absorbed_j < led.lost_j["top"] < led.absorbed_j
    else:
        # air 5 K warmer than the block: the top face gains heat from it overall (a negative loss),
        # but less than a surface held at the initial temperature would, h A (T_amb - T_0) t
        from lasertwin.physics.bioheat import STEFAN_BOLTZMANN_W_PER_M2_K4

        t_amb = boundary.ambient_c
        h = boundary.top.h_w_per_m2_k + 4 * GELATIN.emissivity * STEFAN_BOLTZMANN_W_PER_M2_K4 * (t_amb + 273.15) ** 3
        area = float(np.sum(grid.dx_m) * np.sum(grid.dy_m))
        elapsed = sum(0.01 if k % 7 else 0.023 for k in range(len(radii)))
        most = h * area * (t_amb - GELATIN.initial_temperature_c) * elapsed
        assert -most < led.lost_j["top"] < -1e-2 * led.absorbed_j


def test_top_loss_matches_direct_time_integral() -> None:
    """The ledger's top loss against h_series * A * (T_top_cell - T_amb) integrated by the
    trapezoidal rule over fine steps (independent of the modal bookkeeping)."""
    grid = small_grid()
    solver = BioheatSolver(GELATIN, grid, Boundary.insulated(top=Face.convective(200.0)))
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 2e-3, 0.5)
    g_top = 1.0 / (1.0 / 200.0 + 0.5 * grid.dz_m[0] / KAPPA)
    area = np.outer(grid.dx_m, grid.dy_m)
    rate = lambda: g_top * float((area * (solver.surface_temperature_c() - T0)).sum())  # noqa: E731
    dt, total, r0 = 0.005, 0.0, rate()
    for _ in range(1000):
        solver.step(dt, irr)
        r1 = rate()
        total += 0.5 * dt * (r0 + r1)
        r0 = r1
    assert solver.energy.lost_j["top"] == pytest.approx(total, rel=1e-4)


def test_absorbed_power_exact_on_any_grid() -> None:
    # Coarse, odd grid: 3 lateral cells under a 1 mm spot, top cell = absorption depth.
    grid = Grid(np.linspace(-0.02, 0.02, 41), np.linspace(-0.02, 0.02, 41), np.array([0.0, 12e-6, 1e-4, 5e-3, 0.02]))
    solver = BioheatSolver(GELATIN, grid)
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 1e-3, 2.0)
    solver.step(0.5, irr)
    assert solver.energy.absorbed_j == pytest.approx(0.5 * 2.0 * (1.0 - math.exp(-GELATIN.absorption_per_m * 0.02)), rel=1e-12)


# ------------------------------------------------------------------------ 4. convergence
def test_second_order_grid_convergence() -> None:
    """Richardson on three nested grids (every cell halved twice): the mean temperature of the
    coarse grid's top centre cell, 1 mm spot on gelatin after 2 s."""
    grid = Grid.graded(size_m=(0.03, 0.03, 0.01), core_cell_m=4e-4, core_half_width_m=1e-3,
                       lateral_growth=1.3, max_lateral_cell_m=4e-3, top_cell_m=8e-6,
                       depth_growth=1.5, max_depth_cell_m=2e-3)
    i, j = centre(grid)
    xr, yr, zr = grid.x_edges_m[i:i + 2], grid.y_edges_m[j:j + 2], grid.z_edges_m[:2]
    values = []
    for _ in range(3):
        solver = BioheatSolver(GELATIN, grid, Boundary.insulated())
        solver.step(2.0, gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 1e-3, 1.0))
        t = solver.temperature_c()
        mx = (grid.x_centres_m > xr[0]) & (grid.x_centres_m < xr[1])
        my = (grid.y_centres_m > yr[0]) & (grid.y_centres_m < yr[1])
        mz = grid.z_centres_m < zr[1]
        vol = np.einsum("i,j,k->ijk", grid.dx_m[mx], grid.dy_m[my], grid.dz_m[mz])
        values.append(float((t[np.ix_(mx, my, mz)] * vol).sum() / vol.sum()))
        grid = grid.refined()
    order = math.log2((values[0] - values[1]) / (values[1] - values[2]))
    assert order >= 1.8


# ------------------------------------------------------------------------ 5. steady state
def test_steady_slab_convective_top_fixed_bottom(default_grid: Grid) -> None:
    grid = column_grid(default_grid.z_edges_m)  # graded: 1 um to 2.5 mm cells
    h, t_amb, t_bot = 200.0, 30.0, 19.0
    boundary = Boundary.insulated(top=Face.convective(h), bottom=Face.fixed(t_bot), ambient_c=t_amb)
    solver = BioheatSolver(GELATIN, grid, boundary)
    zero = np.zeros((1, 1))
    solver.step(1e7, zero)  # the exponential integrator lands on the discrete steady state
    depth = float(grid.z_edges_m[-1])
    r = 1.0 / h + depth / KAPPA
    exact = t_amb + (t_bot - t_amb) * (1.0 / h + grid.z_centres_m / KAPPA) / r
    assert np.max(np.abs(solver.temperature_c()[0, 0] - exact)) <= 1e-3 * abs(t_bot - t_amb)
    # the ledger's loss rates are the steady flux: in through the top, out through the bottom
    before = solver.energy
    solver.step(10.0, zero)
    after = solver.energy
    flux_w = (t_amb - t_bot) / r * 1e-4  # column area 1 cm^2
    assert (after.lost_j["bottom"] - before.lost_j["bottom"]) / 10.0 == pytest.approx(flux_w, rel=1e-6)
    assert (after.lost_j["top"] - before.lost_j["top"]) / 10.0 == pytest.approx(-flux_w, rel=1e-6)


# ------------------------------------------------------------------- exactness, API, state
def test_exact_in_time_for_constant_source() -> None:
    grid = small_grid()
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 2e-3, 0.5)
    a = BioheatSolver(GELATIN, grid)
    b = BioheatSolver(GELATIN, grid)
    for _ in range(100):
        a.step(0.01, irr)
    for dt in (0.25, 0.5, 0.25):
        b.step(dt, irr)
    ta, tb = a.temperature_c() - T0, b.temperature_c() - T0
    assert np.max(np.abs(ta - tb)) <= 1e-9 * np.max(np.abs(ta))
    assert a.time_s == pytest.approx(1.0)


def test_surface_map_is_top_layer_and_footprint_objects_work() -> None:
    grid = small_grid()

    class Footprint:
        def cell_average_w_per_m2(self, x_edges_m: np.ndarray, y_edges_m: np.ndarray) -> np.ndarray:
            return gaussian_cell_average(x_edges_m, y_edges_m, (2e-3, 0.0), 1.5e-3, 0.3)

    a = BioheatSolver(GELATIN, grid)
    b = BioheatSolver(GELATIN, grid)
    a.step(0.7, Footprint())
    b.step(0.7, Footprint().cell_average_w_per_m2(grid.x_edges_m, grid.y_edges_m))
    np.testing.assert_array_equal(a.surface_temperature_c(), b.surface_temperature_c())
    np.testing.assert_allclose(a.surface_temperature_c(), a.temperature_c()[:, :, 0], rtol=0, atol=1e-9)
    x, y = a.surface_coordinates_m()
    assert x.shape == (grid.shape[0],) and y.shape == (grid.shape[1],)
    # the hottest cell is the one under the offset spot centre
    i, j = np.unravel_index(np.argmax(a.surface_temperature_c()), a.surface_temperature_c().shape)
    assert abs(x[i] - 2e-3) <= grid.dx_m[i] and abs(y[j]) <= grid.dy_m[j]
    a.reset()
    assert a.time_s == 0.0 and a.stored_energy_j == 0.0 and a.energy.absorbed_j == 0.0
    np.testing.assert_array_equal(a.temperature_c(), np.full(grid.shape, T0))


def test_set_tissue_keeps_field_and_balance() -> None:
    grid = small_grid()
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 2e-3, 0.5)
    ref = BioheatSolver(GELATIN, grid)
    s = BioheatSolver(GELATIN, grid)
    for solver in (ref, s):
        solver.step(3.0, irr)
    field = s.temperature_c()
    s.set_tissue(GELATIN)  # same tissue: nothing may change
    np.testing.assert_allclose(s.temperature_c(), field, rtol=0, atol=1e-9)
    for solver in (ref, s):
        solver.step(2.0, irr)
    np.testing.assert_allclose(s.temperature_c(), ref.temperature_c(), rtol=0, atol=1e-8)
    field = s.temperature_c()
    s.set_tissue(GELATIN.with_(absorption_per_m=6e4, conductivity_w_per_m_k=0.7, heat_capacity_j_per_m3_k=3.9e6))
    np.testing.assert_allclose(s.temperature_c(), field, rtol=0, atol=1e-9)
    s.step(2.0, irr)
    led = s.energy
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j


def test_graded_grid_geometry() -> None:
    g = Grid.default()
    nx, ny, nz = g.shape
    assert g.x_edges_m[0] == pytest.approx(-0.04) and g.x_edges_m[-1] == pytest.approx(0.04)
    assert g.z_edges_m[0] == 0.0 and g.z_edges_m[-1] == pytest.approx(0.02)
    assert g.dz_m[0] <= 1e-6 and g.dx_m.min() == pytest.approx(2e-4)
    ratios = g.dz_m[1:] / g.dz_m[:-1]
    assert np.all(ratios <= 1.3 + 1e-9)
    np.testing.assert_allclose(g.x_edges_m, -g.x_edges_m[::-1], atol=1e-15)
    assert g.n_cells == nx * ny * nz


# ----------------------------------------------------------------------- 6. bad input
def _snapshot(s: BioheatSolver) -> tuple:
    led = s.energy
    return (s.time_s, s.temperature_c().copy(), led.absorbed_j, dict(led.lost_j), led.stored_j)


def _same(a: tuple, b: tuple) -> bool:
    return a[0] == b[0] and np.array_equal(a[1], b[1]) and a[2:] == b[2:]


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan"), float("inf"), "fast", None, True])
def test_bad_dt_rejected_state_unchanged(dt: object) -> None:
    grid = small_grid()
    s = BioheatSolver(GELATIN, grid, Boundary(ambient_c=25.0))
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 2e-3, 0.5)
    s.step(0.01, irr)
    before = _snapshot(s)
    with pytest.raises(ParameterError) as err:
        s.step(dt, irr)  # type: ignore[arg-type]
    assert err.value.name == "dt_s" and "> 0" in err.value.allowed
    assert _same(before, _snapshot(s))


def test_bad_irradiance_rejected_state_unchanged() -> None:
    grid = small_grid()
    nx, ny, _ = grid.shape
    s = BioheatSolver(GELATIN, grid)
    good = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 2e-3, 0.5)
    s.step(0.01, good)
    before = _snapshot(s)

    class BadFootprint:
        def cell_average_w_per_m2(self, x_edges_m: np.ndarray, y_edges_m: np.ndarray) -> np.ndarray:
            return np.ones((3, 3))

    negative = good.copy()
    negative[1, 2] = -1.0
    nan, inf = good.copy(), good.copy()
    nan[0, 0], inf[4, 4] = np.nan, np.inf
    for bad in (negative, nan, inf, np.ones((nx + 1, ny)), np.ones((nx, ny, 1)), np.ones(nx), "hot",
                BadFootprint()):
        with pytest.raises(ParameterError) as err:
            s.step(0.01, bad)
        assert err.value.name == "irradiance"
        assert _same(before, _snapshot(s))


def test_grid_too_coarse_for_absorption_layer() -> None:
    coarse = Grid.graded(size_m=(0.02, 0.02, 0.01), top_cell_m=20e-6)  # 1/mu_a = 12.3 um
    with pytest.raises(ParameterError) as err:
        BioheatSolver(GELATIN, coarse)
    assert err.value.name == "grid.z_edges_m"
    BioheatSolver(get_tissue("bone"), coarse)  # 1/mu_a = 74 um: fine
    s = BioheatSolver(get_tissue("bone"), coarse)
    s.step(1.0, np.ones(coarse.shape[:2]) * 100.0)
    before = _snapshot(s)
    with pytest.raises(ParameterError):
        s.set_tissue(GELATIN)
    assert _same(before, _snapshot(s)) and s.tissue.name == "bone"


@pytest.mark.parametrize(
    "make",
    [
        lambda: Grid(np.array([0.0, -1.0]), np.array([0.0, 1.0]), np.array([0.0, 1.0])),
        lambda: Grid(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.1, 1.0])),
        lambda: Grid(np.array([0.0]), np.array([0.0, 1.0]), np.array([0.0, 1.0])),
        lambda: Grid(np.array([0.0, np.nan]), np.array([0.0, 1.0]), np.array([0.0, 1.0])),
        lambda: Grid.graded(core_cell_m=-1e-4),
        lambda: Grid.graded(lateral_growth=0.9),
        lambda: Face("adiabatic"),
        lambda: Face.convective(-5.0),
        lambda: Face("fixed", 10.0),
        lambda: Boundary(top="insulated"),  # type: ignore[arg-type]
        lambda: Boundary.insulated(front=Face.insulated()),
        lambda: BioheatSolver("gelatin"),  # type: ignore[arg-type]
    ],
)
def test_bad_configuration_raises(make) -> None:  # noqa: ANN001
    with pytest.raises(ParameterError):
        make()


def test_default_boundary_values() -> None:
    b = Boundary()
    assert b.top.kind == "convective" and b.top.h_w_per_m2_k == EFFECTIVE_SURFACE_H_W_PER_M2_K == 200.0
    assert b.bottom.kind == "fixed" and not b.top_radiation
    assert BioheatSolver(GELATIN, small_grid()).ambient_c == T0


def test_benchmark_quick_runs(capsys: pytest.CaptureFixture[str]) -> None:
    figures = run_benchmark(quick=True)
    assert figures["cells"] == Grid.default().n_cells and figures["ms_per_step"] > 0.0
    assert figures["energy_residual_rel"] < 1e-9
    assert figures["separable_ms_per_step"] > 0.0 and figures["rig_exchange_ms_per_step"] > 0.0
    assert figures["separable_first_step_ms"] > 0.0 and figures["rig_exchange_first_step_ms"] > 0.0
    assert "ms per step" in capsys.readouterr().out


def test_matches_direct_matrix_exponential_of_assembled_fv_system() -> None:
    """Independent check of the modal machinery (Kronecker diagonalisation, fast-mode shortcut,
    boundary forcing): assemble the 3-D finite-volume system cell by cell and integrate it with
    scipy.linalg.expm."""
    from scipy.linalg import expm, solve

    x = np.array([-2e-3, -0.5e-3, 0.0, 1e-3, 3e-3])
    y = np.array([-1e-3, 0.0, 2e-3, 2.5e-3])
    z = np.array([0.0, 1e-6, 3e-6, 1e-5, 1e-4, 1e-3])
    grid = Grid(x, y, z)
    t_amb = 27.0
    boundary = Boundary(top=Face.convective(150.0), bottom=Face.fixed(18.0), x_min=Face.insulated(),
                        x_max=Face.convective(40.0, 35.0), y_min=Face.fixed(), y_max=Face.insulated(),
                        ambient_c=t_amb, top_radiation=True)
    tissue = GELATIN.with_(absorption_per_m=5e5)
    solver = BioheatSolver(tissue, grid, boundary)
    k, cv = tissue.conductivity_w_per_m_k, tissue.heat_capacity_j_per_m3_k
    h_top = 150.0 + 4.0 * tissue.emissivity * 5.670374419e-8 * (t_amb + 273.15) ** 3
    nx, ny, nz = grid.shape
    dx, dy, dz = grid.dx_m, grid.dy_m, grid.dz_m
    idx = lambda i, j, m: (i * ny + j) * nz + m  # noqa: E731
    n = nx * ny * nz
    a = np.zeros((n, n))
    b = np.zeros(n)
    cap = np.zeros(n)

    def face(p: int, g: float, temp: float) -> None:
        a[p, p] += g
        b[p] += g * (temp - T0)

    for i in range(nx):
        for j in range(ny):
            for m in range(nz):
                p = idx(i, j, m)
                cap[p] = cv * dx[i] * dy[j] * dz[m]
                for di, dj, dm in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
                    i2, j2, m2 = i + di, j + dj, m + dm
                    if i2 < nx and j2 < ny and m2 < nz:
                        if di:
                            g = k / (0.5 * (dx[i] + dx[i2])) * dy[j] * dz[m]
                        elif dj:
                            g = k / (0.5 * (dy[j] + dy[j2])) * dx[i] * dz[m]
                        else:
                            g = k / (0.5 * (dz[m] + dz[m2])) * dx[i] * dy[j]
                        q = idx(i2, j2, m2)
                        a[p, p] += g
                        a[q, q] += g
                        a[p, q] -= g
                        a[q, p] -= g
                if m == 0:
                    face(p, dx[i] * dy[j] / (1.0 / h_top + 0.5 * dz[0] / k), t_amb)
                if m == nz - 1:
                    face(p, dx[i] * dy[j] * k / (0.5 * dz[-1]), 18.0)
                if i == nx - 1:
                    face(p, dy[j] * dz[m] / (1.0 / 40.0 + 0.5 * dx[-1] / k), 35.0)
                if j == 0:
                    face(p, dx[i] * dz[m] * k / (0.5 * dy[0]), t_amb)
    irr = np.arange(1.0, nx * ny + 1.0).reshape(nx, ny) * 1e3
    frac = np.exp(-tissue.absorption_per_m * z[:-1]) - np.exp(-tissue.absorption_per_m * z[1:])
    src = (irr * np.outer(dx, dy))[:, :, None] * frac[None, None, :]
    theta_ss = solve(a, src.ravel() + b)
    for dt, t in ((0.01, 0.01), (0.01, 0.02), (0.3, 0.32), (0.01, 0.33)):
        solver.step(dt, irr)
        theta = theta_ss - expm(-(a / cap[:, None]) * t) @ theta_ss
        got = (solver.temperature_c() - T0).ravel()
        assert np.max(np.abs(got - theta)) <= 1e-9 * np.max(np.abs(theta)), t
    led = solver.energy
    assert abs(led.residual_j) <= 1e-9 * led.absorbed_j


def test_accepts_the_optics_footprint() -> None:
    from lasertwin.physics import optics
    from lasertwin.physics.layout import SPECIMEN_CENTRE_M

    fp = optics.default_beam().footprint(np.array(SPECIMEN_CENTRE_M) + [0.0, 0.0, 0.1], np.diag([1.0, -1.0, -1.0]))
    solver = BioheatSolver(get_tissue("liver"))
    g = solver.grid
    power = float((fp.cell_average_w_per_m2(g.x_edges_m, g.y_edges_m) * np.outer(g.dx_m, g.dy_m)).sum())
    solver.step(0.01, fp)
    assert power > 0.5
    assert solver.energy.absorbed_j == pytest.approx(0.01 * power * solver.absorbed_fraction, rel=1e-12)


def test_fused_step_kernel_equals_the_numpy_reference():
    from lasertwin.physics.bioheat.kernel import step_and_top, step_and_top_numpy

    rng = np.random.default_rng(0)
    y = rng.random((7, 5, 4))
    decay_xy, decay_z, w = rng.random((7, 5)), rng.random(4), rng.normal(size=(7, 5, 4))
    qm, me = rng.random((7, 5)), rng.normal(size=(7, 5))
    gz, ez = rng.random(4), rng.normal(size=4)
    y0 = y.copy()
    y2, top, top2 = y.copy(), np.empty((7, 5)), np.empty((7, 5))
    step_and_top(y, decay_xy, decay_z, qm, gz, me, ez, w, top)
    step_and_top_numpy(y2, decay_xy, decay_z, qm, gz, me, ez, w, top2)
    np.testing.assert_allclose(y, y2, rtol=1e-14)
    np.testing.assert_allclose(top, top2, rtol=1e-12)
    # what the update is, mode by mode: decay (the product of its lateral and its z factor), plus
    # both separable sources (a lateral map times its z profile), and the top map the weighted
    # sum over the stored modes
    for i, j, c in ((0, 0, 0), (6, 4, 3), (3, 2, 1)):
        want = decay_xy[i, j] * decay_z[c] * y0[i, j, c] + qm[i, j] * gz[c] + me[i, j] * ez[c]
        assert y[i, j, c] == pytest.approx(want, rel=1e-14)
    assert top[6, 4] == pytest.approx(float(w[6, 4] @ y[6, 4]), rel=1e-12)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_laser_only_kernel_is_the_fused_kernel_without_exchange_bit_for_bit(dtype):
    """The pass the solver takes while the exchange is off leaves out the exchange's zero source:
    the same state and top map, bit for bit, over several steps."""
    from lasertwin.physics.bioheat.kernel import step_and_top, step_and_top_laser

    rng = np.random.default_rng(4)
    y = rng.normal(size=(9, 8, 13)).astype(dtype)
    w = rng.normal(size=(9, 8, 13)).astype(dtype)
    decay_xy, decay_z, qm = rng.random((9, 8)), rng.random(13), 1e3 * rng.random((9, 8))
    gz, ez = 1e-3 * rng.normal(size=13), rng.normal(size=13)
    y2, top, top2 = y.copy(), np.empty((9, 8)), np.empty((9, 8))
    for _ in range(4):
        step_and_top(y, decay_xy, decay_z, qm, gz, np.zeros((9, 8)), ez, w, top)
        step_and_top_laser(y2, decay_xy, decay_z, qm, gz, w, top2)
    assert np.array_equal(y, y2) and np.array_equal(top, top2)
    assert np.abs(top).max() > 0.0


def test_separable_decay_is_exp_of_minus_lambda_dt():
    # The step's decay as the product of the axes' factors is exp(-Lambda dt) to rounding, for
    # every mode of the default grid (Lambda = (lx + ly + lz) / c_v), at a tick and at a long step.
    from lasertwin.physics.bioheat.modes import MEMORYLESS, modal_basis, step_coefficients

    tissue = get_tissue("liver")
    m = modal_basis(tissue, Grid.default(), Boundary(), tissue.initial_temperature_c, tissue.initial_temperature_c)
    for dt in (0.01, 2.0):
        co = step_coefficients(m.lam, m.pz[0, :], m.pz.T @ m.frac / m.cv, m.pz[0, :] / m.cv, None, dt, m.rates)
        x = m.lam * dt
        exact = np.exp(-x)
        slow = x <= MEMORYLESS  # the modes a step carries over; the others decay below 4e-18
        np.testing.assert_allclose(co.decay[slow], exact[slow], rtol=1e-13, atol=0.0)
        np.testing.assert_allclose(co.decay[~slow], exact[~slow], rtol=0.0, atol=1e-17)
        np.testing.assert_array_equal(co.decay_slow, co.decay[:, :, :co.n_slow])
        assert co.decay_xy.shape == m.lam.shape[:2] and co.decay_z.shape == m.lam.shape[2:]


# ------------------------------------------------------------------------ moving beam
class _Spot:
    """A spot as step_moving reads it (centre, 1/e^2 radius, transmitted power)."""

    def __init__(self, x_m: float, y_m: float, w_m: float, p_w: float) -> None:
        self.centre_m = np.array([x_m, y_m])
        self.spot_radius_m = w_m
        self.transmitted_power_w = p_w


def moving_gaussian_rise(x_m: float, y_m: float, t_s: float, x0_m: float, v_m_per_s: float,
                         w_m: float, p_w: float) -> float:
    """Surface rise at (x, y) and t of a surface-absorbed Gaussian (1/e^2 radius w, power P)
    moving along x at v from x0 at t = 0, insulated semi-infinite medium (Carslaw & Jaeger's
    instantaneous point source, doubled by the insulated surface, convolved with the Gaussian):
    dT = int_0^t 2P/c_v / (2 pi (s2 + 2 alpha u)) exp(-r(t-u)^2 / (2 (s2 + 2 alpha u)))
         / sqrt(4 pi alpha u) du,  s2 = w^2/4,  u = t - tau."""
    s2 = w_m * w_m / 4.0

    def f(s: float) -> float:  # u = s^2 removes the u^-1/2 singularity (du/sqrt(u) = 2 ds)
        u = s * s
        var = s2 + 2.0 * ALPHA * u
        xc = x0_m + v_m_per_s * (t_s - u)
        r2 = (x_m - xc) ** 2 + y_m * y_m
        return 2.0 * 2.0 * p_w / CV / (2.0 * math.pi * var) * math.exp(-r2 / (2.0 * var)) / math.sqrt(4.0 * math.pi * ALPHA)

    val, _ = quad(f, 0.0, math.sqrt(t_s), limit=400, epsabs=0.0, epsrel=1e-10)
    return val


def test_moving_gaussian_reference_is_the_arctan_form_at_rest() -> None:
    for w, t in ((1e-3, 0.5), (3e-3, 20.0)):
        assert moving_gaussian_rise(0.0, 0.0, t, 0.0, 0.0, w, 1.0) == pytest.approx(arctan_centre_rise(w, t, 1.0), rel=1e-6)


@pytest.fixture(scope="module")
def scan_grid(default_grid: Grid) -> Grid:
    """0.2 mm cells over +-7 mm along x (the scan line), the default grid's y and z."""
    wide = Grid.graded(core_half_width_m=7e-3)
    return Grid(wide.x_edges_m, default_grid.y_edges_m, default_grid.z_edges_m)


SCAN = dict(w=1e-3, v=0.1, x0=-5e-3, p=1.0, t=0.1)  # 10 mm in 0.1 s: one radius per 10 ms step


def _scan(solver: BioheatSolver, dt: float, mode: str) -> int:
    w, v, x0, p, t_end = SCAN["w"], SCAN["v"], SCAN["x0"], SCAN["p"], SCAN["t"]
    g = solver.grid
    n = int(round(t_end / dt))
    subs = 0
    for k in range(n):
        a, b = _Spot(x0 + v * k * dt, 0.0, w, p), _Spot(x0 + v * (k + 1) * dt, 0.0, w, p)
        if mode == "moving":
            subs += solver.step_moving(dt, a, b)
        else:  # the twin's single-spot rule: trapezoidal mean of the two end footprints
            qa = gaussian_cell_average(g.x_edges_m, g.y_edges_m, tuple(a.centre_m), w, p)
            qb = gaussian_cell_average(g.x_edges_m, g.y_edges_m, tuple(b.centre_m), w, p)
            solver.step(dt, 0.5 * (qa + qb))
            subs += 1
    return subs


@pytest.fixture(scope="module")
def scan_results(scan_grid: Grid) -> dict:
    tissue = GELATIN.with_(absorption_per_m=1.0 / float(scan_grid.dz_m[0]))
    out = {}
    for name, dt, mode in (("moving", 0.01, "moving"), ("naive", 0.01, "naive"), ("fine", 0.0005, "naive")):
        solver = BioheatSolver(tissue, scan_grid, Boundary.insulated())
        subs = _scan(solver, dt, mode)
        out[name] = (solver.surface_temperature_c() - T0, solver.energy, subs)
    return out


def test_moving_step_subdivides_and_conserves_energy(scan_results: dict) -> None:
    surf, led, subs = scan_results["moving"]
    # a 1 mm shift per 10 ms step at the default fraction 0.25: 4 sub-steps per step
    assert subs == 40
    p_t = SCAN["p"] * SCAN["t"]
    # energy delivered along the scan is P t: into the block (1 - exp(-mu depth) = 1 here)...
    assert led.absorbed_j == pytest.approx(p_t, rel=5e-3)
    # ...and held in it (insulated faces)
    assert led.stored_j == pytest.approx(p_t, rel=5e-3)


def test_moving_trail_matches_closed_form_and_fine_steps(scan_grid: Grid, scan_results: dict) -> None:
    """Along the scan line at the end of the scan (spot of w = 1 mm, 1 W, 0.1 m/s, now at
    x = 5 mm).  Behind the spot (x <= 4 mm) the 10 ms moving step matches the moving-Gaussian
    closed form within 2 % of the peak rise (grid error for a 1 mm spot ~0.5 %) and the 0.5 ms
    reference within 2 % (1.6 % one radius behind).  Under the spot the closed form (surface absorption) is above both
    solver runs by the absorption-depth correction sqrt(pi)/(2 mu sqrt(alpha t)) ~ 2.4 % for the
    ~10 ms dwell, so there the moving step is held to the fine reference (3 %: its last
    sub-step shift is 0.25 w, the reference's 0.05 w).  The single-spot loop's trapezoid of the
    two end footprints (1 mm apart) leaves lumps of > 10 % of the peak."""
    xs = scan_grid.x_centres_m
    j = int(np.argmin(np.abs(scan_grid.y_centres_m)))
    sel = np.nonzero((xs > -4e-3) & (xs < 5.5e-3))[0][::3]
    exact = np.array([moving_gaussian_rise(xs[i], 0.0, SCAN["t"], SCAN["x0"], SCAN["v"], SCAN["w"], SCAN["p"]) for i in sel])
    peak = exact.max()
    moving = scan_results["moving"][0][sel, j]
    fine = scan_results["fine"][0][sel, j]
    naive = scan_results["naive"][0][sel, j]
    trail = xs[sel] <= 4.0e-3 + 1e-12
    assert trail.sum() >= 10
    assert np.max(np.abs(moving - exact)[trail]) < 0.02 * peak
    assert np.max(np.abs(moving - fine)[trail]) < 0.02 * peak
    assert np.max(np.abs(moving - fine)) < 0.03 * peak
    assert np.max(np.abs(naive - exact)) > 0.10 * peak  # the lumps are visible


def test_step_moving_at_rest_is_one_step() -> None:
    grid = small_grid()
    a = BioheatSolver(GELATIN, grid, Boundary())
    b = BioheatSolver(GELATIN, grid, Boundary())
    spot = _Spot(1e-3, -2e-3, 1.5e-3, 0.7)
    assert a.step_moving(0.01, spot, spot) == 1
    b.step(0.01, gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (1e-3, -2e-3), 1.5e-3, 0.7))
    np.testing.assert_allclose(a.surface_temperature_c(), b.surface_temperature_c(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs", [
    dict(dt_s=0.0), dict(max_shift_fraction=0.0), dict(max_substeps=0), dict(max_substeps=True),
    dict(start=object()), dict(end=_Spot(0.0, 0.0, -1e-3, 1.0)), dict(end=_Spot(np.nan, 0.0, 1e-3, 1.0)),
])
def test_step_moving_bad_input_leaves_state(kwargs: dict) -> None:
    grid = small_grid()
    s = BioheatSolver(GELATIN, grid, Boundary())
    s.step(0.01, gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.0, 0.0), 1e-3, 1.0))
    before = _snapshot(s)
    args = dict(dt_s=0.01, start=_Spot(0.0, 0.0, 1e-3, 1.0), end=_Spot(2e-3, 0.0, 1e-3, 1.0))
    args.update(kwargs)
    with pytest.raises(ParameterError):
        s.step_moving(args.pop("dt_s"), args.pop("start"), args.pop("end"), **args)
    assert _same(before, _snapshot(s))


def test_section_equals_the_full_field_row() -> None:
    grid = small_grid()
    s = BioheatSolver(GELATIN, grid, Boundary(ambient_c=25.0))
    s.step(0.5, gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (1e-3, 0.0), 2e-3, 1.0))
    s.set_tissue(GELATIN.with_(conductivity_w_per_m_k=0.6))  # exercise the second modal part
    s.step(0.3, gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (-1e-3, 0.5e-3), 1e-3, 1.0))
    full = s.temperature_c()
    for j in (0, grid.shape[1] // 2, grid.shape[1] - 1):
        np.testing.assert_allclose(s.temperature_section_c(j), full[:, j, :], rtol=0, atol=1e-10)
    for bad in (-1, grid.shape[1], 1.5, True):
        with pytest.raises(ParameterError):
            s.temperature_section_c(bad)


def test_step_fast_path_is_the_validated_path_and_rejects_the_same() -> None:
    # a float dt and a float64 map skip only the validating copy: bit-identical states
    grid = Grid.uniform((0.01, 0.01, 0.005), (6, 5, 4))
    irr = gaussian_cell_average(grid.x_edges_m, grid.y_edges_m, (0.001, 0.0), 2e-3, 0.5)
    tissue = GELATIN.with_(absorption_per_m=1.0 / float(grid.dz_m[0]))
    a = BioheatSolver(tissue, grid, Boundary.insulated())
    b = BioheatSolver(tissue, grid, Boundary.insulated())
    for dt in (0.01, 0.01, 0.02):
        a.step(dt, irr.tolist())  # a list: the validated path
        b.step(dt, irr)  # fast path
    assert np.array_equal(a.surface_temperature_c(), b.surface_temperature_c())
    assert np.array_equal(a.temperature_section_c(2), b.temperature_section_c(2))
    before = b.surface_temperature_c()
    for bad in (np.full(irr.shape, np.nan), -irr, np.full(irr.shape, np.inf), irr[:, :-1]):
        with pytest.raises(ParameterError, match="irradiance"):
            b.step(0.01, bad)
    with pytest.raises(ParameterError, match="dt_s"):
        b.step(-0.01, irr)
    assert np.array_equal(b.surface_temperature_c(), before)


def test_a_separable_source_steps_the_solver_as_its_map_does():
    """The footprint's separable form (and the trapezoid of two) gives the state, the top map
    and the ledger of its dense map, up to rounding: only the transform's arithmetic differs."""
    from lasertwin.physics import optics
    from lasertwin.physics.layout import SPECIMEN_CENTRE_M
    from lasertwin.physics.optics import CellEdges

    a, b = BioheatSolver(get_tissue("liver")), BioheatSolver(get_tissue("liver"))
    g = a.grid
    edges = CellEdges(g.x_edges_m, g.y_edges_m)
    down = np.diag([1.0, -1.0, -1.0])
    spots = [optics.default_beam().footprint(np.array(SPECIMEN_CENTRE_M) + [1e-4 * k, 0.0, 0.1 + 0.01 * k], down)
             for k in range(4)]
    for k in range(3):
        sep = 0.5 * (spots[k].cell_average_on(edges, separable=True) + spots[k + 1].cell_average_on(edges, separable=True) * 0.7)
        a.step(0.01, sep)
        b.step(0.01, 0.5 * (spots[k].cell_average_on(edges) + spots[k + 1].cell_average_on(edges) * 0.7))
    ta, tb = a.surface_temperature_c(), b.surface_temperature_c()
    assert tb.max() - tb.min() > 1.0  # it heated
    np.testing.assert_allclose(ta, tb, rtol=0.0, atol=1e-12 * (tb.max() - tb.min()))
    np.testing.assert_allclose(a.temperature_c(), b.temperature_c(), rtol=0.0, atol=1e-12 * (tb.max() - tb.min()))
    assert a.energy.absorbed_j == pytest.approx(b.energy.absorbed_j, rel=1e-14)
    assert abs(a.energy.residual_j) < 1e-9 * a.energy.absorbed_j
    with pytest.raises(ParameterError):
        a.step(0.01, optics.SeparableIrradiance(np.ones((1, 3)), np.ones((1, g.shape[1]))))


@pytest.mark.parametrize("evap_on, air_on, dh", [(1.0, 1.0, 3.0), (1.0, 0.0, 0.0), (0.0, 1.0, -2.0), (1.0, 1.0, -40.0)])
def test_compiled_exchange_pass_gives_the_laws_cell_powers(evap_on, air_on, dh):
    """The solver's one-pass exchange (compiled) against the numpy form of the same laws: each
    cell's power and the two sums; h + dh below zero is clipped to no evaporation."""
    from lasertwin.physics.bioheat.corrections import exchange_cell_power_w, exchange_flux_w_per_m2

    rng = np.random.default_rng(3)
    surface = 20.0 + 40.0 * rng.random((9, 7))
    area = 1e-8 * (1.0 + rng.random((9, 7)))
    exchange = np.array([evap_on, 15.0, 0.8, 0.45, 21.0, air_on, 22.0])
    out = np.empty((9, 7))
    evap_w, air_w = exchange_cell_power_w(surface, exchange, dh, area, out)
    evap, air = exchange_flux_w_per_m2(surface, exchange, dh)
    np.testing.assert_allclose(out, -(evap + air) * area, rtol=1e-13, atol=0.0)
    assert evap_w == pytest.approx(float((evap * area).sum()), rel=1e-12, abs=0.0)
    assert air_w == pytest.approx(float((air * area).sum()), rel=1e-12, abs=0.0)
    assert (evap_w > 0.0) == (evap_on == 1.0 and dh > -15.0)  # warm wet surface: the sink cools
