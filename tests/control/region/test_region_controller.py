"""Tests of lasertwin.control.region.controller: the planned controller's laser power per ring delivers
the plan's ring energies exactly (f_j P_j (1 - R) = q_j), within the laser's limit, and follows
the scan's path."""

from __future__ import annotations

import numpy as np
import pytest

from lasertwin.physics.optics import GaussianBeam, normal_reflectance
from lasertwin.control.region.planner import PlannerConfig, RegionPlanner, ResponseBank, design_plan
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones
from lasertwin.control.region.scan import RingScan, ScanConfig
from lasertwin.control.region.controller import PlannedController, spot_distance_m
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile

REGION = Region.disc((0.0, 0.0), 2.5e-3)
CFG = PlannerConfig(ring_s=(0.4, 1.1), spot_radii_m=(2e-3,), interval_s=0.5, horizon_s=2.0,
                    outside_edges_m=(0.0, 1e-3, 2e-3, 3e-3), n_inside_bands=3, ripple_cycles=0.0)
PROFILE = Profile(target_c=30.0, ramp_s=2.0, hold_s=2.0)


def _controller(max_power_w: float) -> PlannedController:
    zones = RegionZones(REGION, CFG.n_inside_bands, CFG.outside_edges_m, 1e-3)
    scan = RingScan(REGION, ScanConfig(ring_s=CFG.ring_s, cycle_s=0.5), 2.4, 0.3)
    bank = ResponseBank(get_tissue("gelatin"), REGION, zones, CFG.ring_s, 2e-3, CFG.interval_s, 14, CFG.cell_m)
    t = 1.0 - normal_reflectance()
    d = design_plan([bank], PROFILE, 21.0, CFG, max_power_w, t, scan.set_time_shares)
    planner = RegionPlanner(CFG, bank, scan.time_shares(), t, max_power_w, PROFILE, 21.0, d.plan_w)
    return PlannedController(planner, d, scan, GaussianBeam(), 0.01, max_power_w)


def test_ring_powers_deliver_the_planned_ring_energies() -> None:
    c = _controller(30.0)
    t = c.transmission
    for k in range(6):
        cmd = c.command(k * 0.5)
        q = c.planner.q[k]  # what the planner committed (and was told was applied)
        np.testing.assert_allclose(c.shares * c.ring_power_w * t, q, rtol=1e-12, atol=1e-15)
        assert cmd.power_w == c.ring_power_w[c.scan.nearest_ring(k * 0.5 + 0.01)]
        assert cmd.d_f_m == pytest.approx(spot_distance_m(GaussianBeam(), 2e-3))
        # the lateral command is the path's point at the tick's end
        np.testing.assert_allclose(cmd.tip_xy_m, c.scan.point_m(k * 0.5 + 0.01), atol=1e-15)


def test_a_low_laser_limit_clips_each_ring_and_the_planner_is_told() -> None:
    c = _controller(0.05)
    for k in range(6):
        c.command(k * 0.5)
        assert np.all(c.ring_power_w <= 0.05 + 1e-15)
        np.testing.assert_allclose(c.planner.q[k], c.shares * c.ring_power_w * c.transmission, rtol=1e-12, atol=1e-15)
