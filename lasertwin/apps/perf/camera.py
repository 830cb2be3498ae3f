"""``lasertwin bench camera``: speed figures of :mod:`lasertwin.physics.camera` (never a pass/fail)."""

from __future__ import annotations

from typing import Any
import math
import numpy as np
import time
from lasertwin.physics.camera import CameraConfig, ThermalCamera, peak_temperature, radiance_to_temperature, surface_laplacian


def _best_time_s(func: Any, n: int, repeats: int = 5) -> float:
    """Seconds per call: the best of ``repeats`` runs of ``n`` calls (robust to a busy machine)."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(n):
            func(i)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Time the camera: us per ROI frame (all imperfections on), per full frame, per measurement
    (each the best of 5 runs)."""
    from lasertwin.physics.layout import camera_pose, default_tissue_plane

    from lasertwin.physics.bioheat import Grid  # the benchmark images the solver's default surface grid

    grid = Grid.default()
    x_c, y_c = grid.x_centres_m, grid.y_centres_m
    xx, yy = np.meshgrid(x_c, y_c, indexing="ij")
    surface = 21.0 + 29.0 * np.exp(-2.0 * (xx**2 + yy**2) / 4e-3**2)
    pos, rot = camera_pose()
    plane = default_tissue_plane()
    radiance_to_temperature(20.0)  # builds the radiance table once per process, not per camera
    t0 = time.perf_counter()
    cam = ThermalCamera(CameraConfig(), pos, rot, plane, x_c, y_c, np.random.default_rng(0), emissivity_true=0.97)
    setup_s = time.perf_counter() - t0
    cam48 = ThermalCamera(CameraConfig(roi_size_px=48), pos, rot, plane, x_c, y_c, np.random.default_rng(1), emissivity_true=0.97)
    spot = np.zeros(2)
    n_roi = 300 if quick else 3000
    n_full = 3 if quick else 20
    n_meas = 1000 if quick else 10000
    frame = None
    while frame is None:
        frame = cam.expose(0.0, surface, spot)
    cam48.expose(0.0, surface, spot)
    roi_us = _best_time_s(lambda i: cam.expose(i * 0.01, surface, spot), n_roi) * 1e6
    roi48_us = _best_time_s(lambda i: cam48.expose(i * 0.01, surface, spot), n_roi // 2) * 1e6
    cam.expose(0.0, surface, full=True)
    full_ms = _best_time_s(lambda i: cam.expose(100.0 + i, surface, full=True), n_full, repeats=3) * 1e3
    peak_us = _best_time_s(lambda i: peak_temperature(frame, spot, cam), n_meas) * 1e6
    lap_us = _best_time_s(lambda i: surface_laplacian(frame, spot, cam), n_meas) * 1e6
    per_trial_s = 9000 * (roi_us + peak_us + lap_us) * 1e-6
    figures = {
        "grid_cells": int(x_c.size * y_c.size),
        "setup_s": setup_s,
        "roi_px": cam.config.roi_size_px,
        "us_per_roi_frame": roi_us,
        "us_per_roi_frame_48px": roi48_us,
        "ms_per_full_frame": full_ms,
        "us_per_peak_temperature": peak_us,
        "us_per_surface_laplacian": lap_us,
        "s_per_9000_frame_trial": per_trial_s,
    }
    print(f"camera benchmark ({x_c.size} x {y_c.size} graded grid, all imperfections on, best of 5)")
    print(f"  setup (pixel-to-grid map, once per pose): {setup_s * 1e3:8.1f} ms")
    print(f"  ROI frame {cam.config.roi_size_px} x {cam.config.roi_size_px} px:                 {roi_us:8.1f} us")
    print(f"  ROI frame 48 x 48 px:                 {roi48_us:8.1f} us")
    print(f"  full frame {cam.mode.width_px} x {cam.mode.height_px} px:              {full_ms:8.2f} ms")
    print(f"  T_peak:                               {peak_us:8.2f} us")
    print(f"  Laplacian:                            {lap_us:8.2f} us")
    print(f"  camera share of a 9000-frame trial:   {per_trial_s:8.3f} s")
    return figures
