"""``lasertwin bench fast``: the fast fidelity level's figures.

* the servo lag of the MuJoCo arm, identified for the kinematic surrogate;
* the CPU of one 90 s trial: fast (compiled loop and Python loop) against full, same specimen
  and seed;
* what a new process pays once: the import, the first fast trial (numba's cache loaded), and
  (not ``--quick``) numba compiling the kernels into an empty cache;
* ``lasertwin study --fidelity fast`` as a user runs it (a subprocess, 2 workers), without and
  with its 4 Rerun recordings;
* the 1000-trial fast sweep (experiments/sweep_fast_1000.toml) on 2 cores, run whole (``--quick``:
  its first 40 trials, extrapolated).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["run_benchmark"]

_FIRST_TRIAL = """
import time
t0 = time.perf_counter()
from lasertwin.apps.trial import warm_up
t1 = time.perf_counter()
warm_up("fast")
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _python(code: str, env: dict[str, str] | None = None) -> list[float]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, **(env or {})})
    return [float(v) for v in out.stdout.split()]


def _cli_wall(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "lasertwin.apps.cli", *args], capture_output=True, text=True, check=True)
    return time.perf_counter() - t0


def _cpu(config: Any, **run: Any) -> tuple[float, Any]:
    from lasertwin.apps.trial import Trial

    trial = Trial(config)
    t0 = time.process_time()
    result = trial.run(**run)
    return time.process_time() - t0, result


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    from lasertwin.bench.fast.arm import SERVO_LAG_S, identify_servo_lag
    from lasertwin.apps.trial import TrialConfig, warm_up

    figures: dict[str, Any] = {}
    ident = identify_servo_lag(hold_s=0.6 if quick else 1.5)
    figures["servo_lag"] = {**ident, "constant_s": SERVO_LAG_S}
    print("fast fidelity level (CPU figures: time.process_time of this process)")
    print(f"  servo lag identified from the MuJoCo arm: {ident['lag_s'] * 1e3:.3f} ms (in use: {SERVO_LAG_S * 1e3:.3f} ms); "
          f"surrogate vs MuJoCo d_f {ident['rms_error_m'] * 1e6:.1f} um RMS, {ident['max_error_m'] * 1e6:.1f} um max "
          f"(MuJoCo's lag behind its reference: {ident['mujoco_max_lag_m'] * 1e6:.0f} um max)")

    cfg = TrialConfig()
    warm_up("fast")
    fast_cfg = replace(cfg, bench=replace(cfg.bench, fidelity="fast"))
    fast_cpu, fast = _cpu(fast_cfg, compiled=True)
    python_cpu, _ = _cpu(fast_cfg, compiled=False)
    # The full level's trials run whole in both forms: a short trial scaled up to 90 s would count
    # the trial's set-up (the camera's pixel map, the first frame's tables) once per 10 s.
    full_cpu = _cpu(cfg)[0]
    # the study's default rig (evaporation and the air on, calibrated values): its first gelatin trial
    from lasertwin.apps.study import load_rig
    from lasertwin.apps.study.plan import plan_trials

    rig = plan_trials(load_rig().study_config(tissues=("gelatin",), trials=1))[0].config
    rig_cpu = _cpu(rig)[0]
    figures.update(fast_trial_cpu_s=fast_cpu, fast_python_loop_cpu_s=python_cpu, full_trial_cpu_s=full_cpu,
                   rig_full_trial_cpu_s=rig_cpu, ratio=full_cpu / fast_cpu, fast_timings_s=dict(fast.timings_s))
    print(f"  90 s trial, CPU: fast {fast_cpu:.3f} s (compiled loop; the Python loop {python_cpu:.2f} s), "
          f"full {full_cpu:.1f} s: {full_cpu / fast_cpu:.0f}x "
          f"(goal: >= 30x, fast <= 0.2 s); the default rig's full trial {rig_cpu:.1f} s (goal: <= 5 s)")

    imp, first = _python(_FIRST_TRIAL)
    figures.update(import_s=imp, first_fast_trial_s=first)
    line = f"  a new process: import {imp:.2f} s, first fast trial {first:.2f} s (numba's cache, camera tables)"
    if not quick:
        with tempfile.TemporaryDirectory() as cache:
            compile_s = _python(_FIRST_TRIAL, env={"NUMBA_CACHE_DIR": cache})[1]
        figures["first_fast_trial_empty_cache_s"] = compile_s
        line += f"; {compile_s:.1f} s into an empty cache (compiling, once per install)"
    print(line + " (wall)")

    workers = str(min(2, os.cpu_count() or 1))
    with tempfile.TemporaryDirectory() as tmp:
        study = ["study", "--fidelity", "fast", "--no-progress", "--workers", workers]
        plain = _cli_wall([*study, "--out", str(Path(tmp) / "a"), "--record", "none"])
        recorded = _cli_wall([*study, "--out", str(Path(tmp) / "b")])
    figures.update(study_wall_s=plain, study_recorded_wall_s=recorded)
    print(f"  `lasertwin study --fidelity fast --record none` (20 trials, {workers} workers): {plain:.1f} s wall "
          f"(goal: < 5 s); with its 4 median-trial Rerun recordings (the default): {recorded:.1f} s")

    toml = Path(__file__).resolve().parents[3] / "experiments" / "sweep_fast_1000.toml"
    if toml.is_file():
        limit = 40 if quick else 1000
        with tempfile.TemporaryDirectory() as tmp:
            wall = _cli_wall(["sweep", str(toml), "--backend", "process", "--workers", workers, "--no-progress",
                              "--no-plot", "--out", tmp, "--limit", str(limit)])
        figures.update(sweep_trials=limit, sweep_wall_s=wall, sweep_1000_wall_s_estimate=wall * 1000 / limit)
        print(f"  sweep: {limit} fast trials of experiments/sweep_fast_1000.toml on {workers} cores in {wall:.1f} s wall"
              f"{f' -> 1000 trials ~{wall * 1000 / limit / 60:.1f} min' if quick else ''} (goal: 1000 in < 10 min)")
    else:  # an installed wheel has no experiments/
        print("  sweep: experiments/sweep_fast_1000.toml not found (run from a source checkout)")
    return figures
