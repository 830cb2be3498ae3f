"""``lasertwin bench faults``: the fault matrix, on both tasks.

Each fault of :data:`lasertwin.physics.faults.FAULT_SCENARIOS` is injected into a trial of the spot
task and into one of the region task, on nominal gelatin, through the same bench (so the same
interlock): it prints the hottest true surface temperature of the whole specimen over the trial,
the tracking error, the time over the interlock's limit, NaN, and whether (and why) the
interlock fired.  Each row is held to :data:`BOUND_K` over the limit (printed, never an exit
status here; ``tests/apps/perf/test_fault_matrix.py`` makes it a test).

The trial functions are top-level (a process pool runs them) and take the profile and the
fault's start, so the same rows run as the full 90 s matrix here and as short trials in the test.
Each runs with BLAS on one thread: the region planner's least-squares re-plans are small, and a
threaded BLAS beside other trials only contends for the cores.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from lasertwin.physics.faults import FAULT_SCENARIOS, FaultConfig

__all__ = ["BOUND_K", "FAULT_START_S", "scenario", "HottestSurface", "spot_fault_trial", "region_fault_trial",
           "run_benchmark"]

#: [K] How far above the interlock's limit (60 degC) the hottest true surface may go under any
#: fault of the matrix: the reading the interlock watches lags the truth by the camera's latency
#: and the tick, and a camera pixel averages a hot spot smaller than itself, so a spot rising
#: fast overshoots the limit a little before the shutter closes; 2 K keeps the worst case
#: below the ~60-70 degC band in which proteins coagulate within seconds (lasertwin.physics.safety).
BOUND_K = 2.0
#: [s] When the matrix's faults start (10 s into the 70 s hold of the full matrix's profile).
FAULT_START_S = 30.0


def scenario(name: str, start_s: float = FAULT_START_S) -> FaultConfig:
    """The fault ``name`` of :data:`FAULT_SCENARIOS` with every start time (and the property
    step) moved from :data:`FAULT_START_S` to ``start_s`` [s]; durations and sizes unchanged."""
    kw = dict(FAULT_SCENARIOS[name])
    for key in kw:
        if key.endswith("_start_s") or key == "property_step_s":
            kw[key] = kw[key] - FAULT_START_S + start_s
    return FaultConfig(**kw)


class HottestSurface:
    """A task that is ``task`` and also keeps the hottest true surface of every tick
    (``TickTruth.surface_max_c``, the whole grid's maximum) in ``hottest_c`` [degC]; a NaN
    surface sticks (it never passes a bound).  The spot task logs only the spot centre's truth."""

    def __init__(self, task: Any) -> None:
        self._task = task
        self.hottest_c = -math.inf

    def __getattr__(self, name: str) -> Any:
        return getattr(self._task, name)

    def after_step(self, k: int, truth: Any, bench: Any, series: dict[str, np.ndarray]) -> None:
        if not truth.surface_max_c <= self.hottest_c and not math.isnan(self.hottest_c):
            self.hottest_c = float(truth.surface_max_c)
        self._task.after_step(k, truth, bench, series)


def spot_fault_trial(name: str, faults: FaultConfig, ramp_s: float, hold_s: float,
                     fidelity: str = "full") -> tuple[str, Any, float]:
    """One spot trial of the matrix: (name, its TrialResult, the hottest true surface [degC])."""
    from lasertwin.apps.trial import SpotTaskConfig, Trial, TrialConfig
    from lasertwin.bench.config import BenchConfig
    from lasertwin.common.blas import one_blas_thread
    from lasertwin.physics.tissue import get_tissue
    from lasertwin.tasks.spot import Profile

    cfg = TrialConfig(bench=BenchConfig(specimen=get_tissue("gelatin"), faults=faults, fidelity=fidelity),
                      task=SpotTaskConfig(Profile(ramp_s=ramp_s, hold_s=hold_s)))
    trial = Trial(cfg)
    probe = HottestSurface(trial.task)
    trial.task = probe
    with one_blas_thread():
        res = trial.run()
    return name, res, probe.hottest_c


def region_fault_trial(name: str, faults: FaultConfig, ramp_s: float, hold_s: float) -> tuple[str, Any, float]:
    """One region trial of the matrix: (name, its RegionResult, the hottest true surface [degC])."""
    from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig, RegionTaskConfig, run_region_trial
    from lasertwin.common.blas import one_blas_thread
    from lasertwin.physics.tissue import get_tissue
    from lasertwin.tasks.spot import Profile

    cfg = RegionConfig(bench=replace(REGION_BENCH, specimen=get_tissue("gelatin"), faults=faults),
                       task=RegionTaskConfig(profile=Profile(ramp_s=ramp_s, hold_s=hold_s), snapshot_period_s=0.0))
    with one_blas_thread():  # the planner's re-plans too, not only the bench's ticks
        res = run_region_trial(cfg)
    return name, res, float(np.max(res.series["surface_max_c"]))


def _interlock_text(event: dict[str, Any] | None) -> str:
    return f"{event['reason']} at {event['time_s']:.2f} s" if event else "-"


def _spot_rows(hold_s: float, workers: int, limit: float) -> dict[str, Any]:
    from lasertwin.common.pool import run_pool

    jobs = [(name, scenario(name), 20.0, hold_s) for name in FAULT_SCENARIOS]
    print(f"spot task: nominal gelatin, {20.0 + hold_s:g} s trials, interlock limit {limit:g} degC, "
          f"bound {limit + BOUND_K:g} degC")
    head = f"{'fault':<36} {'hottest':>9} {'RMSE':>7} {'over limit':>10} {'NaN':>4}  interlock"
    print(head)
    print("-" * (len(head) + 20))
    rows = {}
    for name, res, hottest in run_pool(spot_fault_trial, jobs, workers):
        m = res.metrics
        nan = any(np.isnan(v).any() for k, v in res.series.items() if k.startswith("t_true"))
        rows[name] = {**m, "hottest_true_c": hottest, "status": res.status, "interlock": res.interlock, "nan": bool(nan),
                      "within_bound": bool(hottest <= limit + BOUND_K)}
        print(f"{name:<36} {hottest:>7.2f} C {m['rmse_measured_k']:>5.2f} K {m['time_over_limit_s']:>8.2f} s "
              f"{str(nan):>4}  {_interlock_text(res.interlock)}")
    return rows


def _region_rows(hold_s: float, workers: int, limit: float) -> dict[str, Any]:
    from lasertwin.common.pool import run_pool

    jobs = [(name, scenario(name), 20.0, hold_s) for name in FAULT_SCENARIOS]
    print(f"\nregion task: 10 mm disc on nominal gelatin, {20.0 + hold_s:g} s trials, the interlock on the hottest pixel")
    head = f"{'fault':<36} {'hottest':>9} {'hold mean err':>13} {'over limit':>10} {'NaN':>4}  interlock"
    print(head)
    print("-" * (len(head) + 20))
    rows = {}
    for name, res, hottest in run_pool(region_fault_trial, jobs, workers):
        s, m = res.series, res.metrics
        nan = bool(np.isnan(s["mean_true_c"]).any())
        over = float(np.count_nonzero(s["surface_max_c"] > limit) * 0.01)
        rows[name] = {"max_true_c": hottest, "hottest_true_c": hottest,
                      "hold_mean_error_k": m.get("hold_mean_error_k", float("nan")), "time_over_limit_s": over,
                      "status": res.status, "interlock": res.interlock, "nan": nan,
                      "within_bound": bool(hottest <= limit + BOUND_K)}
        print(f"{name:<36} {hottest:>7.2f} C {rows[name]['hold_mean_error_k']:>11.2f} K {over:>8.2f} s {str(nan):>4}  "
              f"{_interlock_text(res.interlock)}")
    return rows


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """The fault matrix on the spot task and the region task (module docstring); ``quick``: a
    20 s hold instead of 70 s."""
    import os

    from lasertwin.physics.safety import SafetyConfig

    limit = SafetyConfig().max_temperature_c
    hold = 20.0 if quick else 70.0
    workers = os.cpu_count() or 1
    spot = _spot_rows(hold, workers, limit)
    region = _region_rows(hold, workers, limit)
    worst_spot = max(r["hottest_true_c"] for r in spot.values())
    worst_region = max(r["hottest_true_c"] for r in region.values())
    from .scanner import scanner_fault_rows

    scanner = scanner_fault_rows(0.1 if quick else 0.3, 0.0503 if quick else 0.1503)
    print(f"\nhottest true surface under any fault: spot task {worst_spot:.2f} degC, region task {worst_region:.2f} degC "
          f"(interlock limit {limit:g} degC, bound {limit + BOUND_K:g} degC)")
    return {"spot": spot, "region": region, "scanner": scanner, "worst_max_true_c": max(worst_spot, worst_region),
            "worst_spot_c": worst_spot, "worst_region_c": worst_region, "limit_c": limit,
            "bound_c": limit + BOUND_K}
