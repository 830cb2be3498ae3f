"""A short region trial of the scanner method on the full bench: the arm holds the head still,
the mirrors draw the pattern within their limits, the heat goes where the pattern says, and the
trial reports the scanner's goal."""

from __future__ import annotations

from dataclasses import replace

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
    # a 32 degC target: at 50 degC the 10 Hz rings run away past 100 degC within half a second
    cfg = RegionConfig(bench=bench, task=RegionTaskConfig(profile=Profile(target_c=32.0, ramp_s=1.0, hold_s=0.5),
                                                          snapshot_period_s=0.5),
                       controller=RegionControllerConfig(method="scanner", samples_per_frame=8,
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
    assert paths.shape == (res.series["time_s"].size, 8, 2)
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
