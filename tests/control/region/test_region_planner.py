"""Tests of lasertwin.control.region.planner: the response bank is the solver's superposition, the design
meets its own objective within the laser's bounds, and the receding-horizon loop rejects a plant
that is not its model (another specimen, another camera offset)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.physics.bioheat import BioheatSolver
from lasertwin.exceptions import ParameterError
from lasertwin.control.region.planner import PlannerConfig, RegionPlanner, ResponseBank, design_plan
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones
from lasertwin.control.region.scan import RingScan, ScanConfig
from lasertwin.control.region.planner import planner_grid, power_cap_w, ring_irradiance, scan_ripple_k_per_w
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile

REGION = Region.disc((0.0, 0.0), 2.5e-3)
CFG = PlannerConfig(ring_s=(0.3, 0.7, 1.1), spot_radii_m=(1.5e-3,), interval_s=0.5, horizon_s=3.0, cell_m=5e-4,
                    outside_edges_m=(0.0, 1e-3, 2e-3, 3e-3), n_inside_bands=3)
ZONES = RegionZones(REGION, CFG.n_inside_bands, CFG.outside_edges_m, 2e-3)
PROFILE = Profile(target_c=30.0, ramp_s=4.0, hold_s=8.0)
N = 26


@pytest.fixture(scope="module")
def bank() -> ResponseBank:
    return ResponseBank(get_tissue("gelatin"), REGION, ZONES, CFG.ring_s, 1.5e-3, CFG.interval_s, N, CFG.cell_m)


def _zone_means(solver: BioheatSolver, weights: np.ndarray) -> np.ndarray:
    return weights @ (solver.surface_temperature_c() - solver.reference_temperature_c).ravel()


def test_bank_prediction_is_the_solvers_superposition(bank) -> None:
    # Eq. 1 is linear with constant properties and the solver is exact in time for a piecewise-
    # constant source: any plan's zone means equal the sum of the bank's pulse responses, to
    # round-off.
    rng = np.random.default_rng(3)
    q = rng.uniform(0.0, 0.5, size=(10, bank.n_rings))
    solver = BioheatSolver(get_tissue("gelatin"), bank.grid)
    maps = [ring_irradiance(bank.grid, REGION, s, 1.5e-3) for s in CFG.ring_s]
    direct = []
    for k in range(14):
        src = sum(q[k, j] * maps[j] for j in range(bank.n_rings)) if k < q.shape[0] else np.zeros(bank.grid.shape[:2])
        solver.step(CFG.interval_s, src)
        direct.append(_zone_means(solver, bank.weights))
    pred = bank.rise(q, 14)
    np.testing.assert_allclose(pred, np.array(direct), rtol=1e-9, atol=1e-11)
    # and the forced matrix is the same superposition, block by block
    blocks = np.arange(10) // 2
    f = bank.forced_matrix(14, blocks)
    qb = q[::2]  # a plan constant over each block of two intervals
    np.testing.assert_allclose(np.einsum("ebmj,mj->eb", f, qb), bank.rise(np.repeat(qb, 2, axis=0), 14), rtol=1e-12)


def test_ring_map_carries_one_watt(bank) -> None:
    g = bank.grid
    area = np.outer(g.dx_m, g.dy_m)
    for s in CFG.ring_s:
        assert float((ring_irradiance(g, REGION, s, 1.5e-3) * area).sum()) == pytest.approx(1.0, rel=1e-9)


def test_design_meets_its_objective_within_the_laser_bounds(bank) -> None:
    shares = np.full(bank.n_rings, 1.0 / bank.n_rings)
    d = design_plan([bank], PROFILE, 21.0, CFG, 30.0, 0.99, lambda s: shares)
    hold = CFG.interval_s * np.arange(1, d.predicted_c.shape[0] + 1) >= PROFILE.ramp_s + 3.0
    inside = d.predicted_c[np.ix_(hold, ZONES.inside)]
    # the model is exact and unconstrained enough for a 5 mm disc at 30 degC: on its own model
    # the plan holds every inside zone within 0.1 K of r from 3 s after the ramp (the plan is
    # blocked in 2 s steps, so the corner of r(t) takes a block to turn)
    assert np.max(np.abs(inside - PROFILE.target_c)) < 0.1
    assert np.all(d.plan_w >= 0.0) and np.all(d.plan_w <= 30.0 * 0.99 * shares + 1e-12)
    out = d.predicted_c[:, ZONES.beyond_margin]
    assert out.max() <= CFG.outside_limit_c + 1e-6


def _line_max_c(bank: ResponseBank, plan_w: np.ndarray, ring_s: tuple[float, ...], spot_m: float) -> float:
    """The hottest point of the margin's line (all of its cells) at the interval ends, from the
    solver itself (not the bank)."""
    solver = BioheatSolver(get_tissue("gelatin"), bank.grid)
    maps = [ring_irradiance(bank.grid, REGION, s, spot_m) for s in ring_s]
    top = -np.inf
    for k in range(plan_w.shape[0]):
        solver.step(CFG.interval_s, sum(plan_w[k, j] * maps[j] for j in range(len(maps))))
        top = max(top, float(solver.surface_temperature_c()[bank.line_mask].max()))
    return top


def test_margin_ceiling_binds_on_the_line_not_on_the_band_mean() -> None:
    # A ring 1 mm outside a 5 mm disc heats the surface beyond the 2 mm margin.  The surface
    # there falls with the distance from the ring, so the line just beyond the margin is hotter
    # than the mean of the 2-3 mm band: a plan whose band mean the old ceiling holds at L still
    # puts the line above L.  The ceiling on the line refuses that plan; its own plan, run on the
    # solver, keeps every cell of the line within the hinge's leak of L (working-set tolerance
    # 1e-3 K plus (inside residual, < 9 K) / outside_weight 1e4, so < 0.01 K).
    ring, spot = (1.4,), 2.5e-3
    cfg = replace(CFG, ring_s=ring, spot_radii_m=(spot,), outside_limit_c=27.0)
    bank = ResponseBank(get_tissue("gelatin"), REGION, ZONES, ring, spot, CFG.interval_s, N, CFG.cell_m)
    one = lambda s: np.ones(1)  # noqa: E731
    old = design_plan([bank], PROFILE, 21.0, replace(cfg, line_limit_c=None), 30.0, 0.99, one)
    assert old.predicted_c[:, ZONES.beyond_margin].max() <= 27.0 + 0.01  # the band-mean ceiling holds ...
    assert _line_max_c(bank, old.plan_w, ring, spot) > 27.0 + 0.01  # ... and lets the line through
    new = design_plan([bank], PROFILE, 21.0, replace(cfg, line_limit_c=27.0), 30.0, 0.99, one)
    assert _line_max_c(bank, new.plan_w, ring, spot) <= 27.0 + 0.01
    # the price is the disc: less power, so the hold's inside bands fall short of r
    assert new.predicted_c[-1, ZONES.inside].mean() < old.predicted_c[-1, ZONES.inside].mean()


def test_power_cap_leaves_the_ripple_its_room() -> None:
    cfg = replace(CFG, peak_rows=False)
    cap = power_cap_w(cfg, 50.0, np.array([21.0, 40.0, 50.0, 60.0]), 2.0, 30.0)
    room = 50.0 + cfg.peak_excess_k - np.array([21.0, 40.0, 50.0, 60.0]) - cfg.hot_excess_k
    np.testing.assert_allclose(cap, np.minimum(np.maximum(room, 0.0) / 2.0, 30.0))
    assert np.all(power_cap_w(cfg, 50.0, np.array([30.0]), float("nan"), 7.0) == 7.0)
    # with the peak rows the hottest point is held point by point, and the cap is the laser's
    assert np.all(power_cap_w(CFG, 50.0, np.array([21.0, 50.0, 60.0]), 2.0, 30.0) == 30.0)


def test_receding_horizon_rejects_another_specimen(bank) -> None:
    # The plant is the solver on a drawn specimen far from the nominal model (liver's heat
    # capacity and conductivity on gelatin's absorption: a rise ~17 % larger): the planner, fed
    # only the plant's zone means, brings the inside zones to r in the hold.  (A camera's constant
    # offset would be invisible to it, as to any controller that watches the camera.)
    plant_tissue = get_tissue("gelatin").with_(heat_capacity_j_per_m3_k=3.6e6, conductivity_w_per_m_k=0.51)
    plant = BioheatSolver(plant_tissue, bank.grid)
    maps = [ring_irradiance(bank.grid, REGION, s, 1.5e-3) for s in CFG.ring_s]
    shares = np.full(bank.n_rings, 1.0 / bank.n_rings)
    d = design_plan([bank], PROFILE, 21.0, CFG, 30.0, 0.99, lambda s: shares)
    planner = RegionPlanner(CFG, bank, shares, 0.99, 30.0, PROFILE, 21.0, d.plan_w)
    t0 = plant.reference_temperature_c
    planner.observe(0.0, np.full(ZONES.n_zones, t0))
    errors = []
    for k in range(int(PROFILE.duration_s / CFG.interval_s)):
        q = planner.plan()
        plant.step(CFG.interval_s, sum(q[j] * maps[j] for j in range(bank.n_rings)))
        t = (k + 1) * CFG.interval_s
        z = t0 + _zone_means(plant, bank.weights)
        planner.observe(t, z)
        if t >= PROFILE.ramp_s + 3.0:
            errors.append(z[ZONES.inside] - PROFILE.target_c)
    err = np.array(errors)
    assert np.max(np.abs(err)) < 0.4
    assert np.max(np.abs(planner.gain[ZONES.inside] - 1.0)) > 0.05  # it did learn a gain
    assert len(planner.replan_wall_s) == int(PROFILE.duration_s / CFG.interval_s)


def test_time_shares_of_the_scan_follow_the_request() -> None:
    scan = RingScan(Region.disc((0.0, 0.0), 5e-3), ScanConfig(ring_s=(0.25, 0.55, 0.85, 1.1), cycle_s=2.0), 2.4, 0.3)
    want = np.array([0.1, 0.2, 0.3, 0.4])
    got = scan.set_time_shares(want)
    np.testing.assert_allclose(got, want, atol=0.01)
    # the time the path is nearest each ring, sampled over ten cycles, is that share
    t = np.arange(scan.config.spin_up_s, scan.config.spin_up_s + 20.0, 2e-3)  # ten cycles after the spin-up
    ring = np.array([scan.nearest_ring(float(x)) for x in t])
    np.testing.assert_allclose(np.bincount(ring, minlength=4) / ring.size, got, atol=0.01)


@pytest.mark.parametrize("make", [
    lambda: PlannerConfig(ring_s=(0.5, 0.4)),
    lambda: PlannerConfig(spot_radii_m=()),
    lambda: PlannerConfig(interval_s=0.0),
    lambda: PlannerConfig(gain_bounds=(1.2, 2.0)),
    lambda: RegionZones(REGION, 0),
    lambda: RegionZones(REGION, 3, (1e-3, 2e-3)),
    lambda: ScanConfig(ring_s=(0.5, 0.4)),
    lambda: ScanConfig(ring_s=(1.6,)),
    lambda: ScanConfig(transfer_accel_fraction=1.0),
    lambda: PlannerConfig(turn_accel_fraction=0.95),
])
def test_bad_planner_configuration_raises(make) -> None:  # noqa: ANN001
    with pytest.raises(ParameterError):
        make()


def test_planner_grid_covers_the_zones() -> None:
    g = planner_grid(REGION, 3e-3, 5e-4)
    assert g.x_centres_m.max() >= REGION.radius_m + 3e-3
    assert math.isclose(float(np.min(g.dx_m)), 5e-4, rel_tol=1e-9)


def test_ripple_is_the_moving_spots_deviation_and_falls_with_the_spot() -> None:
    # The ripple is the moving spot's response minus that of its time average (both linear in
    # the power): positive, and a wider spot passing at the same speed heats each point for
    # longer at a lower irradiance, so its ripple per watt is smaller (~ w^-1.5 for a surface
    # absorber).
    region = Region.disc((0.0, 0.0), 2.5e-3)
    scan = RingScan(region, ScanConfig(ring_s=(1.0,), cycle_s=0.5), 2.4, 0.3)
    grid = planner_grid(region, 3e-3, 5e-4)
    ripple = [scan_ripple_k_per_w(BioheatSolver(get_tissue("gelatin"), grid), region, scan, w, cycles=2.0)
              for w in (1.5e-3, 3e-3)]
    assert ripple[0] > ripple[1] > 0.0
    assert ripple[0] / ripple[1] > 2.0 ** 1.0  # at least w^-1 (w^-1.5 for short passes)


def test_a_tissue_layout_replaces_the_rings_and_spots_for_its_class_only() -> None:
    cfg = PlannerConfig(ring_s=(1.05,), spot_radii_m=(7e-3,), tissue_layouts=(("bone", (1.1,), (7e-3,)),))
    bone = cfg.for_tissue("bone")
    assert (bone.ring_s, bone.spot_radii_m, bone.tissue_layouts) == ((1.1,), (7e-3,), ())
    assert cfg.for_tissue("gelatin") is cfg
    assert PlannerConfig().for_tissue("bone") == PlannerConfig()  # by default one layout for every tissue
    with pytest.raises(ParameterError, match=r"tissue_layouts\[0\].*ring_s"):
        PlannerConfig(tissue_layouts=(("bone", (2.0,), (7e-3,)),))
    with pytest.raises(ParameterError, match="tissue_layouts"):
        PlannerConfig(tissue_layouts=(("bone", (1.1,)),))
