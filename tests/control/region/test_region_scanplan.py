"""Tests of lasertwin.control.region.scanplan and .scancontrol: the pattern's zones as the planner's
sources hold the model's disc flat, the rate is the slowest within the swing's budget that the
mirrors follow, the mirrors' tracking through the scanner's own servo law, and the controller's
frame reference."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import normal_reflectance
from lasertwin.physics.scanner import ScannerConfig, servo_track
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.region import Region, RegionZones
from lasertwin.tasks.spot import Profile
from lasertwin.control.region.patterns import RasterPattern, RingsPattern, SpiralPattern, zone_of
from lasertwin.control.region.planner import RegionPlanner
from lasertwin.control.region.scancontrol import ScannerController, scanner_feasible, servo_delay_s, tracking_error_m
from lasertwin.control.region.scanplan import SCAN_PLANNER, ScanPlanConfig, pattern_zone_edges_m, plan_scan

PROFILE = Profile(ramp_s=6.0, hold_s=6.0)
TR = 1.0 - float(normal_reflectance())


def _plan(feasible=lambda _p, _w: True, budget: float = 0.4):
    reg = Region.disc()
    # 1 s design blocks: the short profile's ramp needs them (the study's 6 s blocks rank the candidates)
    cfg = ScanPlanConfig(patterns=("rings",), spot_radii_m=(0.75e-3,), swing_budget_k=budget,
                         planner=replace(SCAN_PLANNER, design_block_s=1.0))
    pc = cfg.planner
    zones = RegionZones(reg, pc.n_inside_bands, pc.outside_edges_m, 2e-3)
    n_int = int(math.ceil(PROFILE.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
    return plan_scan(cfg, reg, zones, get_tissue("gelatin"), n_int, None, PROFILE, 21.0, 30.0, TR, 200.0, feasible), zones


@pytest.fixture(scope="module")
def plan():
    return _plan()


def test_zone_sources_hold_the_models_disc_flat_in_the_hold(plan) -> None:
    p, zones = plan
    d = p.design
    t = d.bank.interval_s * np.arange(1, d.predicted_c.shape[0] + 1)
    hold = (t >= PROFILE.ramp_s + 2.0) & (t <= PROFILE.duration_s)  # two seconds into the hold
    inside = d.predicted_c[hold][:, zones.inside]
    # every band of the model's disc within 0.3 K of r (the 8 bands are 0.6 mm wide)
    assert np.abs(inside - PROFILE.target_c).max() < 0.3
    # and the bands beyond the margin under their 45 degC ceiling
    assert d.predicted_c[hold][:, zones.beyond_margin].max() <= 45.0 + 0.05
    assert np.all(p.hold_zone_power_w <= 30.0) and np.all(p.hold_zone_power_w >= 0.0)


def test_rate_is_the_slowest_within_the_budget(plan) -> None:
    p, _ = plan
    rates = sorted(p.swing_by_rate_k)
    swings = [p.swing_by_rate_k[f] for f in rates]
    assert all(b < a for a, b in zip(swings, swings[1:]))  # the swing falls with the rate
    ok = [f for f in rates if p.swing_by_rate_k[f] <= 0.4]
    assert p.pattern.rate_hz == (ok[0] if ok else rates[-1])


def test_rate_respects_the_mirrors_and_falls_back_to_the_fastest_they_follow() -> None:
    p, _ = _plan(feasible=lambda pat, _w: pat.rate_hz <= 25.0)
    assert p.pattern.rate_hz == 25.0 and not p.notes["within_budget"]
    p2, _ = _plan(budget=1e3)  # any rate is within a huge budget: the slowest
    assert p2.pattern.rate_hz == 10.0 and p2.notes["within_budget"]


def test_servo_delay_is_the_servos_low_frequency_lag() -> None:
    sc = ScannerConfig()
    ax = sc.x_axis
    f = 20.0  # far below the 1 kHz natural frequency
    h = 1e-5
    t = np.arange(int(0.2 / h)) * h
    ref = 1e-3 * np.sin(2 * math.pi * f * t)
    out = np.empty(t.size + 1)
    servo_track(0.0, 0.0, ref, 1, h, ax.omega_n_rad_per_s, ax.damping_ratio, ax.max_angle_rad, ax.max_rate_rad_per_s,
                t.size, t.size, out)
    last = t >= 0.1
    c_ref = np.sum(ref[last] * np.exp(-2j * math.pi * f * t[last]))
    c_out = np.sum(out[1:][last] * np.exp(-2j * math.pi * f * (t[last] + h)))
    lag_s = -np.angle(c_out / c_ref) / (2 * math.pi * f)
    # the closed form's 2 zeta / omega_n, plus the half servo step the held reference adds
    assert lag_s == pytest.approx(servo_delay_s(sc) + h / 2, rel=0.005)


def test_lead_cuts_the_tracking_error_and_fast_patterns_are_refused() -> None:
    sc = ScannerConfig()
    pat = RasterPattern(rate_hz=25.0)
    led = tracking_error_m(pat, sc, 0.08, servo_delay_s(sc))
    assert led < 0.25 * tracking_error_m(pat, sc, 0.08, 0.0)
    assert scanner_feasible(pat, sc, 0.08, 1e-3)
    assert not scanner_feasible(replace(pat, rate_hz=200.0), sc, 0.08, 1e-3)  # several mm behind the path
    assert not scanner_feasible(SpiralPattern(radius_m=0.03, rate_hz=10.0), sc, 0.02, 1e-3)  # beyond the stops


def test_controller_reference_puts_each_zones_power_along_the_path(plan) -> None:
    p, zones = plan
    planner = RegionPlanner(replace(SCAN_PLANNER, design_block_s=1.0), p.bank, p.duty, TR, 30.0, PROFILE, 21.0, p.design.plan_w)
    ctl = ScannerController(planner, p, (0.0, 0.0), 0.04, 0.01, 30.0, TR, 64, lead_s=2e-4)
    ctl.zone_power_w = np.linspace(1.0, 8.0, p.duty.size)
    ref, top = ctl.reference(0.123)  # the first frame: its samples at the parts' starts
    assert top == 8.0
    t = 0.123 + np.arange(64) * (0.01 / 64)
    pat = p.pattern
    tf = 0.123 + (np.arange(64 * 16) + 0.5) * (0.01 / (64 * 16))
    want = (ctl.zone_power_w[zone_of(pat.offset_m(tf), p.zone_edges_m)] * pat.power_fraction(tf)).reshape(64, 16).mean(axis=1)
    assert np.allclose(ref.power_fractions * top, want)  # each sample's average over its part
    assert np.allclose(ref.offsets_m, pat.offset_m(t + 2e-4))  # the positions led by the servo's delay
    ref2, _ = ctl.reference(0.133)  # the next frame's samples walk on by 0.618 of a part
    assert np.allclose(ref2.offsets_m, pat.offset_m(0.133 + (np.arange(64) + 0.6180339887) * (0.01 / 64) + 2e-4))
    # over whole frames of whole figures the mean power is sum_k c_k P_k: what the planner was told
    # it applied (the samples' midpoints alone would miss the blanked jumps: 11 % too much here)
    ctl._frame = -1
    frames = [ctl.reference(0.01 * k) for k in range(10)]
    mean_w = np.mean([r.power_fractions.mean() * tp for r, tp in frames])
    assert mean_w == pytest.approx(float(np.dot(p.duty, ctl.zone_power_w)), rel=0.01)
    assert isinstance(p.pattern, RingsPattern) and np.allclose(pattern_zone_edges_m(p.pattern, 8), p.pattern.annulus_edges_m)


def test_ranking_sees_a_pattern_that_is_not_round() -> None:
    """The raster's first and last lines lie wholly in the outer zones, so radial zone powers
    make it hot at its top and bottom; the band means cannot see it, the ranking's point-by-point
    SD does: on the model the raster's disc ends with a larger spread than the rings'."""
    reg = Region.disc()
    cfg = ScanPlanConfig(patterns=("rings", "raster"), spot_radii_m=(1e-3,), planner=replace(SCAN_PLANNER, design_block_s=1.0))
    pc = cfg.planner
    zones = RegionZones(reg, pc.n_inside_bands, pc.outside_edges_m, 2e-3)
    n_int = int(math.ceil(PROFILE.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
    p = plan_scan(cfg, reg, zones, get_tissue("gelatin"), n_int, None, PROFILE, 21.0, 30.0, TR, 200.0)
    assert p.final_sd_k["raster@1mm"] > p.final_sd_k["rings@1mm"] + 0.2
    assert p.name == "rings"


def test_the_sampled_drive_converges_to_the_continuous_one_and_coarse_samples_cost_accuracy() -> None:
    """The bench's drive (samples every T_s, held or interpolated): with one sample per servo step
    both holds are the continuous drive to within a servo step's motion; at 16 samples a frame both
    leave a 25 Hz raster further off its path than the continuous drive does."""
    sc = ScannerConfig()
    pat = RasterPattern(radius_m=5e-3, rate_hz=25.0)
    throw, lead = 0.079, servo_delay_s(sc)
    cont = tracking_error_m(pat, sc, throw, lead)
    fine = sc.servo_step_s
    for hold in ("zero", "linear"):
        assert abs(tracking_error_m(pat, sc, throw, lead, sample_period_s=fine, hold=hold) - cont) < 0.05e-3
        assert tracking_error_m(pat, sc, throw, lead, sample_period_s=0.01 / 16, hold=hold) > 2.0 * cont


def test_candidates_expand_counts_radii_and_turns_and_the_default_is_todays() -> None:
    from lasertwin.control.region.patterns import CirclePattern
    from lasertwin.control.region.scanplan import WIDE_SCAN_PLAN, candidate_patterns

    today = candidate_patterns(ScanPlanConfig(), 5e-3, 10.0)
    assert [n for n, _ in today] == ["rings", "spiral", "raster", "lissajous"]
    assert today[0][1] == RingsPattern(radius_m=5e-3, rate_hz=10.0, n_rings=8)
    cfg = ScanPlanConfig(patterns=("rings", "circle", "spiral"), ring_counts=(1, 3), circle_s=(0.0, 0.5), spiral_turns=(2.0,))
    got = dict(candidate_patterns(cfg, 5e-3, 20.0))
    assert list(got) == ["rings1", "rings3", "circle0", "circle0.5", "spiral2"]
    assert got["rings3"].n_rings == 3 and got["spiral2"].turns == 2.0
    assert got["circle0.5"] == CirclePattern(radius_m=5e-3, rate_hz=20.0, ring_s=0.5)
    # the circle is one zone, the whole disc
    assert pattern_zone_edges_m(got["circle0"], 8).tolist() == [0.0, 5e-3]
    assert WIDE_SCAN_PLAN.rank_by_swing and max(WIDE_SCAN_PLAN.spot_radii_m) >= 3e-3
    for bad in (dict(ring_counts=(0,)), dict(circle_s=(1.5,)), dict(spiral_turns=(0.5,)), dict(rank_by_swing=1)):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            ScanPlanConfig(**bad)


def test_only_designs_the_one_candidate_and_it_is_the_full_plans_own() -> None:
    """``only`` (an earlier screen's choice) designs that candidate alone: the same design, cost
    and rate as the candidate has in the full plan, from the same start."""
    reg = Region.disc()
    cfg = ScanPlanConfig(patterns=("rings", "raster"), spot_radii_m=(1e-3,), planner=replace(SCAN_PLANNER, design_block_s=1.0))
    pc = cfg.planner
    zones = RegionZones(reg, pc.n_inside_bands, pc.outside_edges_m, 2e-3)
    n_int = int(math.ceil(PROFILE.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
    args = (cfg, reg, zones, get_tissue("gelatin"), n_int, None, PROFILE, 21.0, 30.0, TR, 200.0)
    full = plan_scan(*args)
    one = plan_scan(*args, only=("raster", 1e-3))
    assert one.name == "raster" and len(one.candidates) == 1 and list(one.costs_k) == ["raster@1mm"]
    np.testing.assert_allclose(one.design.plan_w, next(c for c in full.candidates if c.name == "raster").design.plan_w,
                               rtol=0, atol=1e-12)
    assert one.costs_k["raster@1mm"] == pytest.approx(full.costs_k["raster@1mm"], abs=1e-12)
    with pytest.raises(ParameterError, match="only"):
        plan_scan(*args, only=("raster", 2e-3))
