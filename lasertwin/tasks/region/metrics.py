"""Figures of a region trial that a clinician asks for (hold tracking, spread, outside, dose)."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from lasertwin.tasks.spot import Profile

__all__ = ["region_metrics", "region_goal", "scanner_goal", "goal_met", "summary"]


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2))) if ok.any() else float("nan")


def _nan_stat(func: Callable[[np.ndarray], Any], values: np.ndarray) -> float:
    return float(func(values)) if np.isfinite(values).any() else float("nan")


def _hold_fraction(values: np.ndarray, hold: np.ndarray, threshold: float) -> float:
    v = values[hold]
    ok = np.isfinite(v)
    return float(np.mean(v[ok] >= threshold)) if ok.any() else float("nan")


def region_metrics(series: dict[str, np.ndarray], profile: Profile, target_band_k: float = 2.0) -> dict[str, float]:
    """Hold-phase figures from the series (true surface unless named 'measured')."""
    t = series["time_s"]
    hold = t >= profile.ramp_s
    r = series["reference_c"]
    m = series["mean_true_c"]
    mc = series["mean_cycle_true_c"]
    out = {
        "hold_rmse_mean_true_k": _rmse(m[hold], r[hold]),
        "hold_rmse_mean_measured_k": _rmse(series["mean_measured_c"][hold], r[hold]),
        "ramp_rmse_mean_true_k": _rmse(m[~hold], r[~hold]),
        "hold_max_abs_mean_error_k": float(np.nanmax(np.abs(m[hold] - r[hold]))) if hold.any() else float("nan"),
        "hold_max_abs_mean_cycle_error_k": _nan_stat(np.nanmax, np.abs(mc[hold] - r[hold])) if hold.any() else float("nan"),
        "hold_mean_error_k": float(np.nanmean(m[hold] - r[hold])) if hold.any() else float("nan"),
        "hold_sd_mean_k": _nan_stat(np.nanmean, series["sd_true_c"][hold]),
        "hold_sd_max_k": _nan_stat(np.nanmax, series["sd_true_c"][hold]),
        "hold_sd_cycle_mean_k": _nan_stat(np.nanmean, series["sd_cycle_true_c"][hold]),
        "hold_sd_cycle_max_k": _nan_stat(np.nanmax, series["sd_cycle_true_c"][hold]),
        "hold_min_max_spread_mean_k": _nan_stat(np.nanmean, series["max_true_c"][hold] - series["min_true_c"][hold]),
        "hold_region_min_c": _nan_stat(np.nanmin, series["min_true_c"][hold]),
        "hold_region_max_c": _nan_stat(np.nanmax, series["max_true_c"][hold]),
        "max_region_c": float(np.nanmax(series["max_true_c"])),
        "outside_peak_c": float(np.nanmax(series["outside_peak_c"])),
        "margin_peak_c": float(np.nanmax(series["margin_peak_c"])),
        "area_above_43_outside_max_m2": float(np.nanmax(series["area_above_43_outside_m2"])),
        "hold_fraction_mean_within_band": float(np.mean(np.abs(m[hold] - r[hold]) <= target_band_k)) if hold.any() else float("nan"),
        "spot_radius_min_m": float(np.nanmin(series["spot_radius_m"])),
        "spot_radius_max_m": float(np.nanmax(series["spot_radius_m"])),
        "d_f_min_m": float(np.nanmin(series["d_f_actual_m"])),
        "d_f_max_m": float(np.nanmax(series["d_f_actual_m"])),
    }
    if "surface_max_c" in series:
        out["surface_peak_c"] = float(np.nanmax(series["surface_max_c"]))
    if "within_2k_area_fraction" in series:
        # share of the hold during which >= 90 % of the disc's area is within +-2 K of r
        out["hold_fraction_area90_within_2k"] = _hold_fraction(series["within_2k_area_fraction"], hold, 0.9)
        out["hold_fraction_area90_within_2k_cycle"] = _hold_fraction(series["within_2k_cycle_area_fraction"], hold, 0.9)
    if "within_1k_area_fraction" in series:
        # share of the hold during which >= 90 % of the disc's area is within +-1 K of r
        out["hold_fraction_area90_within_1k"] = _hold_fraction(series["within_1k_area_fraction"], hold, 0.9)
        out["hold_area_within_1k_mean"] = _nan_stat(np.nanmean, series["within_1k_area_fraction"][hold])
    if "mirror_rate_max_rad_per_s" in series:
        out["mirror_angle_max_rad"] = _nan_stat(np.nanmax, series["mirror_angle_max_rad"])
        out["mirror_rate_max_rad_per_s"] = _nan_stat(np.nanmax, series["mirror_rate_max_rad_per_s"])
    if "saturation" in series:
        out["saturated_fraction"] = float(np.mean(series["saturation"] != 0))
    return out


def region_goal(metrics: dict[str, float], target_c: float, *, mean_band_k: float = 0.5, sd_k: float = 1.0,
                area_time_fraction: float = 0.9, peak_excess_k: float = 5.0, margin_c: float = 45.0,
                max_speed_m_per_s: float = 0.3, max_accel_m_per_s2: float = 2.4, max_power_w: float = 30.0) -> dict[str, bool]:
    """The region goal, term by term (true surface).  The mean is judged on the
    cycle-averaged disc mean (the scan's own ripple averaged out), as the spread."""
    g = metrics.get
    return {
        "mean_within_0_5k": bool(g("hold_max_abs_mean_cycle_error_k", np.inf) <= mean_band_k),
        "sd_cycle_le_1k": bool(g("hold_sd_cycle_max_k", np.inf) <= sd_k),
        "area90_within_2k_90pct": bool(g("hold_fraction_area90_within_2k", 0.0) >= area_time_fraction),
        "peak_le_target_plus_5k": bool(g("surface_peak_c", np.inf) <= target_c + peak_excess_k),
        "margin_le_45c": bool(g("margin_peak_c", np.inf) <= margin_c),
        "arm_within_limits": bool(g("arm_speed_max_m_per_s", np.inf) <= max_speed_m_per_s
                                  and g("arm_accel_max_m_per_s2", np.inf) <= max_accel_m_per_s2),
        "power_within_laser": bool(g("delivered_power_max_w", np.inf) <= max_power_w),
    }


def scanner_goal(metrics: dict[str, float], target_c: float, *, mean_band_k: float = 0.5, sd_k: float = 0.5,
                 area_time_fraction: float = 0.9, peak_excess_k: float = 3.0,
                 margin_c: float = 45.0, max_angle_rad: float = float("inf"), max_rate_rad_per_s: float = float("inf"),
                 max_speed_m_per_s: float = 0.3, max_accel_m_per_s2: float = 2.4, max_power_w: float = 30.0) -> dict[str, bool]:
    """The scanner's stricter goal, term by term: during the hold the disc's cycle-averaged mean
    within ``mean_band_k`` of r as the camera reads it, the spatial SD of the cycle-averaged disc
    at most ``sd_k``, >= 90 % of the disc's area within +-1 K of r for >= ``area_time_fraction``
    of the hold (the true surface at every tick); at all times no surface point above
    target + ``peak_excess_k``, nothing beyond the margin above ``margin_c``, and the mirrors
    (their stops and slew limit; no mirror figures: no scanner, met), the arm and the laser
    within their limits."""
    g = metrics.get
    return {
        "mean_camera_within_0_5k": bool(g("hold_max_abs_mean_cycle_error_measured_k", np.inf) <= mean_band_k),
        "sd_cycle_le_0_5k": bool(g("hold_sd_cycle_max_k", np.inf) <= sd_k),
        "area90_within_1k_90pct": bool(g("hold_fraction_area90_within_1k", 0.0) >= area_time_fraction),
        "peak_le_target_plus_3k": bool(g("surface_peak_c", np.inf) <= target_c + peak_excess_k),
        "margin_le_45c": bool(g("margin_peak_c", np.inf) <= margin_c),
        "mirrors_within_limits": bool(np.nan_to_num(g("mirror_angle_max_rad", 0.0), nan=0.0) <= max_angle_rad * (1 + 1e-9)
                                      and np.nan_to_num(g("mirror_rate_max_rad_per_s", 0.0), nan=0.0)
                                      <= max_rate_rad_per_s * (1 + 1e-6)),
        "arm_within_limits": bool(g("arm_speed_max_m_per_s", np.inf) <= max_speed_m_per_s
                                  and g("arm_accel_max_m_per_s2", np.inf) <= max_accel_m_per_s2),
        "power_within_laser": bool(g("delivered_power_max_w", np.inf) <= max_power_w),
    }


def summary(result: Any) -> dict[str, Any]:
    """JSON-able summary of one trial."""
    cfg = result.config
    return {
        "tissue": cfg.bench.specimen.name,
        "power_w": cfg.bench.beam.power_w,
        "region": cfg.task.region.as_dict(),
        "margin_m": cfg.task.margin_m,
        "target_c": cfg.task.profile.target_c,
        "law": cfg.controller.ring.law,
        "rings": len(result.ring_s),
        "status": result.status,
        "metrics": result.metrics,
    }


def goal_met(metrics: dict[str, float], target_band_k: float = 2.0, sd_k: float = 1.5, margin_c: float = 45.0) -> dict[str, bool]:
    """The task's goal, checked term by term on the hold (true surface)."""
    return {
        "mean_within_band": bool(metrics["hold_max_abs_mean_error_k"] <= target_band_k),
        "sd_ok": bool(metrics["hold_sd_max_k"] <= sd_k),
        "sd_mean_ok": bool(metrics["hold_sd_mean_k"] <= sd_k),
        "margin_ok": bool(metrics["margin_peak_c"] <= margin_c),
    }
