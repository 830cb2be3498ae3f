"""``lasertwin bench robot``: speed figures of :mod:`lasertwin.physics.robot` (never a pass/fail)."""

from __future__ import annotations

from typing import Any
import numpy as np
import time
from lasertwin.physics.robot import PandaTwin


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Arm alone: a d_f command changing every 10 ms over a 90 s trial (9 s with ``quick``)."""
    t0 = time.perf_counter()
    twin = PandaTwin()
    build_s = time.perf_counter() - t0
    trial_s = 9.0 if quick else 90.0
    period = twin.config.control_period_s
    n = int(round(trial_s / period))
    lo, hi = twin.focus_range_m
    rng = np.random.default_rng(0)
    # A ramp-and-hold like the paper's trials plus 2 mm jitter: a new command every period.
    t = np.arange(n) * period
    base = np.interp(t, [0, 0.2 * trial_s, trial_s], [0.08, 0.3, 0.3])
    commands = np.clip(base + rng.normal(0, 0.002, n), lo, hi)
    t0 = time.perf_counter()
    for d in commands:
        twin.command_focus_distance(float(d))
        twin.step(period)
    wall = time.perf_counter() - t0
    # Tracking over the same trial (outside the timed loop): measured vs reference d_f, and the
    # lateral drift of the tip off the target.
    twin.reset()
    centre = twin.config.target_xy
    lag_err = drift = 0.0
    for d in commands:
        twin.command_focus_distance(float(d))
        twin.step(period)
        lag_err = max(lag_err, abs(twin.focus_distance_m() - twin.focus_reference_m))
        drift = max(drift, float(np.hypot(*(twin.fibre_tip_pose()[0][:2] - centre))))
    steps = int(round(trial_s / twin.config.timestep_s))
    figures = {
        "trial_s": trial_s,
        "wall_s": wall,
        "build_s": build_s,
        "steps_per_s": steps / wall,
        "real_time_factor": trial_s / wall,
        "ik_updates": n * int(round(period / twin.config.ik_period_s)),
        "focus_range_m": list(twin.focus_range_m),
        "max_tracking_error_m": lag_err,
        "max_lateral_drift_m": drift,
    }
    print(f"robot: {trial_s:g} s trial, d_f command every {period * 1e3:g} ms, physics at {1 / twin.config.timestep_s:g} Hz")
    print(f"  model build          {build_s:8.3f} s")
    print(f"  wall time            {wall:8.3f} s")
    print(f"  physics steps / s    {figures['steps_per_s']:8.0f}")
    print(f"  real-time factor     {figures['real_time_factor']:8.1f} x")
    print(f"  reachable d_f        [{lo:.4f}, {hi:.4f}] m")
    print(f"  |d_f - reference|    {lag_err * 1e3:8.3f} mm max (measured at the 10 ms ticks)")
    print(f"  lateral drift        {drift * 1e3:8.4f} mm max")
    return figures
