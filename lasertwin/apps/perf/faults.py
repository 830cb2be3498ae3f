"""``lasertwin bench faults``: the fault matrix, on both tasks (never a pass/fail).

Each fault of :data:`lasertwin.physics.faults.FAULT_SCENARIOS` is injected into a trial of the spot task
and into one of the region task, on nominal gelatin, through the same bench (so the same
interlock): it prints the hottest true surface temperature, the tracking error, the time over the
interlock's limit, NaN, and whether (and why) the interlock fired.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from lasertwin.physics.faults import FAULT_SCENARIOS, FaultConfig

__all__ = ["run_benchmark", "region_fault_trial"]


def region_fault_trial(name: str, faults: FaultConfig, hold_s: float) -> tuple[str, Any]:
    """One region trial of the matrix (a top-level function, so a process pool can run it)."""
    from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig, RegionTaskConfig, run_region_trial
    from lasertwin.physics.tissue import get_tissue
    from lasertwin.tasks.spot import Profile

    cfg = RegionConfig(bench=replace(REGION_BENCH, specimen=get_tissue("gelatin"), faults=faults),
                       task=RegionTaskConfig(profile=Profile(ramp_s=20.0, hold_s=hold_s), snapshot_period_s=0.0))
    return name, run_region_trial(cfg)


def _spot_rows(quick: bool) -> dict[str, Any]:
    from lasertwin.apps.study import TrialSpec, run_trials
    from lasertwin.physics.tissue import get_tissue
    from lasertwin.tasks.spot import Profile
    from lasertwin.apps.trial import SpotTaskConfig, TrialConfig
    from lasertwin.bench.config import BenchConfig

    profile = Profile(ramp_s=20.0, hold_s=20.0 if quick else 70.0)
    base = TrialConfig(bench=BenchConfig(specimen=get_tissue("gelatin")), task=SpotTaskConfig(profile))
    specs = [TrialSpec(name, k, replace(base, bench=replace(base.bench, faults=FaultConfig(**kw))))
             for k, (name, kw) in enumerate(FAULT_SCENARIOS.items())]
    limit = base.bench.safety.max_temperature_c
    rows = {}
    print(f"spot task: nominal gelatin, {profile.duration_s:g} s trials, interlock limit {limit:g} degC")
    head = f"{'fault':<36} {'max true':>9} {'RMSE':>7} {'over limit':>10} {'NaN':>4}  interlock"
    print(head)
    print("-" * (len(head) + 20))
    for spec, res in run_trials(specs, progress=False):
        m = res.metrics
        nan = any(np.isnan(v).any() for k, v in res.series.items() if k.startswith("t_true"))
        rows[spec.tissue] = {**m, "status": res.status, "interlock": res.interlock, "nan": bool(nan)}
        il = f"{res.interlock['reason']} at {res.interlock['time_s']:.2f} s" if res.interlock else "-"
        print(f"{spec.tissue:<36} {m['max_true_c']:>7.2f} C {m['rmse_measured_k']:>5.2f} K {m['time_over_limit_s']:>8.2f} s {str(nan):>4}  {il}")
    return rows


def _region_rows(quick: bool) -> dict[str, Any]:
    import os

    from lasertwin.common.pool import run_pool

    hold = 20.0 if quick else 70.0
    names = list(FAULT_SCENARIOS)
    jobs = [(name, FaultConfig(**FAULT_SCENARIOS[name]), hold) for name in names]
    print(f"\nregion task: 10 mm disc on nominal gelatin, {20.0 + hold:g} s trials")
    head = f"{'fault':<36} {'max true':>9} {'hold mean err':>13} {'over limit':>10} {'NaN':>4}  interlock"
    print(head)
    print("-" * (len(head) + 20))
    rows = {}
    for name, res in run_pool(region_fault_trial, jobs, os.cpu_count() or 1):
        s, m = res.series, res.metrics
        hottest = float(np.nanmax(s["surface_max_c"])) if "surface_max_c" in s else float(np.nanmax(s["max_true_c"]))
        nan = bool(np.isnan(s["mean_true_c"]).any())
        limit = res.config.bench.safety.max_temperature_c
        over = float(np.count_nonzero(s["surface_max_c"] > limit) * 0.01) if "surface_max_c" in s else float("nan")
        rows[name] = {"max_true_c": hottest, "hold_mean_error_k": m.get("hold_mean_error_k", float("nan")),
                      "time_over_limit_s": over, "status": res.status, "interlock": res.interlock, "nan": nan}
        il = f"{res.interlock['reason']} at {res.interlock['time_s']:.2f} s" if res.interlock else "-"
        print(f"{name:<36} {hottest:>7.2f} C {rows[name]['hold_mean_error_k']:>11.2f} K {over:>8.2f} s {str(nan):>4}  {il}")
    return rows


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """The fault matrix on the spot task and the region task (module docstring)."""
    spot = _spot_rows(quick)
    region = _region_rows(quick)
    limit = 60.0
    worst_spot = max(r["max_true_c"] for r in spot.values())
    worst_region = max(r["max_true_c"] for r in region.values())
    print(f"\nhottest true surface under any fault: spot task {worst_spot:.2f} degC, region task {worst_region:.2f} degC "
          f"(interlock limit {limit:g} degC)")
    return {"spot": spot, "region": region, "worst_max_true_c": max(worst_spot, worst_region),
            "worst_spot_c": worst_spot, "worst_region_c": worst_region, "limit_c": limit}
