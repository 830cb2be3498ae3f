"""Tests of lasertwin.control.region.modelcheck: the check is the model's own linear response (a plan
twice as strong gives twice the rise everywhere), and no power leaves the tissue at rest."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lasertwin.control.region.planner import PlannerConfig, ResponseBank, design_plan
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones
from lasertwin.control.region.scan import RingScan, ScanConfig
from lasertwin.control.region.modelcheck import check_design, score
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile

REGION = Region.disc((0.0, 0.0), 2.5e-3)
CFG = PlannerConfig(ring_s=(0.4, 1.1), spot_radii_m=(2e-3,), interval_s=0.5, horizon_s=2.0,
                    outside_edges_m=(0.0, 1e-3, 2e-3, 3e-3), n_inside_bands=3)
PROFILE = Profile(target_c=30.0, ramp_s=2.0, hold_s=2.0)
T0 = 21.0


@pytest.fixture(scope="module")
def design_and_scan():
    tissue = get_tissue("gelatin")
    zones = RegionZones(REGION, CFG.n_inside_bands, CFG.outside_edges_m, 1e-3)
    scan = RingScan(REGION, ScanConfig(ring_s=CFG.ring_s, cycle_s=0.5), 2.4, 0.3)
    bank = ResponseBank(tissue, REGION, zones, CFG.ring_s, 2e-3, CFG.interval_s, 12, CFG.cell_m)
    d = design_plan([bank], PROFILE, T0, CFG, 30.0, 0.99, scan.set_time_shares)
    return tissue, d, scan


def _check(tissue, d, scan):  # noqa: ANN001, ANN202
    return check_design(d, scan, tissue, PROFILE, T0, REGION, 1e-3, 0.99, dt_s=0.02)


def test_the_check_is_linear_in_the_plan(design_and_scan) -> None:
    tissue, d, scan = design_and_scan
    one = _check(tissue, d, scan)
    two = _check(tissue, replace(d, plan_w=2.0 * d.plan_w), scan)
    # the tissue starts at the ambient (21 degC) and Eq. 1 is linear: every rise doubles
    assert two["peak_c"] - T0 == pytest.approx(2.0 * (one["peak_c"] - T0), rel=1e-9)
    assert two["margin_peak_c"] - T0 == pytest.approx(2.0 * (one["margin_peak_c"] - T0), rel=1e-9)
    assert two["ripple_max_k"] == pytest.approx(2.0 * one["ripple_max_k"], rel=1e-9)
    assert two["sd_cycle_max_k"] == pytest.approx(2.0 * one["sd_cycle_max_k"], rel=1e-9)
    assert one["peak_c"] > one["margin_peak_c"] > T0


def test_no_power_no_rise_and_the_score_counts_every_miss(design_and_scan) -> None:
    tissue, d, scan = design_and_scan
    cold = _check(tissue, replace(d, plan_w=np.zeros_like(d.plan_w)), scan)
    assert cold["peak_c"] == pytest.approx(T0, abs=1e-12) and cold["ripple_max_k"] == pytest.approx(0.0, abs=1e-12)
    assert cold["area90_fraction"] == 0.0  # 9 K below r everywhere
    met = {"sd_cycle_max_k": 1.0, "area90_fraction": 0.9, "peak_c": 55.0, "margin_peak_c": 45.0, "mean_cycle_error_max_k": 0.5}
    assert score(met, 50.0) == 0.0
    assert score({**met, "margin_peak_c": 50.0, "sd_cycle_max_k": 1.5}, 50.0) == pytest.approx(1.0 + 0.5)


def test_peak_rows_hold_the_hottest_point_under_the_moving_spot() -> None:
    # One circle on the rim under a narrow spot: the spot's pulses ride well above the
    # time average.  The peak rows (time-averaged rise + each point's own ripple times the
    # power, under target + peak_excess_k) keep the hottest point of the moving spot, run on the
    # model, under the limit; the same design without any hold on the peak passes it.
    tissue = get_tissue("gelatin")
    cfg = replace(CFG, ring_s=(1.0,), spot_radii_m=(1.5e-3,), line_limit_c=None, outside_limit_c=100.0, peak_excess_k=1.0)
    zones = RegionZones(REGION, cfg.n_inside_bands, cfg.outside_edges_m, 1e-3)
    profile = Profile(target_c=30.0, ramp_s=2.0, hold_s=2.0)
    limit_c = profile.target_c + cfg.peak_excess_k
    peaks = {}
    for rows in (True, False):
        scan = RingScan(REGION, ScanConfig(ring_s=cfg.ring_s, cycle_s=0.5), 2.4, 0.3)
        bank = ResponseBank(tissue, REGION, zones, cfg.ring_s, 1.5e-3, cfg.interval_s, 10, cfg.cell_m, scan=scan)
        c = cfg if rows else replace(cfg, peak_rows=False, peak_excess_k=50.0)  # no hold on the peak at all
        d = design_plan([bank], profile, T0, c, 30.0, 0.99, scan.set_time_shares)
        peaks[rows] = check_design(d, scan, tissue, profile, T0, REGION, 1e-3, 0.99, dt_s=0.02)["peak_c"]
    assert bank.n_peak >= 1
    assert peaks[False] > limit_c + 1.0  # the unheld design's pulses pass the limit by more than 1 K
    assert peaks[True] <= limit_c + 0.1
