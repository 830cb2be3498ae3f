"""``lasertwin bench viz``: size, chunk count and write time of a recording of a synthetic 90 s
trial with the twin's shapes (the figures go to the README, not here)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.physics import layout
from .geometry import camera_window
from .options import DEFAULT_SNAPSHOT_PERIOD_S
from .record import record_trial
from .scene import default_robot_model

__all__ = ["synthetic_result", "run_benchmark", "chunk_count"]


def synthetic_result(duration_s: float = 90.0, snapshot_period_s: float = DEFAULT_SNAPSHOT_PERIOD_S,
                      grid: Any = None, seed: int = 0) -> Any:
    """A stand-in TrialResult with the twin's shapes: a Gaussian hot spot growing along a 20 s
    ramp to 50 degC, on the default grid, with full camera-window frames (for the benchmark and
    the tests; no physics)."""
    from types import SimpleNamespace

    from lasertwin.physics.bioheat import Grid
    from lasertwin.physics.camera import CameraConfig
    from lasertwin.physics.tissue import get_tissue

    rng = np.random.default_rng(seed)
    grid = grid if grid is not None else Grid.default()
    tissue = get_tissue("gelatin")
    t0 = tissue.initial_temperature_c
    dt = 0.01
    n = int(round(duration_s / dt))
    t = np.arange(n) * dt
    ramp = np.clip(t / 20.0, 0.0, 1.0)
    r = t0 + (50.0 - t0) * ramp
    series = {
        "time_s": t, "reference_c": r, "reference_measured_c": np.where(np.arange(n) % 100 == 7, np.nan, r),
        "t_true_c": r + 0.3 * np.sin(t), "d_f_command_m": 0.08 + 0.2 * ramp, "d_f_actual_m": 0.08 + 0.2 * ramp - 1e-4,
        "spot_radius_m": 1e-3 + 2e-3 * ramp, "i_request_w_per_m2": 3e4 / (1 + 4 * ramp),
        "i_delivered_w_per_m2": 3e4 / (1 + 4 * ramp), "laplacian_k_per_m2": -1e6 * np.ones(n),
        "frame_age_s": np.full(n, 0.02), "saturation": np.zeros(n),
        "a_T": 0.152 + 0.01 * ramp, "a_f": -0.288 + 0.01 * ramp, "a_r": 1.0 + 0.1 * ramp,
    }
    series["t_measured_c"] = np.where(np.isnan(series["reference_measured_c"]), np.nan, r + 0.05 * rng.standard_normal(n))
    q_home = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785])
    for j in range(7):
        series[f"q{j + 1}"] = q_home[j] + 0.05 * ramp * (j % 3 - 1)
    cam = CameraConfig()
    first_row, win_h, win_w = camera_window(cam)
    xc, yc, zc = grid.x_centres_m, grid.y_centres_m, grid.z_centres_m
    uu, vv = np.meshgrid(np.arange(win_w), np.arange(win_h))
    tip_rot = np.diag([1.0, -1.0, -1.0])
    snaps = []
    for k in range(0, n, max(1, int(round(snapshot_period_s / dt)))):
        amp = series["t_true_c"][k] - t0
        w = series["spot_radius_m"][k]
        surface = t0 + amp * np.exp(-2 * (xc[:, None] ** 2 + yc[None, :] ** 2) / (2 * w) ** 2)
        section = t0 + amp * np.exp(-2 * xc[:, None] ** 2 / (2 * w) ** 2 - zc[None, :] / 1e-3)
        image = t0 + amp * np.exp(-2 * ((uu - 320) ** 2 + (vv - 120) ** 2) / (8 * w / 0.24e-3) ** 2)
        image = np.round((image + 0.03 * rng.standard_normal(image.shape)) / 0.01) * 0.01
        frame = SimpleNamespace(image_c=image, row0=first_row, col0=0)
        d = series["d_f_actual_m"][k]
        snaps.append(SimpleNamespace(
            time_s=float(t[k]), surface_c=surface, section_c=section, frame=frame, qpos=np.array([series[f"q{j + 1}"][k] for j in range(7)]),
            tip_position_m=np.array(layout.SPECIMEN_CENTRE_M) + np.array([0.0, 0.0, d]), tip_rotation=tip_rot,
            spot_centre_m=np.zeros(2), spot_radius_m=float(w)))
    config = SimpleNamespace(bench=SimpleNamespace(specimen=tissue, seed=seed, camera=cam, grid=grid, robot=None),
                             task=SimpleNamespace(profile=SimpleNamespace(target_c=50.0, ramp_s=20.0, hold_s=70.0)),
                             controller=SimpleNamespace(spec="adaptive"))
    return SimpleNamespace(config=config, series=series, metrics={"rmse_measured_k": 0.05}, status="ok",
                           wall_time_s=0.0, timings_s={}, snapshots=snaps)


def chunk_count(path: str | Path) -> int:
    """Number of chunks of the recording in a .rrd file (blueprint not counted)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    return sum(1 for _ in reader.stream(store=reader.recordings()[0]).to_chunks())


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Recording size, chunk count and write time of a synthetic 90 s trial (9 s with ``quick``)
    at the default snapshot rate, with the Panda if its MuJoCo model loads."""
    duration = 9.0 if quick else 90.0
    t0 = time.perf_counter()
    result = synthetic_result(duration)
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    model = default_robot_model(result.config)
    model_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "trial.rrd"
        t0 = time.perf_counter()
        record_trial(result, path, robot_model=model, include_robot=model is not None)
        write_s = time.perf_counter() - t0
        size = path.stat().st_size
        chunks = chunk_count(path)
    figures = {
        "duration_s": duration,
        "snapshot_rate_hz": 1.0 / DEFAULT_SNAPSHOT_PERIOD_S,
        "snapshots": len(result.snapshots),
        "series_rows": int(result.series["time_s"].size),
        "robot": model is not None,
        "size_mb": size / 1e6,
        "size_mb_per_simulated_s": size / 1e6 / duration,
        "chunks": chunks,
        "write_s": write_s,
        "model_load_s": model_s,
        "synthetic_build_s": build_s,
    }
    print(f"viz: {duration:g} s synthetic trial, {figures['snapshots']} snapshots at {figures['snapshot_rate_hz']:g} Hz, "
          f"{figures['series_rows']} series rows, robot {'yes' if figures['robot'] else 'no'}")
    print(f"  recording {figures['size_mb']:.2f} MB ({figures['size_mb_per_simulated_s']:.3f} MB per simulated s) in "
          f"{chunks} chunks, written in {write_s:.2f} s (model load {model_s:.2f} s)")
    return figures
