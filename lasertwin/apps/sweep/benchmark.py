"""``lasertwin bench sweep``: trials per minute of each backend and the overhead per trial."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .backends import execute, import_ray, ray_available
from .plan import plan_sweep
from .run import run_sweep
from .spec import SweepSpec
from .table import TABLE_NAME, read_table

__all__ = ["run_benchmark"]

# ------------------------------------------------------------------------------------ benchmark
def run_benchmark(quick: bool = False, trials: int | None = None, hold_s: float | None = None) -> dict[str, Any]:
    """Trials per minute serial vs process pool vs local Ray, and the overhead per trial
    (experiments/bench_sweep.py).  Trials: a 1 s ramp and a ``hold_s`` hold (default 4 s, 1 s
    quick); ``trials`` per backend (default 24, 8 quick)."""
    import tempfile

    n = int(trials) if trials is not None else (8 if quick else 24)
    hold = float(hold_s) if hold_s is not None else (1.0 if quick else 4.0)
    if n < 1:
        raise ParameterError("trials", trials, "an integer >= 1")
    check.positive("hold_s", hold, "s")
    spec = SweepSpec(name="bench", seed=0, tissues=("gelatin",), trials_per_point=n,
                     base=(("profile.ramp_s", 1.0), ("profile.hold_s", hold)))
    cores = os.cpu_count() or 1
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    figures: dict[str, Any] = {"trials": n, "trial_sim_s": 1.0 + hold, "cores": cores, "load_average_1min": load}
    backends = ["serial", "process"] + (["ray"] if ray_available() else [])
    print(f"sweep benchmark: {n} trials of {1.0 + hold:g} s simulated, {cores} cores, load average {load:.2f}")
    execute(plan_sweep(spec)[0])  # warm this process's imports and Panda for the serial run
    for backend in backends:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            if backend == "ray":
                ray = import_ray()
                ray.init(address="local", num_cpus=cores, include_dashboard=False)
                startup = time.perf_counter() - t0
                figures["ray_startup_s"] = startup
                try:
                    t1 = time.perf_counter()
                    outcome = run_sweep(spec, tmp, backend="ray", workers=cores, progress=False, plot=False)
                    wall = time.perf_counter() - t1
                    empty = ray.remote(num_cpus=1)(_noop)
                    ray.get([empty.remote(i) for i in range(2 * cores)])
                    t2 = time.perf_counter()
                    m = 200 if not quick else 50
                    ray.get([empty.remote(i) for i in range(m)])
                    figures["ray_empty_task_ms"] = 1e3 * (time.perf_counter() - t2) / m
                    probe = plan_sweep(spec)[0]
                    t3 = time.perf_counter()
                    ray.get([empty.remote(probe) for _ in range(m)])
                    figures["ray_task_with_trialconfig_ms"] = 1e3 * (time.perf_counter() - t3) / m
                finally:
                    ray.shutdown()
            else:
                outcome = run_sweep(spec, tmp, backend=backend, workers=1 if backend == "serial" else cores,
                                    progress=False, plot=False)
                wall = time.perf_counter() - t0
            rows = read_table(Path(tmp) / TABLE_NAME)
        compute = sum(r["wall_time_s"] for r in rows)
        used = 1 if backend == "serial" else min(cores, n)
        overhead_ms = 1e3 * (wall * used - compute) / n
        figures[backend] = {"wall_s": wall, "trials_per_min": 60.0 * n / wall, "compute_per_trial_s": compute / n,
                            "overhead_per_trial_ms": overhead_ms, "failed": outcome.failed}
        print(f"  {backend:<8} {60.0 * n / wall:7.1f} trials/min  wall {wall:6.2f} s  compute/trial "
              f"{compute / n:6.3f} s  overhead/trial {overhead_ms:7.1f} ms (worker-seconds not spent in trials)")
    base = figures["serial"]
    for backend in backends[1:]:
        f = figures[backend]
        f["speed_up_vs_serial"] = f["trials_per_min"] / base["trials_per_min"]
        # > 1 when trials slow each other down (shared memory bandwidth, busy or shared cores)
        f["trial_slowdown_when_parallel"] = f["compute_per_trial_s"] / base["compute_per_trial_s"]
        print(f"  {backend}: {f['speed_up_vs_serial']:.2f}x the serial rate; a trial takes "
              f"{f['trial_slowdown_when_parallel']:.2f}x as long as alone (first trial per worker: imports, Panda, JIT)")
    if "ray" in figures:
        print(f"  ray: start-up {figures['ray_startup_s']:.2f} s; an empty task round trip "
              f"{figures['ray_empty_task_ms']:.2f} ms, with a TrialConfig argument {figures['ray_task_with_trialconfig_ms']:.2f} ms")
    else:
        print("  ray: not installed (pip install 'lasertwin[ray]')")
    return figures


def _noop(x: Any = None) -> int:
    return 0

