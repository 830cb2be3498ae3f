"""Tests of lasertwin.tasks.region.metrics on series with known answers: the +-1 K area share,
the mirrors' figures and the scanner's goal term by term."""

from __future__ import annotations

import numpy as np
import pytest

from lasertwin.tasks.region.metrics import region_metrics, scanner_goal
from lasertwin.tasks.region.task import REGION_COLUMNS
from lasertwin.tasks.spot import Profile


def _series(n: int = 1000, dt: float = 0.01) -> tuple[dict[str, np.ndarray], Profile]:
    """A 10 s trial with a 4 s ramp: everything on target, the 1 K share given per test."""
    prof = Profile(ramp_s=4.0, hold_s=6.0)
    t = dt * np.arange(1, n + 1)
    s = {c: np.full(n, np.nan) for c in REGION_COLUMNS}
    r = np.asarray(prof.reference_c(t, 21.0), dtype=float)
    s.update(time_s=t, reference_c=r, mean_true_c=r.copy(), mean_cycle_true_c=r.copy(), mean_measured_c=r.copy(),
             sd_true_c=np.full(n, 0.3), sd_cycle_true_c=np.full(n, 0.2), min_true_c=r - 1, max_true_c=r + 1,
             outside_peak_c=np.full(n, 44.0), margin_peak_c=np.full(n, 43.0), surface_max_c=r + 1.0,
             area_above_43_outside_m2=np.zeros(n), within_2k_area_fraction=np.ones(n),
             within_2k_cycle_area_fraction=np.ones(n), spot_radius_m=np.full(n, 1e-3), d_f_actual_m=np.full(n, 0.05),
             within_1k_area_fraction=np.ones(n))
    return s, prof


def test_area_share_within_1k_counts_the_hold_only() -> None:
    s, prof = _series()
    hold = s["time_s"] >= prof.ramp_s
    idx = np.flatnonzero(hold)
    frac = np.ones(s["time_s"].size)
    frac[~hold] = 0.0  # the ramp does not count
    frac[idx[:150]] = 0.89  # 150 of the hold's 601 ticks just under 90 %
    frac[idx[150:200]] = 0.90  # exactly 90 % counts
    s["within_1k_area_fraction"] = frac
    m = region_metrics(s, prof)
    assert m["hold_fraction_area90_within_1k"] == pytest.approx(1.0 - 150 / idx.size, abs=1e-12)
    assert m["hold_area_within_1k_mean"] == pytest.approx((150 * 0.89 + 50 * 0.9 + (idx.size - 200)) / idx.size)


def test_mirror_figures_are_the_series_largest_and_nan_without_a_scanner() -> None:
    s, prof = _series()
    s["mirror_angle_max_rad"][:] = 0.01
    s["mirror_angle_max_rad"][500] = 0.05
    s["mirror_rate_max_rad_per_s"][:] = 20.0
    m = region_metrics(s, prof)
    assert m["mirror_angle_max_rad"] == 0.05 and m["mirror_rate_max_rad_per_s"] == 20.0
    s2, _ = _series()
    m2 = region_metrics(s2, prof)
    assert np.isnan(m2["mirror_angle_max_rad"])
    assert scanner_goal({**m2, "hold_max_abs_mean_cycle_error_measured_k": 0.0}, prof.target_c)["mirrors_within_limits"]


def _metrics() -> dict[str, float]:
    return {"hold_max_abs_mean_cycle_error_measured_k": 0.4, "hold_sd_cycle_max_k": 0.45,
            "hold_fraction_area90_within_1k": 0.92, "surface_peak_c": 52.9, "margin_peak_c": 44.9,
            "mirror_angle_max_rad": 0.1, "mirror_rate_max_rad_per_s": 100.0, "arm_speed_max_m_per_s": 0.01,
            "arm_accel_max_m_per_s2": 0.5, "delivered_power_max_w": 12.0}


def test_scanner_goal_is_met_just_inside_every_limit() -> None:
    g = scanner_goal(_metrics(), 50.0, max_angle_rad=0.2, max_rate_rad_per_s=140.0)
    assert all(g.values()), g


@pytest.mark.parametrize("key, value, term", [
    ("hold_max_abs_mean_cycle_error_measured_k", 0.51, "mean_camera_within_0_5k"),
    ("hold_sd_cycle_max_k", 0.51, "sd_cycle_le_0_5k"),
    ("hold_fraction_area90_within_1k", 0.89, "area90_within_1k_90pct"),
    ("surface_peak_c", 53.01, "peak_le_target_plus_3k"),
    ("margin_peak_c", 45.01, "margin_le_45c"),
    ("mirror_rate_max_rad_per_s", 141.0, "mirrors_within_limits"),
    ("mirror_angle_max_rad", 0.21, "mirrors_within_limits"),
    ("arm_accel_max_m_per_s2", 2.5, "arm_within_limits"),
    ("delivered_power_max_w", 30.5, "power_within_laser"),
])
def test_scanner_goal_fails_exactly_the_term_broken(key: str, value: float, term: str) -> None:
    m = _metrics()
    m[key] = value
    g = scanner_goal(m, 50.0, max_angle_rad=0.2, max_rate_rad_per_s=140.0)
    assert [k for k, ok in g.items() if not ok] == [term]


def test_a_trial_that_ends_before_the_hold_gets_nan_hold_figures() -> None:
    """A runaway or a trip that ends the series in the ramp: the hold's figures are NaN, the
    figures of the whole trial stay numbers."""
    s, prof = _series()
    keep = s["time_s"] < prof.ramp_s - 1.0
    s = {k: v[keep] for k, v in s.items()}
    m = region_metrics(s, prof)
    for k in ("hold_sd_max_k", "hold_sd_mean_k", "hold_region_max_c", "hold_fraction_area90_within_1k"):
        assert np.isnan(m[k]), k
    assert m["surface_peak_c"] == pytest.approx(float(s["surface_max_c"].max()))
    assert not scanner_goal(m, prof.target_c)["area90_within_1k_90pct"]
