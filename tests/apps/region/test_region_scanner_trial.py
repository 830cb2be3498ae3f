"""A short region trial of the scanner method on the full bench: the arm holds the head still,
the mirrors draw the pattern within their limits, the heat goes where the pattern says, and the
trial reports the scanner's goal."""

from __future__ import annotations

import cmath
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from lasertwin.apps.region.trial import (REGION_BENCH, SCANNER_DETECTOR_TAU_S, RegionConfig, RegionControllerConfig,
                                         RegionTaskConfig, RegionTrial)
from lasertwin.control.region.scanplan import ScanPlanConfig
from lasertwin.exceptions import ParameterError
from lasertwin.tasks.spot import Profile


@pytest.fixture(scope="module")
def trial():
    # the interlock off: at the rates these mirrors follow every point pulses by 10-40 K and the
    # interlock trips within a few frames (docs/region.md); here the mechanics are tested
    bench = replace(REGION_BENCH, safety=replace(REGION_BENCH.safety, enabled=False))
    # a 32 degC target: at 50 degC the 10 Hz rings run away past 100 degC within half a second;
    # 16 samples a frame: the fewest on which the mirrors follow 10 Hz rings under a 1 mm spot
    # (the plan checks them on the bench's staircase of samples)
    cfg = RegionConfig(bench=bench, task=RegionTaskConfig(profile=Profile(target_c=32.0, ramp_s=1.0, hold_s=0.5),
                                                          snapshot_period_s=0.5),
                       controller=RegionControllerConfig(method="scanner", samples_per_frame=16,
                                                         scan_plan=ScanPlanConfig(patterns=("rings",), spot_radii_m=(1e-3,),
                                                                                  rates_hz=(10.0, 20.0))))
    tr = RegionTrial(cfg)
    return tr, tr.run()


def test_scanner_bench_has_the_head_and_the_detector_lag(trial) -> None:
    tr, _ = trial
    b = tr.bench.config
    assert b.scanner is not None and b.camera.detector_time_constant_s == SCANNER_DETECTOR_TAU_S
    assert REGION_BENCH.scanner is None  # the arm's methods keep today's bench
    assert RegionConfig().bench_config().scanner is None


def test_arm_holds_still_and_the_mirrors_keep_their_limits(trial) -> None:
    tr, res = trial
    s = res.series
    on = s["laser_on"] == 1
    assert on.sum() > 100
    for k in ("tip_x_m", "tip_y_m"):
        assert np.ptp(s[k][on]) < 1e-4  # the head stays over the centre within 0.1 mm
    ax = tr.bench.config.scanner.x_axis
    m = res.metrics
    assert 0.0 < m["mirror_rate_max_rad_per_s"] <= ax.max_rate_rad_per_s * (1 + 1e-9)
    assert 0.0 < m["mirror_angle_max_rad"] <= ax.max_angle_rad
    assert m["goal_scanner_mirrors_within_limits"] == 1.0
    assert {"goal_scanner_area90_within_1k_90pct", "goal_scanner_peak_le_target_plus_3k"} <= set(m)


def test_frame_paths_are_the_pattern_and_the_heat_lands_on_the_disc(trial) -> None:
    tr, res = trial
    paths = res.scan_path_m
    assert paths.shape == (res.series["time_s"].size, 16, 2)
    ring = tr.scan_plan.pattern
    # the frames' samples are the pattern, led by the servo's delay, about the disc's centre
    r = np.hypot(paths[..., 0], paths[..., 1])
    assert r.max() <= ring.radius_m * ring.outer_s + 1e-9
    # the disc is heated from within: its mean rose, and more than the surface 2 mm beyond it
    s = res.series
    assert s["mean_true_c"][-1] > s["mean_true_c"][0] + 5.0 and res.status == "ok"
    assert s["margin_peak_c"][-1] < s["mean_true_c"][-1]


def test_scanner_settings_are_checked() -> None:
    with pytest.raises(ParameterError, match="samples_per_frame"):
        RegionControllerConfig(method="scanner", samples_per_frame=0)
    with pytest.raises(ParameterError, match="rates_hz"):
        ScanPlanConfig(rates_hz=(30.0,))  # 0.3 figures per frame
    with pytest.raises(ParameterError, match="patterns"):
        ScanPlanConfig(patterns=("zigzag",))


def _sampled_circle_error_bounds_m(rho_m: float, rate_hz: float, n_per_turn: int, hold: str, ax, lead_s: float):
    """(lower, upper) bounds [m] on the led servo's largest distance from a circle of radius rho
    turning at rate_hz, fed n samples a turn held as ``hold`` says.  As a complex signal the held
    samples of e^(i w t) carry the harmonics m = 1 + jn, each at sinc(pi m / n) (a zero-order hold
    of samples at their parts' middles) or sinc^2 (the chord through samples at their parts'
    ends), with no phase of their own; the servo H(i m w) e^(i m w lead) then passes them, and the
    error's harmonics are those less the circle itself at m = 1.  Its largest norm lies between its
    RMS (Parseval: the root of the harmonics' squared sum) and the harmonics' summed norms."""
    wn, z = ax.omega_n_rad_per_s, ax.damping_ratio
    power = 1 if hold == "zero" else 2
    mags = []
    for j in range(-60, 61):
        m = 1 + j * n_per_turn
        om = 2 * math.pi * rate_hz * m
        c = (math.sin(math.pi * m / n_per_turn) / (math.pi * m / n_per_turn)) ** power
        h = wn**2 / (wn**2 - om**2 + 2j * z * wn * om) * cmath.exp(1j * om * lead_s)
        mags.append(rho_m * abs(h * c - (1.0 if m == 1 else 0.0)))
    mags = np.array(mags)
    return float(np.sqrt(np.sum(mags**2))), float(np.sum(mags))


def test_the_plans_mirror_check_is_on_the_drive_the_bench_gives() -> None:
    """A 200 Hz circle fed 16 samples a 10 ms frame (8 a turn): the servo follows the circle
    itself to within (f / f_n)^2 of its radius, but a staircase of 8 samples a turn carries images
    at 7 and 9 times the rate that a 1 kHz servo passes in part, and their error bounds (the
    closed form above) bracket a quarter of a 1 mm spot from above and a quarter of a 2 mm one from
    below; the chord through the same samples carries its images at sinc^2 and is followed under
    the 1 mm spot.  The planner's check (bench_feasible) says so on each drive."""
    from lasertwin.apps.region.scanner import bench_feasible
    from lasertwin.apps.region.trial import SCANNER_HEAD
    from lasertwin.control.region.patterns import CirclePattern
    from lasertwin.control.region.scancontrol import TRACKING_SHARE, servo_delay_s, tracking_error_m

    circle = CirclePattern(rate_hz=200.0, ring_s=0.7)
    rho = 0.7 * circle.radius_m
    ts = 0.01 / 16
    lead = servo_delay_s(SCANNER_HEAD)
    ax = SCANNER_HEAD.x_axis
    assert SCANNER_HEAD.y_axis == ax and SCANNER_HEAD.reference_hold == "zero"  # the scanner method's bench
    lo_zero, hi_zero = _sampled_circle_error_bounds_m(rho, 200.0, 8, "zero", ax, lead)
    lo_lin, hi_lin = _sampled_circle_error_bounds_m(rho, 200.0, 8, "linear", ax, lead)
    assert TRACKING_SHARE * 1e-3 < lo_zero and hi_zero < TRACKING_SHARE * 2e-3 and hi_lin < TRACKING_SHARE * 1e-3
    # the sampled servo's own error lies within the bounds (sampled on servo steps, to a few um)
    for hold, lo, hi in (("zero", lo_zero, hi_zero), ("linear", lo_lin, hi_lin)):
        err = tracking_error_m(circle, SCANNER_HEAD, 0.08, lead, sample_period_s=ts, hold=hold)
        assert lo - 5e-6 <= err <= hi + 5e-6, (hold, lo, err, hi)
    beam = REGION_BENCH.beam
    continuous = bench_feasible(SCANNER_HEAD, beam, None)
    staircase = bench_feasible(SCANNER_HEAD, beam, ts)
    chord = bench_feasible(replace(SCANNER_HEAD, reference_hold="linear"), beam, ts)
    assert continuous(circle, 1e-3) and not staircase(circle, 1e-3) and staircase(circle, 2e-3)
    assert chord(circle, 1e-3)


def test_the_trials_plan_checks_the_mirrors_at_its_samples_per_frame(monkeypatch) -> None:
    """scanner_plan hands the planner the check at the trial's frame over its samples_per_frame,
    and keeps plans of different sample counts apart: 8 samples a turn of a 200 Hz circle are not
    followed under a 1 mm spot (above), 32 are (the images' sinc falls as 1 / n and the servo's
    gain at 31 times the rate is under three hundredths)."""
    from lasertwin.apps.region import scanner as scanner_mod
    from lasertwin.apps.region.trial import SCANNER_HEAD
    from lasertwin.control.region.patterns import CirclePattern
    from lasertwin.tasks.region.measurement import RegionZones

    checks = []

    def fake_plan_scan(*args, only=None):
        checks.append(args[-1])
        return SimpleNamespace(name="circle0.7", spot_radius_m=1e-3, notes={})

    monkeypatch.setattr(scanner_mod, "plan_scan", fake_plan_scan)
    monkeypatch.setattr(scanner_mod, "_PLANS", {})
    circle = CirclePattern(rate_hz=200.0, ring_s=0.7)
    for n in (16, 64):
        cfg = RegionConfig(controller=RegionControllerConfig(method="scanner", samples_per_frame=n))
        pc = cfg.controller.scan_plan.planner
        zones = RegionZones(cfg.task.region, pc.n_inside_bands, pc.outside_edges_m, cfg.task.margin_m)
        scanner_mod.scanner_plan(cfg, zones, 10, SCANNER_HEAD, 0.9, 30.0, 0.01)
        scanner_mod.scanner_plan(cfg, zones, 10, SCANNER_HEAD, 0.9, 30.0, 0.01)  # kept: no second plan
    assert len(checks) == 2
    assert not checks[0](circle, 1e-3) and checks[1](circle, 1e-3)


def test_the_candidates_are_screened_once_per_model_and_each_start_gets_the_choices_design(monkeypatch) -> None:
    """A wide plan's screen of every candidate is the long part: scanner_plan screens once per
    model, from the tissues' default start, and gives a specimen that starts elsewhere the chosen
    candidate's own design (plan_scan's ``only``); a specimen at the default start takes the
    screen itself, and a start met again is kept."""
    from lasertwin.apps.region import scanner as scanner_mod
    from lasertwin.apps.region.trial import SCANNER_HEAD
    from lasertwin.tasks.region.measurement import RegionZones

    calls = []

    def fake_plan_scan(config, region, zones, tissue, n, boundary, profile, start_c, *rest, only=None):
        calls.append((start_c, only))
        return SimpleNamespace(name="rings4", spot_radius_m=4e-3, notes={})

    monkeypatch.setattr(scanner_mod, "plan_scan", fake_plan_scan)
    monkeypatch.setattr(scanner_mod, "_PLANS", {})
    monkeypatch.setattr(scanner_mod, "_CHOICES", {})
    base = RegionConfig(controller=RegionControllerConfig(method="scanner"))
    pc = base.controller.scan_plan.planner
    zones = RegionZones(base.task.region, pc.n_inside_bands, pc.outside_edges_m, base.task.margin_m)
    start0 = scanner_mod.SCREEN_START_C
    assert start0 == base.bench.specimen.initial_temperature_c
    plans = []
    for start in (19.5, 22.25, 19.5, start0):
        sp = replace(base.bench.specimen, initial_temperature_c=start)
        cfg = replace(base, bench=replace(base.bench, specimen=sp))
        plans.append(scanner_mod.scanner_plan(cfg, zones, 10, SCANNER_HEAD, 0.9, 30.0, 0.01))
    choice = ("rings4", 4e-3)
    assert calls == [(start0, None), (19.5, choice), (22.25, choice)]
    assert plans[0] is plans[2] and plans[0] is not plans[1]
    assert plans[0].notes["screened_from_c"] == start0
    # another tissue is another model: screened afresh
    other = replace(base, bench=replace(base.bench, specimen=replace(base.bench.specimen, name="bone")))
    scanner_mod.scanner_plan(other, zones, 10, SCANNER_HEAD, 0.9, 30.0, 0.01)
    assert calls[-1] == (start0, None)
