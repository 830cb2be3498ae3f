"""``lasertwin bench fast``: the fast fidelity level's figures.

* the servo lag of the MuJoCo arm, identified for the kinematic surrogate;
* the CPU of one fast 90 s trial against a full one (same specimen and seed);
* the wall time of the study at the fast level (20 trials, 2 workers);
* a 1000-trial fast sweep's wall time on 2 cores, extrapolated from a timed batch.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

__all__ = ["run_benchmark"]


def _fast_trial_cpu(seed: int) -> float:
    from ..twin import TrialConfig, run_trial

    t0 = time.process_time()
    run_trial(TrialConfig(fidelity="fast", seed=seed))
    return time.process_time() - t0


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    from ..kinematic_arm import SERVO_LAG_S, identify_servo_lag
    from ..study import StudyConfig, run_study
    from ..tasks import Profile
    from ..twin import TrialConfig, run_trial

    figures: dict[str, Any] = {}
    ident = identify_servo_lag(hold_s=0.6 if quick else 1.5)
    figures["servo_lag"] = {**ident, "constant_s": SERVO_LAG_S}
    print("fast fidelity level")
    print(f"  servo lag identified from the MuJoCo arm: {ident['lag_s'] * 1e3:.3f} ms (in use: {SERVO_LAG_S * 1e3:.3f} ms); "
          f"surrogate vs MuJoCo d_f {ident['rms_error_m'] * 1e6:.1f} um RMS, {ident['max_error_m'] * 1e6:.1f} um max "
          f"(MuJoCo's lag behind its reference: {ident['mujoco_max_lag_m'] * 1e6:.0f} um max)")

    # one trial at each level: the full one shortened in quick mode (its cost is per tick)
    cfg = TrialConfig()
    run_trial(replace(cfg, fidelity="fast", profile=Profile(ramp_s=0.5, hold_s=0.5)))  # warm: numba, tables, maps
    t0 = time.process_time()
    fast = run_trial(replace(cfg, fidelity="fast"))
    fast_cpu = time.process_time() - t0
    full_s = 10.0 if quick else cfg.profile.duration_s
    t0 = time.process_time()
    run_trial(replace(cfg, profile=Profile(ramp_s=min(20.0, full_s / 2), hold_s=full_s - min(20.0, full_s / 2))))
    full_cpu = (time.process_time() - t0) * cfg.profile.duration_s / full_s
    timings = fast.timings_s
    figures.update(fast_trial_cpu_s=fast_cpu, full_trial_cpu_s=full_cpu, ratio=full_cpu / fast_cpu,
                   fast_timings_s=dict(timings))
    print(f"  90 s trial, CPU: fast {fast_cpu:.2f} s, full {full_cpu:.1f} s{' (from a 10 s trial)' if quick else ''}: "
          f"{full_cpu / fast_cpu:.0f}x (goal: >= 30x, fast <= 0.2 s)")
    print("  fast trial's parts (wall): " + ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()))

    workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    run_study(StudyConfig(trials=1 if quick else 5, template=TrialConfig(fidelity="fast")), workers=workers,
              progress=False, record="none")
    study_wall = time.perf_counter() - t0
    figures["study_wall_s"] = study_wall
    print(f"  study at the fast level ({4 if quick else 20} trials, {workers} workers): {study_wall:.1f} s wall (goal: < 5 s for 20)")

    batch = 4 if quick else 20
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        cpus = list(pool.map(_fast_trial_cpu, range(batch)))
    wall = time.perf_counter() - t0
    per_trial_wall = wall / batch
    figures.update(sweep_batch=batch, sweep_batch_wall_s=wall, sweep_1000_wall_s_estimate=1000 * per_trial_wall,
                   sweep_trial_cpu_s=sum(cpus) / batch)
    print(f"  sweep: {batch} fast trials on {workers} cores in {wall:.1f} s wall -> 1000 trials ~{1000 * per_trial_wall / 60:.1f} min "
          f"(goal: < 10 min)")
    return figures
